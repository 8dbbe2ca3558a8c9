"""The operating point about which the castor is linearized or swept: speed, load, contact.

Every path about straight rolling at constant speed (`castor.eigenvalues` and
`castor.state_matrix`, the sweeps by linearization and by the fit, the stability maps, the
critical speeds, the Hopf points of the limit-cycle continuation) checks its operating point here,
with the errors naming the variable and its range:

* the catalogue's ranges of the inputs v and F_load (`castor.spec.variables`), the
  same that Castor.fmu enforces;
* the contact condition: in straight rolling the ground carries the castor's weight and the
  load, F_N = (m_arm + m_wheel) g + F_load, and it can only push (F_N >= 0); below that the wheel
  lifts off and there is no straight rolling to linearize about (with the elastic tyre the side
  force would even reverse, as it scales with F_N);
* with the elastic tyre (tyre = 1), the model's minimum speed `TYRE_MIN_SPEED`
  (docs/model.md section 8.5): near standstill the one-state tyre is no rolling tyre any more.

`low_speed_warning` is the time simulation's counterpart of the last rule: a run may pass
through low speeds (a gear braking to rest), so it warns instead of refusing.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable

import numpy as np

from castor.spec.errors import OperatingPointError
from castor.spec.variables import by_name, in_range, range_text

__all__ = ["TYRE_MIN_SPEED", "LowSpeedWarning", "LiftOffWarning", "StiffFrictionWarning", "lift_off_warning",
           "check_input", "normal_force", "check_contact", "check_tyre_speed", "tyre_speed_refusal",
           "check_operating_point", "low_speed_warning", "signal_speeds"]

# m/s. Below it the tyre's relaxation time sigma_tyre / v exceeds 0.3 s (default sigma_tyre = 0.3 m),
# longer than any shimmy period, and the deflection follows the contact patch's leading point
# instead of the slip angle: at rest the model is the torsional spring
# (C_M_alpha + e C_F_alpha) F_N (e - a) / sigma_tyre about the steer axis, negative when the trail e
# is shorter than the half contact length a, where a real tyre has the positive yaw stiffness of
# its contact patch (which the one-state model does not have). Ten times tyre.V_MIN, below
# which the tread-width damping is held.
TYRE_MIN_SPEED = 1.0


class LowSpeedWarning(UserWarning):
    """A simulation with the elastic tyre runs below `TYRE_MIN_SPEED` (docs/model.md section 8.5)."""


class LiftOffWarning(UserWarning):
    """The normal force pulled during a simulation: the model's contact is bilateral (docs/fmu_interface.md,
    "Steps"), so the wheel stayed on the ground where a real one would lift off."""


class StiffFrictionWarning(UserWarning):
    """The steer friction is so stiff that the explicit integrator needs more than 100 steps per output
    interval (per communication step in the FMUs, which log the same text at initialization)."""


def lift_off_warning(t: np.ndarray, contact_ok: np.ndarray, stacklevel: int = 2) -> None:
    """Warn (LiftOffWarning) once if ``contact_ok`` is false at any of the times ``t`` [s]."""
    lost = np.flatnonzero(~np.asarray(contact_ok, dtype=bool))
    if lost.size:
        warnings.warn(f"the normal force pulls (wheel lift-off) at {lost.size} of {len(t)} output times, first "
                      f"at t = {float(t[lost[0]]):g} s: the model keeps the wheel on the ground (a bilateral "
                      "contact), so the results beyond are no real castor's", LiftOffWarning,
                      stacklevel=stacklevel + 1)


def check_input(name: str, value: float) -> float:
    """``value`` of the input ``name`` (v, F_load, ...) as a float, if it lies in the catalogue's
    range; else OperatingPointError naming it and the range."""
    var = by_name(name)
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise OperatingPointError(name, value, f"a number, {range_text(var)}") from None
    if not in_range(var, number):
        allowed = range_text(var) if math.isfinite(number) else f"a finite number, {range_text(var)}"
        raise OperatingPointError(name, value, allowed)
    return number


def normal_force(params, F_load: float) -> float:
    """The ground's normal force F_N [N] on the wheel in straight rolling: weight plus load."""
    return params.mass * params.g + F_load


def check_contact(params, F_load: float) -> None:
    """OperatingPointError naming F_load when the ground would have to pull the wheel (F_N < 0)."""
    F_N = normal_force(params, F_load)
    if F_N < 0.0:
        weight = params.mass * params.g
        raise OperatingPointError(
            "F_load", F_load, f"F_load >= -{weight:.6g} N (the castor's weight (m_arm + m_wheel) g): the "
            f"ground must push the wheel, here the normal force F_N = (m_arm + m_wheel) g + F_load = {F_N:.6g} N "
            "would pull (lift-off)")


def tyre_speed_refusal(params, v: float) -> str:
    """Why the elastic tyre cannot be linearized or fitted at speed v [m/s] ('' when it can): a sweep's
    reason column (its text before the colon names the rule, for the refusal summary)."""
    if params.tyre and v < TYRE_MIN_SPEED:
        return (f"below the elastic tyre's minimum speed: v = {v:g} m/s < {TYRE_MIN_SPEED:g} m/s with tyre = 1 "
                "(near standstill the one-state tyre is no rolling tyre; docs/model.md section 8.5)")
    return ""


def check_tyre_speed(params, v: float) -> None:
    """OperatingPointError naming v when the elastic tyre runs below TYRE_MIN_SPEED."""
    if tyre_speed_refusal(params, v):
        raise OperatingPointError(
            "v", v, f"v >= {TYRE_MIN_SPEED:g} m/s with the elastic tyre (tyre = 1): below it the one-state tyre "
            "is no rolling tyre (at rest a torsional spring, negative when trail < a_contact; docs/model.md "
            "section 8.5)")


def check_operating_point(params, v: float, F_load: float = 0.0) -> tuple[float, float]:
    """(v, F_load) as floats if straight rolling at speed v [m/s] under the load F_load [N] is in the
    model's range (catalogue ranges, contact, the tyre's minimum speed); else OperatingPointError."""
    v = check_input("v", v)
    F_load = check_input("F_load", F_load)
    check_contact(params, F_load)
    check_tyre_speed(params, v)
    return v, F_load


def low_speed_warning(params, speeds: Iterable[float], stacklevel: int = 2) -> None:
    """Warn (LowSpeedWarning) once if the elastic tyre runs at any of ``speeds`` [m/s] below TYRE_MIN_SPEED."""
    if not params.tyre:
        return
    slow = [float(v) for v in speeds if abs(float(v)) < TYRE_MIN_SPEED]
    if slow:
        warnings.warn(f"the elastic tyre (tyre = 1) runs at {min(slow, key=abs):g} m/s, below its model's "
                      f"minimum speed {TYRE_MIN_SPEED:g} m/s: near standstill the one-state tyre is no rolling "
                      "tyre (docs/model.md section 8.5)", LowSpeedWarning, stacklevel=stacklevel + 1)


def signal_speeds(v: float | Callable[[float], float], t_end: float, samples: int = 101) -> list[float]:
    """The speeds [m/s] a simulation's input v takes on [0, t_end] [s]: a constant, the values of a
    `Steps`, or a function of time sampled at ``samples`` times."""
    if not callable(v):
        return [float(v)]
    times, values = getattr(v, "times", None), getattr(v, "values", None)
    if times is not None and values is not None and hasattr(v, "initial"):
        return [float(v.initial)] + [float(x) for tb, x in zip(times, values) if tb <= t_end]
    if not (math.isfinite(t_end) and t_end > 0):
        return []
    return [float(v(t_end * i / (samples - 1))) for i in range(samples)]
