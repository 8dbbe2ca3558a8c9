"""Batched linearization: the state matrices and eigenvalues of many gears at many operating points.

`eigenvalues_batch` is `castor.eigenvalues` over a grid of configurations (gears) x operating
points in one call, and `state_matrices_batch` is `castor.state_matrix` so: the same matrices and
eigenvalues (to 1e-10 relative, tests/test_batched.py), the same refusals in the same words.

Configurations: one `Parameters`, or a sequence of them, optionally with ``vary``: a mapping of
parameter names to 1-D arrays of values, one per configuration, that replace the given ones (an
atlas over 1-4 parameters passes its flattened grid, a Monte Carlo its samples; no `Parameters`
object is built per configuration). Every configuration is validated as `Parameters` validates:
a value outside its range, or a combination a rule of castor.spec.rules refuses, raises one
`ParameterError` naming the parameter, the configuration and the allowed range (with
``invalid="refuse"``, the configuration is refused at all its points instead, that error's message
its reason).

Operating points: ``v`` [m/s], ``F_load`` [N], ``radius`` [m] (inf: straight running) and
``delta_command`` [rad], each a number, a 1-D array over the points, or a 2-D array
(configurations x points) that broadcasts to the grid (n_configurations, n_points). A point
outside the model's range is not an exception but a refusal: ``ok`` false and ``reason`` the
message `castor.eigenvalues` raises there (the checks of `castor.physics.operating_point`, the
turn radius; a steady turn Newton's method does not find; a singular linearization).

Arrays of the results have the grid's shape (n_configurations, n_points) and, for eigenvalues, a
last axis of the largest reduced state's size, ``size`` being each configuration's (3 to 7 with
the elastic support, free camber and tyre): eigenvalues are sorted as `castor.eigenvalues` sorts
them (by decreasing real part) and padded with NaN beyond ``size``; a refused point is all NaN.
`EigenvalueBatch.dominant` selects the least damped oscillatory mode as `castor.dominant_mode`
does, for every point at once.

Inside, one compiled call per `CHUNK` points (castor_linearize.c) evaluates the reduced dynamics
and their Jacobians at the points' straight-rolling states: the same right-hand side (castor_rhs)
at the same states with the same central differences as `castor.state_matrix` (step
JACOBIAN_STEP, truncation error O(step^2), about 1e-12 relative; linearization's module
docstring), so that the matrices are the scalar path's to the last bit, or to rounding in a turn.
The equilibria of a turn or a steering command are Newton's iterations of the scalar path,
vectorized in numpy over the chunk (stacked LAPACK solves, one compiled call per iteration for f
and J at every point still iterating). The eigenvalues are numpy's stacked eigvals, one stack per
state size. Without the compiled library (CASTOR_KERNEL=numpy, or no compiler) the batch loops
over `castor.state_matrix` on the numpy model, with the same results to rounding.
"""

from __future__ import annotations

import ctypes
import functools
import math
import os
import re
import types
from collections.abc import Mapping, Sequence
import dataclasses
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from castor.native.component import declare
from castor.oracle.dynamics import CastorDynamics
from castor.oracle.manifold import Manifold
from castor.spec.errors import ArgumentError, CastorError, ParameterError
from castor.spec.inputs import InputValues
from castor.spec.parameters import Parameters, announced
from castor.spec.schema import MAX_STATE
from castor.spec.variables import PARAMETER_NAMES, PARAMETERS, by_name, closest_names, typed_value

from .linearization import (JACOBIAN_STEP, OSCILLATORY_MIN_FREQ, TURN_MAX_ITERATIONS, TURN_TOLERANCE,
                            _check_operating_point, no_turn_message, state_matrix)
from .operating_point import TYRE_MIN_SPEED

__all__ = ["StateMatrixBatch", "EigenvalueBatch", "DominantModes", "state_matrices_batch", "eigenvalues_batch",
           "parameter_table", "MAX_TURN_RATE"]

MAX_TURN_RATE = 10.0        # rad/s: |v / radius|, r_support's range (as castor.state_matrix refuses it)
CHUNK = 4096                # points per compiled call: its buffers stay small whatever the batch's size
EIGENVALUE_ROWS = 65536     # points whose state matrices eigenvalues_batch holds at once (~25 MB at most)
SINGULAR = "singular mass matrix or constraints at the operating point"
_INDEX = {name: i for i, name in enumerate(PARAMETER_NAMES)}
_OPERATING_POINT = ("v", "F_load", "radius", "delta_command")
_STRIDE = MAX_STATE - 2     # CASTOR_LIN_MAX (castor_linearize.h): the compiled outputs' stride
_INPUT_FIELDS = tuple(f.name for f in dataclasses.fields(InputValues))     # castor_inputs' fields, in order
_D = ctypes.POINTER(ctypes.c_double)
_INTS = ctypes.POINTER(ctypes.c_int)


@dataclass(frozen=True)
class StateMatrixBatch:
    """The reduced state matrices of a grid of configurations x operating points (module docstring).

    ``matrices[c, k]`` is `castor.state_matrix` of configuration c at point k, its leading
    ``size[c]`` x ``size[c]`` block (NaN beyond it, and everywhere at a refused point).
    """

    matrices: np.ndarray     # (n_configurations, n_points, n, n) [1/s and mixed units: the reduced state's]
    size: np.ndarray         # (n_configurations,) int: each configuration's reduced state size
    ok: np.ndarray           # (n_configurations, n_points) bool: linearized
    reason: np.ndarray       # (n_configurations, n_points) str objects: why not ('' where ok)
    v: np.ndarray            # (n_configurations, n_points) [m/s]: each point's speed

    @property
    def shape(self) -> tuple[int, int]:
        """(n_configurations, n_points)."""
        return cast(tuple[int, int], self.ok.shape)

    def eigenvalues(self) -> EigenvalueBatch:
        """The eigenvalues of every matrix (numpy's stacked eigvals, one group per state size)."""
        n_c, n_p = self.shape
        n_max = self.matrices.shape[-1]
        ev = np.full((n_c, n_p, n_max), complex(math.nan, math.nan))
        for n in np.unique(self.size):
            rows = np.flatnonzero(self.size == n)
            sub_ok = self.ok[rows]
            if not sub_ok.any():
                continue
            c_idx, p_idx = np.nonzero(sub_ok)
            A = self.matrices[rows[c_idx], p_idx][:, :n, :n]
            w = np.linalg.eigvals(A).astype(complex)
            order = np.argsort(-w.real, axis=-1)
            ev[rows[c_idx], p_idx, :n] = np.take_along_axis(w, order, axis=-1)
        return EigenvalueBatch(ev, self.size, self.ok, self.reason, self.v)


@dataclass(frozen=True)
class DominantModes:
    """The least damped oscillatory mode at every point (`castor.dominant_mode`'s), NaN where there
    is none: ``ok`` false, with the reason (a refusal's, or 'no oscillatory mode at v = ... m/s')."""

    eigenvalue: np.ndarray   # (n_configurations, n_points) complex [1/s]
    zeta: np.ndarray         # damping ratio -Re(s)/|s| [-] (negative: unstable)
    omega_s: np.ndarray      # damped natural frequency |Im(s)| [rad/s]
    omega_n: np.ndarray      # undamped natural frequency |s| [rad/s]
    ok: np.ndarray           # bool: an oscillatory mode was found
    reason: np.ndarray       # str objects: why not ('' where ok)


@dataclass(frozen=True)
class EigenvalueBatch:
    """The eigenvalues of a grid of configurations x operating points (module docstring).

    ``eigenvalues[c, k, :size[c]]`` is `castor.eigenvalues` of configuration c at point k (sorted by
    decreasing real part); NaN beyond ``size[c]`` and at a refused point (``ok`` false).
    """

    eigenvalues: np.ndarray  # (n_configurations, n_points, n) complex [1/s]
    size: np.ndarray         # (n_configurations,) int
    ok: np.ndarray           # (n_configurations, n_points) bool
    reason: np.ndarray       # (n_configurations, n_points) str objects ('' where ok)
    v: np.ndarray            # (n_configurations, n_points) [m/s]

    @property
    def shape(self) -> tuple[int, int]:
        """(n_configurations, n_points)."""
        return cast(tuple[int, int], self.ok.shape)

    @property
    def growth_rate(self) -> np.ndarray:
        """max Re(s) [1/s] at every point (NaN where refused)."""
        re = self.eigenvalues.real
        out = np.full(self.shape, math.nan)
        np.max(re, axis=-1, out=out, where=np.isfinite(re), initial=-math.inf)
        out[~self.ok] = math.nan
        return out

    def dominant(self) -> DominantModes:
        """The least damped oscillatory mode at every point, as `castor.dominant_mode` selects it: of
        the roots with Im(s) > OSCILLATORY_MIN_FREQ, the least zeta (the first in the sorted order on
        a tie)."""
        s = self.eigenvalues
        osc = np.isfinite(s) & (s.imag > OSCILLATORY_MIN_FREQ)
        with np.errstate(invalid="ignore", divide="ignore"):
            wn = np.hypot(s.real, s.imag)      # abs(complex)'s rounding (np.abs differs in the last bit)
            zeta = np.where(osc, -s.real / wn + 0.0, math.inf)
        k = np.argmin(zeta, axis=-1)[..., None]
        found = np.take_along_axis(osc, k, axis=-1)[..., 0]
        pick = np.where(found, np.take_along_axis(s, k, axis=-1)[..., 0], complex(math.nan, math.nan))
        reason = self.reason.copy()
        for c, p in zip(*np.nonzero(self.ok & ~found)):
            reason[c, p] = f"no oscillatory mode at v = {float(self.v[c, p])} m/s"
        return DominantModes(pick, np.where(found, np.take_along_axis(zeta, k, axis=-1)[..., 0], math.nan),
                             np.abs(pick.imag), np.hypot(pick.real, pick.imag), found, reason)


# ---------------------------------------------------------------- the configurations

def _configurations(params: Parameters | Sequence[Parameters], vary: Mapping[str, ArrayLike] | None
                    ) -> tuple[np.ndarray, set[str]]:
    """The configurations' table, not validated, and the names varied (`parameter_table`)."""
    bases = [params] if isinstance(params, Parameters) else list(params)
    if not bases or not all(isinstance(p, Parameters) for p in bases):
        raise ArgumentError("params is invalid: allowed a Parameters or a non-empty sequence of Parameters")
    base_table = np.array([[float(getattr(p, name)) for name in PARAMETER_NAMES] for p in bases])
    columns: dict[str, np.ndarray] = {}
    for name, values in (vary or {}).items():
        if name not in _INDEX:
            raise ParameterError(name, values, f"a parameter name ({closest_names(name, PARAMETER_NAMES)})")
        try:
            column = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            raise ArgumentError(f"vary[{name!r}] is invalid: allowed an array of numbers") from None
        if column.ndim > 1:
            raise ArgumentError(f"vary[{name!r}] has shape {column.shape}: allowed a number or a 1-D array "
                                "(one value per configuration)")
        columns[name] = column
    shapes = [(len(bases),)] + [c.shape for c in columns.values()]
    try:
        n_c = int(np.broadcast_shapes(*shapes)[0]) if shapes else 1
    except ValueError:
        lengths = ", ".join(f"{name}: {c.shape[0] if c.ndim else 1}" for name, c in columns.items())
        raise ArgumentError(f"vary's arrays and params do not broadcast: {len(bases)} Parameters, {lengths}; "
                            "allowed arrays of one length (or 1)") from None
    table = np.broadcast_to(base_table, (n_c, len(PARAMETER_NAMES))).copy()
    for name, column in columns.items():
        table[:, _INDEX[name]] = column
    return table, set(columns)


def parameter_table(params: Parameters | Sequence[Parameters],
                    vary: Mapping[str, ArrayLike] | None = None) -> np.ndarray:
    """The configurations as a table (n_configurations x the catalogue's parameters, in its order,
    Booleans and Integers as numbers), validated as `Parameters` validates (module docstring):
    ParameterError for the first configuration it refuses."""
    table, changed = _configurations(params, vary)
    errors = _invalid(table, changed)
    if errors:
        raise errors[min(errors)]
    return table


def _invalid(table: np.ndarray, changed: set[str]) -> dict[int, ParameterError]:
    """The configurations a `Parameters` would refuse, each with its ParameterError (naming it): the
    checks of castor.Parameters in C (castor_check_parameters_many: the catalogue's ranges and the rules
    of castor.spec.rules, generated into castor_rules.c), or `Parameters` itself without the library.
    Only the varied parameters (``changed``) can be wrong: without any, every configuration is valid."""
    errors: dict[int, ParameterError] = {}
    if not changed:
        return errors
    lib = _library()
    if lib is None:
        for i, row in enumerate(table):
            try:
                _parameters(row)
            except ParameterError as exc:
                errors[i] = ParameterError(exc.name, exc.value, f"{exc.allowed} (configuration {i})")
        return errors
    par = np.ascontiguousarray(table, dtype=float)
    blamed = bytes(1 if name in changed else 0 for name in PARAMETER_NAMES)
    why = ctypes.create_string_buffer(1024)
    start = 0
    while start < len(par):
        first = int(lib.castor_check_parameters_many(par[start:].ctypes.data_as(_D), len(par) - start, blamed, why,
                                                     len(why)))
        if first < 0:
            raise RuntimeError("castor_check_parameters_many refused its arguments")
        if first == 0:
            break
        i = start + first - 1
        text = why.value.decode("utf-8", "replace")
        found = re.match(r"parameter '(\w+)' = .*? is invalid: allowed (.*)", text, re.S)
        if found is None:
            errors[i] = ParameterError("?", math.nan, f"{text} (configuration {i})")
        else:
            name, allowed = found.groups()
            value = typed_value(by_name(name), float(table[i, _INDEX[name]]))
            errors[i] = ParameterError(name, value, f"{allowed} (configuration {i})")
        start = i + 1
    return errors


def _parameters(row: np.ndarray) -> Parameters:
    fields: dict[str, Any] = {v.name: typed_value(v, float(x)) for v, x in zip(PARAMETERS, row)}
    with announced():
        return Parameters(**fields)


# ---------------------------------------------------------------- the operating points

def _grid(n_c: int, **arrays: ArrayLike) -> dict[str, np.ndarray]:
    """The operating point's arrays broadcast to (n_c, n_points) (module docstring); ArgumentError
    naming the one that does not fit."""
    out = {}
    for name, value in arrays.items():
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ArgumentError(f"{name} is invalid: allowed a number or an array of numbers") from None
        if a.ndim > 2:
            raise ArgumentError(f"{name} has shape {a.shape}: allowed a number, a 1-D array (the points) or a "
                                "2-D array (configurations x points)")
        out[name] = a if a.ndim == 2 else a.reshape(1, -1)
    shape: tuple[int, ...] = (n_c, 1)
    for name, a in out.items():
        try:
            shape = np.broadcast_shapes(shape, a.shape)
        except ValueError:
            raise ArgumentError(f"{name} has shape {a.shape}, which does not broadcast to the grid {shape} "
                                "(configurations x points)") from None
    return {name: np.broadcast_to(a, shape) for name, a in out.items()}


def _in_range(name: str, x: np.ndarray) -> np.ndarray:
    """castor.spec.variables.in_range of a real input, elementwise."""
    var = by_name(name)
    ok = np.isfinite(x)
    if var.low is not None:
        ok &= x >= var.low
    if var.high is not None:
        ok &= x <= var.high
    return ok


def _refused(table: np.ndarray, points: dict[str, np.ndarray]) -> np.ndarray:
    """Where `_check_operating_point` refuses (its checks, elementwise; `_reason` gives its words)."""
    v, F_load, radius, command = (points[n] for n in _OPERATING_POINT)
    mass_g = ((table[:, _INDEX["m_arm"]] + table[:, _INDEX["m_wheel"]]) * table[:, _INDEX["g"]])[:, None]
    tyre = (table[:, _INDEX["tyre"]] != 0.0)[:, None]
    good = _in_range("v", v) & _in_range("F_load", F_load)
    good &= ~(mass_g + F_load < 0.0)
    good &= ~(tyre & (v < TYRE_MIN_SPEED))
    good &= _in_range("delta_command", command)
    good &= ~(np.isnan(radius) | (radius == 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        good &= ~(np.isfinite(radius) & ~(np.abs(v / radius) <= MAX_TURN_RATE))
    return ~good


@functools.lru_cache(maxsize=4096)
def _reason(m_arm: float, m_wheel: float, g: float, tyre: float, v: float, F_load: float, radius: float,
            command: float) -> str:
    """The message `_check_operating_point` refuses a point with ('' when it does not): the one source
    of the words (the checks read only the castor's mass, g and tyre)."""
    castor = types.SimpleNamespace(mass=m_arm + m_wheel, g=g, tyre=int(tyre))
    try:
        _check_operating_point(cast(Parameters, castor), v, F_load, radius, command)
    except ValueError as exc:
        return str(exc)
    return ""


# ---------------------------------------------------------------- the batch

def state_matrices_batch(params: Parameters | Sequence[Parameters], v: ArrayLike, F_load: ArrayLike = 0.0,
                         radius: ArrayLike = math.inf, delta_command: ArrayLike = 0.0,
                         vary: Mapping[str, ArrayLike] | None = None, invalid: str = "raise") -> StateMatrixBatch:
    """`castor.state_matrix` of every configuration at every operating point (module docstring).

    Args:
        params: a Parameters, or a sequence of them (one per configuration).
        v: forward speeds [m/s]; F_load: vertical loads on A [N]; radius: turn radii [m] (inf:
            straight running, negative: a right turn); delta_command: held steering commands [rad].
            Each a number, a 1-D array (the points) or a 2-D array (configurations x points).
        vary: parameter name -> 1-D array of values, one per configuration, replacing params'.
        invalid: "raise": a configuration `Parameters` refuses raises its ParameterError (the first
            one's); "refuse": it is refused at every point, its reason the ParameterError's message
            (a Monte Carlo's sample that breaks a rule of castor.spec.rules, say).

    Raises ParameterError for a configuration `Parameters` refuses (with invalid="raise") and
    ArgumentError for arrays of the wrong shape; an operating point outside the model's range is a
    refusal (``ok`` false).
    """
    table, points, errors = _prepare(params, v, F_load, radius, delta_command, vary, invalid)
    return _matrices(table, points, errors)


def _prepare(params: Parameters | Sequence[Parameters], v: ArrayLike, F_load: ArrayLike, radius: ArrayLike,
             delta_command: ArrayLike, vary: Mapping[str, ArrayLike] | None, invalid: str
             ) -> tuple[np.ndarray, dict[str, np.ndarray], dict[int, ParameterError]]:
    """The checked arguments of `state_matrices_batch`: (the configurations' table, the operating
    points on the grid, the invalid configurations' errors)."""
    if invalid not in ("raise", "refuse"):
        raise ArgumentError(f"invalid = {invalid!r} is invalid: allowed 'raise' or 'refuse'")
    table, changed = _configurations(params, vary)
    errors = _invalid(table, changed)
    if errors and invalid == "raise":
        raise errors[min(errors)]
    return table, _grid(len(table), v=v, F_load=F_load, radius=radius, delta_command=delta_command), errors


def _matrices(table: np.ndarray, points: dict[str, np.ndarray], errors: dict[int, ParameterError]
              ) -> StateMatrixBatch:
    """`state_matrices_batch` of checked arguments (`_prepare`)."""
    n_c = len(table)
    bad_rows = np.zeros(n_c, dtype=bool)
    bad_rows[list(errors)] = True
    refused = _refused(table, points) & ~bad_rows[:, None]
    shape = refused.shape
    reason = np.full(shape, "", dtype=object)
    for c, error in errors.items():
        reason[c, :] = str(error)
    for c, k in zip(*np.nonzero(refused)):
        reason[c, k] = _reason(table[c, _INDEX["m_arm"]], table[c, _INDEX["m_wheel"]], table[c, _INDEX["g"]],
                               table[c, _INDEX["tyre"]], *(float(points[n][c, k]) for n in _OPERATING_POINT))
        if not reason[c, k]:
            raise RuntimeError(f"castor.physics.batched: point {(c, k)} refused, but castor.state_matrix takes it")
    size, matrices, failed = _linearize(table, points, ~refused & ~bad_rows[:, None])
    for (c, k), text in failed.items():
        reason[c, k] = text
    ok = ~refused & ~bad_rows[:, None]
    for c, k in failed:
        ok[c, k] = False
    matrices[~ok] = math.nan
    return StateMatrixBatch(matrices, size, ok, reason, np.array(points["v"]))


def _library() -> ctypes.CDLL | None:
    """The compiled library with its signatures declared; None with CASTOR_KERNEL=numpy or without it
    (then castor.state_matrix's kernel says why, or falls back to numpy)."""
    if (os.environ.get("CASTOR_KERNEL") or "").lower() == "numpy":
        return None
    from castor.native.library import load_library
    lib = load_library()
    return None if lib is None else declare(lib)


def _linearize(table: np.ndarray, points: dict[str, np.ndarray], todo: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, dict[tuple[int, int], str]]:
    """(size, matrices NaN-padded, {point: why it failed}) at the points ``todo``."""
    lib = _library()
    if lib is None:
        return _linearize_scalar(table, points, todo)
    return _linearize_compiled(lib, table, points, todo)


def _linearize_compiled(lib: ctypes.CDLL, table: np.ndarray, points: dict[str, np.ndarray], todo: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, dict[tuple[int, int], str]]:
    """`_linearize` by the compiled library, `CHUNK` points per call (castor_linearize_many): the
    Jacobian at straight rolling, or at the equilibrium that Newton's method finds (here, in numpy, all
    points of a chunk at once, with the scalar path's iterations: `_newton`)."""
    n_c, n_p = todo.shape
    par = np.ascontiguousarray(table, dtype=float)
    size = np.zeros(n_c, dtype=np.intc)
    if lib.castor_reduced_size_many(par.ctypes.data_as(_D), n_c, size.ctypes.data_as(_INTS)) != 0:
        raise RuntimeError("castor_reduced_size_many refused its arguments")
    n_max = max(int(size.max()), 1)
    matrices = np.full((n_c, n_p, n_max, n_max), math.nan)
    failed: dict[tuple[int, int], str] = {}
    flat = np.flatnonzero(todo)
    for start in range(0, len(flat), CHUNK):
        c, k = np.divmod(flat[start:start + CHUNK], n_p)
        J, why = _chunk(lib, par, c, *(points[name][c, k] for name in _OPERATING_POINT))
        matrices[c, k] = J[:, :n_max, :n_max]
        for i, text in why.items():
            failed[int(c[i]), int(k[i])] = text
    return size.astype(int), matrices, failed


class _Points:
    """One chunk's points for castor_linearize_many: the buffers of its arguments and outputs."""

    def __init__(self, lib: ctypes.CDLL, par: np.ndarray, configuration: np.ndarray, U: np.ndarray,
                 linear_tyre: np.ndarray) -> None:
        self.lib, self.par = lib, par
        self.set_of = np.ascontiguousarray(configuration, dtype=np.intc)
        self.U = np.ascontiguousarray(U, dtype=float)
        self.linear_tyre = np.ascontiguousarray(linear_tyre, dtype=np.uint8)
        m = len(self.set_of)
        self.n_r = np.zeros(m, dtype=np.intc)
        self.r, self.f = np.empty((m, _STRIDE)), np.empty((m, _STRIDE))
        self.J = np.empty((m, _STRIDE, _STRIDE))
        self.bad = np.zeros(m, dtype=np.uint8)

    def evaluate(self, r_in: np.ndarray | None = None, with_f: bool = True) -> None:
        """r, f(r) (``with_f``), its Jacobian J and the failures at the straight-rolling states, or at r_in."""
        start = None if r_in is None else np.ascontiguousarray(r_in, dtype=float)   # alive over the call
        r_ptr = None if start is None else start.ctypes.data_as(_D)
        code = self.lib.castor_linearize_many(
            self.par.ctypes.data_as(_D), len(self.par), self.set_of.ctypes.data_as(_INTS),
            self.U.ctypes.data_as(ctypes.c_void_p), self.linear_tyre.ctypes.data_as(ctypes.c_char_p), r_ptr,
            len(self.set_of), JACOBIAN_STEP, self.n_r.ctypes.data_as(_INTS), self.r.ctypes.data_as(_D),
            self.f.ctypes.data_as(_D) if with_f else None, self.J.ctypes.data_as(_D),
            self.bad.ctypes.data_as(ctypes.c_char_p))
        if code < 0:
            raise RuntimeError("castor_linearize_many refused its arguments")


def _chunk(lib: ctypes.CDLL, par: np.ndarray, c: np.ndarray, v: np.ndarray, F_load: np.ndarray,
           radius: np.ndarray, command: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
    """The Jacobians (m x _STRIDE x _STRIDE, NaN-padded) of m points of configurations c, and why
    some failed, as castor.state_matrix at each (castor.physics.linearization._Reduced)."""
    m = len(c)
    straight = np.isinf(radius)
    r_s = np.where(straight, 0.0, v / np.where(straight, 1.0, radius))
    U = np.zeros((m, len(_INPUT_FIELDS)))
    for name, values in (("v", v), ("F_load", F_load), ("r_support", r_s), ("ay_support", r_s * v),
                         ("delta_command", command)):
        U[:, _INPUT_FIELDS.index(name)] = values
    rolling = straight & (command == 0.0)          # about straight rolling: the Jacobian there, no Newton
    J = np.full((m, _STRIDE, _STRIDE), math.nan)
    why: dict[int, str] = {}
    at = np.flatnonzero(rolling)
    if at.size:
        pts = _Points(lib, par, c[at], U[at], straight[at])
        pts.evaluate(with_f=False)
        J[at] = pts.J
        why |= {int(at[i]): SINGULAR for i in np.flatnonzero(pts.bad)}
    turn = np.flatnonzero(~rolling)
    if turn.size:
        J_turn, why_turn = _newton(_Points(lib, par, c[turn], U[turn], straight[turn]))
        J[turn] = J_turn
        why |= {int(turn[i]): text for i, text in why_turn.items()}
    J[list(why)] = math.nan
    return J, why


def _newton(pts: _Points) -> tuple[np.ndarray, dict[int, str]]:
    """The Jacobians at the equilibria of pts's points and why some have none: Newton's method from
    straight rolling, each point's iterations those of castor.physics.linearization._equilibrium (the
    same tolerance, the same stacked LAPACK solves: the same iterates)."""
    pts.evaluate()
    m, n_r = len(pts.n_r), pts.n_r.astype(int)
    block = (np.arange(_STRIDE)[None, :] < n_r[:, None])
    J_block = block[:, :, None] & block[:, None, :]
    why: dict[int, str] = {int(i): SINGULAR for i in np.flatnonzero(pts.bad)}
    r, f, J = pts.r.copy(), pts.f.copy(), pts.J.copy()
    scale = 1.0 + np.where(J_block, np.abs(J), -math.inf).reshape(m, -1).max(axis=1)
    active = pts.bad == 0
    for _ in range(TURN_MAX_ITERATIONS):
        residual = np.where(block, np.abs(f), -math.inf).max(axis=1)
        active &= ~(residual <= TURN_TOLERANCE * scale)
        if not active.any():
            break
        for n in np.unique(n_r[active]):
            sel = np.flatnonzero(active & (n_r == n))
            for i, step in _solve(J[sel, :n, :n], f[sel, :n]).items():
                if isinstance(step, str):
                    why[int(sel[i])] = step
                    active[sel[i]] = False
                else:
                    r[sel[i], :n] = r[sel[i], :n] - step
        pts.evaluate(r)
        for j in np.flatnonzero(active & (pts.bad != 0)):
            why[int(j)] = SINGULAR
            active[j] = False
        f[active], J[active] = pts.f[active], pts.J[active]
    else:
        residual = np.where(block, np.abs(f), -math.inf).max(axis=1)
        for j in np.flatnonzero(active):
            why[int(j)] = no_turn_message(float(residual[j]))
    J[list(why)] = math.nan
    return J, why


def _solve(A: np.ndarray, b: np.ndarray) -> dict[int, np.ndarray | str]:
    """x of A x = b for each of the stacked systems (np.linalg.solve's, the scalar path's), or the text
    of its LinAlgError where one is singular."""
    try:
        x = np.linalg.solve(A, b[..., None])[..., 0]
        return dict(enumerate(x))
    except np.linalg.LinAlgError:
        out: dict[int, np.ndarray | str] = {}
        for i in range(len(A)):
            try:
                out[i] = np.linalg.solve(A[i], b[i])
            except np.linalg.LinAlgError as exc:
                out[i] = str(exc)
        return out


def _linearize_scalar(table: np.ndarray, points: dict[str, np.ndarray], todo: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, dict[tuple[int, int], str]]:
    """`_linearize` without the compiled library: castor.state_matrix at each point (numpy's kernel)."""
    n_c, n_p = todo.shape
    configs: dict[int, Parameters] = {}
    for c in range(n_c):
        try:
            configs[c] = _parameters(table[c])
        except ParameterError:          # refused whole (state_matrices_batch's invalid="refuse"): no points
            pass
    blocks: dict[tuple[int, int], np.ndarray] = {}
    failed: dict[tuple[int, int], str] = {}
    size = np.zeros(n_c, dtype=int)
    for c, k in zip(*np.nonzero(todo)):
        try:
            blocks[c, k] = state_matrix(configs[c], float(points["v"][c, k]), F_load=float(points["F_load"][c, k]),
                                        radius=float(points["radius"][c, k]),
                                        delta_command=float(points["delta_command"][c, k]))
        except (ValueError, CastorError) as exc:
            failed[c, k] = str(exc)
    for (c, _), A in blocks.items():
        size[c] = len(A)
    for row in np.flatnonzero(size == 0):
        size[row] = _state_size(configs[int(row)]) if int(row) in configs else 0
    n_max = max(int(size.max()), 1)
    matrices = np.full((n_c, n_p, n_max, n_max), math.nan)
    for (c, k), A in blocks.items():
        matrices[c, k, :len(A), :len(A)] = A
    return size, matrices, failed


def _state_size(p: Parameters) -> int:
    """The reduced state's size of a configuration (the coordinate partition of castor.oracle.manifold)."""
    return Manifold(CastorDynamics(p)).reduced_coordinates().n


def eigenvalues_batch(params: Parameters | Sequence[Parameters], v: ArrayLike, F_load: ArrayLike = 0.0,
                      radius: ArrayLike = math.inf, delta_command: ArrayLike = 0.0,
                      vary: Mapping[str, ArrayLike] | None = None, invalid: str = "raise") -> EigenvalueBatch:
    """`castor.eigenvalues` of every configuration at every operating point: the arguments of
    `state_matrices_batch`; the result an `EigenvalueBatch` (``.dominant()``: the shimmy modes).

    Example, an atlas of sigma x trail over 100 speeds (a grid of 900 configurations)::

        s, t = np.meshgrid(np.linspace(10, 120, 30), np.linspace(0.05, 0.2, 30), indexing="ij")
        batch = eigenvalues_batch(Parameters(), np.linspace(0, 80, 100),
                                  vary={"sigma": s.ravel(), "trail": t.ravel()})
        zeta = batch.dominant().zeta.reshape(30, 30, 100)
    """
    table, points, errors = _prepare(params, v, F_load, radius, delta_command, vary, invalid)
    n_c, n_p = points["v"].shape
    rows = max(1, EIGENVALUE_ROWS // max(n_p, 1))       # configurations per slice: the matrices stay small
    parts = []
    for start in range(0, n_c, rows):
        part = {name: a[start:start + rows] for name, a in points.items()}
        mine = {c - start: e for c, e in errors.items() if start <= c < start + rows}
        parts.append(_matrices(table[start:start + rows], part, mine).eigenvalues())
    if len(parts) == 1:
        return parts[0]
    n_max = max(b.eigenvalues.shape[-1] for b in parts)
    ev = np.full((n_c, n_p, n_max), complex(math.nan, math.nan))
    at = 0
    for b in parts:
        ev[at:at + len(b.size), :, :b.eigenvalues.shape[-1]] = b.eigenvalues
        at += len(b.size)
    return EigenvalueBatch(ev, np.concatenate([b.size for b in parts]), np.concatenate([b.ok for b in parts]),
                           np.concatenate([b.reason for b in parts]), np.concatenate([b.v for b in parts]))
