"""What the C layer and Python share besides the variable catalogue: statuses and the saved state.

The generator `castor.native.layout` writes these into ``csrc/castor_layout.h``,
so that C and Python read the same numbers from one place:

- `Status`: the status every call of the co-simulation component returns (the
  values of FMI's statuses, which the glue passes on as they are);
- `StepStatus`: why an integration stopped (the compiled integrator's codes);
- `Phase`: the component's life-cycle phases (the saved state records one);
- `STATE_FIELDS`: the serialized FMU state, field by field (docs/fmu_interface.md,
  "Saved states"). Its format version is a hash of this schema and of the
  catalogue's parameter and input names, so a change of the record cannot forget
  to change the version.

A leaf module (standard library only): the FMU's bundle imports it too.
"""

from __future__ import annotations

import enum
import hashlib
from dataclasses import dataclass

__all__ = ["Status", "StepStatus", "Phase", "Interface",
           "StateField", "STATE_FIELDS", "STATE_MAGIC", "MAX_STATE", "COORDINATES",
           "MAX_ANGLE", "MAX_STEPS_PER_DO_STEP", "FULL_LAYOUT", "FULL", "N_FULL",
           "DOP_STAGES_EXTENDED", "DOP_INTERPOLATOR_POWER", "TERMS_PARAMETERS", "state_format_version"]


class Status(enum.IntEnum):
    """What every call of the component returns (the numbers of fmi2Status and fmi3Status)."""

    OK = 0
    WARNING = 1
    DISCARD = 2
    ERROR = 3
    FATAL = 4


class StepStatus(enum.IntEnum):
    """Why the compiled integrator stopped (0: it reached the target)."""

    OK = 0
    SINGULAR = 1            # singular mass matrix or constraints
    NONFINITE_STATE = 2     # the state or the error estimate became NaN or infinite
    STEER_RANGE = 3         # |delta| left the model's range (the castor diverged)
    CAMBER_RANGE = 4        # |psi| left the model's range
    STEP_TOO_SMALL = 5      # the step size underflowed
    TOO_MANY_STEPS = 6      # more than the allowed steps for one call (a bound on its work)
    NONFINITE_OUTPUT = 7    # an output at the target is NaN or infinite
    BEYOND_BOUND = 8        # the target lies past the integrator's bound or before its last step


class Phase(enum.IntEnum):
    """The component's life-cycle phases, in its own terms (no FMI version's): each call is allowed
    in some of them (the table of castor_component.c), and the saved state records the current one."""

    INSTANTIATED = 0
    INITIALIZATION = 1
    STEPPING = 2            # initialized: steps allowed
    STEP_FAILED = 3         # a step was discarded: the instance stays at its last good time
    TERMINATED = 4
    ERROR = 5               # initialization refused: reset or free the instance
    EVENT_MODE = 6          # Model Exchange: initialized, at an event (inputs may jump: their impulses)
    CONTINUOUS_TIME_MODE = 7   # Model Exchange: between events (the host integrates the states)


class Interface(enum.IntEnum):
    """Which interface an instance serves: co-simulation (the component steps) or Model Exchange
    (the host integrates the continuous states, castor_continuous.c)."""

    CO_SIMULATION = 0
    MODEL_EXCHANGE = 1


# the generalized coordinates q of the C model, in order (castor_model.h's CASTOR_Q...)
COORDINATES = ("x", "y", "z", "delta", "psi", "theta")
MAX_STATE = 10              # room for the largest integrator state (elastic support, free camber, tyre: 9)
MAX_ANGLE = 1.3             # rad: |delta| or |psi| beyond this, the castor has diverged (axle near vertical)
MAX_STEPS_PER_DO_STEP = 100_000   # integrator steps one doStep may take: bounds its work, else Discard
DOP_STAGES_EXTENDED = 16    # DOP853's stages with the three of its dense output
DOP_INTERPOLATOR_POWER = 7
# the parameters of the derivation's generated terms (castor.oracle.derivation: castor_terms.h and the
# numpy module), in the order of their parameter vector; offset is no catalogue variable (Parameters
# derives it from the trail)
TERMS_PARAMETERS = ("m_arm", "m_wheel", "I_arm_x", "I_arm_y", "I_arm_z", "I_wheel_x", "I_wheel_y", "I_wheel_z",
                    "R_wheel", "rake", "offset", "h_arm", "x_G0", "y_G0", "z_G0", "g")


# castor_outputs' second buffer ("full"): where each quantity starts and how many values it has
FULL_LAYOUT: tuple[tuple[str, int], ...] = (
    ("q", 6), ("qd", 6), ("qdd", 6),          # generalized coordinates, velocities, accelerations
    ("F_long", 1), ("F_lat", 1), ("F_normal", 1),   # ground force on the wheel [N]
    ("F_x", 1), ("F_y", 1), ("M_camber", 1))   # the support's constraint forces [N], the camber lock [N m]
FULL: dict[str, slice] = {}
_at = 0
for _name, _size in FULL_LAYOUT:
    FULL[_name] = slice(_at, _at + _size)
    _at += _size
N_FULL = _at


@dataclass(frozen=True)
class StateField:
    """One field of the serialized state: ``count`` values of ``dtype`` (``"f64"``, ``"i32"`` or
    ``"u8"``); ``count`` is a number, or a name of the catalogue's sizes (``"parameters"``,
    ``"inputs"``), or ``"n"`` times ``per_state`` (the integrator state's size)."""

    name: str
    dtype: str
    count: int | str = 1
    per_state: int = 1
    meaning: str = ""


# In serialization order; the C decoder requires exactly these fields, in this order, with these
# types and sizes (docs/fmu_interface.md, "Saved states").
STATE_FIELDS: tuple[StateField, ...] = (
    StateField("phase", "i32", meaning="Phase: the component's life-cycle phase"),
    StateField("start_time", "f64", meaning="the experiment's start time [s]"),
    StateField("parameters", "f64", "parameters", meaning="parameter values in catalogue order"),
    StateField("changed", "u8", "parameters", meaning="1 for each parameter the master set"),
    StateField("inputs", "f64", "inputs", meaning="input values as set"),
    StateField("last_inputs", "f64", "inputs", meaning="the input values as set when the integrator last took them"),
    StateField("inputs_set", "u8", "inputs", meaning="1 for each input set since the integrator took them"),
    StateField("input_rates", "f64", "inputs", meaning="the input derivatives as set (order 1, per second; 0 for "
               "the support's motion)"),
    StateField("failed", "u8", meaning="1: a step failed; the instance stays at its last good time"),
    StateField("lifted_off", "u8", meaning="1: the last step ended with a pulling normal force"),
    StateField("impulse", "f64", 2, meaning="J_A_x, J_A_y of the last step [N s]"),
    StateField("pending_impulse", "f64", 2, meaning="impulse of jumps since the last step [N s]"),
    StateField("n_state", "i32", meaning="integrator state size n; 0 before initialization ends"),
    StateField("time", "f64", meaning="the model's time [s]"),
    StateField("state", "f64", "n", meaning="the integrator state at that time"),
    StateField("held_t0", "f64", meaning="start time of the held inputs [s]"),
    StateField("held_inputs", "f64", "inputs", meaning="the held inputs of the current step"),
    StateField("held_x_support", "f64", meaning="the support point's ground-frame x at held_t0 [m]"),
    StateField("held_rates", "f64", "inputs", meaning="the rates at which the held inputs ramp from held_t0 on "
               "(per second)"),
    StateField("n_rhs", "f64", meaning="right-hand side evaluations so far"),
    StateField("solver_started", "u8", meaning="1: the solver's derivative and step size are valid"),
    StateField("solver_stepped", "u8", meaning="1: its last step (t_old, y_old, K) is valid"),
    StateField("dense_valid", "u8", meaning="1: the dense-output stages and interpolant are valid"),
    StateField("solver_t", "f64", meaning="the solver's time [s] (at or past the model's time)"),
    StateField("solver_t_old", "f64", meaning="start of its last step [s]"),
    StateField("h_abs", "f64", meaning="its next step size [s]"),
    StateField("h_previous", "f64", meaning="its last step size [s]"),
    StateField("t_bound", "f64", meaning="the time it may not step past [s] (inf: none)"),
    StateField("y", "f64", "n", meaning="solver state at solver_t"),
    StateField("f", "f64", "n", meaning="derivative at solver_t"),
    StateField("y_old", "f64", "n", meaning="solver state at solver_t_old"),
    StateField("K", "f64", "n", DOP_STAGES_EXTENDED, "the last step's stages, row by row"),
    StateField("F", "f64", "n", DOP_INTERPOLATOR_POWER, "the dense-output interpolant, row by row"),
)

STATE_MAGIC = b"CASTOR-FMU-STATE"


def state_format_version(parameter_names: tuple[str, ...], input_names: tuple[str, ...]) -> int:
    """The serialized state's format version (32 bits): a hash of the schema and of the names
    whose order the parameter and input fields follow."""
    text = repr([(f.name, f.dtype, f.count, f.per_state) for f in STATE_FIELDS])
    text += repr(parameter_names) + repr(input_names) + repr(STATE_MAGIC)
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") & 0x7FFFFFFF
