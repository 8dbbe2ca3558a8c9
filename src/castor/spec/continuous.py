"""Model Exchange's view of the castor: its continuous-state slots and its event indicators.

The integrator state s of the C model (castor_model.h) holds the independent coordinates and
velocities of the coordinate partition, so its size follows from the parameters (3 to 9 values).
A model description is static: CastorNative.fmu declares one continuous state for every value s can
hold, a *slot* (`CONTINUOUS_STATES`), and maps the slots a configuration uses onto s; the others are
inactive: they read 0, their derivative is 0, a value set into them is ignored (docs/fmu_interface.md,
"Model Exchange"). `EVENT_INDICATORS` lists the switching functions of the right-hand side's
non-smooth terms. `castor.native.layout` generates the C enumerations and tables from both; the
model description's variables and the pages' tables are written from them.

A leaf module (standard library only), as castor.spec.schema.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["StateSlot", "EventIndicator", "CONTINUOUS_STATES", "EVENT_INDICATORS", "STATE_PREFIX",
           "state_name", "derivative_name"]

STATE_PREFIX = "state."      # a slot's variable is state.<name>, its derivative der(state.<name>)


@dataclass(frozen=True)
class StateSlot:
    """One continuous state of Model Exchange: a value the integrator state s may hold."""

    name: str                 # the variable is state.<name>
    coordinate: str           # the generalized coordinate of castor_model.h (x, y, delta, psi, theta), or y_tyre
    order: str                # "position": the coordinate; "velocity": its rate (y: e_s . v_A); "tyre": y_tyre
    unit: str
    derivative_unit: str
    nominal: float            # its order of magnitude (a solver's absolute tolerance scales with it)
    description: str


# In slot order: the positions, the velocities, the tyre's deflection (castor_model.c's order of s).
CONTINUOUS_STATES: tuple[StateSlot, ...] = (
    StateSlot("x", "x", "position", "m", "m/s", 1.0,
              "ground-frame x of the axle point A (every configuration)"),
    StateSlot("y", "y", "position", "m", "m/s", 0.01,
              "ground-frame y of A (elastic support; rigid: inactive, y = y_support)"),
    StateSlot("delta", "delta", "position", "rad", "rad/s", 0.1, "steer angle (every configuration)"),
    StateSlot("psi", "psi", "position", "rad", "rad/s", 0.01, "camber angle (free camber)"),
    StateSlot("theta", "theta", "position", "rad", "rad/s", 1.0, "wheel spin angle (every configuration)"),
    StateSlot("v_lateral", "y", "velocity", "m/s", "m/s2", 0.1,
              "A's velocity along the support's lateral axis e_s (elastic tyre on an elastic support)"),
    StateSlot("delta_dot", "delta", "velocity", "rad/s", "rad/s2", 1.0, "steer rate (every configuration)"),
    StateSlot("psi_dot", "psi", "velocity", "rad/s", "rad/s2", 0.1,
              "camber rate (free camber with the elastic tyre or an elastic support)"),
    StateSlot("y_tyre", "y_tyre", "tyre", "m", "m/s", 0.001, "the tyre string's lateral deflection (elastic tyre)"),
)


@dataclass(frozen=True)
class EventIndicator:
    """One switching function of the right-hand side: it changes sign where a term is not smooth."""

    name: str
    unit: str
    description: str


# Inactive ones (the term is absent from this configuration) are 1 throughout.
EVENT_INDICATORS: tuple[EventIndicator, ...] = (
    EventIndicator("freeplay_upper", "rad", "delta - delta_command - freeplay/2: the steer spring's freeplay band's "
                   "upper edge (K_steer != 0, freeplay > 0)"),
    EventIndicator("freeplay_lower", "rad", "delta - delta_command + freeplay/2: the band's lower edge"),
    EventIndicator("normal_force", "N", "F_normal: the wheel would lift off where it falls below 0 (logged, as in "
                   "co-simulation: the contact stays bilateral)"),
    EventIndicator("saturation_upper", "rad", "alpha - alpha_sat: the tyre's side force saturates above "
                   "(elastic tyre, alpha_sat > 0)"),
    EventIndicator("saturation_lower", "rad", "alpha + alpha_sat: and below"),
    EventIndicator("damping_floor_upper", "m/s", "V - 0.1 m/s: the tread damping's speed floor max(abs(V), 0.1 m/s), "
                   "V the wheel's rolling speed (elastic tyre)"),
    EventIndicator("damping_floor_lower", "m/s", "V + 0.1 m/s: the floor's other edge"),
    EventIndicator("rolling_reversal", "m/s", "V: abs(V) in the string's relaxation (elastic tyre)"),
)


def state_name(slot: StateSlot) -> str:
    """The slot's variable name: ``state.delta``."""
    return STATE_PREFIX + slot.name


def derivative_name(slot: StateSlot) -> str:
    """The name of the slot's derivative: ``der(state.delta)``."""
    return f"der({state_name(slot)})"
