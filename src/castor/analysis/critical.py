"""Where does a gear shimmy, and what makes it stable: unstable speed bands and required values.

The gear designer's first question (``castor critical``, docs/critical.md): over a range of
speeds, where is the castor unstable, how badly, and what value of one parameter (the steer
damping sigma, the trail, a stiffness) keeps its damping ratio above a margin up to a speed.

Everything comes from the linearization about straight rolling (`castor.eigenvalues`):

* the growth rate ``max Re(s)`` [1/s] over the physical roots decides stability at a speed
  (the neutral rolling root s = 0 of v = 0 aside: at rest there is nothing to roll);
* the least damping ratio ``zeta`` [-] is the least of the modes' -Re(s)/|s| (a real unstable
  root counts -1), the damping of the shimmy mode where it is oscillatory;
* a grid of speeds brackets each sign change of the growth rate, and brentq refines it to
  `ROOT_XTOL`; the least zeta is refined from its grid minima by bounded minimization (the grids
  in one batched linearization, castor.eigenvalues_batch; the refinements point by point);
* the required value of a parameter is a root of ``min over v of zeta - margin``, bracketed on a
  geometric grid over the parameter's catalogue range (`VALUES_PER_DECADE`) and refined by
  brentq (relative tolerance `VALUE_RTOL`).

Features narrower than a grid spacing (a band, a stable window of a parameter) can be missed: a
finer ``speeds`` grid finds them. The walk for a required value stops at the parameter range's end
at once when the margin holds there too: a gap inside that stretch (values that fail between two
that pass) is assumed away. `verify_by_fit` confirms the band edges with Castor.fmu
runs fitted by the paper's eq. 23 (`castor.analysis.fit`).

All results are frozen dataclasses of plain floats (SI units, the catalogue's), their
``to_dict`` the JSON that ``castor critical --out`` writes.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from castor.spec.errors import ArgumentError, CastorError
from castor.physics.linearization import OSCILLATORY_MIN_FREQ, dominant_mode, modes
from castor.physics.operating_point import TYRE_MIN_SPEED, check_contact, check_input
from castor.spec.parameters import Parameters
from castor.spec.variables import by_name, in_range, range_text

__all__ = ["Band", "Requirement", "CriticalReport", "FitCheck", "NoRequiredValue", "critical_report",
           "required_value", "check_request", "verify_by_fit", "growth_rate", "least_zeta", "default_speeds", "UNITS",
           "ROOT_XTOL", "VALUE_RTOL", "VALUES_PER_DECADE", "NOT_DESIGN_PARAMETERS"]

ROOT_XTOL = 1e-10          # m/s: brentq tolerance of a band edge (well inside the 1e-6 m/s asked of it)
SPEED_XATOL = 1e-7         # m/s: bounded minimization of zeta over speed
VALUE_RTOL = 1e-7          # relative brentq tolerance of a required parameter value
MARGIN_SPEEDS = 81         # at most this many speeds bracket the least zeta of a required value
MARGIN_XATOL = 1e-5        # m/s: its bounded minimization (zeta is quadratic there: ~1e-10 in zeta)
VALUES_PER_DECADE = 6      # the geometric grid that brackets a required value (a factor 1.47 apart)
DECADES = 7                # that grid spans the range's top 7 decades (sigma: 0.01 ... 1e5 N m s/rad)
GRID_SPACING = 0.5         # m/s: the default grid of speeds over v's catalogue range
ZERO_ROOT = 1e-9           # 1/s: below it a root of v = 0 is the neutral rolling root
# initial conditions and integrator tolerances: no design parameter moves the linear boundary with these
NOT_DESIGN_PARAMETERS = ("delta_0", "delta_dot_0", "psi_0", "y_0", "y_tyre_0", "rtol", "atol", "friction_rate",
                         "M_friction", "freeplay", "alpha_sat")

# the unit of every field of the results (JSON "units")
UNITS = {"v_min": "m/s", "v_max": "m/s", "grid_spacing": "m/s", "F_load": "N", "onset": "m/s", "end": "m/s",
         "omega_onset": "rad/s", "omega_end": "rad/s", "least_zeta": "1", "v_least_zeta": "m/s",
         "omega_least_zeta": "rad/s", "up_to": "m/s", "margin": "1", "v_binding_low": "m/s",
         "v_binding_high": "m/s", "v_edge": "m/s", "v_fit": "m/s", "v_below": "m/s", "v_above": "m/s",
         "zeta_fit_below": "1", "zeta_fit_above": "1"}


class NoRequiredValue(CastorError, ValueError):
    """No value of the parameter within its catalogue range meets the margin (a result of the model,
    refused by name)."""


def _plain(x: float) -> float:
    """A plain float, -0.0 as 0.0 (reprs and JSON show numbers, not numpy scalars or signed zeros)."""
    return float(x) + 0.0


def _hz(omega: float) -> float:
    return omega / (2 * math.pi)


@dataclass(frozen=True)
class Band:
    """One unstable speed band: the castor is unstable for onset < v < end [m/s].

    ``open_below`` / ``open_above``: the band reaches the scanned range's lowest / highest speed
    (the edge there is the range's, not a root). ``omega_onset`` and ``omega_end`` [rad/s] are the
    damped frequency of the dominant (least damped oscillatory) mode at the edges, ``least_zeta``
    [-] the least damping ratio inside the band and ``v_least_zeta`` [m/s] where. ``kind`` is
    "shimmy" when an oscillatory mode is unstable at the band's worst speed, "divergence" when a
    real root is.
    """

    onset: float
    end: float
    omega_onset: float
    omega_end: float
    least_zeta: float
    v_least_zeta: float
    kind: str = "shimmy"
    open_below: bool = False
    open_above: bool = False

    def __post_init__(self) -> None:
        for name in ("onset", "end", "omega_onset", "omega_end", "least_zeta", "v_least_zeta"):
            object.__setattr__(self, name, _plain(getattr(self, name)))
        object.__setattr__(self, "open_below", bool(self.open_below))
        object.__setattr__(self, "open_above", bool(self.open_above))


@dataclass(frozen=True)
class Requirement:
    """The values of ``parameter`` that keep zeta >= ``margin`` for every speed up to ``up_to`` [m/s].

    They form the interval [low, high] in the parameter's unit (``unit``, the catalogue's), the one
    that holds the current value or, when that fails, the nearest one; ``low`` or ``high`` is None
    where the interval reaches the end of the catalogue range (``sigma >= 48.7``: high is None).
    ``v_binding_low`` / ``v_binding_high`` [m/s]: the speed where zeta = margin at that end (where
    the requirement binds). ``current`` is the gear's value.
    """

    parameter: str
    unit: str
    current: float
    margin: float
    up_to: float
    low: float | None
    high: float | None
    v_binding_low: float | None
    v_binding_high: float | None

    def __post_init__(self) -> None:
        for name in ("current", "margin", "up_to", "low", "high", "v_binding_low", "v_binding_high"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _plain(value))

    @property
    def met(self) -> bool:
        """True when the current value already meets the margin."""
        return ((self.low is None or self.current >= self.low) and (self.high is None or self.current <= self.high))

    def text(self) -> str:
        """The requirement in words: 'sigma >= 48.6916 N m s/rad (binds at 18.0312 m/s)'."""
        unit = _unit_text(self.unit)
        parts = []
        if self.low is not None:
            parts.append(f"{self.parameter} >= {self.low:.6g}{unit} (binds at {self.v_binding_low:.6g} m/s)")
        if self.high is not None:
            parts.append(f"{self.parameter} <= {self.high:.6g}{unit} (binds at {self.v_binding_high:.6g} m/s)")
        return " and ".join(parts)


@dataclass(frozen=True)
class FitCheck:
    """A band edge ``v_edge`` [m/s] checked by Castor.fmu runs fitted with eq. 23.

    ``zeta_fit_below`` / ``zeta_fit_above`` [-] are the fitted damping ratios at ``v_below`` and
    ``v_above`` [m/s], either side of the edge; ``v_fit`` [m/s] the speed where the fitted zeta
    crosses zero (brentq between them), None if the fit refused a run (``reason``). ``confirmed``:
    the fitted zeta changes sign across the edge as the linearization's does.
    """

    v_edge: float
    v_below: float
    v_above: float
    zeta_fit_below: float
    zeta_fit_above: float
    v_fit: float | None
    confirmed: bool
    reason: str = ""

    def __post_init__(self) -> None:
        for name in ("v_edge", "v_below", "v_above", "zeta_fit_below", "zeta_fit_above", "v_fit"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _plain(value))
        object.__setattr__(self, "confirmed", bool(self.confirmed))


@dataclass(frozen=True)
class CriticalReport:
    """Stability of a gear over the speeds ``v_min`` ... ``v_max`` [m/s] under the load ``F_load`` [N].

    ``bands``: the unstable speed bands, in increasing speed (none: stable over the range).
    ``least_zeta`` [-]: the least damping ratio over the range, at ``v_least_zeta`` [m/s], where the
    dominant mode's frequency is ``omega_least_zeta`` [rad/s]. ``grid_spacing`` [m/s]: the largest
    spacing of the grid that bracketed the roots (features narrower than it can be missed).
    ``requirement`` (`required_value`) and ``fit_checks`` (`verify_by_fit`) when asked
    for. ``changes``: the gear's parameters that differ from the defaults (Table 1).
    """

    v_min: float
    v_max: float
    grid_spacing: float
    F_load: float
    bands: tuple[Band, ...]
    least_zeta: float
    v_least_zeta: float
    omega_least_zeta: float
    changes: dict[str, float | bool] = field(default_factory=dict)
    requirement: Requirement | None = None
    fit_checks: tuple[FitCheck, ...] = ()

    def __post_init__(self) -> None:
        for name in ("v_min", "v_max", "grid_spacing", "F_load", "least_zeta", "v_least_zeta", "omega_least_zeta"):
            object.__setattr__(self, name, _plain(getattr(self, name)))
        object.__setattr__(self, "bands", tuple(self.bands))
        object.__setattr__(self, "fit_checks", tuple(self.fit_checks))

    @property
    def stable(self) -> bool:
        """True when no band is unstable over the range."""
        return not self.bands

    def to_dict(self) -> dict:
        """Plain JSON types, with the unit of every numeric field under "units"."""
        out = asdict(self)
        out["units"] = dict(UNITS, **{f"changes.{k}": by_name(k).unit for k in self.changes})
        if self.requirement is not None:
            out["units"]["requirement.low"] = out["units"]["requirement.high"] = self.requirement.unit
            out["units"]["requirement.current"] = self.requirement.unit
        return out


# ---------------------------------------------------------------- the linearization's verdicts
def _roots_at(params: Parameters, v: float, F_load: float):
    found = modes(params, v, F_load)
    if v == 0.0:        # the rolling root of a castor at rest is neutral, not unstable
        found = [m for m in found if abs(m.eigenvalue) > ZERO_ROOT]
    return found


def growth_rate(params: Parameters, v: float, F_load: float = 0.0) -> float:
    """max Re(s) [1/s] over the linearization's roots at speed v [m/s] (positive: unstable)."""
    return max(m.eigenvalue.real for m in _roots_at(params, v, F_load))


def least_zeta(params: Parameters, v: float, F_load: float = 0.0) -> float:
    """The least damping ratio [-] of the modes at v [m/s]: -Re(s)/|s|, -1 for a real unstable root."""
    return min(m.zeta for m in _roots_at(params, v, F_load))


def _on_grid(params: Parameters, grid: np.ndarray, F_load: float) -> tuple[np.ndarray, np.ndarray]:
    """(`growth_rate`, `least_zeta`) at every speed of ``grid`` [m/s] from one batched linearization
    (castor.eigenvalues_batch: the eigenvalues of castor.eigenvalues), with the rules of `_roots_at`
    and `castor.Mode` applied to all at once: the same numbers as the scalar functions. A speed the
    batch refuses, or where no root is left, goes to the scalar functions (their error)."""
    from castor.physics.batched import eigenvalues_batch
    speeds = np.asarray(grid, dtype=float)
    batch = eigenvalues_batch(params, speeds, F_load)
    s = batch.eigenvalues[0]
    root = np.isfinite(s) & ~(s.imag < -OSCILLATORY_MIN_FREQ)         # modes(): one per pair or real root
    s = np.where(np.abs(s.imag) > OSCILLATORY_MIN_FREQ, s, s.real + 0j)
    wn = np.hypot(s.real, s.imag)                                       # abs(complex)'s rounding
    root &= ~((speeds == 0.0)[:, None] & ~(wn > ZERO_ROOT))
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(wn > 0, -s.real / wn, 0.0) + 0.0
    growth = np.max(np.where(root, s.real, -np.inf), axis=1)
    least = np.min(np.where(root, zeta, np.inf), axis=1)
    for k in np.flatnonzero(~batch.ok[0] | ~root.any(axis=1)):
        growth[k] = growth_rate(params, float(speeds[k]), F_load)
        least[k] = least_zeta(params, float(speeds[k]), F_load)
    return growth, least


def _omega(params: Parameters, v: float, F_load: float) -> float:
    """The dominant mode's damped frequency [rad/s] at v, 0 without an oscillatory mode."""
    try:
        return dominant_mode(params, v, F_load).omega_s
    except ValueError:
        return 0.0


def default_speeds(params: Parameters | None = None) -> np.ndarray:
    """The catalogue's whole range of v [m/s], `GRID_SPACING` apart (from the elastic tyre's
    minimum speed with tyre = 1)."""
    var = by_name("v")
    assert var.low is not None and var.high is not None      # v has a range
    low = TYRE_MIN_SPEED if params is not None and params.tyre else var.low
    return np.linspace(low, var.high, int(round((var.high - low) / GRID_SPACING)) + 1)


def _check_speeds(params: Parameters, speeds: Sequence[float] | np.ndarray) -> np.ndarray:
    grid = np.unique(np.asarray(speeds, dtype=float))
    if grid.size < 2:
        raise ArgumentError(f"speeds: {grid.size} distinct speed(s) given: allowed at least 2 (a grid that "
                            "brackets the roots)")
    for v in (grid[0], grid[-1]):
        check_input("v", v)
    if params.tyre and grid[0] < TYRE_MIN_SPEED:
        raise ArgumentError(f"speeds from {grid[0]:g} m/s are invalid with the elastic tyre (tyre = 1): allowed "
                            f"v >= {TYRE_MIN_SPEED:g} m/s (docs/model.md section 8.5)")
    return grid


def _least_zeta_on(f: Callable[[float], float], grid: np.ndarray, values: np.ndarray,
                   keep: int = 3, xatol: float = SPEED_XATOL) -> tuple[float, float]:
    """(min f, where) over [grid[0], grid[-1]]: the grid's ``keep`` lowest local minima refined by
    bounded minimization (and the ends as they are)."""
    n = len(grid)
    candidates = [i for i in range(n)
                  if (i == 0 or values[i] <= values[i - 1]) and (i == n - 1 or values[i] <= values[i + 1])]
    best_v, best = float(grid[int(np.argmin(values))]), float(values.min())
    for i in sorted(candidates, key=lambda i: values[i])[:keep]:
        if 0 < i < n - 1:
            r = minimize_scalar(f, bounds=(float(grid[i - 1]), float(grid[i + 1])), method="bounded",
                                options={"xatol": xatol})
            if r.fun < best:
                best_v, best = float(r.x), float(r.fun)
    return best, best_v


def _edge(f: Callable[[float], float], a: float, b: float) -> float:
    """The root of f between a and b (f(a), f(b) of opposite signs, or one of them zero)."""
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    return float(brentq(f, a, b, xtol=ROOT_XTOL))


def _bands(params: Parameters, grid: np.ndarray, F_load: float) -> tuple[Band, ...]:
    growth = _on_grid(params, grid, F_load)[0]
    unstable = growth > 0.0
    bands = []
    i, n = 0, len(grid)

    def g(v: float) -> float:
        return growth_rate(params, v, F_load)

    def z(v: float) -> float:
        return least_zeta(params, v, F_load)

    while i < n:
        if not unstable[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and unstable[j + 1]:
            j += 1
        onset = float(grid[0]) if i == 0 else _edge(g, float(grid[i - 1]), float(grid[i]))
        end = float(grid[-1]) if j == n - 1 else _edge(g, float(grid[j]), float(grid[j + 1]))
        inside = np.concatenate([[onset], grid[i:j + 1], [end]])
        worst, v_worst = _least_zeta_on(z, inside, _on_grid(params, inside, F_load)[1])
        real_worst = any(not m.oscillatory and m.eigenvalue.real > 0 for m in _roots_at(params, v_worst, F_load))
        bands.append(Band(onset, end, _omega(params, onset, F_load), _omega(params, end, F_load), worst, v_worst,
                          "divergence" if real_worst else "shimmy", open_below=i == 0, open_above=j == n - 1))
        i = j + 1
    return tuple(bands)


def _differences(params: Parameters) -> dict[str, float | bool]:
    defaults = Parameters()
    return {name: getattr(params, name) for name in Parameters.names()
            if getattr(params, name) != getattr(defaults, name)}


def critical_report(params: Parameters, speeds: Sequence[float] | np.ndarray | None = None,
                    F_load: float = 0.0) -> CriticalReport:
    """The unstable speed bands and the least damping ratio of the gear ``params`` over ``speeds``
    [m/s] (a grid that brackets the roots; default `default_speeds`) under the vertical load
    ``F_load`` [N] on A.

    Raises ArgumentError for fewer than two speeds and OperatingPointError for speeds or a load
    outside the catalogue's ranges or without contact.
    """
    grid = _check_speeds(params, default_speeds(params) if speeds is None else speeds)
    F_load = check_input("F_load", F_load)
    check_contact(params, F_load)
    zetas = _on_grid(params, grid, F_load)[1]
    worst, v_worst = _least_zeta_on(lambda v: least_zeta(params, v, F_load), grid, zetas)
    return CriticalReport(float(grid[0]), float(grid[-1]), float(np.diff(grid).max()), F_load,
                          _bands(params, grid, F_load), worst, v_worst, _omega(params, v_worst, F_load),
                          changes=_differences(params))


# ---------------------------------------------------------------- the value that meets a margin
def _unit_text(unit: str) -> str:
    return "" if unit in ("1", "-") else " " + unit.replace(".", " ")


def _design_parameter(params: Parameters, name: str) -> tuple[float, float]:
    """The range [a, b] that --fix ``name`` scans: its catalogue range, on the current value's side of 0
    for a signed parameter. ArgumentError naming it for a parameter that is no design parameter."""
    from castor.spec.variables import PARAMETER_NAMES, closest_names
    if name not in PARAMETER_NAMES:
        raise ArgumentError(f"--fix {name}: unknown parameter '{name}'; {closest_names(name, PARAMETER_NAMES)}")
    var = by_name(name)
    if var.kind != "Real" or name in NOT_DESIGN_PARAMETERS:
        what = "a switch" if var.kind != "Real" else "an initial condition, a tolerance or a nonlinearity"
        raise ArgumentError(f"--fix {name}: {what}, which does not move the linear stability boundary: allowed "
                            "a real design parameter (sigma, trail, K_lateral, K_steer, ...; castor params)")
    assert var.low is not None and var.high is not None        # every real parameter has a range
    current = float(getattr(params, name))
    if var.low >= 0:
        return var.low, var.high
    if current == 0.0:
        raise ArgumentError(f"--fix {name}: {name} = 0 and its range {range_text(var)} has both signs: set it to a "
                            "value of the sign to search first (--set)")
    return (0.0, var.high) if current > 0 else (var.low, 0.0)


def _value_grid(a: float, b: float, current: float) -> np.ndarray:
    """A grid over [a, b] geometric in |x| (VALUES_PER_DECADE over the top DECADES decades), with a, b
    and the current value."""
    top = max(abs(a), abs(b))
    sign = 1.0 if b > 0 else -1.0
    n = VALUES_PER_DECADE * DECADES + 1
    magnitudes = np.geomspace(top * 10.0 ** -DECADES, top, n)
    inside = [sign * m for m in magnitudes if min(a, b) <= sign * m <= max(a, b)]
    return np.unique(np.array([a, b, current, *inside]))


def check_request(params: Parameters, parameter: str, up_to: float, margin: float,
                  speeds: Sequence[float] | np.ndarray | None = None) -> tuple[float, float, np.ndarray]:
    """The arguments of `required_value` checked before any work: (the range it scans [a, b] in the
    parameter's unit, the speeds [m/s]); ArgumentError or OperatingPointError naming the bad one."""
    if not (math.isfinite(margin) and 0.0 <= margin < 1.0):
        raise ArgumentError(f"--margin {margin!r} is invalid: allowed 0 <= margin < 1 (a damping ratio)")
    a, b = _design_parameter(params, parameter)
    var = by_name("v")
    if not (math.isfinite(up_to) and in_range(var, up_to)):
        raise ArgumentError(f"--up-to {up_to:g} m/s is invalid: allowed {range_text(var)}")
    grid = _check_speeds(params, default_speeds(params) if speeds is None else speeds)
    if up_to <= grid[0]:
        raise ArgumentError(f"--up-to {up_to:g} m/s is invalid: allowed above the lowest speed {grid[0]:g} m/s")
    return a, b, grid


def _margin_speeds(grid: np.ndarray, up_to: float) -> np.ndarray:
    """The speeds that bracket the least zeta up to ``up_to``: the grid's below it and up_to itself, at
    most `MARGIN_SPEEDS` of them (evenly spaced from the lowest when the grid is finer)."""
    inside = np.append(grid[grid < up_to], up_to)
    if len(inside) > MARGIN_SPEEDS:
        inside = np.linspace(inside[0], up_to, MARGIN_SPEEDS)
    return inside


def required_value(params: Parameters, parameter: str, up_to: float, margin: float = 0.0,
                   speeds: Sequence[float] | np.ndarray | None = None, F_load: float = 0.0) -> Requirement:
    """The values of ``parameter`` that keep every mode's damping ratio >= ``margin`` [-] at every
    speed from the lowest of ``speeds`` [m/s] (default `default_speeds`) up to ``up_to`` [m/s],
    under the load ``F_load`` [N].

    The least zeta over speed is bracketed on at most `MARGIN_SPEEDS` of the speeds and refined
    between them. From the current value the geometric grid of the parameter's range
    (`VALUES_PER_DECADE`) is walked both ways to the nearest values that meet the margin (or, if
    the current value does, to the nearest that do not), and brentq refines each edge.

    Returns the interval holding the current value or the nearest one (`Requirement`). Raises
    NoRequiredValue, naming the parameter and whether increasing or decreasing it helps, when no
    value of the grid over its catalogue range meets the margin, or when it does not move the
    boundary; ArgumentError for a parameter that is no design parameter, a margin outside [0, 1) or
    ``up_to`` not above the lowest speed.
    """
    a, b, grid = check_request(params, parameter, up_to, margin, speeds)
    grid = _margin_speeds(grid, up_to)
    F_load = check_input("F_load", F_load)
    check_contact(params, F_load)
    var = by_name(parameter)
    seen: dict[float, tuple[float, float]] = {}

    def worst(x: float) -> tuple[float, float]:
        """(least zeta over the speeds - margin, where) at parameter = x; (nan, nan) for no valid gear."""
        if x not in seen:
            try:
                with warnings.catch_warnings():         # a scan passes through odd bodies (InertiaWarning)
                    warnings.simplefilter("ignore")
                    p = params.replace(**{parameter: float(x)})
                    check_contact(p, F_load)
                    zetas = _on_grid(p, grid, F_load)[1]
                    z, v = _least_zeta_on(lambda v: least_zeta(p, v, F_load), grid, zetas, xatol=MARGIN_XATOL)
                    seen[x] = (z - margin, v)
            except (ValueError, CastorError):
                seen[x] = (math.nan, math.nan)
        return seen[x]

    def ok(k: int) -> bool:
        return worst(float(values[k]))[0] >= 0.0       # False for nan

    current = float(getattr(params, parameter))
    values = _value_grid(a, b, current)
    n, k_now = len(values), int(np.searchsorted(values, current))
    ends = [worst(float(values[k]))[0] for k in (0, k_now, n - 1)]
    if all(math.isfinite(x) for x in ends) and max(ends) - min(ends) < 1e-12:
        raise NoRequiredValue(f"--fix {parameter}: {parameter} does not move the stability boundary"
                              f"{_unused(params, parameter)} (the least zeta up to {up_to:g} m/s is "
                              f"{ends[1] + margin:.4g} at its current value and at both ends of {_scanned(var, a, b)})")

    def walk(k: int, step: int) -> int:
        """The last index from k in the direction step that meets the margin, all between meeting it;
        the range's end at once when it meets the margin too (a gap narrower than the walk is assumed
        away: module docstring)."""
        end = 0 if step < 0 else n - 1
        if ok(end):
            return end
        while 0 <= k + step < n and ok(k + step):
            k += step
        return k

    if ok(k_now):
        i, j = walk(k_now, -1), walk(k_now, 1)
    else:
        found = None
        for d in range(1, n):
            for k in (k_now - d, k_now + d):
                if 0 <= k < n and ok(k):
                    found = k
                    break
            if found is not None:
                break
        if found is None:
            raise _refusal(parameter, _scanned(var, a, b), values, [worst(float(x))[0] for x in values], k_now,
                           margin, up_to)
        far = walk(found, -1 if found < k_now else 1)          # on, away from the current value
        i, j = min(found, far), max(found, far)

    def f(x: float) -> float:
        s = worst(x)[0]
        return s if math.isfinite(s) else -1.0

    def edge(lo: int, hi: int) -> float:
        """The edge between neighbours of the grid, one meeting the margin and one not."""
        x0, x1 = float(values[lo]), float(values[hi])
        failing = x0 if not ok(lo) else x1
        if not math.isfinite(worst(failing)[0]):        # that one cannot be linearized: stop at the other
            return x1 if failing == x0 else x0
        return float(brentq(f, x0, x1, xtol=VALUE_RTOL * max(abs(x0), abs(x1)), rtol=VALUE_RTOL))

    low = None if i == 0 else edge(i - 1, i)
    high = None if j == n - 1 else edge(j, j + 1)
    return Requirement(parameter, var.unit, current, margin, up_to, low, high,
                       None if low is None else worst(low)[1], None if high is None else worst(high)[1])


def _unused(params: Parameters, parameter: str) -> str:
    """Why a parameter can be unused by this gear (the switch that leaves it out), or ''."""
    if parameter == "K_lateral" and params.rigid_lateral:
        return ": rigid_lateral = true leaves K_lateral out (--set rigid_lateral=false)"
    if parameter == "K_camber" and params.rigid_camber:
        return ": rigid_camber = true leaves K_camber out"
    if "(tyre = 1)" in by_name(parameter).description and not params.tyre:
        return f": the rigid wheel (tyre = 0) leaves {parameter} out (--set tyre=1)"
    return ""


def _scanned(var, a: float, b: float) -> str:
    """The range --fix scans, in words: the catalogue's, or its side of 0 for a signed parameter."""
    if (a, b) == (var.low, var.high):
        return range_text(var)
    side = f"0 < {var.name} <= {b:g}" if b > 0 else f"{a:g} <= {var.name} < 0"
    return f"{side}{_unit_text(var.unit)} (the current value's side of 0)"


def _refusal(parameter: str, scanned: str, values: np.ndarray, slack: list[float], k_now: int, margin: float,
            up_to: float) -> NoRequiredValue:
    """NoRequiredValue: no grid value meets the margin; which way helps, or that none moves it."""
    var = by_name(parameter)
    s = np.array(slack)
    if not np.isfinite(s).any():
        return NoRequiredValue(f"--fix {parameter}: no gear in {scanned} can be linearized")
    best = int(np.nanargmax(s))
    if float(np.nanmax(s) - np.nanmin(s)) < 1e-9:
        return NoRequiredValue(f"--fix {parameter}: {parameter} does not move the stability boundary (the least zeta "
                               f"up to {up_to:g} m/s is {s[best] + margin:.4g} over {scanned})")
    if np.isfinite(s[k_now]) and s[best] <= s[k_now] + 1e-12:
        direction = f"its current value {values[k_now]:.4g}{_unit_text(var.unit)} is the best"
    else:
        direction = _direction(parameter, values, s, k_now, best)
    return NoRequiredValue(
        f"--fix {parameter}: no value in {scanned} keeps zeta >= {margin:g} up to {up_to:g} m/s "
        f"({direction}: the least zeta is at best {s[best] + margin:.4g}, at {parameter} = {values[best]:.4g}"
        f"{_unit_text(var.unit)})")


def _direction(parameter: str, values: np.ndarray, slack: np.ndarray, k_now: int, best: int) -> str:
    """Which way to move ``parameter`` from the grid's value ``k_now``, from the least zeta computed on
    the grid (``slack``): the sign of its change towards the best value (``best``) at the current one
    (the neighbour on that side). An optimum inside the range is said as one (past it, moving on
    lowers zeta again); a first step towards it that lowers zeta (the current value a local best,
    or a dip between) is said as that, not as help."""
    toward = 1 if best > k_now else -1
    word = "increasing" if toward > 0 else "decreasing"
    first = slack[k_now + toward] - slack[k_now] if np.isfinite(slack[k_now]) else math.nan
    if not first > 0.0:         # the first step towards the best lowers zeta, or cannot be compared
        return (f"{word} {parameter} lowers zeta at first, then raises it" if first <= 0.0 else
                f"{word} {parameter} reaches a better value")
    if best in (0, len(values) - 1):
        return f"{word} {parameter} helps"
    return f"{word} {parameter} helps up to an optimum inside the range, past which it lowers zeta again"


# ---------------------------------------------------------------- the fit's confirmation
def verify_by_fit(params: Parameters, report: CriticalReport, fmu_path=None, F_load: float | None = None,
                  offset: float = 0.05) -> tuple[FitCheck, ...]:
    """Each band edge that is a root (not a range end) checked by runs of the castor: the paper's fit
    (eq. 23, `castor.analysis.sweep.evaluate_point`) at ``(1 -/+ offset)`` times the edge
    [m/s], and the fitted zeta's own zero between them (brentq, to 1e-4 m/s). The runs are in
    process on the compiled castor library (``fmu_path`` None, as `castor.analysis.sweep.sweep`
    does: the FMUs' response bit for bit) or through the FMU at ``fmu_path``."""
    from .sweep import evaluate_point
    F_load = report.F_load if F_load is None else F_load
    fields = params.as_dict()
    checks = []
    fmu = None if fmu_path is None else str(fmu_path)
    if fmu is None:
        from .fit_runs import library_available
        library_available()           # one clear error, not a refusal per run

    def fit_zeta(v: float) -> tuple[float, str]:
        _, zeta, _, ok, reason = evaluate_point(fields, v, "fit", fmu, F_load)
        return (zeta if ok else math.nan), reason

    def fitted(v: float) -> float:
        zeta = fit_zeta(v)[0]
        if not math.isfinite(zeta):
            raise _FitRefused
        return zeta

    for band in report.bands:
        for v_edge, open_end in ((band.onset, band.open_below), (band.end, band.open_above)):
            if open_end:
                continue
            below, above = v_edge * (1 - offset), v_edge * (1 + offset)
            (z_below, r_below), (z_above, r_above) = fit_zeta(below), fit_zeta(above)
            e_below, e_above = least_zeta(params, below, F_load), least_zeta(params, above, F_load)
            ok = math.isfinite(z_below) and math.isfinite(z_above)
            confirmed = ok and z_below * e_below > 0 and z_above * e_above > 0
            v_fit = None
            if confirmed:
                try:
                    v_fit = float(brentq(fitted, below, above, xtol=1e-4))
                except _FitRefused:
                    pass
            checks.append(FitCheck(v_edge, below, above, z_below, z_above, v_fit, confirmed,
                                   "" if ok else (r_below or r_above)))
    return tuple(checks)


class _FitRefused(Exception):
    """The fit refused a run inside the fitted zeta's root search."""
