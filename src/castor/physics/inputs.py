"""External inputs of the castor: forward speed, support motion, load, steer moment.

An input schedule is evaluated at a time t and gives an :class:`InputValues`
with the rates that the constraint equations need (dv/dt, the support's
lateral velocity and acceleration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Union

from .errors import InputError
from .variables import by_name, in_range, range_text

__all__ = ["InputValues", "InputSchedule", "PiecewiseInputs", "Signal", "Steps"]

Signal = Union[float, Callable[[float], float]]
DERIVATIVE_STEP = 1e-6  # s; central difference for rates of user-given functions of time


@dataclass(frozen=True)
class InputValues:
    """Input values at one instant (SI units)."""

    v: float            # forward speed of A [m/s]
    v_dot: float        # its rate [m/s2]
    y_s: float          # lateral support position [m]
    vy_s: float         # lateral support velocity [m/s]
    ay_s: float         # lateral support acceleration [m/s2]
    F_load: float       # vertical load on A, downwards [N]
    M_steer: float      # external moment about the steer axis [N m]

    def check(self, t: float) -> None:
        """Raise InputError if any value is not finite or outside its catalogue range.

        A held value object (constant inputs) is checked once."""
        if self.__dict__.get("_checked"):
            return
        for name, public in (("v", "v"), ("y_s", "y_support"), ("vy_s", "vy_support"), ("ay_s", "ay_support"),
                             ("F_load", "F_load"), ("M_steer", "M_steer")):
            value = getattr(self, name)
            var = by_name(public)
            if not in_range(var, value):
                raise InputError(public, value, t, range_text(var) if math.isfinite(value) else
                                 f"a finite number, {range_text(var)}")
        if not math.isfinite(self.v_dot):
            raise InputError("v_dot", self.v_dot, t)
        object.__setattr__(self, "_checked", True)


class Steps:
    """A piecewise-constant input with jumps at breakpoints, like an FMU input set at
    communication points: ``Steps(40.0, {0.5: 30.0})`` is 40 before t = 0.5 s and 30 from
    there on.

    :func:`castor.simulate` integrates up to each breakpoint, then applies the jump
    as the FMU does (the mass-weighted least change of the velocities, an impulse).
    Calling it gives the value at t (right-continuous).
    """

    def __init__(self, initial: float, jumps: dict[float, float] | None = None) -> None:
        self.initial = float(initial)
        items = sorted((float(t), float(x)) for t, x in (jumps or {}).items())
        for t, x in items:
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
    """Inputs as constants or functions of time t [s].

    ``y_support`` with ``vy_support=None`` is differentiated numerically;
    constant ``y_support`` and ``vy_support`` mean the ramp
    y_s(t) = y_support + vy_support t.
    """

    def __init__(self, v: Signal = 40.0, y_support: Signal = 0.0, vy_support: Signal | None = None,
                 F_load: Signal = 0.0, M_steer: Signal = 0.0) -> None:
        self._v = v
        self._y = y_support
        self._vy = vy_support
        self._F = F_load
        self._M = M_steer
        signals = (v, y_support, vy_support, F_load, M_steer)
        # constant inputs without a support ramp: one value for all times (the integrator's hot path)
        self._constant: InputValues | None = None
        if not any(callable(sig) for sig in signals) and not vy_support:
            self._constant = InputValues(float(v), 0.0, float(y_support), 0.0, 0.0, float(F_load),
                                         float(M_steer))

    def held(self) -> "PiecewiseInputs | None":
        """The same inputs as values held from t = 0 (a support ramp included), or None when any is a
        function of time: what the compiled integrator evaluates itself."""
        signals = (self._v, self._y, self._vy, self._F, self._M)
        if any(callable(sig) for sig in signals):
            return None
        return PiecewiseInputs(0.0, float(self._v), float(self._y), float(self._vy or 0.0), float(self._F),
                               float(self._M))

    def at(self, t: float) -> InputValues:
        """The input values at time t [s]."""
        if self._constant is not None:
            return self._constant
        v, y, vy = self._v, self._y, self._vy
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
        F = float(self._F(t)) if callable(self._F) else float(self._F)
        M = float(self._M(t)) if callable(self._M) else float(self._M)
        return InputValues(v_now, v_dot, y_now, vy_now, ay, F, M)


@dataclass(frozen=True)
class PiecewiseInputs:
    """Inputs held over a communication step starting at t0 [s] (the FMU's semantics).

    v, F_load and M_steer are constant; the support moves with constant
    acceleration ay_support (default 0: linear in time with rate vy_support):
    y_s(t) = y_support + vy_support tau + ay_support tau^2 / 2, tau = t - t0.
    """

    t0: float
    v: float
    y_support: float
    vy_support: float
    F_load: float
    M_steer: float
    ay_support: float = 0.0

    def __post_init__(self) -> None:
        held = None
        if self.vy_support == 0.0 and self.ay_support == 0.0:   # one value for the whole step (hot path)
            held = InputValues(self.v, 0.0, self.y_support, 0.0, 0.0, self.F_load, self.M_steer)
        object.__setattr__(self, "_held", held)

    def at(self, t: float) -> InputValues:
        if self._held is not None:
            return self._held
        tau = t - self.t0
        return InputValues(self.v, 0.0, self.y_support + (self.vy_support + 0.5 * self.ay_support * tau) * tau,
                           self.vy_support + self.ay_support * tau, self.ay_support, self.F_load, self.M_steer)

    def continues(self, other: "PiecewiseInputs", rel_tol: float = 1e-12) -> bool:
        """True when ``other`` is the same input signal continued (no restart needed)."""
        if (self.v, self.ay_support, self.F_load, self.M_steer) != (
                other.v, other.ay_support, other.F_load, other.M_steer):
            return False
        u = self.at(other.t0)
        return (abs(u.y_s - other.y_support) <= rel_tol * max(1.0, abs(u.y_s))
                and abs(u.vy_s - other.vy_support) <= rel_tol * max(1.0, abs(u.vy_s)))
