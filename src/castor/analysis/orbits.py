"""Periodic orbits of the castor by shooting, with their Floquet multipliers.

* `ReducedSystem` is the flow at fixed parameters, speed and load in
  the reduced state r (`castor.oracle.manifold.Manifold.reduced_coordinates`:
  the integrator state without the cyclic x and theta; straight rolling is r = 0).
* `shoot` finds a periodic orbit: the state on the Poincare section
  delta = 0 (delta rising) and the period T solve phi_T(r) = r, Newton with a
  finite-difference Jacobian of the flow (each column one compiled integration
  of one period). The Floquet multipliers (`floquet_multipliers`) are the
  eigenvalues of the monodromy matrix d phi_T / d r on the section.
* `steady_orbit` starts shooting from the orbit a long run settles on.

Continuation (`castor.analysis.continuation`) builds on these.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from castor.spec.errors import CastorError
from castor.spec.inputs import InputSchedule
from castor.spec.parameters import Parameters
from castor.physics.simulation import Simulator

__all__ = ["ShootingError", "ReducedSystem", "PeriodicOrbit", "shoot", "floquet_multipliers", "steady_orbit",
           "peak", "component_scales", "jacobian_columns",
           "SHOOT_TOL", "FD_STEP", "INTEGRATOR_RTOL", "INTEGRATOR_ATOL", "AMPLITUDE_SAMPLES"]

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


def peak(values: np.ndarray) -> float:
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


def component_scales(system: ReducedSystem, r: np.ndarray, T: float) -> np.ndarray:
    """A size for each state component: its range over the guessed orbit."""
    _, states = system.trajectory(r, T, 64)
    scale = np.max(np.abs(states), axis=0)
    return np.maximum(scale, 1e-9 * max(float(scale.max()), 1e-12))


def jacobian_columns(system: ReducedSystem, r: np.ndarray, T: float, end: np.ndarray, scale: np.ndarray,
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
            scale = component_scales(system, r, T)
        end = system.flow(r, T)
        monodromy = jacobian_columns(system, r, T, end, scale, range(system.n))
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
    scale = component_scales(system, r, T)
    free = [j for j in range(system.n) if j != system.i_delta]
    residual = math.inf
    for it in range(1, max_iterations + 1):
        end = system.flow(r, T)
        G = end - r
        residual = float(np.max(np.abs(G) / scale))
        if residual < tol:
            break
        J = np.empty((system.n, system.n))
        J[:, :-1] = jacobian_columns(system, r, T, end, scale, free)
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
    amplitude = peak(states[:, system.i_delta])
    mu = floquet_multipliers(system, r, T, scale) if multipliers else np.array([])
    return PeriodicOrbit(r, T, amplitude, mu, residual, it, system.names)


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

