"""External inputs of the castor: the support's planar motion, load, steer moment.

The support (the vehicle that carries the hinge A) moves in the plane as a rigid body: heading
psi_s, yaw rate r_s, yaw acceleration rd_s; its point S (where A is mounted) has the velocity
components v (forward) and vy (lateral) in the support frame, and lies at (x_s, y_s) in the
ground frame (docs/model.md section 3). An input schedule is evaluated at a time t and gives an
:class:`InputValues` with the rates that the constraint equations need.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

from .errors import InputError
from .variables import by_name, in_range, range_text

__all__ = ["InputValues", "InputSchedule", "PiecewiseInputs", "Signal", "Steps", "support_travel"]

Signal = float | Callable[[float], float]
DERIVATIVE_STEP = 1e-6  # s; central difference for rates of user-given functions of time


@dataclass(frozen=True)
class InputValues:
    """Input values at one instant (SI units); the fields of castor_model.h's castor_inputs.

    Velocities are support-frame components of the support point's velocity, and their rates are
    the time derivatives of those components (not of the acceleration's components: the
    acceleration along the support's lateral axis is ay_s + r_s v, forward v_dot - r_s vy_s).
    With psi_s = r_s = rd_s = 0 every field means what it meant before the support could yaw.
    """

    v: float            # forward velocity of the support point, support frame [m/s]
    v_dot: float        # its rate [m/s2]
    y_s: float          # the support point's ground-frame y [m]
    vy_s: float         # lateral velocity of the support point, support frame [m/s]
    ay_s: float         # its rate [m/s2]
    F_load: float       # vertical load on A, downwards [N]
    M_steer: float      # external moment about the steer axis [N m]
    x_s: float = 0.0    # the support point's ground-frame x [m] (matters only with a heading)
    psi_s: float = 0.0  # heading of the support [rad]
    r_s: float = 0.0    # its yaw rate [rad/s]
    rd_s: float = 0.0   # its yaw acceleration [rad/s2]

    def check(self, t: float) -> None:
        """Raise InputError if any value is not finite or outside its catalogue range.

        A held value object (constant inputs) is checked once."""
        if self.__dict__.get("_checked"):
            return
        for name, public in (("v", "v"), ("y_s", "y_support"), ("vy_s", "vy_support"), ("ay_s", "ay_support"),
                             ("F_load", "F_load"), ("M_steer", "M_steer"), ("psi_s", "psi_support"),
                             ("r_s", "r_support"), ("rd_s", "rd_support")):
            value = getattr(self, name)
            var = by_name(public)
            if not in_range(var, value):
                raise InputError(public, value, t, range_text(var) if math.isfinite(value) else
                                 f"a finite number, {range_text(var)}")
        for name in ("v_dot", "x_s"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(name, getattr(self, name), t)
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

    :func:`castor.simulate` integrates up to each breakpoint, then applies the jump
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
    """Inputs as constants or functions of time t [s].

    ``y_support`` with ``vy_support=None`` is differentiated numerically;
    constant ``y_support`` and ``vy_support`` mean the ramp
    y_s(t) = y_support + vy_support t.
    """

    def __init__(self, v: Signal = 40.0, y_support: Signal = 0.0, vy_support: Signal | None = None,
                 F_load: Signal = 0.0, M_steer: Signal = 0.0, psi_support: float = 0.0, r_support: float = 0.0,
                 rd_support: float = 0.0, ax_support: float = 0.0, ay_support: float = 0.0) -> None:
        self._v = v
        self._y = y_support
        self._vy = vy_support
        self._F = F_load
        self._M = M_steer
        signals = (v, y_support, vy_support, F_load, M_steer)
        # the support's yaw and accelerations: constants, held from t = 0 (PiecewiseInputs' semantics)
        self._motion = {"psi_support": psi_support, "r_support": r_support, "rd_support": rd_support,
                        "ax_support": ax_support, "ay_support": ay_support}
        for name, value in self._motion.items():
            if callable(value) or isinstance(value, Steps):
                raise TypeError(f"{name} must be a number: the yawing and accelerating support takes values held "
                                "from t = 0 (for other histories step castor.Simulator with PiecewiseInputs)")
            if not math.isfinite(float(value)):
                raise ValueError(f"{name} = {value!r} is invalid: allowed a finite number")
        self._piecewise: PiecewiseInputs | None = None
        if any(float(x) != 0.0 for x in self._motion.values()):
            if any(callable(sig) for sig in signals):
                raise TypeError("psi_support, r_support, rd_support, ax_support and ay_support need v, y_support, "
                                "vy_support, F_load and M_steer to be numbers (held from t = 0), not functions "
                                "of time")
            self._piecewise = self.held()
        # constant inputs without a support ramp: one value for all times (the integrator's hot path)
        self._constant: InputValues | None = None
        if (not (callable(v) or callable(y_support) or callable(vy_support) or callable(F_load) or callable(M_steer))
                and not vy_support and self._piecewise is None):
            self._constant = InputValues(float(v), 0.0, float(y_support), 0.0, 0.0, float(F_load),
                                         float(M_steer))

    def held(self) -> PiecewiseInputs | None:
        """The same inputs as values held from t = 0 (a support ramp included), or None when any is a
        function of time: what the compiled integrator evaluates itself."""
        v, y, vy, F, M = self._v, self._y, self._vy, self._F, self._M
        if callable(v) or callable(y) or callable(vy) or callable(F) or callable(M):
            return None
        return PiecewiseInputs(0.0, float(v), float(y), float(vy or 0.0), float(F), float(M),
                               **{k: float(x) for k, x in self._motion.items()})

    def at(self, t: float) -> InputValues:
        """The input values at time t [s]."""
        if self._constant is not None:
            return self._constant
        if self._piecewise is not None:
            return self._piecewise.at(t)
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

    F_load and M_steer are constant. The support's heading turns with constant yaw acceleration,
    psi(tau) = psi_support + r_support tau + rd_support tau^2 / 2, tau = t - t0, and its point's
    support-frame velocity components change linearly at the rates the accelerations
    (ax_support, ay_support: components of the acceleration along the support's axes) give at
    t0: v(tau) = v + (ax_support + r_support vy_support) tau, vy(tau) = vy_support +
    (ay_support - r_support v) tau. The support point travels by the integral of that velocity
    (:func:`support_travel`) from (x_support, y_support) in the ground frame. Without yaw and
    forward acceleration this is v constant and y_s(t) = y_support + vy_support tau +
    ay_support tau^2 / 2, as before the support could yaw.

    ``x_support`` is not an FMU input: the ground-frame x where the support point starts, which a
    simulator carries from step to step (the FMU's castor_sim keeps it in its state).
    """

    t0: float
    v: float
    y_support: float
    vy_support: float
    F_load: float
    M_steer: float
    ay_support: float = 0.0
    psi_support: float = 0.0
    r_support: float = 0.0
    rd_support: float = 0.0
    ax_support: float = 0.0
    x_support: float = 0.0

    @functools.cached_property
    def _held(self) -> InputValues | None:
        """One value for the whole step when the support neither moves sideways nor yaws (the hot path),
        else None. Not a field (the saved state holds the fields only); computed once per instance."""
        if (self.vy_support == 0.0 and self.ay_support == 0.0 and self.psi_support == 0.0 and self.r_support == 0.0
                and self.rd_support == 0.0 and self.ax_support == 0.0):
            # x_s, which nothing reads without a heading, stays at x_support here: x_s_at gives the
            # travelled value
            return InputValues(self.v, 0.0, self.y_support, 0.0, 0.0, self.F_load, self.M_steer, self.x_support)
        return None

    @property
    def rates(self) -> tuple[float, float]:
        """(dv/dt, dvy/dt) [m/s2]: the rates of the support-frame velocity components over the step."""
        return (self.ax_support + self.r_support * self.vy_support, self.ay_support - self.r_support * self.v)

    def _travel(self, tau: float) -> tuple[float, float]:
        du, dw = self.rates
        return support_travel(tau, self.psi_support, self.r_support, self.rd_support, self.v, du, self.vy_support,
                              dw)

    def x_s_at(self, t: float) -> float:
        """The support point's ground-frame x [m] at t (also on the hot path)."""
        return self.x_support + self._travel(t - self.t0)[0]

    def at(self, t: float) -> InputValues:
        if self._held is not None:
            return self._held
        tau = t - self.t0
        du, dw = self.rates
        dx, dy = self._travel(tau)
        return InputValues(self.v + du * tau, du, self.y_support + dy, self.vy_support + dw * tau, dw, self.F_load,
                           self.M_steer, self.x_support + dx,
                           self.psi_support + (self.r_support + 0.5 * self.rd_support * tau) * tau,
                           self.r_support + self.rd_support * tau, self.rd_support)

    def continued(self, t: float) -> PiecewiseInputs:
        """This signal held from t [s] on, as a communication step starting at t takes it: the
        FMU inputs whose held motion continues this one (:meth:`continues` holds; a master that
        sets these at every communication point gets the motion held from t0)."""
        u = self.at(t)
        du, dw = self.rates
        return PiecewiseInputs(t, u.v, u.y_s, u.vy_s, self.F_load, self.M_steer,
                               ay_support=dw + u.r_s * u.v, psi_support=u.psi_s, r_support=u.r_s,
                               rd_support=self.rd_support, ax_support=du - u.r_s * u.vy_s, x_support=u.x_s)

    def continues(self, other: PiecewiseInputs, rel_tol: float = 1e-12) -> bool:
        """True when ``other`` is the same input signal continued (no restart needed): at its start
        its instantaneous values equal this signal's there (to ``rel_tol``; F_load and M_steer exactly).
        castor_sim.c's castor_sim_set_inputs applies the same rule."""
        if (self.F_load, self.M_steer) != (other.F_load, other.M_steer):
            return False
        a, b = self.at(other.t0), other.at(other.t0)
        for name in ("v", "v_dot", "y_s", "vy_s", "ay_s", "psi_s", "r_s", "rd_s"):
            x, y = getattr(a, name), getattr(b, name)
            if not abs(x - y) <= rel_tol * max(1.0, abs(x)):
                return False
        return True
