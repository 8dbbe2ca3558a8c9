"""Equations of motion: unconstrained Lagrange system plus constraints (Udwadia-Kalaba).

Unconstrained castor: M(q) qdd = Q(q, qd, t), with M and the velocity terms
from the generated Lagrangian (``_generated.py``) and the applied forces of
docs/model.md section 3. Constraints in acceleration form A qdd = b, rows in this
order (those that apply), each a physical velocity component so that its
multiplier is a force in newtons (a moment for "camber"):

    long     e_l . v_P = 0      longitudinal no-slip  -> F_long (ground on wheel)
    lat      e_t . v_P = 0      lateral no-slip       -> F_lat (rigid wheel; the elastic tyre
                                                         replaces it, docs/model.md section 8)
    contact  e_z . v_P = 0      contact (z_P = 0)     -> F_normal
    x        e_f . v_A = v(t)   forward speed         -> support force on A along the support's
             (- r_support eta elastic)                   heading e_f
    y        e_s . v_A = vy(t)  rigid lateral support -> support force on A along its lateral axis e_s
             (y = y_support(t))
    camber   psid = 0           rigid_camber          -> camber moment of the support [N m]

The support yaws (heading psi_support, rate r_support, acceleration rd_support, docs/model.md
section 3): v_P, the mass matrix and the velocity terms carry its rheonomic parts (generated),
and with zero heading, yaw rate and yaw acceleration every row is the one it was before. eta = e_s . (A - S) is the
lateral spring's deflection of an elastic support (S the support point), xi = e_f . (A - S).

With the elastic tyre the applied forces depend on the normal force (the
multiplier of "contact"): Q = Q0 + w F_normal, so the multipliers solve a
non-symmetric system (A M^-1 (A^T + w e_contact^T)) lam = b - A M^-1 Q0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from castor.spec.inputs import InputValues
from castor.spec.parameters import Parameters

from . import _generated as gen
from .tyre import TyreForces, TyreModel

__all__ = ["CastorDynamics", "ConstrainedAcceleration", "udwadia_kalaba", "lagrange_multiplier_solve"]

N_Q = 6
IX, IY, IZ, IDELTA, IPSI, ITHETA = range(N_Q)


def steer_spring_deflection(delta: float, freeplay: float) -> float:
    """The steer spring's deflection [rad]: delta (relative to the command delta_command) less the
    dead band of width ``freeplay`` [rad] (0 inside it). The spring moment -K_steer times it is
    continuous, its slope jumps at the band's edges (DOP853's error control places steps there)."""
    if freeplay <= 0.0:
        return delta
    half = 0.5 * freeplay
    return delta - half if delta > half else delta + half if delta < -half else 0.0


def friction_moment(delta_dot: float, M_friction: float, rate: float) -> float:
    """Coulomb friction about the steer axis [N m], regularized: -M_friction tanh(delta_dot / rate).

    A smooth law (no events): it differs from the ideal Coulomb moment only for |delta_dot|
    within a few ``rate`` [rad/s] of zero, and its dissipated power -M delta_dot is >= 0."""
    return -M_friction * np.tanh(delta_dot / rate)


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
    lam: np.ndarray      # constraint multipliers, rows as in CastorDynamics.rows [N, N m]
    M: np.ndarray        # mass matrix
    Q: np.ndarray        # applied plus velocity-dependent generalized forces (tyre forces included)
    A: np.ndarray        # constraint rows
    b: np.ndarray        # right-hand side of A qdd = b
    rows: tuple[str, ...] = ("long", "lat", "contact", "x", "y")
    tyre: TyreForces | None = None   # the elastic tyre's state and forces (None: rigid wheel)

    def multiplier(self, row: str) -> float:
        """The multiplier of a named constraint row, 0.0 when the row does not apply."""
        return float(self.lam[self.rows.index(row)]) if row in self.rows else 0.0

    @property
    def ground(self) -> tuple[float, float, float]:
        """(F_long, F_lat, F_normal) [N]: the ground force on the wheel in the heading frame."""
        F_lat = self.tyre.F if self.tyre is not None else self.multiplier("lat")
        return self.multiplier("long"), F_lat, self.multiplier("contact")


class CastorDynamics:
    """Constrained dynamics of one castor with fixed parameters."""

    def __init__(self, params: Parameters) -> None:
        self.params = params
        self.p = param_vector(params)
        self.rigid = bool(params.rigid_lateral)
        self.rigid_camber = bool(params.rigid_camber)
        self.tyre = TyreModel.from_parameters(params) if params.tyre else None
        self.rows: tuple[str, ...] = (("long",) + (() if self.tyre else ("lat",)) + ("contact", "x")
                                      + (("y",) if self.rigid else ()) + (("camber",) if self.rigid_camber else ()))
        self.n_constraints = len(self.rows)
        # rows of contact_rows() that are constraints (the tyre drops the lateral one)
        self._contact_sel = [0, 2] if self.tyre else [0, 1, 2]
        self._i_x = self.rows.index("x")

    # ---------------------------------------------------------------- pieces
    @staticmethod
    def support_motion(u: InputValues) -> tuple[float, float, float]:
        """(psi_support, r_support, rd_support): the rheonomic arguments w of the generated terms."""
        return (u.psi_support, u.r_support, u.rd_support)

    @staticmethod
    def support_axes(u: InputValues) -> tuple[np.ndarray, np.ndarray]:
        """(e_f, e_s): the support's forward and lateral axes in the ground frame (x, y components)."""
        c, s = np.cos(u.psi_support), np.sin(u.psi_support)
        return np.array([c, s]), np.array([-s, c])

    def support_offsets(self, q: np.ndarray, u: InputValues) -> tuple[float, float]:
        """(xi, eta) [m]: A - S along the support's forward and lateral axes (S the support point)."""
        e_f, e_s = self.support_axes(u)
        d = np.array([q[IX] - u.x_support, q[IY] - u.y_support])
        return float(e_f @ d), float(e_s[0] * d[0] + e_s[1] * d[1])

    def contact_height(self, q: np.ndarray) -> float:
        """Height z_P [m] of the contact point above the ground."""
        return gen.contact_height(q, self.p)[0]

    def velocity_rows(self, q: np.ndarray, u: InputValues) -> np.ndarray:
        """Constraint rows A(q, t) (k x 6): A qd = c(q, t) at velocity level."""
        A = np.zeros((self.n_constraints, N_Q))
        w = self.support_motion(u)
        self._fill_rows(A, np.reshape(gen.contact_rows(q, w, self.p)[:18], (3, N_Q)), u)
        return A

    def _fill_rows(self, A: np.ndarray, contact: np.ndarray, u: InputValues) -> None:
        """The constraint rows into A (zeros), from the three contact rows (3 x 6)."""
        nc = len(self._contact_sel)
        A[:nc] = contact if nc == 3 else contact[self._contact_sel]
        e_f, e_s = self.support_axes(u)
        A[self._i_x, IX:IY + 1] = e_f
        if self.rigid:
            A[self._i_x + 1, IX:IY + 1] = e_s
        if self.rigid_camber:
            A[-1, IPSI] = 1.0

    def velocity_rhs(self, q: np.ndarray, u: InputValues) -> np.ndarray:
        """c(q, t) in A qd = c: the contact point's velocity the support's yaw gives it (zero slip and
        contact velocity without yaw), e_f . v_A = v (- r_support eta, elastic), e_s . v_A = vy_support, psid = 0."""
        c = np.zeros(self.n_constraints)
        nc = len(self._contact_sel)
        contact_c = np.array(gen.contact_rows(q, self.support_motion(u), self.p)[18:21])
        c[:nc] = contact_c[self._contact_sel]
        if self.rigid:
            c[self._i_x] = u.v
            c[self._i_x + 1] = u.vy_support
        else:
            c[self._i_x] = u.v - u.r_support * self.support_offsets(q, u)[1]
        return c

    def applied_forces(self, q: np.ndarray, qd: np.ndarray, u: InputValues) -> np.ndarray:
        """Generalized forces of springs, damper, load and steer moment (no gravity)."""
        pr = self.params
        Q = np.zeros(N_Q)
        if not self.rigid:      # the lateral spring along the support's lateral axis e_s
            _, e_s = self.support_axes(u)
            force = -pr.K_lateral * self.support_offsets(q, u)[1]
            Q[IX] = force * e_s[0]
            Q[IY] = force * e_s[1]
        Q[IZ] = -u.F_load
        Q[IDELTA] = -pr.sigma * qd[IDELTA] + u.M_steer
        if pr.K_steer != 0.0:
            # the spring towards the steering command, its freeplay band centred there
            Q[IDELTA] -= pr.K_steer * steer_spring_deflection(q[IDELTA] - u.delta_command, pr.freeplay)
        if pr.M_friction != 0.0:
            Q[IDELTA] += friction_moment(qd[IDELTA], pr.M_friction, pr.friction_rate)
        Q[IPSI] = -pr.K_camber * q[IPSI]
        return Q

    def system(self, q: np.ndarray, qd: np.ndarray, u: InputValues
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """M, Q, A, b of the constrained system at (q, qd) and inputs u."""
        return self._system(q, qd, u)[:4]

    def _system(self, q: np.ndarray, qd: np.ndarray, u: InputValues
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """M, Q, A, b and the three contact rows (3 x 6; the lateral one serves the tyre)."""
        w = self.support_motion(u)
        out = gen.dynamics_terms(q, qd, w, self.p)
        M = np.reshape(out[:36], (N_Q, N_Q))
        Q = np.add(out[36:42], out[42:48]) + self.applied_forces(q, qd, u)
        k = self.n_constraints
        A = np.zeros((k, N_Q))
        contact = np.reshape(out[48:66], (3, N_Q))
        self._fill_rows(A, contact, u)
        b = np.zeros(k)
        b[:len(self._contact_sel)] = np.negative(out[66:69])[self._contact_sel]
        rates = gen.support_rows(q, qd, w, self.p)[12:14]     # de/dt . qd of e_f and e_s
        if self.rigid:
            b[self._i_x] = u.v_dot - rates[0]
            b[self._i_x + 1] = u.vy_support_dot - rates[1]
        else:
            # d/dt of e_f . v_A = v - r_support eta (docs/model.md section 3)
            xi, eta = self.support_offsets(q, u)
            lateral = float(self.support_axes(u)[1] @ qd[IX:IY + 1])
            r = u.r_support
            b[self._i_x] = (u.v_dot - u.rd_support * eta + r * r * xi + r * u.vy_support - r * lateral
                            - rates[0])
        return M, Q, A, b, contact

    def momentum_coupling(self, q: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray]:
        """(M, B): the generalized momentum is M qd + B r_support (B: the support's yaw rate's share)."""
        out = gen.dynamics_terms(q, np.zeros(N_Q), self.support_motion(u), self.p)
        return np.reshape(out[:36], (N_Q, N_Q)), np.array(out[72:78])

    def tyre_kinematics(self, q: np.ndarray, qd: np.ndarray, u: InputValues, lateral_row: np.ndarray | None = None
                        ) -> tuple[float, float, float, float, np.ndarray, np.ndarray]:
        """(V, slip velocity, heading rate, yaw rate, lateral row, yaw row) of docs/model.md section 8,
        each value a row . qd plus the support's yaw's part."""
        w = self.support_motion(u)
        out = gen.tyre_rows(q, w, self.p)
        rows, offsets = np.reshape(out[:18], (3, N_Q)), out[18:21]
        contact = gen.contact_rows(q, w, self.p)
        if lateral_row is None:
            lateral_row = np.reshape(contact[:18], (3, N_Q))[1]
        slip_offset = -contact[19]            # e_t . v_P = lat . qd - c_lat
        return (float(rows[1] @ qd) + offsets[1], float(lateral_row @ qd) + slip_offset,
                float(rows[0] @ qd) + offsets[0], float(rows[2] @ qd) + offsets[2], lateral_row, rows[2])

    # ---------------------------------------------------------------- solve
    def accelerations(self, q: np.ndarray, qd: np.ndarray, u: InputValues,
                      y_tyre: float = 0.0) -> ConstrainedAcceleration:
        """Constrained accelerations and multipliers (full-rank Udwadia-Kalaba form).

        For full-row-rank A the fundamental equation reduces to
        qdd = a + M^-1 A^T lam, lam = (A M^-1 A^T)^-1 (b - A a). With the
        elastic tyre (deflection ``y_tyre`` [m]) the tyre forces add
        Q0 + w F_normal, see the module docstring.
        """
        M, Q, A, b, contact = self._system(q, qd, u)
        if self.tyre is None:
            sol = np.linalg.solve(M, np.column_stack((Q, A.T)))
            a, MiAt = sol[:, 0], sol[:, 1:]
            lam = np.linalg.solve(A @ MiAt, b - A @ a)
            return ConstrainedAcceleration(a + MiAt @ lam, lam, M, Q, A, b, self.rows)
        tyre = self.tyre
        V, v_sy, r_h, r, lat, yaw = self.tyre_kinematics(q, qd, u, contact[1])
        alpha, force_per_N, moment_per_N = tyre.force_factors(y_tyre)
        M_damp = -tyre.damping_coefficient(V) * r
        Q0 = Q + yaw * M_damp
        w = lat * force_per_N + yaw * moment_per_N
        sol = np.linalg.solve(M, np.column_stack((Q0, A.T, w)))
        a, MiBt = sol[:, 0], sol[:, 1:-1].copy()
        i_contact = self.rows.index("contact")
        MiBt[:, i_contact] += sol[:, -1]
        lam = np.linalg.solve(A @ MiBt, b - A @ a)
        F_N = lam[i_contact]
        forces = TyreForces(y=float(y_tyre), alpha=alpha, F=force_per_N * F_N, M_align=moment_per_N * F_N,
                            M_damp=M_damp, V=V, slip_velocity=v_sy, heading_rate=r_h, yaw_rate=r,
                            y_dot=tyre.y_dot(y_tyre, V, v_sy, r_h))
        return ConstrainedAcceleration(a + MiBt @ lam, lam, M, Q0 + w * F_N, A, b, self.rows, forces)

    # ---------------------------------------------------------------- outputs
    def energy(self, q: np.ndarray, qd: np.ndarray, u: InputValues) -> float:
        """Kinetic plus potential energy [J] (gravity, camber spring, lateral spring)."""
        T, V = gen.energy(q, qd, self.support_motion(u), self.p)
        E = T + V + 0.5 * self.params.K_camber * q[IPSI] ** 2
        if not self.rigid:
            E += 0.5 * self.params.K_lateral * self.support_offsets(q, u)[1] ** 2
        if self.params.K_steer != 0.0:
            E += 0.5 * self.params.K_steer * steer_spring_deflection(q[IDELTA] - u.delta_command,
                                                                     self.params.freeplay) ** 2
        return E

    def support_force_on_castor(self, q: np.ndarray, acc: ConstrainedAcceleration, u: InputValues) -> np.ndarray:
        """Force [N] of the vehicle on the castor at A, inertial axes."""
        fs = acc.multiplier("y") if self.rigid else -self.params.K_lateral * self.support_offsets(q, u)[1]
        e_f, e_s = self.support_axes(u)
        horizontal = acc.multiplier("x") * e_f + fs * e_s
        return np.array([horizontal[0], horizontal[1], -u.F_load])

    def ground_force(self, q: np.ndarray, ground: tuple[float, float, float], u: InputValues) -> np.ndarray:
        """Ground force [N] on the wheel, inertial axes, from (F_long, F_lat, F_normal)."""
        geo = gen.geometry(q, self.support_motion(u), self.p)
        e_l, e_t = np.array(geo[9:12]), np.array(geo[12:15])
        return ground[0] * e_l + ground[1] * e_t + ground[2] * np.array([0.0, 0.0, 1.0])

    def support_wrench(self, q: np.ndarray, qd: np.ndarray, acc: ConstrainedAcceleration, u: InputValues
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Force [N] and moment about A [N m] that the castor exerts on the support.

        Newton-Euler of arm and wheel: the vehicle's force is
        sum m a_G - F_ground - m g, its moment about A
        sum (rho x m a_G + dH/dt) - rho_P x F_ground - M_ground - (sum m rho) x g
        (M_ground: the tyre's moments about e_z); the castor exerts the opposite on the support.
        """
        ne = gen.newton_euler(q, qd, acc.qdd, self.support_motion(u), self.p)
        sum_ma, L_A = np.array(ne[0:3]), np.array(ne[3:6])
        sum_m_rho, rho_P = np.array(ne[6:9]), np.array(ne[9:12])
        g_vec = np.array([0.0, 0.0, -self.params.g])
        F_ground = self.ground_force(q, acc.ground, u)
        F_vehicle = sum_ma - F_ground - self.params.mass * g_vec
        M_vehicle = L_A - np.cross(rho_P, F_ground) - np.cross(sum_m_rho, g_vec)
        if acc.tyre is not None:
            M_vehicle[2] -= acc.tyre.M_align + acc.tyre.M_damp
        return -F_vehicle, -M_vehicle

