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

The variable catalogue of both vehicle FMUs lives here too (PARAMETERS, INPUTS, OUTPUTS, RANGES,
`variable_names`: names, units, descriptions, ranges, start values and, by their order, the value
references). Vehicle.fmu (pythonfmu) runs these equations; VehicleNative.fmu runs a C implementation
of them (castor/native/csrc/vehicle_model.c, its layout generated from this catalogue by
castor.native.vehicle_layout), for which this module is the declared test oracle: the tests compare
the two FMUs on the same inputs (tests/test_vehicle_native.py). A change of the equations here must
be made there too, and those tests say where it was not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

if TYPE_CHECKING:       # annotations only: Vehicle.fmu runs this file with the standard library
    import numpy as np

__all__ = ["VehicleParameters", "derivatives", "accelerations", "mount_motion", "static_loads", "turn_moment",
           "rk4_step", "substeps", "STATE_NAMES", "MOUNT_NAMES", "PARAMETERS", "INPUTS", "OUTPUTS", "RANGES",
           "DERIVATIVES",
           "SUBSTEP", "X_MAIN_ALLOWED", "allowed_text", "variable_names", "variable_table"]

STATE_NAMES = ("X", "Y", "psi", "u", "w", "r")
MOUNT_NAMES = ("v", "vy", "ax", "ay", "x", "y")     # per mount, suffixed _1, _2 in Vehicle.fmu
U_MIN = 0.1      # m/s: the main gear's slip angle uses max(u, U_MIN) (standing still it has no meaning)
SUBSTEP = 2.5e-4      # s: the longest Runge-Kutta substep of a communication step (time scales >= 0.02 s)

# The vehicle FMUs' variables, in value-reference order: the parameters, the inputs, the outputs.
PARAMETERS = {  # name: (unit, description, kind); the start values are VehicleParameters' defaults
    "m_vehicle": ("kg", "vehicle mass", "Real"),
    "I_vehicle": ("kg.m2", "yaw inertia about the centre of mass", "Real"),
    "x_main": ("m", "main gear axle, body x from the centre of mass (behind: negative)", "Real"),
    "C_main": ("N/rad", "cornering stiffness of the main gear (all its tyres)", "Real"),
    "n_castors": ("1", "castors carried (1 or 2): the vertical load shares", "Integer"),
    "x_mount_1": ("m", "mount of castor 1, body x", "Real"),
    "y_mount_1": ("m", "mount of castor 1, body y", "Real"),
    "x_mount_2": ("m", "mount of castor 2, body x", "Real"),
    "y_mount_2": ("m", "mount of castor 2, body y", "Real"),
    "v_0": ("m/s", "initial forward speed, and the speed governor's reference", "Real"),
    "k_speed": ("N.s/m", "speed governor gain: thrust F_thrust + k_speed (v_0 - u)", "Real"),
    "M_turn": ("N.m", "amplitude of the S-turn yaw-moment program (0: none)", "Real"),
    "t_turn": ("s", "start of the S-turn program", "Real"),
    "T_turn": ("s", "duration of the S-turn program (left, then right)", "Real"),
    "g": ("m/s2", "gravity", "Real"),
}
INPUTS = {"M_brake": ("N.m", "yaw moment of differential braking (added to the program)"),
          "F_thrust": ("N", "forward thrust (added to the governor's)")}    # name: (unit, description); start 0
for _k in (1, 2):
    INPUTS.update({
        f"Fx_{_k}": ("N", f"force of castor {_k} on the vehicle, body x (its F_support_x)"),
        f"Fy_{_k}": ("N", f"force of castor {_k} on the vehicle, body y (its F_support_y)"),
        f"Mz_{_k}": ("N.m", f"yaw moment of castor {_k} on the vehicle about its mount (its M_support_z)"),
        f"dFx_{_k}": ("N/s", f"rate of Fx_{_k} over the step (0: held)"),
        f"dFy_{_k}": ("N/s", f"rate of Fy_{_k} over the step (0: held)"),
        f"dMz_{_k}": ("N.m/s", f"rate of Mz_{_k} over the step (0: held)")})
OUTPUTS = {"X": ("m", "centre of mass, ground x"), "Y": ("m", "centre of mass, ground y"),
           "psi": ("rad", "heading (castors' psi_support)"), "u": ("m/s", "forward velocity of the centre of mass"),
           "w": ("m/s", "lateral velocity of the centre of mass"), "r": ("rad/s", "yaw rate (castors' r_support)"),
           "rd": ("rad/s2", "yaw acceleration (castors' rd_support)")}
for _k in (1, 2):
    OUTPUTS.update({
        f"v_{_k}": ("m/s", f"mount {_k}: forward velocity, body frame (castor's v)"),
        f"vy_{_k}": ("m/s", f"mount {_k}: lateral velocity, body frame (castor's vy_support)"),
        f"ax_{_k}": ("m/s2", f"mount {_k}: forward acceleration, body frame (castor's ax_support)"),
        f"ay_{_k}": ("m/s2", f"mount {_k}: lateral acceleration, body frame (castor's ay_support)"),
        f"x_{_k}": ("m", f"mount {_k}: ground x"),
        f"y_{_k}": ("m", f"mount {_k}: ground y (castor's y_support)"),
        f"F_load_{_k}": ("N", f"mount {_k}: static vertical load on castor {_k} (castor's F_load)")})
# Model Exchange (VehicleNative.fmu): the continuous states are the outputs X ... r (STATE_NAMES), and their
# derivatives the variables der(X) ... der(r) after the outputs (Vehicle.fmu, co-simulation only, has none)
_PER_SECOND = {"m": "m/s", "rad": "rad/s", "m/s": "m/s2", "rad/s": "rad/s2"}
DERIVATIVES = {f"der({n})": (_PER_SECOND[OUTPUTS[n][0]], f"time derivative of {n} (Model Exchange)")
               for n in STATE_NAMES}
# name -> (min, max), inclusive, of the parameters that have a range (every value must be finite)
RANGES: dict[str, tuple[float | None, float | None]] = {
    "m_vehicle": (1e-3, None), "I_vehicle": (1e-6, None), "C_main": (0.0, None), "n_castors": (1, 2),
    "v_0": (1e-3, None), "k_speed": (0.0, None), "T_turn": (1e-6, None), "g": (0.0, None)}
# what the combination rule of x_main says is allowed (% the castors' mean mount x [m])
X_MAIN_ALLOWED = "behind the castors' mounts (x_main < %g m), so that both carry weight"


def allowed_text(name: str) -> str:
    """What a refusal of parameter ``name`` says is allowed (its range; every value must be finite)."""
    low, high = RANGES.get(name, (None, None))
    if low is not None and high is not None:
        return f"{low:g} or {high:g}" if PARAMETERS[name][2] == "Integer" and high == low + 1 \
            else f"{low:g} <= {name} <= {high:g}"
    if low is not None:
        return f">= {low:g}"
    if high is not None:
        return f"<= {high:g}"
    return "a finite number"


def variable_names() -> list[str]:
    """Every variable of VehicleNative.fmu in value-reference order (VR = position); Vehicle.fmu has them
    all but the derivatives, at the same value references."""
    return [*PARAMETERS, *INPUTS, *OUTPUTS, *DERIVATIVES]


def variable_table() -> dict[str, tuple[str, float | None, float | None]]:
    """name -> (unit, min, max) of every variable (the builder's XML post-processing)."""
    table: dict[str, tuple[str, float | None, float | None]] = {
        n: (u, *RANGES.get(n, (None, None))) for n, (u, _, _) in PARAMETERS.items()}
    table.update({n: (u, None, None) for n, (u, _) in {**INPUTS, **OUTPUTS, **DERIVATIVES}.items()})
    return table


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
        for f in fields(self):      # each in catalogue order: finite, then within RANGES
            value = getattr(self, f.name)
            low, high = RANGES.get(f.name, (None, None))
            if not math.isfinite(value):
                raise ValueError(f"parameter '{f.name}' = {value!r} is invalid: allowed a finite number")
            if (low is not None and value < low) or (high is not None and value > high):
                raise ValueError(f"parameter '{f.name}' = {value!r} is invalid: allowed {allowed_text(f.name)}")
        if not self.x_main < self.mount_x_mean:
            raise ValueError(f"parameter 'x_main' = {self.x_main!r} is invalid: allowed "
                             + X_MAIN_ALLOWED % self.mount_x_mean)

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


def substeps(h: float) -> int:
    """The Runge-Kutta substeps of a communication step of h [s]: the fewest of at most SUBSTEP."""
    return max(1, math.ceil(h / SUBSTEP - 1e-9))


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
