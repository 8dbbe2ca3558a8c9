"""Somieski's nose-gear shimmy benchmark on the 3D castor with the elastic tyre.

Somieski (Aerospace Science and Technology 1 (1997) 545-555) studies a yawing
nose gear: yaw inertia I about the steer axis, centring spring K, steer damper
k, caster e, and a stretched-string tyre. Written in this project's sign
convention (docs/model.md section 8.4) his linear model has three states
[psi, dpsi/dt, y]:

    I psi'' = -K psi - (k + kappa/V) psi' - (C_M_alpha + e C_F_alpha) F_z y / sigma_t
    y'      = -(V / sigma_t) y + V psi + (e - a) psi'

`somieski_parameters` builds the same gear from the 3D castor (rake 0,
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
from castor.spec.presets import SOMIESKI, SomieskiGear, somieski_load, somieski_parameters

from .stability import ROOT_XTOL, NoStabilizingDamping, minimal_damping

__all__ = ["SomieskiGear", "SOMIESKI", "somieski_parameters", "somieski_load", "reduced_state_matrix",
           "reduced_minimal_damping", "BoundaryPoint", "stability_boundary"]


def reduced_state_matrix(V: float, k: float, gear: SomieskiGear = SOMIESKI) -> np.ndarray:
    """Somieski's 3-state linear model, state [psi, dpsi/dt, y], at speed V [m/s], damping k [N m s/rad]."""
    g = gear
    return np.array([[0.0, 1.0, 0.0],
                     [-g.K / g.I, -(k + g.kappa / V) / g.I,
                      -(g.C_M_alpha + g.e * g.C_F_alpha) * g.F_z / g.sigma_t / g.I],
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
