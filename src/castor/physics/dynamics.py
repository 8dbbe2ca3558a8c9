"""Equations of motion: unconstrained Lagrange system plus constraints (Udwadia-Kalaba).

Unconstrained castor: M(q) qdd = Q(q, qd, t), with M and the velocity terms
from the generated Lagrangian (``_generated.py``) and the applied forces of
docs/model.md section 3. Constraints in acceleration form A qdd = b, rows in this
order, each a physical velocity component so that its multiplier is a force
in newtons:

    0  e_l . v_P = 0      longitudinal no-slip  -> F_long (ground on wheel)
    1  e_t . v_P = 0      lateral no-slip       -> F_lat
    2  e_z . v_P = 0      contact (z_P = 0)     -> F_normal
    3  xd = v(t)          forward speed         -> support force on A along x
    4  y = y_s(t)         rigid lateral support -> support force on A along y
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _generated as gen
from .inputs import InputValues
from .parameters import Parameters

__all__ = ["CastorDynamics", "ConstrainedAcceleration", "udwadia_kalaba", "lagrange_multiplier_solve"]

N_Q = 6
IX, IY, IZ, IDELTA, IPSI, ITHETA = range(N_Q)


def param_vector(params: Parameters) -> tuple[float, ...]:
    """Parameters in the generated code's order (``_generated.PARAM_ORDER``)."""
    values = {name: getattr(params, name) for name in gen.PARAM_ORDER if name != "offset"}
    values["offset"] = params.offset
    return tuple(float(values[name]) for name in gen.PARAM_ORDER)


def udwadia_kalaba(M: np.ndarray, Q: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Constrained accelerations by the fundamental equation (paper eq. 22).

    qdd = a + M^-1/2 (A M^-1/2)^+ (b - A a), a = M^-1 Q, ^+ the Moore-Penrose
    pseudo-inverse. This is the reference form: it also holds for redundant
    constraint rows. ``CastorDynamics.accelerations`` uses an equivalent
    full-rank form that is cheaper.
    """
    w, V = np.linalg.eigh(M)
    M_inv_sqrt = (V / np.sqrt(w)) @ V.T
    a = np.linalg.solve(M, Q)
    return a + M_inv_sqrt @ np.linalg.pinv(A @ M_inv_sqrt) @ (b - A @ a)


def lagrange_multiplier_solve(M: np.ndarray, Q: np.ndarray, A: np.ndarray,
                              b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """qdd and multipliers from the saddle-point system [M -A^T; A 0] [qdd; lam] = [Q; b]."""
    n, k = M.shape[0], A.shape[0]
    K = np.zeros((n + k, n + k))
    K[:n, :n] = M
    K[:n, n:] = -A.T
    K[n:, :n] = A
    sol = np.linalg.solve(K, np.concatenate([Q, b]))
    return sol[:n], sol[n:]


@dataclass(frozen=True)
class ConstrainedAcceleration:
    """Result of one evaluation of the constrained dynamics."""

    qdd: np.ndarray      # generalized accelerations [m/s2, rad/s2]
    lam: np.ndarray      # constraint multipliers, rows as in the module docstring [N]
    M: np.ndarray        # mass matrix
    Q: np.ndarray        # applied plus velocity-dependent generalized forces
    A: np.ndarray        # constraint rows
    b: np.ndarray        # right-hand side of A qdd = b


class CastorDynamics:
    """Constrained dynamics of one castor with fixed parameters."""

    def __init__(self, params: Parameters) -> None:
        self.params = params
        self.p = param_vector(params)
        self.rigid = bool(params.rigid_lateral)
        self.n_constraints = 5 if self.rigid else 4

    # ---------------------------------------------------------------- pieces
    def contact_height(self, q: np.ndarray) -> float:
        """Height z_P [m] of the contact point above the ground."""
        return gen.contact_height(q, self.p)[0]

    def velocity_rows(self, q: np.ndarray) -> np.ndarray:
        """Constraint rows A(q) (k x 6): A qd = c(t) at velocity level."""
        A = np.zeros((self.n_constraints, N_Q))
        A[:3] = np.reshape(gen.contact_rows(q, self.p), (3, N_Q))
        A[3, IX] = 1.0
        if self.rigid:
            A[4, IY] = 1.0
        return A

    def velocity_rhs(self, u: InputValues) -> np.ndarray:
        """c(t) in A qd = c: zero slip and contact velocity, xd = v, yd = vy_s."""
        c = np.zeros(self.n_constraints)
        c[3] = u.v
        if self.rigid:
            c[4] = u.vy_s
        return c

    def applied_forces(self, q: np.ndarray, qd: np.ndarray, u: InputValues) -> np.ndarray:
        """Generalized forces of springs, damper, load and steer moment (no gravity)."""
        pr = self.params
        Q = np.zeros(N_Q)
        if not self.rigid:
            Q[IY] = -pr.K_lateral * (q[IY] - u.y_s)
        Q[IZ] = -u.F_load
        Q[IDELTA] = -pr.sigma * qd[IDELTA] + u.M_steer
        Q[IPSI] = -pr.K_camber * q[IPSI]
        return Q

    def system(self, q: np.ndarray, qd: np.ndarray, u: InputValues
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """M, Q, A, b of the constrained system at (q, qd) and inputs u."""
        out = gen.dynamics_terms(q, qd, self.p)
        M = np.reshape(out[:36], (N_Q, N_Q))
        Q = np.add(out[36:42], out[42:48]) + self.applied_forces(q, qd, u)
        k = self.n_constraints
        A = np.zeros((k, N_Q))
        A[:3] = np.reshape(out[48:66], (3, N_Q))
        A[3, IX] = 1.0
        b = np.zeros(k)
        b[:3] = np.negative(out[66:69])
        b[3] = u.v_dot
        if self.rigid:
            A[4, IY] = 1.0
            b[4] = u.ay_s
        return M, Q, A, b

    # ---------------------------------------------------------------- solve
    def accelerations(self, q: np.ndarray, qd: np.ndarray, u: InputValues) -> ConstrainedAcceleration:
        """Constrained accelerations and multipliers (full-rank Udwadia-Kalaba form).

        For full-row-rank A the fundamental equation reduces to
        qdd = a + M^-1 A^T lam, lam = (A M^-1 A^T)^-1 (b - A a).
        """
        M, Q, A, b = self.system(q, qd, u)
        sol = np.linalg.solve(M, np.column_stack((Q, A.T)))
        a, MiAt = sol[:, 0], sol[:, 1:]
        lam = np.linalg.solve(A @ MiAt, b - A @ a)
        return ConstrainedAcceleration(a + MiAt @ lam, lam, M, Q, A, b)

    # ---------------------------------------------------------------- outputs
    def energy(self, q: np.ndarray, qd: np.ndarray, u: InputValues) -> float:
        """Kinetic plus potential energy [J] (gravity, camber spring, lateral spring)."""
        T, V = gen.energy(q, qd, self.p)
        E = T + V + 0.5 * self.params.K_camber * q[IPSI] ** 2
        if not self.rigid:
            E += 0.5 * self.params.K_lateral * (q[IY] - u.y_s) ** 2
        return E

    def support_force_on_castor(self, q: np.ndarray, lam: np.ndarray, u: InputValues) -> np.ndarray:
        """Force [N] of the vehicle on the castor at A, inertial axes."""
        fy = lam[4] if self.rigid else -self.params.K_lateral * (q[IY] - u.y_s)
        return np.array([lam[3], fy, -u.F_load])

    def ground_force(self, q: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Ground force [N] on the wheel, inertial axes."""
        geo = gen.geometry(q, self.p)
        e_l, e_t = np.array(geo[9:12]), np.array(geo[12:15])
        return lam[0] * e_l + lam[1] * e_t + lam[2] * np.array([0.0, 0.0, 1.0])

    def support_wrench(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                       lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force [N] and moment about A [N m] that the castor exerts on the support.

        Newton-Euler of arm and wheel: the vehicle's force is
        sum m a_G - F_ground - m g, its moment about A
        sum (rho x m a_G + dH/dt) - rho_P x F_ground - (sum m rho) x g;
        the castor exerts the opposite on the support.
        """
        ne = gen.newton_euler(q, qd, qdd, self.p)
        sum_ma, L_A = np.array(ne[0:3]), np.array(ne[3:6])
        sum_m_rho, rho_P = np.array(ne[6:9]), np.array(ne[9:12])
        g_vec = np.array([0.0, 0.0, -self.params.g])
        F_ground = self.ground_force(q, lam)
        F_vehicle = sum_ma - F_ground - self.params.mass * g_vec
        M_vehicle = L_A - np.cross(rho_P, F_ground) - np.cross(sum_m_rho, g_vec)
        return -F_vehicle, -M_vehicle

