"""Batched linearization: the state matrices and eigenvalues of many gears at many operating points.

`eigenvalues_batch` is `castor.eigenvalues` over a grid of configurations (gears) x operating
points in one call, and `state_matrices_batch` is `castor.state_matrix` so: the same matrices and
eigenvalues (to 1e-10 relative, tests/test_batched.py), the same refusals in the same words.

Configurations: one `Parameters`, or a sequence of them, optionally with ``vary``: a mapping of
parameter names to 1-D arrays of values, one per configuration, that replace the given ones (an
atlas over 1-4 parameters passes its flattened grid, a Monte Carlo its samples; no `Parameters`
object is built per configuration). Every configuration is validated as `Parameters` validates:
a value outside its range, or a combination a rule of castor.spec.rules refuses, raises one
`ParameterError` naming the parameter, the configuration and the allowed range.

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
"""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from castor.spec.errors import ArgumentError, CastorError, ParameterError
from castor.spec.parameters import Parameters, announced
from castor.spec.variables import PARAMETER_NAMES, PARAMETERS, by_name, closest_names, typed_value

from .linearization import OSCILLATORY_MIN_FREQ, _check_operating_point, state_matrix
from .operating_point import TYRE_MIN_SPEED

__all__ = ["StateMatrixBatch", "EigenvalueBatch", "DominantModes", "state_matrices_batch", "eigenvalues_batch",
           "parameter_table", "MAX_TURN_RATE"]

MAX_TURN_RATE = 10.0        # rad/s: |v / radius|, r_support's range (as castor.state_matrix refuses it)
_INDEX = {name: i for i, name in enumerate(PARAMETER_NAMES)}
_OPERATING_POINT = ("v", "F_load", "radius", "delta_command")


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

def parameter_table(params: Parameters | Sequence[Parameters],
                    vary: Mapping[str, ArrayLike] | None = None) -> np.ndarray:
    """The configurations as a table (n_configurations x the catalogue's parameters, in its order,
    Booleans and Integers as numbers), validated as `Parameters` validates (module docstring)."""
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
    if columns:
        _validate(table, set(columns))
    return table


def _validate(table: np.ndarray, changed: set[str]) -> None:
    """ParameterError for the first configuration a `Parameters` would refuse, naming it."""
    for i, row in enumerate(table):
        try:
            _parameters(row)
        except ParameterError as exc:
            raise ParameterError(exc.name, exc.value, f"{exc.allowed} (configuration {i})") from None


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
                         vary: Mapping[str, ArrayLike] | None = None) -> StateMatrixBatch:
    """`castor.state_matrix` of every configuration at every operating point (module docstring).

    Args:
        params: a Parameters, or a sequence of them (one per configuration).
        v: forward speeds [m/s]; F_load: vertical loads on A [N]; radius: turn radii [m] (inf:
            straight running, negative: a right turn); delta_command: held steering commands [rad].
            Each a number, a 1-D array (the points) or a 2-D array (configurations x points).
        vary: parameter name -> 1-D array of values, one per configuration, replacing params'.

    Raises ParameterError for a configuration `Parameters` refuses and ArgumentError for arrays of
    the wrong shape; an operating point outside the model's range is a refusal (``ok`` false).
    """
    table = parameter_table(params, vary)
    n_c = len(table)
    points = _grid(n_c, v=v, F_load=F_load, radius=radius, delta_command=delta_command)
    refused = _refused(table, points)
    shape = refused.shape
    reason = np.full(shape, "", dtype=object)
    for c, k in zip(*np.nonzero(refused)):
        reason[c, k] = _reason(table[c, _INDEX["m_arm"]], table[c, _INDEX["m_wheel"]], table[c, _INDEX["g"]],
                               table[c, _INDEX["tyre"]], *(float(points[n][c, k]) for n in _OPERATING_POINT))
        if not reason[c, k]:
            raise RuntimeError(f"castor.physics.batched: point {(c, k)} refused, but castor.state_matrix takes it")
    size, matrices, failed = _linearize(table, points, ~refused)
    for (c, k), text in failed.items():
        reason[c, k] = text
    ok = ~refused
    for c, k in failed:
        ok[c, k] = False
    matrices[~ok] = math.nan
    return StateMatrixBatch(matrices, size, ok, reason, np.array(points["v"]))


def _linearize(table: np.ndarray, points: dict[str, np.ndarray], todo: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, dict[tuple[int, int], str]]:
    """(size, matrices NaN-padded, {point: why it failed}) at the points ``todo``: castor.state_matrix
    at each."""
    n_c, n_p = todo.shape
    configs = [_parameters(row) for row in table]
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
    for c in np.flatnonzero(size == 0):
        size[c] = _state_size(configs[c])
    n_max = int(size.max())
    matrices = np.full((n_c, n_p, n_max, n_max), math.nan)
    for (c, k), A in blocks.items():
        matrices[c, k, :len(A), :len(A)] = A
    return size, matrices, failed


def _state_size(p: Parameters) -> int:
    """The reduced state's size of a configuration (the coordinate partition of castor.oracle.manifold):
    the positions y (elastic support), delta, psi (free camber); the velocities y_dot (tyre on an
    elastic support), delta_dot, psi_dot (free camber with the tyre or an elastic support); y_tyre."""
    elastic, free, tyre = not p.rigid_lateral, not p.rigid_camber, bool(p.tyre)
    return (elastic + 1 + free) + (tyre and elastic) + 1 + (free and (tyre or elastic)) + tyre


def eigenvalues_batch(params: Parameters | Sequence[Parameters], v: ArrayLike, F_load: ArrayLike = 0.0,
                      radius: ArrayLike = math.inf, delta_command: ArrayLike = 0.0,
                      vary: Mapping[str, ArrayLike] | None = None) -> EigenvalueBatch:
    """`castor.eigenvalues` of every configuration at every operating point: the arguments of
    `state_matrices_batch`; the result an `EigenvalueBatch` (``.dominant()``: the shimmy modes).

    Example, an atlas of sigma x trail over 100 speeds (a grid of 900 configurations)::

        s, t = np.meshgrid(np.linspace(10, 120, 30), np.linspace(0.05, 0.2, 30), indexing="ij")
        batch = eigenvalues_batch(Parameters(), np.linspace(0, 80, 100),
                                  vary={"sigma": s.ravel(), "trail": t.ravel()})
        zeta = batch.dominant().zeta.reshape(30, 30, 100)
    """
    return state_matrices_batch(params, v, F_load, radius, delta_command, vary).eigenvalues()
