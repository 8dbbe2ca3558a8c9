"""External inputs of the castor: the support's planar motion, load, steer moment.

The support (the vehicle that carries the hinge A) moves in the plane as a rigid body: heading
psi_support, yaw rate r_support, yaw acceleration rd_support; its point S (where A is mounted) has
the velocity components v (forward) and vy_support (lateral) in the support frame, and lies at
(x_support, y_support) in the ground frame (docs/model.md section 3). An input schedule is
evaluated at a time t and gives an `InputValues` with the rates that the constraint
equations need. The inputs are the catalogue's (`castor.spec.variables.INPUTS`), under
its names; their fields are generated (`castor.spec.input_fields`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any
from dataclasses import dataclass

from .errors import InputError
from .input_fields import HeldFields, InstantFields
from .variables import INPUT_NAMES, INPUTS, MOTION_TERMS, closest_names, in_range, range_text

__all__ = ["InputValues", "InputSchedule", "PiecewiseInputs", "Signal", "Steps", "support_travel", "SCHEDULED_MOTION",
           "CONSTANT_INPUTS"]

Signal = float | Callable[[float], float]
DERIVATIVE_STEP = 1e-6  # s; central difference for rates of user-given functions of time


# the inputs of the support's motion that InputSchedule takes as functions of time (it differentiates
# them); the others of the motion are numbers held from t = 0, the inputs held constant may be either
SCHEDULED_MOTION = ("v", "y_support", "vy_support")
CONSTANT_INPUTS: tuple[str, ...] = tuple(v.name for v in INPUTS if v.hold == "constant")


@dataclass(frozen=True, kw_only=True)
class InputValues(InstantFields):
    """Input values at one instant (SI units): every input of the catalogue under its name, then
    the support motion's terms (castor.spec.variables.MOTION_TERMS); the fields of
    castor_layout.h's castor_inputs, both generated from the catalogue.

    Velocities are support-frame components of the support point's velocity; v_dot and
    vy_support_dot are the time derivatives of those components, which the physics reads. The
    inputs' fields are the values a master would set at this instant: for a held motion
    (`PiecewiseInputs`) ax_support and ay_support are the acceleration along the support's
    axes there (ax_support = v_dot - r_support vy_support, ay_support = vy_support_dot + r_support v);
    an `InputSchedule` of functions of time leaves them at 0. With psi_support = r_support =
    rd_support = 0 every field means what it meant before the support could yaw.
    """

    def check(self, t: float) -> None:
        """Raise InputError if any value is not finite or outside its catalogue range.

        A held value object (constant inputs) is checked once."""
        if self.__dict__.get("_checked"):
            return
        for var in INPUTS:
            value = getattr(self, var.name)
            if not in_range(var, value):
                raise InputError(var.name, value, t, range_text(var) if math.isfinite(value) else
                                 f"a finite number, {range_text(var)}")
        for var in MOTION_TERMS:
            if not math.isfinite(getattr(self, var.name)):
                raise InputError(var.name, getattr(self, var.name), t)
        object.__setattr__(self, "_checked", True)


# Gauss-Legendre, 8 nodes on [-1, 1]: exact for polynomials of degree 15
_GL_NODES = (-0.9602898564975362, -0.7966664774136267, -0.525532409916329, -0.18343464249564978,
             0.18343464249564978, 0.525532409916329, 0.7966664774136267, 0.9602898564975362)
_GL_WEIGHTS = (0.10122853629037706, 0.22238103445337443, 0.3137066458778869, 0.36268378337836166,
               0.36268378337836166, 0.3137066458778869, 0.22238103445337443, 0.10122853629037706)
TRAVEL_PANEL_ANGLE = 1.0     # rad: the heading turns at most this much over one quadrature panel
TRAVEL_MAX_PANELS = 100_000


def support_travel(tau: float, psi0: float, r0: float, rd: float, u0: float, du: float, w0: float,
                   dw: float) -> tuple[float, float]:
    """Ground-frame displacement (dx, dy) [m] of the support point over tau [s] of a held step.

    The heading is psi0 + r0 t + rd t^2 / 2 and the support-frame velocity components are
    u0 + du t (forward) and w0 + dw t (lateral); the displacement is the integral of
    R_z(psi) [u, w]. Closed form without yaw, else composite 8-node Gauss-Legendre with panels
    over which the heading turns at most TRAVEL_PANEL_ANGLE (its error is then below 1e-16
    relative). castor_sim.c's support_travel is the same algorithm.
    """
    if r0 == 0.0 and rd == 0.0:
        c, s = math.cos(psi0), math.sin(psi0)
        U = (u0 + 0.5 * du * tau) * tau
        W = (w0 + 0.5 * dw * tau) * tau
        return c * U - s * W, s * U + c * W
    span = (abs(r0) + abs(rd) * abs(tau)) * abs(tau)
    n = min(TRAVEL_MAX_PANELS, max(1, math.ceil(span / TRAVEL_PANEL_ANGLE)))
    h = tau / n
    dx = dy = 0.0
    for k in range(n):
        a = k * h
        for xi, wi in zip(_GL_NODES, _GL_WEIGHTS):
            t = a + 0.5 * h * (1.0 + xi)
            psi = psi0 + (r0 + 0.5 * rd * t) * t
            c, s = math.cos(psi), math.sin(psi)
            u, w = u0 + du * t, w0 + dw * t
            dx += wi * (c * u - s * w)
            dy += wi * (s * u + c * w)
    return 0.5 * h * dx, 0.5 * h * dy


class Steps:
    """A piecewise-constant input with jumps at breakpoints, like an FMU input set at
    communication points: ``Steps(40.0, {0.5: 30.0})`` is 40 before t = 0.5 s and 30 from
    there on.

    `castor.simulate` integrates up to each breakpoint, then applies the jump
    as the FMU does (the mass-weighted least change of the velocities, an impulse).
    Calling it gives the value at t (right-continuous).
    """

    def __init__(self, initial: float, jumps: dict[float, float] | None = None) -> None:
        self.initial = float(initial)
        items = sorted((float(t), float(x)) for t, x in (jumps or {}).items())
        for t, _ in items:
            if not math.isfinite(t):
                raise ValueError(f"Steps breakpoint t = {t!r} is invalid: allowed a finite time [s]")
        self.times = tuple(t for t, _ in items)
        self.values = tuple(x for _, x in items)

    def __call__(self, t: float) -> float:
        value = self.initial
        for tb, x in zip(self.times, self.values):
            if t >= tb:
                value = x
        return value

    def __repr__(self) -> str:
        return f"Steps({self.initial!r}, {dict(zip(self.times, self.values))!r})"


def _derivative(f: Callable[[float], float], t: float) -> float:
    h = DERIVATIVE_STEP
    return (f(t + h) - f(t - h)) / (2 * h)


class InputSchedule:
    """Inputs as constants or functions of time t [s], by their catalogue names (defaults: the
    catalogue's start values).

    v, y_support and vy_support (SCHEDULED_MOTION) and the inputs held constant (F_load, M_steer, ...)
    may be functions of time. ``y_support`` with ``vy_support=None`` is differentiated numerically;
    constant ``y_support`` and ``vy_support`` mean the ramp y_support + vy_support t. The other
    inputs of the support's motion (yaw, accelerations) are numbers held from t = 0
    (`PiecewiseInputs`' semantics).
    """

    def __init__(self, **signals: Signal | None) -> None:
        for name in signals:
            if name not in INPUT_NAMES:
                raise TypeError(f"'{name}' is not an input: {closest_names(name, INPUT_NAMES)}")
        self._signals: dict[str, Signal] = {v.name: float(v.start) for v in INPUTS}  # type: ignore[arg-type]
        self._signals.update({n: s for n, s in signals.items() if s is not None})
        self._vy: Signal | None = signals.get("vy_support")
        # the support's yaw and accelerations: constants, held from t = 0 (PiecewiseInputs' semantics)
        self._motion: dict[str, Any] = {v.name: self._signals[v.name] for v in INPUTS
                        if v.hold == "motion" and v.name not in SCHEDULED_MOTION}
        for name, value in self._motion.items():
            if callable(value) or isinstance(value, Steps):
                raise TypeError(f"{name} must be a number: the yawing and accelerating support takes values held "
                                "from t = 0 (for other histories step castor.Simulator with PiecewiseInputs)")
            if not math.isfinite(float(value)):
                raise ValueError(f"{name} = {value!r} is invalid: allowed a finite number")
        scheduled = {n: s for n, s in self._signals.items() if n not in self._motion}
        functions = any(callable(sig) for sig in scheduled.values())
        self._piecewise: PiecewiseInputs | None = None
        if any(float(x) != 0.0 for x in self._motion.values()):
            if functions:
                raise TypeError(f"{', '.join(self._motion)} need {', '.join(scheduled)} to be numbers (held from "
                                "t = 0), not functions of time")
            self._piecewise = self.held()
        # constant inputs without a support ramp: one value for all times (the integrator's hot path)
        self._constant: InputValues | None = None
        if not functions and not self._vy and self._piecewise is None:
            self._constant = InputValues(**{n: float(s) for n, s in scheduled.items()})  # type: ignore[arg-type]

    def held(self) -> PiecewiseInputs | None:
        """The same inputs as values held from t = 0 (a support ramp included), or None when any is a
        function of time: what the compiled integrator evaluates itself."""
        if any(callable(s) for s in self._signals.values()):
            return None
        return PiecewiseInputs(0.0, **{n: float(s) for n, s in self._signals.items()})  # type: ignore[arg-type]

    def at(self, t: float) -> InputValues:
        """The input values at time t [s]."""
        if self._constant is not None:
            return self._constant
        if self._piecewise is not None:
            return self._piecewise.at(t)
        v, y, vy = self._signals["v"], self._signals["y_support"], self._vy
        if callable(v):
            v_now, v_dot = float(v(t)), _derivative(v, t)
        else:
            v_now, v_dot = float(v), 0.0
        if callable(y):
            y_now = float(y(t))
            if vy is None:
                vy_now, ay = _derivative(y, t), (y(t + 1e-4) - 2 * y(t) + y(t - 1e-4)) / 1e-8
            elif callable(vy):
                vy_now, ay = float(vy(t)), _derivative(vy, t)
            else:
                vy_now, ay = float(vy), 0.0
        else:
            rate = 0.0 if vy is None else vy
            if callable(rate):
                raise TypeError("vy_support may be a function of time only when y_support is one")
            vy_now, ay = float(rate), 0.0
            y_now = float(y) + vy_now * t
        held = {n: (float(s(t)) if callable(s) else float(s)) for n, s in self._signals.items()
                if n in CONSTANT_INPUTS}
        # no yaw or acceleration inputs here (ax_support = ay_support = 0, the values a master sets): the
        # functions' rates are v_dot and vy_support_dot
        return InputValues(v=v_now, v_dot=v_dot, y_support=y_now, vy_support=vy_now, vy_support_dot=ay, **held)


@dataclass(frozen=True)
class PiecewiseInputs(HeldFields):
    """Inputs held over a communication step starting at t0 [s] (the FMU's semantics): t0, then
    every input in catalogue order (castor.spec.variables.INPUTS; defaults: the FMU's start
    values), then x_support.

    The inputs held constant (F_load, M_steer, ...) are constant. The support's heading turns with
    constant yaw acceleration, psi(tau) = psi_support + r_support tau + rd_support tau^2 / 2,
    tau = t - t0, and its point's support-frame velocity components change linearly at the rates
    the accelerations (ax_support, ay_support: components of the acceleration along the support's
    axes) give at t0: v(tau) = v + (ax_support + r_support vy_support) tau, vy(tau) = vy_support +
    (ay_support - r_support v) tau. The support point travels by the integral of that velocity
    (`support_travel`) from (x_support, y_support) in the ground frame. Without yaw and
    forward acceleration this is v constant and y(t) = y_support + vy_support tau +
    ay_support tau^2 / 2, as before the support could yaw.

    ``x_support`` is not an FMU input: the ground-frame x where the support point starts, which a
    simulator carries from step to step (the FMU's castor_sim keeps it in its state).
    """

    @functools.cached_property
    def _held(self) -> InputValues | None:
        """One value for the whole step when the support neither moves sideways nor yaws (the hot path),
        else None. Not a field (the saved state holds the fields only); computed once per instance."""
        if (self.vy_support == 0.0 and self.ay_support == 0.0 and self.psi_support == 0.0 and self.r_support == 0.0
                and self.rd_support == 0.0 and self.ax_support == 0.0):
            # x_support, which nothing reads without a heading, stays at its start here: x_support_at
            # gives the travelled value
            return InputValues(**self._constants(), v=self.v, y_support=self.y_support, x_support=self.x_support)
        return None

    def _constants(self) -> dict[str, float]:
        return {n: getattr(self, n) for n in CONSTANT_INPUTS}

    @property
    def rates(self) -> tuple[float, float]:
        """(dv/dt, dvy/dt) [m/s2]: the rates of the support-frame velocity components over the step."""
        return (self.ax_support + self.r_support * self.vy_support, self.ay_support - self.r_support * self.v)

    def _travel(self, tau: float) -> tuple[float, float]:
        du, dw = self.rates
        return support_travel(tau, self.psi_support, self.r_support, self.rd_support, self.v, du, self.vy_support,
                              dw)

    def x_support_at(self, t: float) -> float:
        """The support point's ground-frame x [m] at t (also on the hot path)."""
        return self.x_support + self._travel(t - self.t0)[0]

    def at(self, t: float) -> InputValues:
        if self._held is not None:
            return self._held
        tau = t - self.t0
        du, dw = self.rates
        dx, dy = self._travel(tau)
        v, vy, r = self.v + du * tau, self.vy_support + dw * tau, self.r_support + self.rd_support * tau
        return InputValues(**self._constants(), v=v, v_dot=du, y_support=self.y_support + dy, vy_support=vy,
                           vy_support_dot=dw, x_support=self.x_support + dx,
                           psi_support=self.psi_support + (self.r_support + 0.5 * self.rd_support * tau) * tau,
                           r_support=r, rd_support=self.rd_support, ax_support=du - r * vy, ay_support=dw + r * v)

    def continued(self, t: float) -> PiecewiseInputs:
        """This signal held from t [s] on, as a communication step starting at t takes it: the
        FMU inputs whose held motion continues this one (`continues` holds): every input's
        instantaneous value at t."""
        u = self.at(t)
        return PiecewiseInputs(t, **{n: getattr(u, n) for n in INPUT_NAMES}, x_support=u.x_support)

    def continues(self, other: PiecewiseInputs, rel_tol: float = 1e-12) -> bool:
        """True when ``other`` is the same input signal continued (no restart needed): at its start
        its instantaneous values equal this signal's there (to ``rel_tol``; the inputs held constant
        exactly; x_support is carried, not compared). castor_layout.c's castor_inputs_continue is the
        same rule, generated from the catalogue."""
        a, b = self.at(other.t0), other.at(other.t0)
        for var in (*INPUTS, *MOTION_TERMS):
            x, y = getattr(a, var.name), getattr(b, var.name)
            if var.hold == "constant" and x != y:
                return False
            if var.hold == "motion" and not abs(x - y) <= rel_tol * max(1.0, abs(x)):
                return False
        return True
