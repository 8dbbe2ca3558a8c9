"""Evaluation backends of the castor's dynamics: the compiled C library or numpy.

Both implement the same algorithm (coordinate-partitioned state, constraint
projection, Udwadia-Kalaba) from the same generated expressions. The C library
(`castor.native.library`, sources in ``castor/native/csrc``) is the one
implementation the FMUs and the simulations run; numpy is its test oracle, and the
fallback where no C compiler exists. ``CASTOR_KERNEL=numpy`` forces numpy,
``CASTOR_KERNEL=c`` makes a missing library an error.
"""

from __future__ import annotations

import ctypes
import os
import warnings
from dataclasses import fields

import numpy as np

from castor.native.component import declare as _declare   # the library's one signature table
from castor.oracle import _generated as gen
from castor.oracle.dynamics import IDELTA, IPSI, ITHETA, IX, IY, IZ, CastorDynamics
from castor.oracle.manifold import Manifold
from castor.spec.errors import IntegrationError
from castor.spec.inputs import InputValues
from castor.spec.parameters import Parameters
from castor.spec.schema import FULL, N_FULL
from castor.spec.variables import OUTPUT_NAMES, PARAMETERS

__all__ = ["NumpyKernel", "CKernel", "CInputs", "make_kernel", "output_values", "parameter_vector",
           "N_OUTPUTS", "N_FULL"]

N_OUTPUTS = len(OUTPUT_NAMES)
Q, QD = FULL["q"], FULL["qd"]           # where q and qd lie in castor_outputs' second buffer
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class CInputs(ctypes.Structure):
    """castor_inputs (castor_model.h): the fields of `InputValues`."""

    _fields_ = [(f.name, ctypes.c_double) for f in fields(InputValues)]


def parameter_vector(params: Parameters) -> np.ndarray:
    """The parameters in catalogue order, as the C library takes them (Booleans and Integers as numbers)."""
    return np.array([float(getattr(params, v.name)) for v in PARAMETERS], dtype=float)


def _c_inputs(u: InputValues, target: CInputs) -> CInputs:
    for f in fields(InputValues):
        setattr(target, f.name, getattr(u, f.name))
    return target


def input_table(rows: list[InputValues]) -> np.ndarray:
    """The inputs at n instants as an array of castor_inputs structs: n rows of CInputs' fields (those of
    `InputValues`, in their order), so that row k's memory is the k-th struct
    (``castor_outputs_many`` reads it so)."""
    names = [field[0] for field in CInputs._fields_]
    return np.array([[getattr(u, name) for name in names] for u in rows], dtype=float).reshape(len(rows), len(names))


def output_values(dyn: CastorDynamics, manifold: Manifold, q: np.ndarray, qd: np.ndarray,
                  u: InputValues, y_tyre: float = 0.0) -> dict[str, float]:
    """Outputs at one consistent state (q, qd) with inputs u (and tyre deflection y_tyre [m])."""
    acc = dyn.accelerations(q, qd, u, y_tyre)
    F_A, M_A = dyn.support_wrench(q, qd, acc, u)
    P = gen.geometry(q, dyn.support_motion(u), dyn.p)[0:3]
    res_contact, res_slip = manifold.residuals(q, qd, u)
    c, s = np.cos(u.psi_support), np.sin(u.psi_support)

    def support_frame(vec: np.ndarray) -> tuple[float, float, float]:
        return c * vec[0] + s * vec[1], -s * vec[0] + c * vec[1], vec[2]
    F_long, F_lat, F_normal = acc.ground
    tyre = acc.tyre
    return {
        "delta": q[IDELTA], "delta_dot": qd[IDELTA], "psi": q[IPSI], "psi_dot": qd[IPSI],
        "theta_dot": qd[ITHETA], "x": q[IX], "y": q[IY], "z": q[IZ], "x_P": P[0], "y_P": P[1],
        "F_long": F_long, "F_lat": F_lat, "F_normal": F_normal,
        "F_A_x": F_A[0], "F_A_y": F_A[1], "F_A_z": F_A[2],
        "M_A_x": M_A[0], "M_A_y": M_A[1], "M_A_z": M_A[2],
        "residual_contact": res_contact, "residual_slip": res_slip,
        "energy": dyn.energy(q, qd, u), "contact_ok": bool(F_normal >= 0.0),
        "alpha": tyre.alpha if tyre else 0.0, "y_tyre": tyre.y if tyre else 0.0,
        "F_tyre": tyre.F if tyre else 0.0, "M_tyre": tyre.M_align if tyre else 0.0,
        **dict(zip(("F_support_x", "F_support_y", "F_support_z"), support_frame(F_A))),
        **dict(zip(("M_support_x", "M_support_y", "M_support_z"), support_frame(M_A))),
    }


class NumpyKernel:
    """The hot path in numpy (the reference backend)."""

    name = "numpy"

    def __init__(self, dynamics: CastorDynamics, manifold: Manifold) -> None:
        self.dyn = dynamics
        self.manifold = manifold

    def rhs(self, s: np.ndarray, u: InputValues) -> np.ndarray:
        man = self.manifold
        q, qd = man.full_state(s, u)
        if man.tyre_index is None:
            qdd = self.dyn.accelerations(q, qd, u).qdd
            return np.concatenate((qd[man.pos_idx], man.velocity_rates(qd, qdd, u)))
        acc = self.dyn.accelerations(q, qd, u, s[man.tyre_index])
        assert acc.tyre is not None         # a tyre state: the dynamics have the elastic tyre
        return np.concatenate((qd[man.pos_idx], man.velocity_rates(qd, acc.qdd, u), [acc.tyre.y_dot]))

    def outputs(self, s: np.ndarray, u: InputValues) -> dict[str, float]:
        q, qd = self.manifold.full_state(s, u)
        return output_values(self.dyn, self.manifold, q, qd, u, self.manifold.tyre_deflection(s))

    def full_state(self, s: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray]:
        return self.manifold.full_state(s, u)

    def initial_state(self, u: InputValues) -> np.ndarray:
        """The consistent initial state of the parameters' initial conditions (docs/model.md section 4)."""
        p = self.dyn.params
        q, qd = self.manifold.consistent_initial_state(p.delta_0, p.psi_0, p.delta_dot_0, p.y_0, u)
        return self.manifold.reduce(q, qd, p.y_tyre_0, u)

    def jump(self, s: np.ndarray, u_old: InputValues, u_new: InputValues) -> tuple[np.ndarray, np.ndarray]:
        """(state after an input jump, the castor's impulse on the support [N s] along ground x and y): y
        follows a rigid support and the velocities take the mass-weighted least change (the momentum
        kept when the support's yaw rate jumps)."""
        man, dyn = self.manifold, self.dyn
        q, qd = man.full_state(s, u_old)
        if dyn.rigid:
            q[IY] = u_new.y_support
        qd, multipliers = man.impulse_and_multipliers(q, qd, u_new, u_old=u_old)
        rows = dyn.rows
        e_f, e_s = dyn.support_axes(u_new)
        along = (-multipliers[rows.index("x")], -multipliers[rows.index("y")] if dyn.rigid else 0.0)
        impulse = np.array([along[0] * e_f[0] + along[1] * e_s[0], along[0] * e_f[1] + along[1] * e_s[1]])
        return man.reduce(q, qd, man.tyre_deflection(s), u_new), impulse

    def output_list(self, s: np.ndarray, u: InputValues) -> list[float]:
        """The outputs in OUTPUT_NAMES order as Python floats."""
        return [float(x) for x in self.output_row(s, u)[0]]

    def output_row(self, s: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(outputs in OUTPUT_NAMES order, q, qd) as arrays."""
        q, qd = self.manifold.full_state(s, u)
        out = output_values(self.dyn, self.manifold, q, qd, u, self.manifold.tyre_deflection(s))
        return np.array([float(out[n]) for n in OUTPUT_NAMES]), q, qd

    def output_rows(self, states: np.ndarray, rows: list[InputValues]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outputs (n x N_OUTPUTS), q and qd (n x 6) at n states, each with its inputs."""
        n = len(states)
        table, qs, qds = np.empty((n, len(OUTPUT_NAMES))), np.empty((n, 6)), np.empty((n, 6))
        for j, (state, u) in enumerate(zip(states, rows)):
            table[j], qs[j], qds[j] = self.output_row(state, u)
        return table, qs, qds


class CKernel:
    """The dynamics in the compiled library, called through ctypes with preallocated buffers."""

    name = "c"

    def __init__(self, dynamics: CastorDynamics, manifold: Manifold, lib: ctypes.CDLL) -> None:
        self.dyn = dynamics
        self.manifold = manifold
        self.lib = lib
        _declare(lib)
        self._par = parameter_vector(dynamics.params)
        self._model = ctypes.create_string_buffer(int(lib.castor_model_size()))
        if lib.castor_model_init(self._model, self._par.ctypes.data_as(_DOUBLE_P)):
            raise IntegrationError(f"no coordinate partition for the rows {dynamics.rows}")
        n = manifold.n_state
        if int(lib.castor_model_state_size(self._model)) != n:
            raise IntegrationError("the compiled model's state size differs from the numpy partition's")
        self._u, self._u2 = CInputs(), CInputs()
        self._s, self._sdot = np.zeros(n), np.zeros(n)
        self._out, self._full = np.zeros(N_OUTPUTS), np.zeros(N_FULL)
        self._q, self._qd = np.zeros(6), np.zeros(6)
        self._impulse = np.zeros(2)
        ptr = lambda a: a.ctypes.data_as(_DOUBLE_P)  # noqa: E731
        self._p_s, self._p_sdot = ptr(self._s), ptr(self._sdot)
        self._p_out, self._p_full = ptr(self._out), ptr(self._full)
        self._p_q, self._p_qd = ptr(self._q), ptr(self._qd)
        self._p_par, self._p_impulse = ptr(self._par), ptr(self._impulse)
        self._u_ref, self._u2_ref = ctypes.byref(self._u), ctypes.byref(self._u2)

    @property
    def model(self) -> ctypes.Array:
        """The castor_model buffer (castor_model.h)."""
        return self._model

    def _load(self, s: np.ndarray, u: InputValues) -> None:
        self._s[:] = s
        _c_inputs(u, self._u)

    def rhs(self, s: np.ndarray, u: InputValues) -> np.ndarray:
        self._load(s, u)
        if self.lib.castor_rhs(self._model, self._u_ref, self._p_s, self._p_sdot):
            raise IntegrationError(f"singular mass matrix or constraints at state {s}")
        return self._sdot.copy()

    def _outputs(self, s: np.ndarray, u: InputValues) -> None:
        self._load(s, u)
        if self.lib.castor_outputs(self._model, self._u_ref, self._p_s, self._p_out, self._p_full):
            raise IntegrationError(f"singular mass matrix or constraints at state {s}")

    def outputs(self, s: np.ndarray, u: InputValues) -> dict[str, float]:
        self._outputs(s, u)
        out = dict(zip(OUTPUT_NAMES, self._out.tolist()))
        out["contact_ok"] = bool(out["contact_ok"])
        return out

    def output_list(self, s: np.ndarray, u: InputValues) -> list[float]:
        """The outputs in OUTPUT_NAMES order as Python floats (contact_ok as 1.0 / 0.0)."""
        self._outputs(s, u)
        return self._out.tolist()

    def output_row(self, s: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(outputs in OUTPUT_NAMES order, q, qd) as arrays (copies)."""
        self._outputs(s, u)
        return self._out.copy(), self._full[Q].copy(), self._full[QD].copy()

    def output_rows(self, states: np.ndarray, rows: list[InputValues]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outputs (n x N_OUTPUTS), q and qd (n x 6) at n states, each with its inputs (one compiled call)."""
        return self.output_table(states, input_table(rows))

    def output_table(self, states: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outputs (n x N_OUTPUTS), q and qd (n x 6) at n states with inputs U (a row per state,
        `input_table`)."""
        states = np.ascontiguousarray(states, dtype=float)
        U = np.ascontiguousarray(U, dtype=float)
        n = len(states)
        out, full = np.empty((n, N_OUTPUTS)), np.empty((n, N_FULL))
        code = self.lib.castor_outputs_many(self._model, U.ctypes.data_as(ctypes.POINTER(CInputs)),
                                            states.ctypes.data_as(_DOUBLE_P), n, out.ctypes.data_as(_DOUBLE_P),
                                            full.ctypes.data_as(_DOUBLE_P))
        if code:
            raise IntegrationError(f"singular mass matrix or constraints at state {states[code - 1]}")
        return out, full[:, Q], full[:, QD]

    def full_state(self, s: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray]:
        self._load(s, u)
        if self.lib.castor_full_state(self._model, self._u_ref, self._p_s, self._p_q, self._p_qd):
            raise IntegrationError(f"singular velocity constraints at state {s}")
        return self._q.copy(), self._qd.copy()

    def initial_state(self, u: InputValues) -> np.ndarray:
        """The consistent initial state of the parameters' initial conditions (docs/model.md section 4)."""
        _c_inputs(u, self._u)
        if self.lib.castor_initial_state(self._model, self._p_par, self._u_ref, self._p_s):
            raise IntegrationError("the initial velocity constraints are singular")
        return self._s.copy()

    def jump(self, s: np.ndarray, u_old: InputValues, u_new: InputValues) -> tuple[np.ndarray, np.ndarray]:
        """(state after an input jump, the castor's impulse on the support [N s] along x and y)."""
        self._load(s, u_old)
        _c_inputs(u_new, self._u2)
        if self.lib.castor_jump(self._model, self._u_ref, self._u2_ref, self._p_s, self._p_impulse):
            raise IntegrationError(f"the constraints after the input jump are singular at state {s}")
        return self._s.copy(), self._impulse.copy()


_WARNED = False


def make_kernel(dynamics: CastorDynamics, manifold: Manifold, backend: str | None = None
                ) -> NumpyKernel | CKernel:
    """The C library when available (or required), else numpy.

    ``backend``: "c", "numpy" or None (from ``$CASTOR_KERNEL``, default: C if possible).
    """
    choice = (backend or os.environ.get("CASTOR_KERNEL") or "auto").lower()
    if choice not in ("auto", "c", "numpy"):
        raise ValueError(f"kernel backend {choice!r} is invalid: allowed 'c', 'numpy' or 'auto'")
    if choice == "numpy":
        return NumpyKernel(dynamics, manifold)
    from castor.native.library import library_error, load_library
    lib = load_library()
    if lib is None:
        if choice == "c":
            raise RuntimeError(f"the compiled castor library is unavailable: {library_error()}")
        global _WARNED
        if not _WARNED:
            _WARNED = True
            warnings.warn(f"using the numpy backend (about 25x slower): the C library is unavailable "
                          f"({library_error()}); set CASTOR_KERNEL=numpy to silence this", RuntimeWarning,
                          stacklevel=2)
        return NumpyKernel(dynamics, manifold)
    return CKernel(dynamics, manifold, lib)
