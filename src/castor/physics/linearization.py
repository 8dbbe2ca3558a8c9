"""Linearized stability about straight rolling at constant speed.

The constrained dynamics is linearized on the constraint manifold in the
independent coordinates of :mod:`manifold`, dropping the ignorable
coordinates x and theta (the equations do not depend on them;
:meth:`Manifold.reduced_coordinates`, also the state of the periodic orbits):

    rigid support:   r = [delta, psi, deltad]          (3 states)
    elastic support: r = [y, delta, psi, deltad, psid] (5 states)

(the elastic tyre adds its deflection y_tyre and the velocities it frees,
rigid_camber removes psi and psid; see :mod:`manifold`). The vertical load
F_load enters through the normal force that the tyre forces scale with.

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

The operating point is checked first (:mod:`castor.physics.operating_point`):
v and F_load in the catalogue's ranges, the ground pushing the wheel, and
with the elastic tyre at least its minimum speed; else OperatingPointError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import CastorDynamics
from .inputs import InputValues
from .kernel import make_kernel
from .manifold import Manifold
from .operating_point import check_operating_point
from .parameters import Parameters

__all__ = ["Mode", "state_matrix", "eigenvalues", "modes", "dominant_mode"]

JACOBIAN_STEP = 1e-6        # state perturbation for the central differences
OSCILLATORY_MIN_FREQ = 1e-6  # rad/s; below this a root counts as real


@dataclass(frozen=True)
class Mode:
    """One linear mode: eigenvalue s = -zeta omega_n + i omega_s."""

    eigenvalue: complex
    omega_s: float   # damped natural frequency [rad/s] (0 for a real root)
    omega_n: float   # undamped natural frequency |s| [rad/s]
    zeta: float      # damping ratio -Re(s)/|s| [-] (negative: unstable)

    @classmethod
    def from_eigenvalue(cls, s: complex) -> "Mode":
        wn = abs(s)
        return cls(complex(s), abs(s.imag), wn, -s.real / wn if wn > 0 else 0.0)

    @property
    def oscillatory(self) -> bool:
        return self.omega_s > OSCILLATORY_MIN_FREQ

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0.0


def state_matrix(params: Parameters, v: float, backend: str | None = None, F_load: float = 0.0) -> np.ndarray:
    """Jacobian of the reduced dynamics about straight rolling at speed v [m/s] under the
    vertical load F_load [N] on A.

    Raises OperatingPointError (a ValueError) for an operating point outside the model's range.
    """
    v, F_load = check_operating_point(params, v, F_load)
    # straight rolling from rest; a saturating tyre has the linear tyre's slope there (module docstring)
    params = params.replace(delta_0=0.0, psi_0=0.0, delta_dot_0=0.0, y_0=0.0, y_tyre_0=0.0, alpha_sat=0.0)
    dyn = CastorDynamics(params)
    man = Manifold(dyn)
    kernel = make_kernel(dyn, man, backend)
    u = InputValues(v, 0.0, 0.0, 0.0, 0.0, F_load, 0.0)
    reduced = man.reduced_coordinates()          # drop x, theta
    n = reduced.n
    q0, qd0 = man.consistent_initial_state(0.0, 0.0, 0.0, 0.0, u)
    s0 = man.reduce(q0, qd0)

    def f(r: np.ndarray) -> np.ndarray:
        return reduced.reduce(kernel.rhs(reduced.full(r, s0), u))

    r0 = reduced.reduce(s0)
    J = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = JACOBIAN_STEP
        J[:, j] = (f(r0 + e) - f(r0 - e)) / (2 * JACOBIAN_STEP)
    return J


def eigenvalues(params: Parameters, v: float, F_load: float = 0.0) -> np.ndarray:
    """Complex eigenvalues [1/s] of the physical modes about straight rolling at v [m/s],
    under the vertical load F_load [N] on A.

    Sorted by decreasing real part (the least stable first).
    """
    ev = np.linalg.eigvals(state_matrix(params, v, F_load=F_load))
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
