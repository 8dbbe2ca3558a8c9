"""Linearized stability about straight rolling at constant speed, or about a steady turn.

The constrained dynamics is linearized on the constraint manifold in the
independent coordinates of `manifold`, dropping the ignorable
coordinates x and theta (the equations do not depend on them;
`Manifold.reduced_coordinates`, also the state of the periodic orbits):

    rigid support:   r = [delta, psi, deltad]          (3 states)
    elastic support: r = [y, delta, psi, deltad, psid] (5 states)

(the elastic tyre adds its deflection y_tyre and the velocities it frees,
rigid_camber removes psi and psid; see `manifold`). The vertical load
F_load enters through the normal force that the tyre forces scale with.

With a held steering command ``delta_command`` (the steer spring's target, docs/model.md 8.4) the
operating point is the equilibrium of straight rolling under it, found as the steady turn's is:
the rigid wheel still rolls at delta = 0 (the ground takes the spring's moment; the arm's camber
and an elastic support give way to the side force), the elastic tyre at a steady slip angle.

About a steady turn (the support point on a circle of radius R at speed v, the support heading
along its velocity: yaw rate v / R, the support frame's velocity components constant) the same
reduced state is linearized at its equilibrium, found by Newton's method: by the symmetry of the
ground about the vertical the reduced dynamics do not depend on the heading, so the Jacobian is
taken at the instant the heading is 0 (y is then the elastic support's deflection).

z and the dependent velocities follow from the constraints, so no
spurious zero eigenvalue of a constraint invariant appears. The Jacobian is
taken by central differences (step ``JACOBIAN_STEP``; truncation error of
order step^2, about 1e-12 relative). The saturating tyre characteristics
(alpha_sat > 0) are linearized exactly: both have slope 1 at the straight
rolling state alpha = 0, the linear tyre's, so the differences are taken on
the linear tyre (on the saturated one a step picks up the cubic term of
g(alpha): relative errors (pi step / (sigma_tyre alpha_sat))^2 / 6, 1e-4 at
alpha_sat = 3e-4 rad, and a step beyond sigma_tyre tan(alpha_sat) would see the
saturation itself).

The operating point is checked first (`castor.physics.operating_point`):
v and F_load in the catalogue's ranges, the ground pushing the wheel, and
with the elastic tyre at least its minimum speed; else OperatingPointError.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from castor.oracle.dynamics import CastorDynamics
from castor.oracle.manifold import Manifold
from castor.spec.errors import OperatingPointError
from castor.spec.inputs import InputValues
from castor.spec.parameters import Parameters
from castor.spec.variables import by_name, in_range, range_text

from .kernel import make_kernel
from .operating_point import check_operating_point

__all__ = ["Mode", "state_matrix", "eigenvalues", "modes", "dominant_mode", "steady_turn", "SteadyTurn"]

JACOBIAN_STEP = 1e-6        # state perturbation for the central differences
TURN_TOLERANCE = 1e-12      # the equilibrium's residual |f| relative to its scale
TURN_MAX_ITERATIONS = 30
OSCILLATORY_MIN_FREQ = 1e-6  # rad/s; below this a root counts as real


@dataclass(frozen=True)
class Mode:
    """One linear mode: eigenvalue s = -zeta omega_n + i omega_s."""

    eigenvalue: complex
    omega_s: float   # damped natural frequency [rad/s] (0 for a real root)
    omega_n: float   # undamped natural frequency |s| [rad/s]
    zeta: float      # damping ratio -Re(s)/|s| [-] (negative: unstable)

    @classmethod
    def from_eigenvalue(cls, s: complex) -> Mode:
        """The mode of eigenvalue ``s`` [1/s], in plain Python numbers (a repr without ``np.float64``;
        ``+ 0.0`` makes the zeta of a root on the imaginary axis 0.0, not -0.0)."""
        s = complex(s)
        wn = abs(s)
        return cls(s, abs(s.imag), wn, (-s.real / wn if wn > 0 else 0.0) + 0.0)

    @property
    def oscillatory(self) -> bool:
        return self.omega_s > OSCILLATORY_MIN_FREQ

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0.0


@dataclass(frozen=True)
class SteadyTurn:
    """The equilibrium of the reduced state in a steady turn (`steady_turn`)."""

    radius: float               # m, positive: a left turn (the centre on the support's left)
    v: float                    # m/s
    reduced_state: np.ndarray   # the reduced state r at equilibrium (module docstring)
    names: tuple[str, ...]      # what each entry of reduced_state is
    q: np.ndarray               # the full coordinates there (heading 0)
    qd: np.ndarray              # the full velocities there
    residual: float             # |f(r)| at the equilibrium

    @property
    def delta(self) -> float:
        """The steady steer angle relative to the support [rad]."""
        return float(self.q[3])


def _check_operating_point(params: Parameters, v: float, F_load: float, radius: float,
                           delta_command: float = 0.0) -> tuple[float, float]:
    """(v, F_load) as floats if the operating point is in the model's range (module docstring),
    ``radius`` a valid turn radius and ``delta_command`` in its range; else OperatingPointError or
    ValueError naming the argument."""
    v, F_load = check_operating_point(params, v, F_load)
    command = by_name("delta_command")
    if not in_range(command, delta_command):
        raise OperatingPointError("delta_command", delta_command, range_text(command))
    if math.isnan(radius) or radius == 0.0:
        raise ValueError(f"radius = {radius!r} is invalid: allowed a nonzero radius [m] (inf: straight running; "
                         "negative: a right turn)")
    if math.isfinite(radius) and not abs(v / radius) <= 10.0:
        raise ValueError(f"radius = {radius!r} m at v = {v!r} m/s is invalid: allowed |v / radius| <= 10 rad/s "
                         "(r_support's range)")
    return v, F_load


class _Reduced:
    """The reduced dynamics f(r) about straight rolling or a steady turn at the instant of heading 0."""

    def __init__(self, params: Parameters, v: float, backend: str | None, F_load: float, radius: float,
                 delta_command: float = 0.0) -> None:
        straight = math.isinf(radius)
        params = params.replace(delta_0=0.0, psi_0=0.0, delta_dot_0=0.0, y_0=0.0, y_tyre_0=0.0)
        if straight:
            # a saturating tyre has the linear tyre's slope at straight rolling (module docstring)
            params = params.replace(alpha_sat=0.0)
        dyn = CastorDynamics(params)
        man = Manifold(dyn)
        self.kernel = make_kernel(dyn, man, backend)
        r_s = 0.0 if straight else v / radius
        self.u = u = InputValues(v=v, F_load=F_load, r_support=r_s, ay_support=r_s * v, delta_command=delta_command)
        self.coordinates = man.reduced_coordinates()          # drop x, theta
        self.n = self.coordinates.n
        q0, qd0 = man.consistent_initial_state(0.0, 0.0, 0.0, 0.0, u)
        self.s0 = man.reduce(q0, qd0, 0.0, u)

    def state(self, r: np.ndarray) -> np.ndarray:
        return self.coordinates.full(r, self.s0)

    def __call__(self, r: np.ndarray) -> np.ndarray:
        return self.coordinates.reduce(self.kernel.rhs(self.state(r), self.u))

    def jacobian(self, r0: np.ndarray) -> np.ndarray:
        J = np.empty((self.n, self.n))
        for j in range(self.n):
            e = np.zeros(self.n)
            e[j] = JACOBIAN_STEP
            J[:, j] = (self(r0 + e) - self(r0 - e)) / (2 * JACOBIAN_STEP)
        return J


def _equilibrium(f: _Reduced) -> tuple[np.ndarray, float]:
    """Newton's method on f(r) = 0 from straight rolling; (r, |f(r)|)."""
    r = f.coordinates.reduce(f.s0)
    value = f(r)
    scale = 1.0 + float(np.abs(f.jacobian(r)).max())
    for _ in range(TURN_MAX_ITERATIONS):
        if np.abs(value).max() <= TURN_TOLERANCE * scale:
            return r, float(np.abs(value).max())
        r = r - np.linalg.solve(f.jacobian(r), value)
        value = f(r)
    raise ValueError(no_turn_message(float(np.abs(value).max())))


def no_turn_message(residual: float) -> str:
    """Why Newton's method found no equilibrium: its residual |f| after TURN_MAX_ITERATIONS."""
    return (f"no steady turn found: |f| = {residual:.3g} after {TURN_MAX_ITERATIONS} Newton iterations (the "
            "castor may not trail at this radius)")


def steady_turn(params: Parameters, v: float, radius: float, F_load: float = 0.0,
                backend: str | None = None, delta_command: float = 0.0) -> SteadyTurn:
    """The castor's equilibrium when its support point runs on a circle of ``radius`` [m] (positive:
    a left turn; inf: straight on) at speed v [m/s], the support heading along its velocity, under the
    load F_load [N] and the held steering command delta_command [rad]."""
    v, F_load = _check_operating_point(params, v, F_load, radius, delta_command)
    f = _Reduced(params, v, backend, F_load, radius, delta_command)
    r, residual = _equilibrium(f)
    q, qd = f.kernel.full_state(f.state(r), f.u)
    return SteadyTurn(radius, v, r, f.coordinates.names, q, qd, residual)


def state_matrix(params: Parameters, v: float, backend: str | None = None, F_load: float = 0.0,
                 radius: float = math.inf, delta_command: float = 0.0) -> np.ndarray:
    """Jacobian of the reduced dynamics about straight rolling at speed v [m/s] under the
    vertical load F_load [N] on A; with a finite ``radius`` [m], about the steady turn of
    `steady_turn` instead; with a held steering command ``delta_command`` [rad], about the
    equilibrium under it.

    Raises OperatingPointError (a ValueError) for an operating point outside the model's range.
    """
    v, F_load = _check_operating_point(params, v, F_load, radius, delta_command)
    f = _Reduced(params, v, backend, F_load, radius, delta_command)
    straight = math.isinf(radius) and delta_command == 0.0
    r0 = f.coordinates.reduce(f.s0) if straight else _equilibrium(f)[0]
    return f.jacobian(r0)


def eigenvalues(params: Parameters, v: float, F_load: float = 0.0, radius: float = math.inf,
                delta_command: float = 0.0) -> np.ndarray:
    """Complex eigenvalues [1/s] of the physical modes about straight rolling at v [m/s],
    under the vertical load F_load [N] on A, or about a steady turn of ``radius`` [m], with the
    held steering command delta_command [rad].

    Sorted by decreasing real part (the least stable first).
    """
    ev = np.linalg.eigvals(state_matrix(params, v, F_load=F_load, radius=radius, delta_command=delta_command))
    return ev[np.argsort(-ev.real)]


def modes(params: Parameters, v: float, F_load: float = 0.0) -> list[Mode]:
    """The physical modes, one per real root or complex pair (positive imaginary part)."""
    result = []
    for s in eigenvalues(params, v, F_load):
        if s.imag < -OSCILLATORY_MIN_FREQ:
            continue
        result.append(Mode.from_eigenvalue(s if abs(s.imag) > OSCILLATORY_MIN_FREQ else s.real))
    return result


def dominant_mode(params: Parameters, v: float, F_load: float = 0.0) -> Mode:
    """The least damped oscillatory mode (the shimmy mode) at v [m/s] and load F_load [N].

    Raises ValueError if the linearization has no oscillatory mode at v.
    """
    osc = [m for m in modes(params, v, F_load) if m.oscillatory]
    if not osc:
        raise ValueError(f"no oscillatory mode at v = {v} m/s")
    return min(osc, key=lambda m: m.zeta)
