"""Somieski's nose-gear shimmy benchmark on the 3D castor with the elastic tyre.

Somieski (Aerospace Science and Technology 1 (1997) 545-555) studies a yawing
nose gear: yaw inertia I about the steer axis, centring spring K, steer damper
k, caster e, and a stretched-string tyre. Written in this project's sign
convention (docs/model.md section 8.4) his linear model has three states
[psi, dpsi/dt, y]:

    I psi'' = -K psi - (k + kappa/V) psi' - (C_M_alpha + e C_F_alpha) F_z y / sigma_t
    y'      = -(V / sigma_t) y + V psi + (e - a) psi'

:func:`somieski_parameters` builds the same gear from the 3D castor (rake 0,
camber locked, rigid lateral support, negligible wheel spin inertia), so that
its linearization must reduce exactly to this model (a test). The stability
boundary is the least steer damping k that makes every mode stable, root-found
at each speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from castor.physics.linearization import eigenvalues
from castor.physics.operating_point import check_operating_point
from castor.physics.parameters import Parameters

from .stability import ROOT_XTOL, NoStabilizingDamping, minimal_damping

__all__ = ["SomieskiGear", "SOMIESKI", "somieski_parameters", "somieski_load", "reduced_state_matrix",
           "reduced_minimal_damping", "BoundaryPoint", "stability_boundary"]


@dataclass(frozen=True)
class SomieskiGear:
    """Somieski's gear data (SI units, this project's sign convention)."""

    I: float = 1.0             # yaw inertia about the steer axis [kg m2]
    K: float = 1.0e5           # centring (steer) stiffness [N m/rad]
    e: float = 0.1             # caster length [m]
    F_z: float = 9000.0        # normal force [N]
    sigma_t: float = 0.3       # relaxation length [m]
    a: float = 0.1             # half contact length [m]
    C_F_alpha: float = 20.0    # cornering stiffness per newton [1/rad]
    C_M_alpha: float = 2.0     # aligning stiffness per newton [m/rad] (Somieski's c_M_alpha = -2)
    kappa: float = 270.0       # tread-width damping [N m2/rad]


SOMIESKI = SomieskiGear()

# the castor's own bodies, chosen so that its yaw inertia about the steer axis is I:
# a 1 kg wheel of diametral inertia 1e-3 kg m2 at the caster, spin inertia negligible
_WHEEL_MASS, _WHEEL_DIAMETRAL, _WHEEL_SPIN = 1.0, 1.0e-3, 1.0e-6


def somieski_parameters(gear: SomieskiGear = SOMIESKI, **changes) -> Parameters:
    """The 3D castor built as Somieski's gear: rake 0, rigid_camber, rigid lateral support,
    trail e, yaw inertia I about the steer axis, the elastic tyre with his data.

    Steer damping ``sigma`` is 0 unless given in ``changes``. Apply his normal force with
    ``F_load = somieski_load(params)``.
    """
    I_arm_z = gear.I - _WHEEL_DIAMETRAL - _WHEEL_MASS * gear.e ** 2
    if I_arm_z <= 0:
        raise ValueError(f"I = {gear.I} kg m2 is invalid: allowed > {_WHEEL_DIAMETRAL + _WHEEL_MASS * gear.e**2:g}")
    values = dict(rake=0.0, trail=gear.e, rigid_camber=True, rigid_lateral=True, tyre=1,
                  m_arm=1.0, m_wheel=_WHEEL_MASS, I_arm_x=1.0, I_arm_y=1.0, I_arm_z=I_arm_z,
                  I_wheel_x=_WHEEL_DIAMETRAL, I_wheel_y=_WHEEL_SPIN, I_wheel_z=_WHEEL_DIAMETRAL,
                  x_G0=0.0, y_G0=0.0, z_G0=-0.3, K_steer=gear.K, sigma=0.0, sigma_tyre=gear.sigma_t,
                  a_contact=gear.a, C_F_alpha=gear.C_F_alpha, C_M_alpha=gear.C_M_alpha, kappa_tyre=gear.kappa,
                  alpha_sat=0.0, delta_dot_0=0.0)
    values.update(changes)
    return Parameters(**values)


def somieski_load(params: Parameters, gear: SomieskiGear = SOMIESKI) -> float:
    """F_load [N] on A that makes the normal force F_z in straight rolling (F_z - m g)."""
    return gear.F_z - params.mass * params.g


def reduced_state_matrix(V: float, k: float, gear: SomieskiGear = SOMIESKI) -> np.ndarray:
    """Somieski's 3-state linear model, state [psi, dpsi/dt, y], at speed V [m/s], damping k [N m s/rad]."""
    g = gear
    return np.array([[0.0, 1.0, 0.0],
                     [-g.K / g.I, -(k + g.kappa / V) / g.I, -(g.C_M_alpha + g.e * g.C_F_alpha) * g.F_z / g.sigma_t / g.I],
                     [V, g.e - g.a, -V / g.sigma_t]])


def _reduced_max_real(V: float, k: float, gear: SomieskiGear) -> float:
    return float(np.linalg.eigvals(reduced_state_matrix(V, k, gear)).real.max())


def reduced_minimal_damping(V: float, gear: SomieskiGear = SOMIESKI, k_max: float = 1.0e5) -> float:
    """Least steer damping [N m s/rad] that stabilizes the 3-state model at V [m/s] (0 if none is needed)."""
    if _reduced_max_real(V, 0.0, gear) < 0:
        return 0.0
    if _reduced_max_real(V, k_max, gear) >= 0:
        raise NoStabilizingDamping(f"no steer damping up to {k_max} N m s/rad stabilizes the gear at V = {V} m/s")
    grid = np.concatenate([[0.0], np.geomspace(1e-2, k_max, 80)])
    for lo, hi in zip(grid[:-1], grid[1:]):
        if _reduced_max_real(V, float(hi), gear) < 0:
            return brentq(lambda k: _reduced_max_real(V, k, gear), float(lo), float(hi), xtol=ROOT_XTOL)
    raise AssertionError("unreachable")


@dataclass(frozen=True)
class BoundaryPoint:
    """One speed of the stability boundary: the critical steer damping of both models."""

    V: float                 # speed [m/s]
    k_castor: float          # least damping of the 3D castor [N m s/rad]
    k_reduced: float         # least damping of Somieski's 3-state model [N m s/rad]
    omega: float             # shimmy frequency at the boundary [rad/s] (3D castor; nan if k = 0)


def stability_boundary(speeds, gear: SomieskiGear = SOMIESKI, **changes) -> list[BoundaryPoint]:
    """Somieski's stability boundary (critical steer damping against speed) by both models."""
    params = somieski_parameters(gear, **changes)
    F_load = somieski_load(params, gear)
    points = []
    for V in speeds:
        V, _ = check_operating_point(params, V, F_load)     # with the tyre: V >= TYRE_MIN_SPEED
        k3 = minimal_damping(params, V, sigma_max=1.0e5, F_load=F_load)
        omega = math.nan
        if k3 > 0:
            ev = eigenvalues(params.replace(sigma=k3), V, F_load)
            omega = float(abs(ev[np.argmax(ev.real)].imag))
        points.append(BoundaryPoint(V, k3, reduced_minimal_damping(V, gear), omega))
    return points
