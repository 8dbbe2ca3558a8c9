"""Branches of periodic orbits by pseudo-arclength continuation, from a Hopf point or an orbit.

`continue_branch` follows the branch of orbits born at a Hopf point in
any parameter (the speed ``v`` or a field of `Parameters`), so that it
turns at folds. It starts at the Hopf point root-found from the eigenvalues
(`hopf_point`), reports the branch's direction (supercritical or
subcritical) and its amplitude relation p - p_c ~ c A^2, and marks folds (a
multiplier through +1, where the parameter turns) and period doublings (a
multiplier through -1). `continue_from_orbit` follows a branch from an
orbit found by shooting (`castor.analysis.orbits`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from castor.spec.errors import CastorError, IntegrationError
from castor.physics.linearization import dominant_mode, state_matrix
from castor.spec.parameters import Parameters

from .orbits import (FD_STEP, PeriodicOrbit, ReducedSystem, ShootingError, component_scales, floquet_multipliers,
                     jacobian_columns, peak)

__all__ = ["HopfPoint", "BranchPoint", "Branch", "hopf_point", "continue_branch", "continue_from_orbit",
           "parametrization", "ParamFn"]

ParamFn = Callable[[float], tuple[Parameters, float]]    # p [the parameter's unit] -> (parameters, speed [m/s])


def parametrization(params: Parameters, parameter: str, v: float | None) -> ParamFn:
    """p -> (Parameters, speed [m/s]): the speed itself when parameter is 'v', else a Parameters
    field set to p on ``params`` at the held speed ``v`` [m/s] (ValueError without it)."""
    if parameter == "v":
        return lambda p: (params, float(p))
    if parameter not in Parameters.names():
        raise ValueError(f"unknown parameter '{parameter}': allowed v or {', '.join(Parameters.names())}")
    if v is None:
        raise ValueError(f"continuation in '{parameter}' needs the speed v [m/s]")
    return lambda p: (params.replace(**{parameter: float(p)}), float(v))


@dataclass(frozen=True)
class HopfPoint:
    """Where the shimmy mode's real part crosses zero in the parameter."""

    value: float                 # the parameter at the Hopf point [its unit; m/s for v]
    omega: float                 # frequency [rad/s]
    eigenvector: np.ndarray      # reduced coordinates, normalized to 1 in delta


def hopf_point(params: Parameters, parameter: str, start: float, stop: float, v: float | None = None,
               F_load: float = 0.0, n_grid: int = 41) -> HopfPoint:
    """The first zero crossing of the shimmy mode's damping on [start, stop], root-found (brentq)."""
    at = parametrization(params, parameter, v)

    def zeta(p: float) -> float:
        pp, vv = at(p)
        return dominant_mode(pp, vv, F_load).zeta

    grid = np.linspace(start, stop, n_grid)
    values = []
    for p in grid:
        try:
            values.append(zeta(float(p)))
        except (ValueError, CastorError):
            values.append(math.nan)
    for a, b, za, zb in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if math.isfinite(za) and math.isfinite(zb) and za * zb < 0:
            p_c = brentq(zeta, float(a), float(b), xtol=1e-12 * max(1.0, abs(float(a))), rtol=1e-14)
            pp, vv = at(p_c)
            J = state_matrix(pp, vv, F_load=F_load)
            ev, vecs = np.linalg.eig(J)
            k = int(np.argmax(np.where(ev.imag > 1e-6, ev.real, -np.inf)))
            system = ReducedSystem(pp, vv, F_load)
            w = vecs[:, k] / vecs[system.i_delta, k]
            return HopfPoint(float(p_c), float(ev[k].imag), w)
    def shown(z: float) -> str:
        return f"{z:.3g}" if math.isfinite(z) else "none (no oscillatory mode)"
    raise ValueError(f"no Hopf point of the shimmy mode for {parameter} in [{start}, {stop}] "
                     f"(damping ratio {shown(values[0])} ... {shown(values[-1])})")


@dataclass
class BranchPoint:
    """One point of a branch of periodic orbits (a CSV row)."""

    parameter: str                       # "v" or a Parameters field
    value: float                         # the parameter's value [its unit; m/s for v]
    amplitude: float                     # max |delta| over the orbit [rad]
    period: float                        # [s] (NaN for brute-force points)
    stable: bool
    max_multiplier: float                # largest |Floquet multiplier| [-] (NaN for brute-force points)
    kind: str                            # hopf, periodic, fold, period-doubling, brute-force-up/-down
    multipliers: np.ndarray = field(default_factory=lambda: np.array([]), repr=False)


@dataclass
class Branch:
    """A branch of periodic orbits from a Hopf point, and what the continuation found on it."""

    parameter: str
    points: list[BranchPoint]
    hopf: HopfPoint
    direction: str                       # "supercritical" or "subcritical"
    amplitude_coefficient: float         # c in p - p_c ~ c A^2 near the Hopf point [parameter unit / rad^2]
    stop_reason: str
    brute_force: list[BranchPoint] = field(default_factory=list)

    @property
    def folds(self) -> list[BranchPoint]:
        """The points where the parameter turns (a multiplier through +1)."""
        return [p for p in self.points if p.kind == "fold"]

    def rows(self) -> list[BranchPoint]:
        return self.points + self.brute_force


class _Continuation:
    """The equations of the branch: G(w) = phi_T(r; p) - r, w = [r without delta, T, p] (scaled)."""

    def __init__(self, at: ParamFn, F_load: float, n_template: ReducedSystem) -> None:
        self.at, self.F_load = at, F_load
        self.n = n_template.n
        self.i_delta = n_template.i_delta
        self.free = [j for j in range(self.n) if j != self.i_delta]
        self._systems: dict[float, ReducedSystem] = {}

    def system(self, p: float) -> ReducedSystem:
        s = self._systems.get(p)
        if s is None:
            params, v = self.at(p)
            if len(self._systems) > 8:
                self._systems.clear()
            s = self._systems[p] = ReducedSystem(params, v, self.F_load)
        return s

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, float, float]:
        r = np.zeros(self.n)
        r[self.free] = w[:-2]
        return r, float(w[-2]), float(w[-1])

    def G(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, T, p = self.unpack(w)
        end = self.system(p).flow(r, T)
        return end - r, end

    def jacobian(self, w: np.ndarray, end: np.ndarray, scale_w: np.ndarray) -> np.ndarray:
        """dG/dw (n x (n + 1)): flows for r, the vector field for T, a flow at p + h for p."""
        r, T, p = self.unpack(w)
        system = self.system(p)
        J = np.empty((self.n, self.n + 1))
        scale_r = np.zeros(self.n)
        scale_r[self.free] = scale_w[:-2]
        J[:, :-2] = jacobian_columns(system, r, T, end, np.maximum(scale_r, 1e-300), self.free)
        for c, j in enumerate(self.free):
            J[j, c] -= 1.0
        J[:, -2] = system.rhs(end)
        h = FD_STEP * scale_w[-1]
        J[:, -1] = (self.system(p + h).flow(r, T) - end) / h
        self._systems.pop(p + h, None)
        return J


def _newton(cont: _Continuation, w: np.ndarray, extra: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
            scale_w: np.ndarray, tol: float, max_iterations: int = 12) -> tuple[np.ndarray, int, np.ndarray]:
    """Newton on [G(w); extra(w)] = 0 (n + 1 equations); the Jacobian is computed once (chord
    iterations) and again when the residual stops falling by 10 x. Returns (w, iterations, G's
    Jacobian at the solution)."""
    J = None
    last = math.inf
    for it in range(1, max_iterations + 1):
        G, end = cont.G(w)
        r, T, p = cont.unpack(w)
        scale_G = np.zeros(cont.n)
        scale_G[cont.free] = scale_w[:-2]
        scale_G[cont.i_delta] = max(float(scale_G.max()), 1e-12)
        res = float(np.max(np.abs(G) / scale_G))
        e_val, e_row = extra(w)
        if res < tol and abs(float(e_val[0])) < tol:
            if J is None:
                J = cont.jacobian(w, end, scale_w)
            return w, it, J
        if J is None or res > 0.1 * last:
            J = cont.jacobian(w, end, scale_w)
        last = res
        A = np.vstack([J, e_row])
        step = np.linalg.solve(A, -np.concatenate([G, e_val]))
        w = w + step
    raise ShootingError(f"continuation corrector did not converge in {max_iterations} iterations "
                        f"(residual {last:.3g})")


def continue_branch(params: Parameters, parameter: str, start: float, stop: float, v: float | None = None,
                    F_load: float = 0.0, n_points: int = 60, max_amplitude: float = 1.0,
                    first_amplitude: float | None = None, step: float = 0.05, max_step: float = 0.2,
                    tol: float = 1e-9, on_point: Callable[[BranchPoint], None] | None = None) -> Branch:
    """The branch of periodic orbits born at the Hopf point of ``parameter`` in [start, stop].

    Args:
        params: the castor (the varied field's value in it is ignored).
        parameter: "v" (the speed) or any field of `Parameters`.
        start: one end of the parameter range searched for the Hopf point and followed.
        stop: its other end.
        v: the speed [m/s] when the parameter is not v.
        F_load: vertical load on A [N].
        n_points: orbits to compute along the branch (the Hopf point is one more row).
        max_amplitude: stop when the steer amplitude exceeds this [rad].
        first_amplitude: the first orbit's steer amplitude [rad] (default 1e-3 of max_amplitude).
        step: the first pseudo-arclength step, in scaled variables (the parameter relative to its
            range, the amplitude to max_amplitude).
        max_step: the largest pseudo-arclength step, in the same scaled variables.
        tol: corrector tolerance, relative to the orbit's size.
        on_point: called with each orbit as it is found (a progress bar).
    """
    at = parametrization(params, parameter, v)
    hopf = hopf_point(params, parameter, start, stop, v, F_load)
    p_c = hopf.value
    base = ReducedSystem(*at(p_c), F_load)
    cont = _Continuation(at, F_load, base)
    n = base.n
    T0 = 2 * math.pi / hopf.omega
    span = abs(stop - start)
    eig_scale = np.abs(hopf.eigenvector)      # component sizes per radian of steer
    scale_w = np.concatenate([eig_scale[cont.free] * max_amplitude, [T0, span]])
    scale_w = np.maximum(scale_w, 1e-12)
    A1 = first_amplitude if first_amplitude is not None else 1e-3 * max_amplitude
    i_dd = cont.free.index(base.i_delta_dot)

    def fixed_rate(target: float):
        def extra(w: np.ndarray):
            row = np.zeros((1, n + 1))
            row[0, i_dd] = 1.0
            return np.array([(w[i_dd] - target) / scale_w[i_dd]]), row / scale_w[i_dd]
        return extra

    def guess(A: float, p: float) -> np.ndarray:
        r = A * np.imag(hopf.eigenvector)         # the linear orbit on the section delta = 0, delta rising
        return np.concatenate([r[cont.free], [T0, p]])

    # two small orbits at fixed steer-rate amplitude give the branch's direction and a secant
    omega = hopf.omega
    w1, _, _ = _newton(cont, guess(A1, p_c), fixed_rate(A1 * omega), scale_w, tol)
    w2, _, J2 = _newton(cont, guess(2 * A1, w1[-1]), fixed_rate(2 * A1 * omega), scale_w, tol)
    points: list[BranchPoint] = []
    points.append(BranchPoint(parameter, p_c, 0.0, T0, False, 1.0, "hopf"))

    record = _recorder(cont, scale_w, parameter)
    first = record(w1, cont.jacobian(w1, cont.G(w1)[1], scale_w))
    second = record(w2, J2)
    points += [first, second]
    if on_point is not None:
        for point in points:
            on_point(point)
    # the amplitude relation p - p_c = c A^2 of the first orbit; the branch's direction
    c = (first.value - p_c) / first.amplitude ** 2
    unstable_side = _unstable_side(at, p_c, span, F_load)      # +1: the equilibrium is unstable for p > p_c
    direction = "supercritical" if np.sign(first.value - p_c) == unstable_side else "subcritical"

    stop_reason = _follow(cont, w1, w2, scale_w, record, points, n_points, (start, stop), max_amplitude,
                          step, max_step, tol, on_point)
    return Branch(parameter, points, hopf, direction, c, stop_reason)


def _recorder(cont: _Continuation, scale_w: np.ndarray, parameter: str
              ) -> Callable[[np.ndarray, np.ndarray], BranchPoint]:
    """A function (w, dG/dw) -> BranchPoint: amplitude, period and Floquet multipliers (the
    monodromy from the corrector's Jacobian plus one flow for the delta column)."""
    n, i_delta = cont.n, cont.i_delta

    def record(w: np.ndarray, J: np.ndarray, kind: str = "periodic") -> BranchPoint:
        r, T, p = cont.unpack(w)
        system = cont.system(p)
        monodromy = np.empty((n, n))
        monodromy[:, cont.free] = J[:, :-2]
        for j in cont.free:
            monodromy[j, j] += 1.0
        h = FD_STEP * max(float(scale_w[:-2].max()), 1e-12)
        rp = r.copy()
        rp[i_delta] += h
        monodromy[:, i_delta] = (system.flow(rp, T) - system.flow(r, T)) / h
        mu = floquet_multipliers(system, r, T, monodromy=monodromy)
        _, states = system.trajectory(r, T)
        amp = peak(states[:, i_delta])
        mmax = float(np.max(np.abs(mu))) if len(mu) else 0.0
        return BranchPoint(parameter, p, amp, T, mmax < 1.0, mmax, kind, mu)

    return record


def continue_from_orbit(params: Parameters, parameter: str, value: float, orbit: PeriodicOrbit,
                        bounds: tuple[float, float], v: float | None = None, F_load: float = 0.0,
                        n_points: int = 30, max_amplitude: float = 1.0, step: float = 0.05, max_step: float = 0.2,
                        tol: float = 1e-9, first_step: float | None = None,
                        on_point: Callable[[BranchPoint], None] | None = None,
                        on_stop: Callable[[str], None] | None = None) -> list[BranchPoint]:
    """Pseudo-arclength continuation in ``parameter`` from an orbit found by `shoot` at
    ``value`` (e.g. an unstable orbit that no Hopf point reaches), towards increasing values
    (``first_step`` < 0: decreasing). The orbit itself is the first point. ``on_stop`` is told why
    the branch ends (as `Branch.stop_reason`)."""
    at = parametrization(params, parameter, v)
    base = ReducedSystem(*at(value), F_load)
    cont = _Continuation(at, F_load, base)
    span = abs(bounds[1] - bounds[0])
    orbit_scale = component_scales(base, orbit.r, orbit.period)
    scale_w = np.maximum(np.concatenate([orbit_scale[cont.free], [orbit.period, span]]), 1e-12)
    w1 = np.concatenate([orbit.r[cont.free], [orbit.period, value]])
    dp = first_step if first_step is not None else 1e-3 * span
    target = value + dp

    def fixed_parameter(w: np.ndarray):
        row = np.zeros((1, cont.n + 1))
        row[0, -1] = 1.0 / scale_w[-1]
        return np.array([(w[-1] - target) / scale_w[-1]]), row

    w2, _, J2 = _newton(cont, np.concatenate([w1[:-1], [target]]), fixed_parameter, scale_w, tol)
    record = _recorder(cont, scale_w, parameter)
    points = [record(w1, cont.jacobian(w1, cont.G(w1)[1], scale_w)), record(w2, J2)]
    if on_point is not None:
        for point in points:
            on_point(point)
    reason = _follow(cont, w1, w2, scale_w, record, points, n_points, bounds, max_amplitude, step, max_step, tol,
                     on_point)
    if on_stop is not None:
        on_stop(reason)
    return points


def _tangent_parameter_rate(J: np.ndarray, scale_w: np.ndarray, direction: np.ndarray) -> float:
    """The parameter component of the branch's unit tangent (scaled variables) where dG/dw = J,
    oriented along ``direction``: 0 at a fold."""
    t = np.linalg.svd(J * scale_w)[2][-1]           # the null vector of the scaled Jacobian
    return float(t[-1] if np.dot(t, direction) >= 0 else -t[-1])


def _exact_jacobian(cont: _Continuation, w: np.ndarray, scale_w: np.ndarray) -> np.ndarray:
    """dG/dw at w itself (the corrector's chord Jacobian may be an earlier iterate's)."""
    return cont.jacobian(w, cont.G(w)[1], scale_w)


def _locate_fold(cont: _Continuation, cur: np.ndarray, tangent: np.ndarray, ds: float, new: np.ndarray,
                 scale_w: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The fold between the points at arclength 0 (``cur``, scaled) and ``ds`` along ``tangent``:
    the corrected point where the tangent's parameter component vanishes (Brent's method on the
    arclength, to 1e-7 of the step), as (w, dG/dw); None when the two ends do not bracket it."""
    ends = tuple(_tangent_parameter_rate(_exact_jacobian(cont, w * scale_w, scale_w), scale_w, tangent)
                 for w in (cur, new))
    if not ends[0] * ends[1] < 0:
        return None
    found: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def rate(s: float) -> float:
        if s <= 0.0:
            return ends[0]
        if s >= ds:
            return ends[1]
        predicted = cur + s * tangent

        def arclength(w: np.ndarray):
            return np.array([float(np.dot(w / scale_w - predicted, tangent))]), (tangent / scale_w)[None, :]

        w = _newton(cont, predicted * scale_w, arclength, scale_w, tol)[0]
        J = _exact_jacobian(cont, w, scale_w)
        found[s] = (w, J)
        return _tangent_parameter_rate(J, scale_w, tangent)

    # p(s) is quadratic about the fold, so an arclength error e moves the parameter by O(e^2)
    xtol = 1e-7 * ds
    s_fold = brentq(rate, 0.0, ds, xtol=xtol, rtol=1e-12)
    if s_fold not in found:             # brentq's best is an end: the turn lies within xtol of it
        s_fold = min(max(s_fold, xtol), ds - xtol)
        rate(s_fold)
    return found[s_fold]


def _follow(cont: _Continuation, w1: np.ndarray, w2: np.ndarray, scale_w: np.ndarray,
            record: Callable[..., BranchPoint], points: list[BranchPoint], n_points: int,
            bounds: tuple[float, float], max_amplitude: float, step: float, max_step: float, tol: float,
            on_point: Callable[[BranchPoint], None] | None = None) -> str:
    """Pseudo-arclength continuation from the secant w1 -> w2, appending to
    ``points`` (and telling ``on_point``); the reason it stopped. A fold is located where the
    branch's tangent has no parameter component and added as a point of its own."""
    parameter = points[-1].parameter
    n_start = len(points)
    prev, cur = w1 / scale_w, w2 / scale_w
    ds = step
    stop_reason = f"the {n_points} points asked for computed"
    tangent = (cur - prev) / np.linalg.norm(cur - prev)
    lo, hi = min(bounds), max(bounds)
    last_step: tuple[np.ndarray, np.ndarray, float] | None = None    # (start, direction, length) that gave cur
    while len(points) - n_start < n_points:
        predicted = cur + ds * tangent

        def arclength(w: np.ndarray, predicted=predicted, tangent=tangent):
            return np.array([float(np.dot(w / scale_w - predicted, tangent))]), (tangent / scale_w)[None, :]

        try:
            w_new, iterations, J_new = _newton(cont, predicted * scale_w, arclength, scale_w, tol)
        except (ShootingError, IntegrationError, np.linalg.LinAlgError) as exc:
            if ds > 1e-4:
                ds *= 0.5
                continue
            stop_reason = f"corrector failed: {exc}"
            break
        new = w_new / scale_w
        new_tangent = (new - cur) / np.linalg.norm(new - cur)
        point = record(w_new, J_new)
        fold, fold_before_cur = None, False
        if np.sign(new_tangent[-1]) != np.sign(tangent[-1]) and tangent[-1] != 0:
            # the secants turned (a multiplier passed +1): the turn is on this step or on the last one
            located = _locate_fold(cont, cur, tangent, ds, new, scale_w, tol)
            if located is None and last_step is not None:
                located = _locate_fold(cont, last_step[0], last_step[1], last_step[2], cur, scale_w, tol)
                fold_before_cur = located is not None
            if located is None:
                point.kind = "fold"             # not bracketed by the tangents: the first point past it
            else:
                fold = record(located[0], located[1], "fold")
        if _passes(points[-1].multipliers, point.multipliers, -1.0):
            point.kind = "period-doubling"
        if fold is not None and lo <= fold.value <= hi:
            points.insert(len(points) - 1 if fold_before_cur else len(points), fold)
            if on_point is not None:
                on_point(fold)
        if not lo <= point.value <= hi:
            stop_reason = f"{parameter} reached the end of the range [{lo:g}, {hi:g}]"
            break
        points.append(point)
        if on_point is not None:
            on_point(point)
        last_step = (cur, tangent, ds)
        prev, cur, tangent = cur, new, new_tangent
        ds = min(max_step, ds * (1.5 if iterations <= 3 else 0.7 if iterations > 6 else 1.0))
        if point.amplitude > max_amplitude:
            stop_reason = f"amplitude above the {max_amplitude:g} rad asked for"
            break
    return stop_reason


def _passes(before: np.ndarray, after: np.ndarray, value: float) -> bool:
    """True when a real multiplier crosses ``value`` between two points."""
    def side(mu: np.ndarray) -> set:
        return {np.sign(m.real - value) for m in mu if abs(m.imag) < 1e-6 and abs(m.real - value) < 0.5}
    b, a = side(before), side(after)
    return bool(b and a and b != a and len(before) == len(after))


def _unstable_side(at: ParamFn, p_c: float, span: float, F_load: float) -> float:
    """+1 if straight rolling is unstable just above p_c, -1 if just below."""
    h = 1e-3 * span
    params, v = at(p_c + h)
    return 1.0 if dominant_mode(params, v, F_load).zeta < 0 else -1.0


