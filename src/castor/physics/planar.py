"""Planar castor (paper section 1, docs/model.md section 6) and its Routh-Hurwitz test.

A rigid castor of mass m and inertia J = m r^2 about its centre of mass G,
hinge A moving at speed v with a lateral spring Ky, no sideslip at the
contact point P, G at l2 behind A, P at l = l1 + l2 behind A, steer damper
sigma. With y the lateral position of A and delta the steer angle, the
linearized equations are

    no sideslip:  yd = v delta + l deltad
    lateral:      m (ydd - l2 deltadd) = -Ky y + F
    yaw about G:  J deltadd = -l1 F - l2 Ky y - sigma deltad

and eliminating the lateral ground force F gives the characteristic cubic

    (J + m l1^2) s^3 + (sigma + m v l1) s^2 + Ky l^2 s + Ky l v = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from castor.spec.errors import ParameterError
from castor.spec.parameters import Parameters

__all__ = ["PlanarCastor", "planar_from_parameters"]


@dataclass(frozen=True)
class PlanarCastor:
    """Parameters of the planar castor (SI units)."""

    m: float       # total mass [kg]
    J: float       # yaw inertia about the centre of mass G [kg m2] (= m r^2)
    l1: float      # distance from G to the contact point P [m]
    l2: float      # distance from the hinge A to G [m]
    Ky: float      # lateral stiffness at A [N/m]
    sigma: float = 0.0  # steer damping [N m s/rad]

    def __post_init__(self) -> None:
        for name in ("m", "J", "Ky"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ParameterError(name, getattr(self, name), "a finite number > 0 (planar model)")
        for name in ("l1", "l2", "sigma"):
            if not math.isfinite(getattr(self, name)):
                raise ParameterError(name, getattr(self, name), "a finite number (planar model)")
        if self.l1 + self.l2 <= 0:
            raise ParameterError("l1 + l2", self.l1 + self.l2, "> 0 (planar model: the contact point behind "
                                 "the hinge)")

    @property
    def l(self) -> float:
        """Distance from A to the contact point P [m] (the paper's d in eq. 2-3)."""
        return self.l1 + self.l2

    @property
    def r_squared(self) -> float:
        """Squared radius of inertia about G [m2]."""
        return self.J / self.m

    def coefficients(self, v: float) -> np.ndarray:
        """Characteristic polynomial coefficients [s^3, s^2, s, 1] at speed v [m/s]."""
        return np.array([self.J + self.m * self.l1**2, self.sigma + self.m * v * self.l1,
                         self.Ky * self.l**2, self.Ky * self.l * v])

    def roots(self, v: float) -> np.ndarray:
        """Eigenvalues [1/s] at speed v [m/s], decreasing real part."""
        r = np.roots(self.coefficients(v))
        return r[np.argsort(-r.real)]

    def routh_hurwitz_stable(self, v: float) -> bool:
        """Routh-Hurwitz for the cubic: all coefficients > 0 and a2 a1 > a3 a0."""
        a3, a2, a1, a0 = self.coefficients(v)
        return bool(a3 > 0 and a2 > 0 and a1 > 0 and a0 > 0 and a2 * a1 > a3 * a0)

    def paper_condition(self, v: float) -> bool:
        """The paper's eq. 2: v > 0 and r^2 < l1 l2 + sigma l / (m v)."""
        return bool(v > 0 and self.r_squared < self.l1 * self.l2 + self.sigma * self.l / (self.m * v))

    def minimal_damping(self, v: float) -> float:
        """Least steer damping [N m s/rad] for stability at v (eq. 3), 0 if none is needed."""
        return max(0.0, self.m * v * (self.r_squared - self.l1 * self.l2) / self.l)


def planar_from_parameters(params: Parameters, K_lateral: float | None = None) -> PlanarCastor:
    """The planar castor that the 3D model reduces to for rake = 0 and a rigid camber.

    m = m_arm + m_wheel; G is the combined centre of mass projected on the
    ground plane; J is the yaw inertia of arm and wheel about G (I_arm_z and
    I_wheel_z plus the parallel-axis terms); l = -d (the trail for rake 0).
    """
    if abs(params.rake) > 1e-12:
        raise ParameterError("rake", params.rake, "0 for the planar model (a vertical steer axis)")
    m = params.mass
    d = params.offset
    xg = (params.m_arm * params.x_G0 + params.m_wheel * d) / m
    yg = params.m_arm * params.y_G0 / m
    J = (params.I_arm_z + params.I_wheel_z
         + params.m_arm * ((params.x_G0 - xg) ** 2 + (params.y_G0 - yg) ** 2)
         + params.m_wheel * ((d - xg) ** 2 + yg**2))
    l = -d
    l2 = -xg
    Ky = params.K_lateral if K_lateral is None else K_lateral
    return PlanarCastor(m=m, J=J, l1=l - l2, l2=l2, Ky=Ky, sigma=params.sigma)
