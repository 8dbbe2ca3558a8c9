"""The constraint manifold: consistent states, impulses, independent coordinates.

The integrator works in independent coordinates (coordinate partitioning):

    rigid support:   positions s = [x, delta, psi, theta],    velocity [deltad]
    elastic support: positions s = [x, y, delta, psi, theta], velocities [deltad, psid]

(rigid_camber drops psi from the positions and psid from the velocities; the
elastic tyre frees a velocity: psid on a rigid support, on an elastic one the
velocity of A along the support's lateral axis, e_s . v_A (yd without a heading),
and appends its deflection y_tyre to the state.) The remaining coordinates
are projected onto the constraint manifold at every evaluation: y = y_support(t), the
ground-frame y of the support point (rigid), psi = 0 (rigid camber), z from z_P = 0 (z_P is z plus a function of
delta and psi, so this is exact in one step), and the dependent velocities
from A(q) qd = c(t). The constraints therefore hold to rounding at every
output time; their residuals are reported, not assumed.

The equations do not depend on x and theta (they are cyclic): the
linearization and the periodic orbits work in the integrator state without
them, `ReducedCoordinates` (`Manifold.reduced_coordinates`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from castor.spec.errors import IntegrationError
from castor.spec.inputs import InputValues

from .dynamics import IDELTA, IPSI, ITHETA, IX, IY, IZ, N_Q, CastorDynamics

__all__ = ["Manifold", "ReducedCoordinates", "CYCLIC", "Q_NAMES"]

Q_NAMES = ("x", "y", "z", "delta", "psi", "theta")   # the generalized coordinates q, in order
CYCLIC = (IX, ITHETA)      # x [m] and theta [rad], ignorable: the equations of motion do not depend on them


@dataclass(frozen=True)
class ReducedCoordinates:
    """The integrator state s without the cyclic coordinates x and theta: r = s[keep].

    r holds the kept positions (y on an elastic support, delta, psi unless rigid_camber), then
    every independent velocity and, with the elastic tyre, y_tyre; straight rolling is r = 0.
    """

    keep: np.ndarray          # indices into s of r's components, in order (integer array)
    delta_index: int          # of delta [rad] in r
    delta_dot_index: int      # of the steer rate delta_dot [rad/s] in r
    names: tuple[str, ...]    # of r's components: 'y', 'delta', ..., 'delta_dot', ..., 'y_tyre'

    @property
    def n(self) -> int:
        """The dimension of r."""
        return len(self.keep)

    def reduce(self, s: np.ndarray) -> np.ndarray:
        """r of the integrator state s (a copy)."""
        return s[self.keep]

    def full(self, r: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The integrator state with r in place and x and theta from ``s`` (a copy of s)."""
        out = s.copy()
        out[self.keep] = r
        return out

_NO_HEADING = InputValues()


class Manifold:
    """Maps between the integrator state and full (q, qd) on the constraint manifold."""

    def __init__(self, dynamics: CastorDynamics) -> None:
        self.dyn = dynamics
        rigid, camber_free, tyre = dynamics.rigid, not dynamics.rigid_camber, dynamics.tyre is not None
        self.pos_idx = np.array([i for i, keep in ((0, True), (IY, not rigid), (IDELTA, True), (IPSI, camber_free),
                                                    (5, True)) if keep])
        n_vel = N_Q - dynamics.n_constraints
        free = [i for i, keep in ((IY, tyre and not rigid), (IDELTA, True), (IPSI, camber_free and (tyre or not rigid)))
                if keep]
        if len(free) != n_vel:
            raise IntegrationError(f"no coordinate partition for {dynamics.rows} (free velocities {free})")
        self.vel_idx = np.array(free)
        # tyre on an elastic support: the free "yd" is the quasi-velocity e_s . v_A, and y joins the
        # dependent velocities (solved with the row e_s)
        self.quasi_lateral = bool(tyre and not rigid)
        self.dep_idx = np.array([i for i in range(N_Q) if i not in self.vel_idx or (self.quasi_lateral and i == IY)])
        self.n_pos = len(self.pos_idx)
        self.n_state = self.n_pos + len(self.vel_idx) + (1 if tyre else 0)
        self.tyre_index = self.n_state - 1 if tyre else None   # y_tyre, the last entry of s
        self.delta_index = int(np.nonzero(self.pos_idx == IDELTA)[0][0])
        self.psi_index = int(np.nonzero(self.pos_idx == IPSI)[0][0]) if camber_free else None

    def reduced_coordinates(self) -> ReducedCoordinates:
        """The integrator state without the cyclic x and theta (the linearization's coordinates)."""
        keep_pos = [i for i, k in enumerate(self.pos_idx) if k not in CYCLIC]
        keep = np.array(keep_pos + list(range(self.n_pos, self.n_state)))
        names = [Q_NAMES[k] for k in self.pos_idx if k not in CYCLIC]
        names += [Q_NAMES[k] + "_dot" for k in self.vel_idx]
        names += ["y_tyre"] if self.tyre_index is not None else []
        return ReducedCoordinates(keep, keep_pos.index(self.delta_index),
                                  len(keep_pos) + list(self.vel_idx).index(IDELTA), tuple(names))

    # ------------------------------------------------------------ positions
    def positions(self, s_pos: np.ndarray, u: InputValues) -> np.ndarray:
        """Full q from the independent positions: y from the support, z from z_P = 0."""
        q = np.zeros(N_Q)
        q[self.pos_idx] = s_pos
        if self.dyn.rigid:
            q[IY] = u.y_support
        q[IZ] -= self.dyn.contact_height(q)
        return q

    # ------------------------------------------------------------ velocities
    def _lateral_row(self, u: InputValues) -> np.ndarray:
        row = np.zeros(N_Q)
        row[IX:IY + 1] = self.dyn.support_axes(u)[1]
        return row

    def velocities(self, q: np.ndarray, s_vel: np.ndarray, u: InputValues) -> np.ndarray:
        """Full qd from the independent velocities: A(q, t) qd = c(q, t)."""
        A = self.dyn.velocity_rows(q, u)
        c = self.dyn.velocity_rhs(q, u)
        qd = np.zeros(N_Q)
        if self.quasi_lateral:
            A, c = np.vstack([A, self._lateral_row(u)]), np.concatenate([c, [s_vel[0]]])
            s_vel = np.array(s_vel, dtype=float)
            s_vel[0] = 0.0
        qd[self.vel_idx] = s_vel
        rhs = c - A[:, self.vel_idx] @ s_vel
        try:
            qd[self.dep_idx] = np.linalg.solve(A[:, self.dep_idx], rhs)
        except np.linalg.LinAlgError as exc:
            raise IntegrationError(f"velocity constraints singular at q = {q}") from exc
        return qd

    def full_state(self, s: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) on the manifold from the integrator state s."""
        q = self.positions(s[:self.n_pos], u)
        return q, self.velocities(q, s[self.n_pos:self.n_pos + len(self.vel_idx)], u)

    def independent_velocities(self, qd: np.ndarray, u: InputValues) -> np.ndarray:
        """The integrator's velocities of a full qd (e_s . v_A for the quasi-velocity)."""
        s_vel = qd[self.vel_idx].copy()
        if self.quasi_lateral:
            s_vel[0] = self._lateral_row(u) @ qd
        return s_vel

    def velocity_rates(self, qd: np.ndarray, qdd: np.ndarray, u: InputValues) -> np.ndarray:
        """d/dt of `independent_velocities`: qdd, and e_s . qdd - r_support e_f . qd for the quasi-velocity."""
        rates = qdd[self.vel_idx].copy()
        if self.quasi_lateral:
            e_f, e_s = self.dyn.support_axes(u)
            rates[0] = e_s @ qdd[IX:IY + 1] - u.r_support * (e_f @ qd[IX:IY + 1])
        return rates

    def reduce(self, q: np.ndarray, qd: np.ndarray, y_tyre: float = 0.0, u: InputValues | None = None) -> np.ndarray:
        """Integrator state s from full (q, qd) and the tyre deflection [m] (elastic tyre); ``u`` gives the
        support's heading for the quasi-velocity (a tyre on an elastic support; default: no heading)."""
        if u is None:
            u = _NO_HEADING
        if self.tyre_index is None:
            return np.concatenate([q[self.pos_idx], self.independent_velocities(qd, u)])
        return np.concatenate([q[self.pos_idx], self.independent_velocities(qd, u), [y_tyre]])

    def tyre_deflection(self, s: np.ndarray) -> float:
        """y_tyre [m] of the integrator state (0.0 for the rigid wheel)."""
        return 0.0 if self.tyre_index is None else float(s[self.tyre_index])

    # ------------------------------------------------------------ projection
    def impulse(self, q: np.ndarray, qd: np.ndarray, u: InputValues,
                held: np.ndarray | None = None) -> np.ndarray:
        """Mass-weighted least change of qd that satisfies the velocity constraints.

        min (qd' - qd)^T M (qd' - qd) subject to A qd' = c (and qd'_i = qd_i
        for the indices in ``held``): the velocity jump that an impulsive
        constraint force produces. Returns qd'.
        """
        return self.impulse_and_multipliers(q, qd, u, held)[0]

    def impulse_and_multipliers(self, q: np.ndarray, qd: np.ndarray, u: InputValues,
                                held: np.ndarray | None = None, u_old: InputValues | None = None
                                ) -> tuple[np.ndarray, np.ndarray]:
        """(qd', Lambda) of `impulse`: M (qd' - qd) = A^T Lambda.

        Lambda holds the impulsive constraint forces [N s], rows as the
        constraint rows (`castor.oracle.dynamics`): 0-2 ground on wheel,
        3 support on the castor along e_f, 4 along e_s (rigid support), then the
        ``held`` rows. With ``u_old`` (an input jump) the support's yaw rate may jump:
        the momentum M qd + B r_support before the jump, less the constraints' impulses, is the
        momentum after it.
        """
        M = self.dyn.system(q, qd, u)[0]
        if u_old is not None and (u_old.r_support != u.r_support or u_old.psi_support != u.psi_support):
            M_old, B_old = self.dyn.momentum_coupling(q, u_old)
            M, B = self.dyn.momentum_coupling(q, u)
            qd = np.linalg.solve(M, M_old @ qd + B_old * u_old.r_support - B * u.r_support)
        A = self.dyn.velocity_rows(q, u)
        c = self.dyn.velocity_rhs(q, u)
        if held is not None and len(held):
            rows = np.zeros((len(held), N_Q))
            rows[np.arange(len(held)), held] = 1.0
            A = np.vstack([A, rows])
            c = np.concatenate([c, qd[held]])
        MiAt = np.linalg.solve(M, A.T)
        multipliers = np.linalg.solve(A @ MiAt, c - A @ qd)
        return qd + MiAt @ multipliers, multipliers

    def consistent_initial_state(self, delta_0: float, psi_0: float, delta_dot_0: float,
                                 y_0: float, u: InputValues) -> tuple[np.ndarray, np.ndarray]:
        """Consistent (q, qd) at t = 0 (docs/model.md section 4).

        z from z_P = 0; deltad = delta_dot_0 is held and the other velocities
        are the mass-weighted least change of straight rolling
        (v_A = v e_f + vy_support e_s, thetad = v / R) onto the velocity constraints.
        With a rigid support this is unique: psid follows from deltad. A starts at the
        support point (x = x_support, y = y_support), or on an elastic support on the support's lateral axis through
        it at the deflection y_0 - y_support (y = y_0 without a heading).
        """
        q = np.zeros(N_Q)
        e_f, e_s = self.dyn.support_axes(u)
        q[0] = u.x_support
        q[IY] = u.y_support
        if not self.dyn.rigid:
            eta = y_0 - u.y_support
            q[0] += eta * e_s[0]
            q[IY] = y_0 if u.psi_support == 0.0 else u.y_support + eta * e_s[1]
        q[IDELTA], q[IPSI] = delta_0, 0.0 if self.dyn.rigid_camber else psi_0
        q[IZ] = -self.dyn.contact_height(q)
        guess = np.zeros(N_Q)
        ground = u.v * e_f + u.vy_support * e_s
        guess[0], guess[IY], guess[5] = ground[0], ground[1], u.v / self.dyn.params.R_wheel
        guess[IDELTA] = delta_dot_0
        return q, self.impulse(q, guess, u, held=np.array([IDELTA]))

    def residuals(self, q: np.ndarray, qd: np.ndarray, u: InputValues) -> tuple[float, float]:
        """|z_P| [m] and the norm of the contact point's material velocity [m/s] in the
        constrained directions (longitudinal and normal only with the elastic tyre)."""
        A = self.dyn.velocity_rows(q, u)
        c = self.dyn.velocity_rhs(q, u)
        n = len(self.dyn._contact_sel)
        return abs(self.dyn.contact_height(q)), float(np.linalg.norm(A[:n] @ qd - c[:n]))
