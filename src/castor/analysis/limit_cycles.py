"""Nonlinear shimmy: periodic orbits, their Floquet multipliers, continuation and a brute-force check.

Linear stability says where shimmy starts; this module says how large it
gets and whether it is reached gently (a supercritical Hopf bifurcation) or
by a jump with hysteresis (subcritical, a fold of limit cycles).

* :func:`shoot` finds a periodic orbit by shooting on the in-process model:
  the state on the Poincare section delta = 0 (delta rising) and the period T
  solve phi_T(r) = r, Newton with a finite-difference Jacobian of the flow
  (each column one compiled integration of one period). The Floquet
  multipliers are the eigenvalues of the monodromy matrix d phi_T / d r.
* :func:`continue_branch` follows the branch of orbits born at a Hopf point
  in any parameter (the speed ``v`` or a field of :class:`Parameters`) by
  pseudo-arclength continuation, so that it turns at folds. It starts at the
  Hopf point root-found from the eigenvalues, reports the branch's direction
  (supercritical or subcritical) and its amplitude relation p - p_c ~ c A^2,
  and marks folds (a multiplier through +1, where the parameter turns) and
  period doublings (a multiplier through -1).
* :func:`brute_force` is the cross-check through Castor.fmu: long runs stepped
  up and down in speed, each starting from the FMU state the previous one
  ended in (fmi2GetFMUstate / fmi2SetFMUstate). Two amplitudes at one speed
  are hysteresis.

Coordinates are those of the linearization (:mod:`castor.physics.linearization`):
the integrator state without the ignorable x and theta.
"""

from __future__ import annotations

import csv
import math
import pathlib
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from castor.csv_files import number_text, replaced_atomically
from castor.physics.errors import ArgumentError, CastorError, IntegrationError
from castor.physics.operating_point import check_contact, check_input
from castor.physics.inputs import InputSchedule
from castor.physics.linearization import dominant_mode, state_matrix
from castor.physics.parameters import Parameters
from castor.physics.simulation import Simulator

__all__ = ["ReducedSystem", "PeriodicOrbit", "BranchPoint", "Branch", "shoot", "floquet_multipliers",
           "hopf_point", "continue_branch", "continue_from_orbit", "brute_force", "BRANCH_COLUMNS",
           "steady_orbit", "Diagram", "diagram", "write_diagram_csv",
           "ShootingError"]

BRANCH_COLUMNS = ("parameter", "value", "amplitude", "period", "stable", "max_multiplier", "kind")
SHOOT_TOL = 1e-10        # residual of phi_T(r) - r, relative to the orbit's size in each component
FD_STEP = 1e-7           # finite-difference step, relative to each component's scale
INTEGRATOR_RTOL, INTEGRATOR_ATOL = 1e-12, 1e-15
AMPLITUDE_SAMPLES = 256  # samples per period for the steer amplitude (parabolic refinement of the peak)


class ShootingError(CastorError):
    """Shooting or continuation did not converge."""


class ReducedSystem:
    """The castor's flow at fixed parameters, speed v [m/s] and load F_load [N], in the reduced state
    r (the integrator state without x and theta; straight rolling is r = 0)."""

    def __init__(self, params: Parameters, v: float, F_load: float = 0.0,
                 rtol: float = INTEGRATOR_RTOL, atol: float = INTEGRATOR_ATOL, backend: str | None = None) -> None:
        self.params = params.replace(delta_0=0.0, psi_0=0.0, delta_dot_0=0.0, y_0=0.0, y_tyre_0=0.0,
                                     rtol=rtol, atol=atol)
        self.v, self.F_load = float(v), float(F_load)
        self.sim = Simulator(self.params, InputSchedule(v=self.v, F_load=self.F_load), backend=backend)
        man = self.sim.manifold
        self.coordinates = man.reduced_coordinates()            # drop x, theta
        self.keep = self.coordinates.keep                       # indices of r in the integrator state
        self.n = self.coordinates.n
        self.i_delta = self.coordinates.delta_index
        self.i_delta_dot = self.coordinates.delta_dot_index
        self._template = np.zeros(man.n_state)
        self.u = self.sim.inputs.at(0.0)
        self.names = list(self.coordinates.names)

    def full(self, r: np.ndarray) -> np.ndarray:
        """The integrator state of r (x = theta = 0)."""
        return self.coordinates.full(r, self._template)

    def rhs(self, r: np.ndarray) -> np.ndarray:
        """dr/dt at r."""
        return self.sim.kernel.rhs(self.full(r), self.u)[self.keep]

    def _start(self, r: np.ndarray, T: float) -> Simulator:
        sim = self.sim
        sim.restart(0.0, self.full(r), T)
        return sim

    def flow(self, r: np.ndarray, T: float) -> np.ndarray:
        """phi_T(r): the state after T [s] (IntegrationError if the castor diverges)."""
        if not (T > 0 and math.isfinite(T)):
            raise ShootingError(f"period T = {T!r} s is invalid: allowed > 0")
        sim = self._start(r, T)
        sim.advance(T)
        return sim.s[self.keep].copy()

    def trajectory(self, r: np.ndarray, T: float, n: int = AMPLITUDE_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
        """(times, states n x dim) of the orbit through r over one period T [s]."""
        sim = self._start(r, T)
        times = np.linspace(0.0, T, n + 1)
        return times, sim.advance_many(times)[:, self.keep]


def _peak(values: np.ndarray) -> float:
    """max |values| of a periodic sample, refined by a parabola through the largest sample."""
    a = np.abs(values[:-1])
    k = int(np.argmax(a))
    y0, y1, y2 = a[k - 1], a[k], a[(k + 1) % len(a)]
    denom = y0 - 2 * y1 + y2
    return float(y1 - 0.125 * (y2 - y0) ** 2 / denom) if denom < 0 else float(y1)


@dataclass
class PeriodicOrbit:
    """One periodic orbit: the state on the section delta = 0 (rising), the period, stability."""

    r: np.ndarray               # reduced state on the section
    period: float               # [s]
    amplitude: float            # max |delta| over the orbit [rad]
    multipliers: np.ndarray     # Floquet multipliers, the trivial one (~1) removed
    residual: float             # max |phi_T(r) - r| / scale
    iterations: int
    names: list[str] = field(default_factory=list)

    @property
    def max_multiplier(self) -> float:
        return float(np.max(np.abs(self.multipliers))) if len(self.multipliers) else 0.0

    @property
    def stable(self) -> bool:
        return self.max_multiplier < 1.0


def _scales(system: ReducedSystem, r: np.ndarray, T: float) -> np.ndarray:
    """A size for each state component: its range over the guessed orbit."""
    _, states = system.trajectory(r, T, 64)
    scale = np.max(np.abs(states), axis=0)
    return np.maximum(scale, 1e-9 * max(float(scale.max()), 1e-12))


def _jacobian_columns(system: ReducedSystem, r: np.ndarray, T: float, end: np.ndarray, scale: np.ndarray,
                      columns: Sequence[int]) -> np.ndarray:
    """d phi_T / d r_j for the listed j, forward differences of step FD_STEP scale_j."""
    J = np.empty((system.n, len(columns)))
    for c, j in enumerate(columns):
        h = FD_STEP * scale[j]
        rp = r.copy()
        rp[j] += h
        J[:, c] = (system.flow(rp, T) - end) / h
    return J


def floquet_multipliers(system: ReducedSystem, r: np.ndarray, T: float, scale: np.ndarray | None = None,
                        monodromy: np.ndarray | None = None) -> np.ndarray:
    """The nontrivial Floquet multipliers of the orbit through r (on the section delta = 0) with
    period T: the eigenvalues of the Poincare map's Jacobian on the section,
    DP = (I - f e_delta^T / f_delta) M without the delta row and column, M = d phi_T / d r the
    monodromy matrix and f the vector field at r. (M's remaining eigenvalue is the trivial 1.)"""
    if monodromy is None:
        if scale is None:
            scale = _scales(system, r, T)
        end = system.flow(r, T)
        monodromy = _jacobian_columns(system, r, T, end, scale, range(system.n))
    f = system.rhs(r)
    i = system.i_delta
    DP = monodromy - np.outer(f, monodromy[i]) / f[i]
    keep = [j for j in range(system.n) if j != i]
    return np.linalg.eigvals(DP[np.ix_(keep, keep)])


def shoot(system: ReducedSystem, r_guess: np.ndarray, T_guess: float, tol: float = SHOOT_TOL,
          max_iterations: int = 30, multipliers: bool = True) -> PeriodicOrbit:
    """The periodic orbit near (r_guess, T_guess): Newton on phi_T(r) - r = 0 with delta = 0 fixed.

    Raises ShootingError when the residual does not fall below ``tol`` (relative to the orbit's
    size in each component) within ``max_iterations``.
    """
    r = np.array(r_guess, dtype=float)
    r[system.i_delta] = 0.0
    T = float(T_guess)
    scale = _scales(system, r, T)
    free = [j for j in range(system.n) if j != system.i_delta]
    residual = math.inf
    for it in range(1, max_iterations + 1):
        end = system.flow(r, T)
        G = end - r
        residual = float(np.max(np.abs(G) / scale))
        if residual < tol:
            break
        J = np.empty((system.n, system.n))
        J[:, :-1] = _jacobian_columns(system, r, T, end, scale, free)
        for c, j in enumerate(free):
            J[j, c] -= 1.0
        J[:, -1] = system.rhs(end)
        step = np.linalg.solve(J, -G)
        r[free] += step[:-1]
        T += step[-1]
        if not (T > 0 and np.all(np.isfinite(r))):
            raise ShootingError(f"shooting diverged at iteration {it} (T = {T:.6g} s)")
    else:
        raise ShootingError(f"shooting did not converge in {max_iterations} iterations: residual {residual:.3g} "
                            f"> {tol:g}")
    times, states = system.trajectory(r, T)
    amplitude = _peak(states[:, system.i_delta])
    mu = floquet_multipliers(system, r, T, scale) if multipliers else np.array([])
    return PeriodicOrbit(r, T, amplitude, mu, residual, it, system.names)


# ---------------------------------------------------------------- Hopf point and continuation
ParamFn = Callable[[float], tuple[Parameters, float]]


def _parametrization(params: Parameters, parameter: str, v: float | None) -> ParamFn:
    """p -> (Parameters, speed): the speed itself when parameter is 'v', else a Parameters field."""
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

    value: float
    omega: float                 # frequency [rad/s]
    eigenvector: np.ndarray      # reduced coordinates, normalized to 1 in delta


def hopf_point(params: Parameters, parameter: str, start: float, stop: float, v: float | None = None,
               F_load: float = 0.0, n_grid: int = 41) -> HopfPoint:
    """The first zero crossing of the shimmy mode's damping on [start, stop], root-found (brentq)."""
    at = _parametrization(params, parameter, v)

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
    raise ValueError(f"no Hopf point of the shimmy mode for {parameter} in [{start}, {stop}] "
                     f"(damping ratio {values[0]:.3g} ... {values[-1]:.3g})")


@dataclass
class BranchPoint:
    """One point of a branch of periodic orbits (a CSV row)."""

    parameter: str
    value: float
    amplitude: float
    period: float
    stable: bool
    max_multiplier: float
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
        J[:, :-2] = _jacobian_columns(system, r, T, end, np.maximum(scale_r, 1e-300), self.free)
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
        parameter: "v" (the speed) or any field of :class:`Parameters`.
        start, stop: the parameter range searched for the Hopf point and followed.
        v: the speed [m/s] when the parameter is not v.
        F_load: vertical load on A [N].
        n_points: orbits to compute along the branch (the Hopf point is one more row).
        max_amplitude: stop when the steer amplitude exceeds this [rad].
        first_amplitude: the first orbit's steer amplitude [rad] (default 1e-3 of max_amplitude).
        step, max_step: pseudo-arclength step in scaled variables (parameter relative to its range,
            amplitude to max_amplitude).
        tol: corrector tolerance, relative to the orbit's size.
        on_point: called with each orbit as it is found (a progress bar).
    """
    at = _parametrization(params, parameter, v)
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
        amp = _peak(states[:, i_delta])
        mmax = float(np.max(np.abs(mu))) if len(mu) else 0.0
        return BranchPoint(parameter, p, amp, T, mmax < 1.0, mmax, kind, mu)

    return record


def continue_from_orbit(params: Parameters, parameter: str, value: float, orbit: PeriodicOrbit,
                        bounds: tuple[float, float], v: float | None = None, F_load: float = 0.0,
                        n_points: int = 30, max_amplitude: float = 1.0, step: float = 0.05, max_step: float = 0.2,
                        tol: float = 1e-9, first_step: float | None = None,
                        on_point: Callable[[BranchPoint], None] | None = None) -> list[BranchPoint]:
    """Pseudo-arclength continuation in ``parameter`` from an orbit found by :func:`shoot` at
    ``value`` (e.g. an unstable orbit that no Hopf point reaches), towards increasing values
    (``first_step`` < 0: decreasing). The orbit itself is the first point."""
    at = _parametrization(params, parameter, v)
    base = ReducedSystem(*at(value), F_load)
    cont = _Continuation(at, F_load, base)
    span = abs(bounds[1] - bounds[0])
    orbit_scale = _scales(base, orbit.r, orbit.period)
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
    _follow(cont, w1, w2, scale_w, record, points, n_points, bounds, max_amplitude, step, max_step, tol,
            on_point)
    return points


def _follow(cont: _Continuation, w1: np.ndarray, w2: np.ndarray, scale_w: np.ndarray,
            record: Callable[[np.ndarray, np.ndarray], BranchPoint], points: list[BranchPoint], n_points: int,
            bounds: tuple[float, float], max_amplitude: float, step: float, max_step: float, tol: float,
            on_point: Callable[[BranchPoint], None] | None = None) -> str:
    """Pseudo-arclength continuation from the secant w1 -> w2, appending to ``points`` (and telling
    ``on_point``); the reason it stopped."""
    parameter = points[-1].parameter
    n_start = len(points)
    prev, cur = w1 / scale_w, w2 / scale_w
    ds = step
    stop_reason = f"{n_points} points"
    tangent = (cur - prev) / np.linalg.norm(cur - prev)
    lo, hi = min(bounds), max(bounds)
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
        if np.sign(new_tangent[-1]) != np.sign(tangent[-1]) and tangent[-1] != 0:
            point.kind = "fold"                 # the parameter turned: a multiplier passed +1
        if _passes(points[-1].multipliers, point.multipliers, -1.0):
            point.kind = "period-doubling"
        if not lo <= point.value <= hi:
            stop_reason = f"{parameter} left [{lo:g}, {hi:g}]"
            break
        points.append(point)
        if on_point is not None:
            on_point(point)
        prev, cur, tangent = cur, new, new_tangent
        ds = min(max_step, ds * (1.5 if iterations <= 3 else 0.7 if iterations > 6 else 1.0))
        if point.amplitude > max_amplitude:
            stop_reason = f"amplitude above {max_amplitude:g} rad"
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


# ---------------------------------------------------------------- brute force through Castor.fmu
def _sweep_direction(task: tuple) -> list[tuple[float, float, str]]:
    """One direction of the brute-force sweep in one process: (speed, amplitude, status) per speed."""
    fmu_path, params, speeds, F_load, duration, step, window, delta_dot_0 = task
    from castor.fmu.runner import CastorFMU, FmuError, deferred_interrupts, interrupt_pending
    results = []
    fmu = CastorFMU(fmu_path, instance_name="brute-force")
    state, t = None, 0.0
    n_steps = int(round(duration / step))
    n_window = int(round(window / step))
    # SIGINT between FMI calls only (inside the slave it would become fmi2Fatal, a failed speed)
    with deferred_interrupts():
        try:
            for v in speeds:
                try:
                    if state is None:
                        fmu.initialize(dict(params, delta_dot_0=delta_dot_0), {"v": v, "F_load": F_load},
                                       step_size=step)
                        t = 0.0
                    else:
                        fmu.set_state(state, t)
                    deltas = []
                    vr = fmu.variables["delta"].valueReference
                    for i in range(n_steps):
                        fmu.step(step, {"v": v} if i == 0 else None)
                        interrupt_pending()
                        if i >= n_steps - n_window:
                            deltas.append(fmu._fmu.getReal([vr])[0])
                    t = fmu.time
                    if state is not None:
                        fmu._fmu.freeFMUstate(state)
                    state = fmu.get_state()
                    results.append((float(v), float(np.max(np.abs(deltas))), "ok"))
                except FmuError as exc:
                    results.append((float(v), math.nan, f"FMU run failed: {exc}"))
                    state = None       # start again from a small disturbance at the next speed
        finally:
            fmu.close()
    return results


def brute_force(fmu_path: str | pathlib.Path, params: Parameters, speeds: Sequence[float], F_load: float = 0.0,
                duration: float = 5.0, step: float = 1e-3, window: float = 1.0, small: float = 0.01,
                large: float | None = None, executor: Executor | None = None) -> list[BranchPoint]:
    """Long Castor.fmu runs stepped up, then down, in speed: each speed continues from the FMU state
    the previous one ended in; the amplitude is max |delta| over the last ``window`` seconds.

    The up sweep starts from straight rolling disturbed by a steer rate ``small`` [rad/s], the down
    sweep from one of ``large`` [rad/s] at the highest speed (default 20 rad/s, about 0.06 rad of
    steer at a nose gear's 320 rad/s; give a large orbit's amplitude times its frequency to start
    on it). With an executor
    (e.g. :func:`castor.analysis.sweep.process_pool` with 2 workers) the two run in parallel.
    """
    speeds = sorted(float(v) for v in speeds)
    if not speeds or speeds[0] < 0:
        raise ValueError("speeds are invalid: allowed a non-empty list of speeds >= 0 m/s")
    if not (0 < window <= duration):
        raise ValueError(f"window = {window!r} is invalid: allowed 0 < window <= duration ({duration})")
    base = params.as_dict()
    large = 20.0 if large is None else large
    tasks = [(str(fmu_path), base, speeds, F_load, duration, step, window, small),
             (str(fmu_path), base, speeds[::-1], F_load, duration, step, window, large)]
    results = list(executor.map(_sweep_direction, tasks)) if executor is not None else \
        [_sweep_direction(t) for t in tasks]
    rows = []
    for label, res in zip(("brute-force-up", "brute-force-down"), results):
        for v, amp, status in res:
            rows.append(BranchPoint("v", v, amp, math.nan, status == "ok", math.nan, label))
    return rows


# ---------------------------------------------------------------- the bifurcation diagram
def steady_orbit(params: Parameters, v: float, F_load: float = 0.0, delta_dot_0: float = 5.0,
                 settle: float = 3.0) -> PeriodicOrbit:
    """The orbit a long in-process run settles on, from a steer-rate disturbance ``delta_dot_0`` [rad/s]
    run for ``settle`` [s], refined by shooting (ShootingError if the run settles on straight rolling)."""
    system = ReducedSystem(params, v, F_load)
    sim = Simulator(system.params.replace(delta_dot_0=delta_dot_0), InputSchedule(v=v, F_load=F_load))
    times = np.arange(0.0, settle, 1e-4)
    states = sim.advance_many(times)[:, system.keep]
    delta = states[:, system.i_delta]
    late = times > settle - 0.5
    if np.max(np.abs(delta[late])) < 1e-6:
        raise ShootingError(f"the run at v = {v:g} m/s settles on straight rolling: no orbit to start from")
    rising = np.nonzero((delta[:-1] < 0) & (delta[1:] >= 0) & late[1:])[0]
    if len(rising) < 3:
        raise ShootingError(f"the run at v = {v:g} m/s does not oscillate (fewer than 3 periods in 0.5 s)")
    period = (times[rising[-1]] - times[rising[-3]]) / 2
    return shoot(system, states[rising[-1] + 1], period)


@dataclass
class Diagram:
    """A bifurcation diagram: branches of orbits (CSV rows), its notes, and the brute-force points."""

    parameter: str
    points: list[BranchPoint]
    notes: list[str]
    brute_force: list[BranchPoint] = field(default_factory=list)
    hopf: HopfPoint | None = None
    direction: str = ""

    def rows(self) -> list[BranchPoint]:
        return self.points + self.brute_force


def diagram(params: Parameters, parameter: str, start: float, stop: float, v: float | None = None,
            F_load: float = 0.0, n_points: int = 60, max_amplitude: float = 1.0, seed: str = "auto",
            seed_disturbance: float = 5.0, on_point: Callable[[BranchPoint], None] | None = None) -> Diagram:
    """Branches of periodic orbits over [start, stop] of ``parameter``.

    seed: "hopf" (continue from the Hopf point of the shimmy mode), "run" (from the orbit a long
    run settles on at ``stop``, continued both ways, e.g. when dry friction leaves no Hopf point in
    the range), or "auto" (hopf if there is one, else run). ``on_point`` is called with each orbit
    as it is found (a progress bar).

    The operating point is checked first (castor.physics.operating_point): the speeds of the range
    (or the held speed) and F_load in the catalogue's ranges, the ground pushing the wheel.
    """
    if seed not in ("auto", "hopf", "run"):
        raise ArgumentError(f"seed {seed!r} is invalid: allowed auto, hopf or run")
    for speed in ((start, stop) if parameter == "v" else (() if v is None else (v,))):
        check_input("v", speed)
    F_load = check_input("F_load", F_load)
    check_contact(params, F_load)
    notes: list[str] = []
    if seed in ("auto", "hopf"):
        try:
            branch = continue_branch(params, parameter, start, stop, v, F_load, n_points, max_amplitude,
                                     on_point=on_point)
        except ValueError as exc:
            if seed == "hopf":
                raise
            notes.append(f"no Hopf point: {exc}; seeded from a long run at {parameter} = {stop:g}")
        else:
            notes.append(f"Hopf point at {parameter} = {branch.hopf.value:.8g}, {branch.direction}, "
                         f"p - p_c = {branch.amplitude_coefficient:.4g} A^2; stopped: {branch.stop_reason}")
            return Diagram(parameter, branch.points, notes, hopf=branch.hopf, direction=branch.direction)
    at = _parametrization(params, parameter, v)
    p_seed, v_seed = at(stop)
    orbit = steady_orbit(p_seed, v_seed, F_load, seed_disturbance)
    notes.append(f"seed orbit at {parameter} = {stop:g}: amplitude {orbit.amplitude:.4g} rad, period "
                 f"{orbit.period:.6g} s, {'stable' if orbit.stable else 'unstable'}")
    span = abs(stop - start)
    points = continue_from_orbit(params, parameter, stop, orbit, (start, stop), v, F_load, n_points,
                                 max_amplitude, first_step=-1e-3 * span * np.sign(stop - start), on_point=on_point)
    return Diagram(parameter, points, notes)


def write_diagram_csv(d: "Diagram | Branch", path: str | pathlib.Path) -> pathlib.Path:
    """The diagram's rows (orbits and brute-force points) as CSV with BRANCH_COLUMNS."""
    path = pathlib.Path(path)
    with replaced_atomically(path) as f:         # whole or not at all
        writer = csv.writer(f)
        writer.writerow(BRANCH_COLUMNS)
        for p in d.rows():
            writer.writerow([p.parameter, number_text(p.value), number_text(p.amplitude), number_text(p.period),
                             p.stable, number_text(p.max_multiplier), p.kind])
    return path
