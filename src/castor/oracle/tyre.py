"""The elastic tyre: straight-tangent stretched string with relaxation length (docs/model.md section 8).

With ``tyre = 1`` the lateral no-slip constraint of the wheel's material point
is replaced by a tyre whose lateral deflection y (at the leading edge of the
contact patch, relative to the wheel plane) obeys the straight-tangent
approximation of the stretched string (Pacejka, Tyre and Vehicle Dynamics,
ch. 5-6):

    dy/dt = -(|V| / sigma_t) y - (V_sy + a r_h)

V = e_l . v_C the rolling speed, V_sy = e_t . v_P the lateral velocity of the
wheel's point at the contact centre, r_h = e_t . de_l/dt the turning rate of
the heading, a the half contact length: V_sy + a r_h is the lateral velocity
of the patch's leading point. For a yawing wheel with caster e this is
Somieski's dy/dt + (V/sigma_t) y = V psi + (e - a) dpsi/dt.

Forces on the wheel, with the model's own normal force F_N:

    alpha   = atan(y / sigma_t)                            slip angle [rad]
    F_tyre  = C_F_alpha F_N f(alpha)       along e_t, at the contact point
    M_tyre  = -C_M_alpha F_N g(alpha)      about e_z, on the wheel plane
    M_damp  = -(kappa_tyre / max(|V|, V_MIN)) r,  r = e_z . omega_arm

f(alpha) = alpha and g(alpha) = alpha, or with alpha_sat > 0: f saturated at
+-alpha_sat and g(alpha) = (alpha_sat / pi) sin(pi alpha / alpha_sat) for
|alpha| <= alpha_sat, 0 beyond (Thota, Krauskopf & Lowenberg 2009). Positive
C_M_alpha turns the wheel plane towards its velocity (Somieski's
c_M_alpha = -2 m/rad is C_M_alpha = +2 here).

Stored energy and dissipation (docs/model.md section 8.3):

    E_tyre = C_F_alpha F_N Phi(y),  Phi(y) = integral_0^y f(atan(eta / sigma_t)) d eta
    D_tyre = F_tyre |V| y / sigma_t + kappa_tyre r^2 / max(|V|, V_MIN)  (>= 0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["TyreModel", "TyreForces", "V_MIN"]

V_MIN = 0.1  # m/s; below this rolling speed the tread-width damping coefficient is held (kappa / V_MIN)


@dataclass(frozen=True)
class TyreForces:
    """The tyre's state and forces at one instant (SI units)."""

    y: float              # lateral deflection at the leading point [m]
    alpha: float          # slip angle atan(y / sigma_t) [rad]
    F: float              # lateral force on the wheel along e_t [N]
    M_align: float        # aligning moment on the wheel plane about e_z [N m]
    M_damp: float         # tread-width damping moment about e_z [N m]
    V: float              # rolling speed e_l . v_C [m/s]
    slip_velocity: float  # lateral velocity of the wheel's point at the contact centre, e_t . v_P [m/s]
    heading_rate: float   # turning rate of the heading e_l about e_z [rad/s]
    yaw_rate: float       # e_z . omega_arm, the wheel plane's yaw rate [rad/s]
    y_dot: float          # dy/dt of the relaxation equation [m/s]


class TyreModel:
    """Characteristics of one elastic tyre (the parameters of `Parameters`)."""

    def __init__(self, sigma_tyre: float, a_contact: float, C_F_alpha: float, C_M_alpha: float,
                 kappa_tyre: float, alpha_sat: float) -> None:
        self.sigma = float(sigma_tyre)
        self.a = float(a_contact)
        self.C_F = float(C_F_alpha)
        self.C_M = float(C_M_alpha)
        self.kappa = float(kappa_tyre)
        self.alpha_sat = float(alpha_sat)

    @classmethod
    def from_parameters(cls, p) -> TyreModel:
        return cls(p.sigma_tyre, p.a_contact, p.C_F_alpha, p.C_M_alpha, p.kappa_tyre, p.alpha_sat)

    # ------------------------------------------------------------ characteristics
    def f(self, alpha: float) -> float:
        """Normalized side force characteristic f(alpha) [rad]."""
        s = self.alpha_sat
        return alpha if s <= 0.0 else min(max(alpha, -s), s)

    def g(self, alpha: float) -> float:
        """Normalized aligning moment characteristic g(alpha) [rad]."""
        s = self.alpha_sat
        if s <= 0.0:
            return alpha
        return (s / math.pi) * math.sin(math.pi * alpha / s) if abs(alpha) <= s else 0.0

    def force_factors(self, y: float) -> tuple[float, float, float]:
        """(alpha, C_F f(alpha), -C_M g(alpha)): the force and moment per newton of normal force."""
        alpha = math.atan(y / self.sigma)
        return alpha, self.C_F * self.f(alpha), -self.C_M * self.g(alpha)

    def damping_coefficient(self, V: float) -> float:
        """kappa / max(|V|, V_MIN) [N m s/rad]."""
        return self.kappa / max(abs(V), V_MIN)

    def y_dot(self, y: float, V: float, slip_velocity: float, heading_rate: float) -> float:
        """The relaxation equation: dy/dt [m/s]."""
        return -(abs(V) / self.sigma) * y - (slip_velocity + self.a * heading_rate)

    # ------------------------------------------------------------ energy
    def potential(self, y: float) -> float:
        """Phi(y) = integral_0^y f(atan(eta / sigma)) d eta [m rad]; E_tyre = C_F F_N Phi."""
        sigma, s = self.sigma, self.alpha_sat

        def linear(z: float) -> float:
            return z * math.atan(z / sigma) - 0.5 * sigma * math.log1p((z / sigma) ** 2)

        if s <= 0.0 or abs(y) <= sigma * math.tan(s):
            return linear(y)
        y_s = sigma * math.tan(s)
        return linear(y_s) + s * (abs(y) - y_s)

    def stored_energy(self, y: float, F_normal: float) -> float:
        """E_tyre [J] of the deflection y [m] at the normal force F_normal [N]."""
        return self.C_F * F_normal * self.potential(y)

    def dissipation(self, forces: TyreForces) -> float:
        """D_tyre [W] >= 0: relaxation (string sliding off the patch) and tread-width damping."""
        return (forces.F * abs(forces.V) * forces.y / self.sigma
                + self.damping_coefficient(forces.V) * forces.yaw_rate ** 2)
