"""The compiled DOP853 loop: scipy's DOP853 step, error control and dense output in C.

``castor_kernel.c`` repeats scipy's algorithm (``scipy.integrate._ivp.rk``:
the Runge-Kutta stages, DOP853's error norm, the step-size control, the
7th-order dense output) with the same coefficients, written here from
scipy's own tables into ``_dop853_coefficients.h``. scipy's solver object
keeps the state (its arrays are updated in place), so FMU states and the
numpy path are unchanged: the numpy backend keeps scipy's DOP853 itself.
One call advances to a target time and returns the state there.
"""

from __future__ import annotations

import ctypes
import pathlib

import numpy as np

from .inputs import PiecewiseInputs
from .variables import OUTPUT_NAMES

N_OUTPUTS = len(OUTPUT_NAMES)

__all__ = ["COEFFICIENTS_HEADER", "coefficients_header_text", "CStepper", "STEP_ERRORS"]

HERE = pathlib.Path(__file__).resolve().parent
COEFFICIENTS_HEADER = HERE / "_dop853_coefficients.h"
STEP_ERRORS = {1: "singular mass matrix or constraints", 2: "state became non-finite",
               5: "step size became too small", 6: "too many steps", 7: "an output became non-finite"}


def coefficients_header_text() -> str:
    """The C header of scipy's DOP853 coefficients (written by ``python -m castor.physics.integrator``)."""
    from scipy.integrate._ivp import dop853_coefficients as c

    def table(name: str, a: np.ndarray) -> str:
        a = np.asarray(a, dtype=float)
        if a.ndim == 1:
            body = ", ".join(repr(float(x)) for x in a)
        else:
            body = ",\n    ".join("{" + ", ".join(repr(float(x)) for x in row) + "}" for row in a)
            body = "\n    " + body + "\n"
        return f"static const double DOP_{name}{''.join(f'[{d}]' for d in a.shape)} = {{{body}}};"

    lines = ["/* DOP853 coefficients from scipy.integrate._ivp.dop853_coefficients (Hairer, Norsett",
             " * & Wanner's DOP853, as scipy uses them), written by castor.physics.integrator;",
             " * a test keeps them equal to scipy's. */",
             "#ifndef CASTOR_DOP853_COEFFICIENTS_H", "#define CASTOR_DOP853_COEFFICIENTS_H", "",
             f"#define DOP_N_STAGES {c.N_STAGES}", f"#define DOP_N_STAGES_EXTENDED {c.N_STAGES_EXTENDED}",
             f"#define DOP_INTERPOLATOR_POWER {c.INTERPOLATOR_POWER}", ""]
    lines += [table(name, getattr(c, name)) for name in ("A", "B", "C", "E3", "E5", "D")]
    return "\n".join(lines + ["", "#endif", ""])


def piecewise_vector(inputs: PiecewiseInputs) -> np.ndarray:
    return np.array([inputs.t0, inputs.v, inputs.y_support, inputs.vy_support, inputs.F_load, inputs.M_steer,
                     inputs.ay_support])


class CStepper:
    """Advances a scipy DOP853 solver with the compiled loop (same steps, same results)."""

    def __init__(self, lib: ctypes.CDLL, kernel, n: int) -> None:
        self.kernel = kernel
        self.n = n
        self._F = np.zeros((7, n))
        self._sc = np.zeros(10)
        self._piece = np.zeros(7)
        self._out = np.zeros(n)
        self.outputs = np.zeros(N_OUTPUTS)      # the outputs at the target (advance_with_outputs)
        self._inputs = None
        self._args: tuple = ()
        self._arrays: tuple | None = None
        self._piece_address, self._F_address = self._piece.ctypes.data, self._F.ctypes.data
        self._sc_address, self._out_address = self._sc.ctypes.data, self._out.ctypes.data
        self._many = lib.castor_dop853_advance_many
        self._fn_ctx = lib.castor_dop853_advance_ctx
        self._fn_outputs_ctx = lib.castor_dop853_advance_outputs_ctx

    def _load(self, solver, inputs: PiecewiseInputs) -> None:
        """Copy the solver's scalars into the C buffer (its arrays are shared in place; their
        addresses are looked up again only when the solver or its arrays change)."""
        sc = self._sc
        arrays = self._arrays
        if (arrays is not None and arrays[0] is solver and solver.t == sc[0] and solver.y is arrays[1]
                and solver.f is arrays[2] and solver.y_old is arrays[4]):
            # the solver as this stepper left it (the common case, every doStep): no reload
            sc[4], sc[8], sc[9] = solver.t_bound, 0.0, 0.0
            if inputs is not self._inputs:
                self._piece[:] = piecewise_vector(inputs)
                self._inputs = inputs
            return
        if solver.y_old is None:
            solver.y_old = np.zeros(self.n)
        if not (solver.y.flags.c_contiguous and solver.y.flags.writeable):
            solver.y = np.ascontiguousarray(solver.y, dtype=float).copy()
        if not (solver.f.flags.c_contiguous and solver.f.flags.writeable):
            solver.f = np.ascontiguousarray(solver.f, dtype=float).copy()
        sc = self._sc
        arrays = (solver, solver.y, solver.f, solver.K_extended, solver.y_old)
        if self._arrays is None or any(a is not b for a, b in zip(arrays, self._arrays)):
            if self._arrays is None or arrays[0] is not self._arrays[0]:
                sc[7] = 0.0                # another solver: recompute the interpolant
            k = self.kernel
            self._args = (k._args_rhs[0], k._args_rhs[1], self._piece_address, self.n, solver.y.ctypes.data,
                          solver.f.ctypes.data, solver.K_extended.ctypes.data, solver.y_old.ctypes.data,
                          self._F_address, self._sc_address)
            self._ctx = (ctypes.c_void_p * 12)(*self._args, self._out_address, self.outputs.ctypes.data)
            self._ctx_address = ctypes.addressof(self._ctx)
            self._arrays = arrays
        if sc[0] != solver.t:
            sc[7] = 0.0                    # a restored solver: recompute the interpolant
        sc[0], sc[1] = solver.t, (solver.t_old if solver.t_old is not None else solver.t)
        sc[2] = solver.h_abs
        sc[3] = solver.h_previous if solver.h_previous is not None else 0.0
        sc[4], sc[5], sc[6] = solver.t_bound, solver.rtol, float(solver.atol)
        sc[8], sc[9] = 0.0, 0.0
        if inputs is not self._inputs:
            self._piece[:] = piecewise_vector(inputs)
            self._inputs = inputs

    def advance_many(self, solver, inputs: PiecewiseInputs, times: np.ndarray, max_angle: float
                     ) -> tuple[int, np.ndarray, int]:
        """States at increasing times [s] in one call; (code, states, number of states written)."""
        self._load(solver, inputs)
        times = np.ascontiguousarray(times, dtype=float)
        states = np.empty((len(times), self.n))
        done = ctypes.c_int(0)
        code = self._many(*self._args, times.ctypes.data, len(times), max_angle, states.ctypes.data,
                          ctypes.byref(done))
        self._store(solver)
        return code, states, done.value

    def advance(self, solver, inputs: PiecewiseInputs, t_target: float, max_steps: int | None,
                max_angle: float) -> tuple[int, np.ndarray]:
        """Step ``solver`` until it reaches t_target [s]; (C return code, state at t_target)."""
        self._load(solver, inputs)
        code = self._fn_ctx(self._ctx_address, t_target, float(max_steps or 1e18), max_angle)
        self._store(solver)
        return code, self._out

    def advance_with_outputs(self, solver, inputs: PiecewiseInputs, t_target: float, max_steps: float,
                             max_angle: float) -> tuple[int, int]:
        """:meth:`advance`, then the outputs at t_target in the same compiled call (in ``self.outputs``;
        the state in ``self._out``). Returns (C return code, RHS evaluations)."""
        self._load(solver, inputs)
        code = self._fn_outputs_ctx(self._ctx_address, t_target, max_steps, max_angle)
        return code, self._store(solver)

    def _store(self, solver) -> int:
        """scipy's bookkeeping as in OdeSolver.step, from the C buffer; returns the RHS evaluations."""
        t, t_old, h_abs, h_previous, _, _, _, _, nfev, steps = self._sc.tolist()
        if steps > 0:                     # at least one step
            solver.t_old = t_old
            solver.h_previous = h_previous
        solver.t = t
        solver.h_abs = h_abs
        nfev = int(nfev)
        solver.nfev += nfev
        if t >= solver.t_bound:
            solver.status = "finished"
        return nfev


def main() -> int:
    COEFFICIENTS_HEADER.write_text(coefficients_header_text())
    print(COEFFICIENTS_HEADER)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
