"""A planar vehicle that carries one or two castors: the equations of Vehicle.fmu and of the
monolithic reference (castor.cosim.systems.monolithic).

A rigid body in the ground plane (docs/cosimulation.md): centre of mass at (X, Y), heading psi,
velocity components u (forward) and w (left) in the body frame, yaw rate r; mass m_vehicle, yaw
inertia I_vehicle. Forces in the body frame:

- the main gear at x = x_main on the body's axis: linear side-force tyres without relaxation,
  F_main = -C_main alpha, alpha = (w + r x_main) / u (its rolling resistance is neglected);
- a thrust F_thrust + k_speed (v_0 - u) (a speed governor holding v_0) along the body's axis;
- a yaw moment M_brake + M_program(t) (differential braking): the S-turn program is
  M_turn sin(2 pi s) (1 - cos(2 pi s)) / 2 for s = (t - t_turn) / T_turn in [0, 1], 0 outside
  (a left then a right turn, smooth to the second derivative at its ends);
- the castors' wrenches (Fx_k, Fy_k, Mz_k) on the body at their mounts (x_k, y_k), body frame (a
  castor's support frame is the body frame: its outputs F_support_x, F_support_y, M_support_z).

Newton-Euler in the body frame:

    m (du/dt - r w) = F_x,   m (dw/dt + r u) = F_y,   I dr/dt = M_z (about the centre of mass).

Each mount k moves as a point of the body: velocity (u - r y_k, w + r x_k) and acceleration
(du/dt - r w - dr/dt y_k - r^2 x_k, dw/dt + r u + dr/dt x_k - r^2 y_k) along the body's axes, the
inputs v, vy_support, ax_support, ay_support of its castor (with psi_support = psi, r_support = r,
rd_support = dr/dt and y_support the mount's ground-frame y). Standard library only: Vehicle.fmu
carries this file.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

if TYPE_CHECKING:       # annotations only: Vehicle.fmu runs this file with the standard library
    import numpy as np

__all__ = ["VehicleParameters", "derivatives", "accelerations", "mount_motion", "static_loads", "turn_moment",
           "rk4_step", "STATE_NAMES", "MOUNT_NAMES"]

STATE_NAMES = ("X", "Y", "psi", "u", "w", "r")
MOUNT_NAMES = ("v", "vy", "ax", "ay", "x", "y")     # per mount, suffixed _1, _2 in Vehicle.fmu
U_MIN = 0.1      # m/s: the main gear's slip angle uses max(u, U_MIN) (standing still it has no meaning)


@dataclass(frozen=True)
class VehicleParameters:
    """Vehicle.fmu's parameters (SI units); defaults: a light aircraft with a nose wheel."""

    m_vehicle: float = 5000.0      # kg
    I_vehicle: float = 2.0e4       # kg m2, yaw inertia about the centre of mass
    x_main: float = -0.5           # m, main gear axle (body x; behind the centre of mass: negative)
    C_main: float = 2.0e5          # N/rad, cornering stiffness of the main gear (all its tyres)
    n_castors: int = 1             # castors carried (1 or 2): the vertical load shares
    x_mount_1: float = 4.0         # m, mount of castor 1 in the body frame
    y_mount_1: float = 0.0
    x_mount_2: float = 4.0         # m, mount of castor 2 (n_castors = 2)
    y_mount_2: float = 0.0
    v_0: float = 5.0               # m/s, initial forward speed and the governor's reference
    k_speed: float = 5.0e3         # N/(m/s), speed governor gain
    M_turn: float = 0.0            # N m, amplitude of the S-turn's yaw-moment program
    t_turn: float = 1.0            # s, its start
    T_turn: float = 6.0            # s, its duration
    g: float = 9.81                # m/s2

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"parameter '{f.name}' = {value!r} is invalid: allowed a finite number")
        for name, low in (("m_vehicle", 1e-3), ("I_vehicle", 1e-6), ("T_turn", 1e-6), ("v_0", 1e-3)):
            if not getattr(self, name) >= low:
                raise ValueError(f"parameter '{name}' = {getattr(self, name)!r} is invalid: allowed >= {low:g}")
        for name in ("C_main", "k_speed", "g"):
            if getattr(self, name) < 0:
                raise ValueError(f"parameter '{name}' = {getattr(self, name)!r} is invalid: allowed >= 0")
        if self.n_castors not in (1, 2):
            raise ValueError(f"parameter 'n_castors' = {self.n_castors!r} is invalid: allowed 1 or 2")
        if not self.x_main < self.mount_x_mean:
            raise ValueError(f"parameter 'x_main' = {self.x_main!r} is invalid: allowed behind the castors' mounts "
                             f"(x_main < {self.mount_x_mean:g} m), so that both carry weight")

    @property
    def mounts(self) -> tuple[tuple[float, float], ...]:
        return tuple((getattr(self, f"x_mount_{k}"), getattr(self, f"y_mount_{k}")) for k in (1, 2))

    @property
    def mount_x_mean(self) -> float:
        return sum(x for x, _ in self.mounts[:self.n_castors]) / self.n_castors


def turn_moment(p: VehicleParameters, t: float) -> float:
    """The S-turn program's yaw moment [N m] at time t [s]."""
    s = (t - p.t_turn) / p.T_turn
    if not 0.0 < s < 1.0:
        return 0.0
    a = 2.0 * math.pi * s
    return p.M_turn * math.sin(a) * 0.5 * (1.0 - math.cos(a))


def static_loads(p: VehicleParameters) -> tuple[float, float]:
    """The vertical load [N] on each castor (the castors share the weight the pitch balance gives the
    castors' line; a castor beyond n_castors carries 0)."""
    total = p.m_vehicle * p.g * (-p.x_main) / (p.mount_x_mean - p.x_main) if p.x_main < 0 else 0.0
    share = total / p.n_castors
    return share, share if p.n_castors == 2 else 0.0


def _forces(p: VehicleParameters, state: Sequence[float] | np.ndarray, t: float, wrenches: Sequence[Sequence[float]],
            M_brake: float, F_thrust: float) -> tuple[float, float, float]:
    """(F_x, F_y, M_z): the body-frame force and the yaw moment about the centre of mass."""
    _, _, _, u, w, r = state
    alpha = (w + r * p.x_main) / max(u, U_MIN)
    F_main = -p.C_main * alpha
    Fx = F_thrust + p.k_speed * (p.v_0 - u)
    Fy = F_main
    Mz = M_brake + turn_moment(p, t) + p.x_main * F_main
    for (x_k, y_k), (fx, fy, mz) in zip(p.mounts, wrenches):
        Fx += fx
        Fy += fy
        Mz += mz + x_k * fy - y_k * fx
    return Fx, Fy, Mz


def accelerations(p: VehicleParameters, state: Sequence[float] | np.ndarray, t: float,
                  wrenches: Sequence[Sequence[float]], M_brake: float = 0.0, F_thrust: float = 0.0
                  ) -> tuple[float, float, float]:
    """(du/dt, dw/dt, dr/dt) under these castor wrenches [N, N, N m] (one triple per mount)."""
    Fx, Fy, Mz = _forces(p, state, t, wrenches, M_brake, F_thrust)
    _, _, _, u, w, r = state
    return Fx / p.m_vehicle + r * w, Fy / p.m_vehicle - r * u, Mz / p.I_vehicle


def derivatives(p: VehicleParameters, state: Sequence[float] | np.ndarray, t: float,
                wrenches: Sequence[Sequence[float]], M_brake: float = 0.0, F_thrust: float = 0.0) -> list[float]:
    """d/dt of the state (X, Y, psi, u, w, r)."""
    _, _, psi, u, w, r = state
    du, dw, dr = accelerations(p, state, t, wrenches, M_brake, F_thrust)
    c, s = math.cos(psi), math.sin(psi)
    return [u * c - w * s, u * s + w * c, r, du, dw, dr]


def mount_motion(p: VehicleParameters, state: Sequence[float], acc: Sequence[float], k: int) -> dict[str, float]:
    """Mount k's (1 or 2) motion: v, vy, ax, ay along the body's axes [m/s, m/s2] and its ground
    position x, y [m], from the state and the accelerations (du/dt, dw/dt, dr/dt)."""
    X, Y, psi, u, w, r = state
    du, dw, dr = acc
    x_k, y_k = p.mounts[k - 1]
    c, s = math.cos(psi), math.sin(psi)
    return {"v": u - r * y_k, "vy": w + r * x_k,
            "ax": du - r * w - dr * y_k - r * r * x_k, "ay": dw + r * u + dr * x_k - r * r * y_k,
            "x": X + c * x_k - s * y_k, "y": Y + s * x_k + c * y_k}


def rk4_step(p: VehicleParameters, state: Sequence[float], t: float, h: float, wrenches: Sequence[Sequence[float]],
             rates: Sequence[Sequence[float]], M_brake: float, F_thrust: float, n_sub: int) -> list[float]:
    """The state after h [s], by n_sub classical Runge-Kutta steps, with the wrenches changing linearly
    at ``rates`` [N/s, N/s, N m/s] from their values at t."""
    x = list(state)
    dt = h / n_sub

    def f(y, tau):
        held = [[a + da * tau for a, da in zip(wr, dr)] for wr, dr in zip(wrenches, rates)]
        return derivatives(p, y, t + tau, held, M_brake, F_thrust)

    for i in range(n_sub):
        tau = i * dt
        k1 = f(x, tau)
        k2 = f([a + 0.5 * dt * b for a, b in zip(x, k1)], tau + 0.5 * dt)
        k3 = f([a + 0.5 * dt * b for a, b in zip(x, k2)], tau + 0.5 * dt)
        k4 = f([a + dt * b for a, b in zip(x, k3)], tau + dt)
        x = [a + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
    return x
