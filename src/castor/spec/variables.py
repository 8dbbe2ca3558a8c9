"""The variable catalogue: every parameter, input and output of the castor, in one table.

One line per variable: name, causality, type, unit, start (default), allowed
range and description (docs/ and the README's variable table). It drives
the validation of `Parameters` and of the
inputs, the FMU slave's registrations, the XML post-processing (units,
min/max) and the README table. A leaf module: it imports nothing of the
model, so every other module may import it.

Ranges: a physical envelope wide enough for any castor or nose gear (and for
the paper's limits, e.g. the planar limit K_camber = 1e9), narrow enough
that one communication step stays a bounded amount of work. Values outside
are refused with the variable's name and this range.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["Variable", "PARAMETERS", "INPUTS", "OUTPUTS", "IMPULSE_OUTPUTS", "CALCULATED", "CATALOGUE",
           "by_name", "range_text", "allowed_text", "in_range", "typed_value", "closest_names", "INPUT_NAMES",
           "OUTPUT_NAMES", "PARAMETER_NAMES", "MOTION_TERMS", "INSTANT_NAMES"]


@dataclass(frozen=True)
class Variable:
    """One variable of Castor.fmu and of the Python API (SI units)."""

    name: str
    causality: str            # "parameter", "calculatedParameter", "input", "output" ("local": MOTION_TERMS)
    unit: str                 # FMI unit name; "1" dimensionless, "-" none (Boolean)
    description: str
    start: float | bool | None = None     # default (parameters, inputs); None for outputs
    low: float | None = None              # allowed range [low, high], inclusive as FMI's min and max
    high: float | None = None             # (None: unbounded)
    kind: str = "Real"                    # "Real", "Integer" or "Boolean"
    choices: tuple[str, ...] = ()         # an Integer that selects a model: the names of its values 0, 1, ...
    # inputs: how the value holds over a communication step (castor.spec.inputs.PiecewiseInputs):
    # "constant", or "motion" (a part of the support's planar motion, which evolves over the step);
    # "carried" for MOTION_TERMS' x_support (carried from step to step, never compared for a jump)
    hold: str = "constant"

    @property
    def is_boolean(self) -> bool:
        return self.kind == "Boolean"

    @property
    def is_integer(self) -> bool:
        return self.kind == "Integer"

    @property
    def variability(self) -> str:
        """FMI 2.0 variability, one rule for both FMUs: fixed for (calculated) parameters, discrete
        for Booleans, continuous for the rest."""
        if self.causality in ("parameter", "calculatedParameter"):
            return "fixed"
        return "discrete" if self.is_boolean else "continuous"

    @property
    def initial(self) -> str | None:
        """FMI 2.0 initial: calculated for outputs and calculated parameters; None (not declared, FMI's
        default exact) for parameters and inputs."""
        return "calculated" if self.causality in ("output", "calculatedParameter") else None


def _p(name, start, unit, description, low=None, high=None, kind="Real", choices=()) -> Variable:
    return Variable(name, "parameter", unit, description, start, low, high, kind, tuple(choices))


def _i(name, start, unit, description, low=None, high=None, hold="constant") -> Variable:
    return Variable(name, "input", unit, description, start, low, high, hold=hold)


def _m(name, start, unit, description, low=None, high=None) -> Variable:
    """An input of the support's planar motion (held as a motion over a step, not as a constant)."""
    return _i(name, start, unit, description, low, high, hold="motion")


def _o(name, unit, description, kind="Real") -> Variable:
    return Variable(name, "output", unit, description, kind=kind)


MIN_MASS, MAX_MASS = 1.0e-6, 1.0e5          # kg; lighter bodies make the mass matrix singular
MIN_INERTIA, MAX_INERTIA = 1.0e-9, 1.0e5     # kg m2
MAX_LENGTH = 10.0         # m
MAX_ANGLE_0 = 1.2         # rad; beyond ~70 deg the no-slip partition of the velocities degenerates
MIN_RELAXATION = 1e-5     # m; shorter tyre relaxation lengths are the rigid wheel (tyre = 0), far stiffer

# Defaults: the paper's Table 1 with sigma = 30 N m s/rad and rake = 0 (its Fig. 4 example).
PARAMETERS: tuple[Variable, ...] = (
    _p("m_arm", 18.0, "kg", "trailing-arm mass", MIN_MASS, MAX_MASS),
    _p("m_wheel", 8.7, "kg", "wheel mass", MIN_MASS, MAX_MASS),
    _p("I_arm_x", 1.13, "kg.m2", "arm inertia about its centre of mass, arm axis x'", MIN_INERTIA,
       MAX_INERTIA),
    _p("I_arm_y", 1.13, "kg.m2", "arm inertia about its centre of mass, arm axis y'", MIN_INERTIA,
       MAX_INERTIA),
    _p("I_arm_z", 0.26, "kg.m2", "arm inertia about its centre of mass, arm axis z' (steer axis)", MIN_INERTIA,
       MAX_INERTIA),
    _p("I_wheel_x", 0.19, "kg.m2", "wheel diametral inertia, x''", MIN_INERTIA, MAX_INERTIA),
    _p("I_wheel_y", 0.31, "kg.m2", "wheel polar inertia (spin axis)", MIN_INERTIA, MAX_INERTIA),
    _p("I_wheel_z", 0.19, "kg.m2", "wheel diametral inertia, z''", MIN_INERTIA, MAX_INERTIA),
    _p("R_wheel", 0.278, "m", "wheel radius", 1e-3, MAX_LENGTH),
    _p("rake", 0.0, "rad", "rake angle of the steer axis, top tilted backwards when positive",
       -1.5707953, 1.5707953),
    _p("trail", 0.0874, "m", "trail t; the offset d follows from t = R tan(rake) - d/cos(rake)",
       -MAX_LENGTH, MAX_LENGTH),
    _p("h_arm", 0.67, "m", "arm height along the steer axis", 0.0, MAX_LENGTH),
    _p("x_G0", 0.03, "m", "arm centre of mass, arm axis x'", -MAX_LENGTH, MAX_LENGTH),
    _p("y_G0", 0.0, "m", "arm centre of mass, arm axis y'", -MAX_LENGTH, MAX_LENGTH),
    _p("z_G0", -0.52, "m", "arm centre of mass, arm axis z'", -MAX_LENGTH, MAX_LENGTH),
    _p("K_camber", 45000.0, "N.m/rad", "camber (flexural) stiffness", 0.0, 1e10),
    _p("rigid_lateral", True, "-", "rigid lateral support (Ky infinite); false: spring K_lateral",
       kind="Boolean"),
    _p("K_lateral", 1.0e5, "N/m", "lateral support stiffness, used when rigid_lateral is false", 0.0, 1e10),
    _p("sigma", 30.0, "N.m.s/rad", "steer (anti-shimmy) damping", 0.0, 1e5),
    _p("K_steer", 0.0, "N.m/rad", "torsional spring about the steer axis, towards delta_command (centring "
       "stiffness)", 0.0, 1e10),
    _p("M_friction", 0.0, "N.m", "Coulomb friction moment about the steer axis (regularized, width "
       "friction_rate)", 0.0, 1e6),
    _p("friction_rate", 0.01, "rad/s", "steer rate over which the friction moment reaches 76 % of "
       "M_friction (tanh regularization)", 1e-6, 10.0),
    _p("freeplay", 0.0, "rad", "dead band of the steer spring K_steer: no moment for |delta - delta_command| "
       "below half of it",
       0.0, 1.0),
    _p("rigid_camber", False, "-", "camber locked, psi = 0 (yaw-only gear models); needs an elastic tyre or "
       "an elastic lateral support", kind="Boolean"),
    _p("tyre", 0, "1", "wheel model: 0 rigid wheel rolling without lateral slip, 1 elastic tyre (stretched "
       "string, straight-tangent approximation)", 0, 1, kind="Integer", choices=("rigid", "elastic")),
    _p("sigma_tyre", 0.3, "m", "tyre relaxation length (tyre = 1)", MIN_RELAXATION, MAX_LENGTH),
    _p("a_contact", 0.1, "m", "half length of the contact patch (tyre = 1)", 0.0, MAX_LENGTH),
    _p("C_F_alpha", 20.0, "1/rad", "cornering stiffness per newton of normal force (tyre = 1)", 0.0, 1e8),
    _p("C_M_alpha", 2.0, "m/rad", "aligning stiffness per newton of normal force; positive turns the wheel "
       "plane towards its velocity (tyre = 1)", -100.0, 100.0),
    _p("kappa_tyre", 0.0, "N.m2/rad", "tread-width damping: moment -(kappa_tyre / V) times the wheel "
       "plane's yaw rate (tyre = 1)", 0.0, 1e7),
    _p("alpha_sat", 0.0, "rad", "slip angle at which the side force saturates; 0: linear tyre (tyre = 1)",
       0.0, 1.5),
    _p("g", 9.81, "m/s2", "gravity", 0.0, 100.0),
    _p("delta_0", 0.0, "rad", "initial steer angle", -MAX_ANGLE_0, MAX_ANGLE_0),
    _p("delta_dot_0", 1.4, "rad/s", "initial steer rate", -100.0, 100.0),
    _p("psi_0", 0.0, "rad", "initial camber angle", -MAX_ANGLE_0, MAX_ANGLE_0),
    _p("y_0", 0.0, "m", "initial lateral position of A (elastic support)", -1.0, 1.0),
    _p("y_tyre_0", 0.0, "m", "initial lateral tyre deflection (tyre = 1)", -1.0, 1.0),
    _p("rtol", 1e-9, "1", "integrator relative tolerance", 1e-14, 1e-3),
    _p("atol", 1e-12, "1", "integrator absolute tolerance", 1e-16, 1e-3),
)

CALCULATED: tuple[Variable, ...] = (
    Variable("offset", "calculatedParameter", "m", "wheel offset d from eq. 1, positive ahead of the steer axis"),
)

INPUTS: tuple[Variable, ...] = (
    _m("v", 40.0, "m/s", "forward velocity of the support point A, along the support's heading", 0.0, 150.0),
    _m("y_support", 0.0, "m", "ground-frame y of the support point at the step's start (it then travels with "
       "the support's velocity)", -1e3, 1e3),
    _m("vy_support", 0.0, "m/s", "lateral velocity of the support point, support frame", -100.0, 100.0),
    _i("F_load", 0.0, "N", "vertical load on A, downwards", -1e7, 1e7),
    _i("M_steer", 0.0, "N.m", "external moment about the steer axis", -1e6, 1e6),
    _m("ay_support", 0.0, "m/s2", "lateral acceleration of the support point, support frame, over a step (its "
       "inertial reaction reaches F_A_y; 0 without yaw: y_support linear in time)", -1e4, 1e4),
    _m("psi_support", 0.0, "rad", "heading of the support (the vehicle) in the ground frame at the step's start",
       -1e4, 1e4),
    _m("r_support", 0.0, "rad/s", "yaw rate of the support at the step's start", -10.0, 10.0),
    _m("rd_support", 0.0, "rad/s2", "yaw acceleration of the support over a step", -1e3, 1e3),
    _m("ax_support", 0.0, "m/s2", "forward acceleration of the support point, support frame, over a step "
       "(0 without yaw: v constant)", -1e4, 1e4),
    _i("delta_command", 0.0, "rad", "steer angle that a nose-wheel steering actuator (tiller, rudder pedals) drives "
       "the steer spring K_steer towards: its moment is -K_steer (delta - delta_command), the freeplay band centred "
       "on delta_command", -MAX_ANGLE_0, MAX_ANGLE_0),
)

# The instantaneous inputs (castor.spec.inputs.InputValues, castor_model's castor_inputs) hold every
# input above and these terms of the support's motion, which the held motion gives at each instant.
MOTION_TERMS: tuple[Variable, ...] = (
    Variable("v_dot", "local", "m/s2", "rate of v, the support point's forward velocity in the support frame",
             hold="motion"),
    Variable("vy_support_dot", "local", "m/s2", "rate of vy_support, its lateral velocity in the support frame "
             "(the acceleration along the lateral axis is vy_support_dot + r_support v)", hold="motion"),
    Variable("x_support", "local", "m", "ground-frame x of the support point (not an input: carried from step to "
             "step)", hold="carried"),
)

OUTPUTS: tuple[Variable, ...] = (
    _o("delta", "rad", "steer angle, relative to the support"),
    _o("delta_dot", "rad/s", "steer rate"),
    _o("psi", "rad", "camber angle"),
    _o("psi_dot", "rad/s", "camber rate"),
    _o("theta_dot", "rad/s", "wheel spin rate relative to the arm"),
    _o("x", "m", "position of the hinge A, ground frame x"),
    _o("y", "m", "position of the hinge A, ground frame y"),
    _o("z", "m", "height of the hinge A above the ground"),
    _o("x_P", "m", "contact point on the ground, ground frame x"),
    _o("y_P", "m", "contact point on the ground, ground frame y"),
    _o("F_long", "N", "ground force on the wheel along the wheel heading"),
    _o("F_lat", "N", "ground force on the wheel, lateral to the heading"),
    _o("F_normal", "N", "ground force on the wheel, normal (positive pushes the wheel up)"),
    _o("F_A_x", "N", "force of the castor on the support at A, ground frame x"),
    _o("F_A_y", "N", "force of the castor on the support at A, ground frame y"),
    _o("F_A_z", "N", "force of the castor on the support at A, ground frame z"),
    _o("M_A_x", "N.m", "moment of the castor on the support about A, ground frame x"),
    _o("M_A_y", "N.m", "moment of the castor on the support about A, ground frame y"),
    _o("M_A_z", "N.m", "moment of the castor on the support about A, ground frame z"),
    _o("residual_contact", "m", "constraint residual abs(z_P)"),
    _o("residual_slip", "m/s", "constraint residual: slip speed of the wheel's material point at P"),
    _o("energy", "J", "kinetic plus potential energy of the castor (gravity, camber, lateral and steer springs); "
       "excludes the potential of F_load (its work enters through F_A_z) and the tyre's stored energy"),
    _o("contact_ok", "-", "false when the normal force would have to pull (wheel lift-off)", kind="Boolean"),
    _o("alpha", "rad", "tyre slip angle atan(y_tyre / sigma_tyre) (0 for the rigid wheel)"),
    _o("y_tyre", "m", "lateral tyre deflection at the leading point of the contact patch (0 rigid wheel)"),
    _o("F_tyre", "N", "tyre side force on the wheel along the lateral heading axis (= F_lat; 0 rigid wheel)"),
    _o("M_tyre", "N.m", "tyre aligning moment on the wheel plane about the vertical (0 rigid wheel)"),
    _o("F_support_x", "N", "force of the castor on the support at A, support frame, forward"),
    _o("F_support_y", "N", "force of the castor on the support at A, support frame, lateral (left)"),
    _o("F_support_z", "N", "force of the castor on the support at A, support frame, up"),
    _o("M_support_x", "N.m", "moment of the castor on the support about A, support frame, forward axis"),
    _o("M_support_y", "N.m", "moment of the castor on the support about A, support frame, lateral axis"),
    _o("M_support_z", "N.m", "moment of the castor on the support about A, support frame, vertical axis"),
)

# Step-level outputs (not functions of the state): the impulse of an input jump.
IMPULSE_OUTPUTS: tuple[Variable, ...] = (
    _o("J_A_x", "N.s", "impulse of the castor on the support at A, ground frame x, at the input jump that started "
       "the last communication step (0 without a jump)"),
    _o("J_A_y", "N.s", "impulse of the castor on the support at A, ground frame y, at that jump (the lateral "
       "part only with a rigid support)"),
)

# In the order of Castor.fmu's ModelVariables (value references).
CATALOGUE: tuple[Variable, ...] = (*PARAMETERS, *CALCULATED, *INPUTS, *OUTPUTS, *IMPULSE_OUTPUTS)
_BY_NAME = {v.name: v for v in CATALOGUE}
PARAMETER_NAMES: tuple[str, ...] = tuple(v.name for v in PARAMETERS)
INPUT_NAMES: tuple[str, ...] = tuple(v.name for v in INPUTS)
OUTPUT_NAMES: tuple[str, ...] = tuple(v.name for v in OUTPUTS)     # the kernel's output order
# the fields of the instantaneous inputs (InputValues, castor_inputs), in order
INSTANT_NAMES: tuple[str, ...] = INPUT_NAMES + tuple(v.name for v in MOTION_TERMS)


def by_name(name: str) -> Variable:
    """The catalogue entry of ``name`` (KeyError if there is none)."""
    return _BY_NAME[name]


def closest_names(name: str, candidates: Sequence[str], n: int = 3) -> str:
    """'did you mean X, Y?' for an unknown ``name``: up to n close candidates (difflib; case
    ignored), or a pointer to the variable table when none is close."""
    folded = {c.lower(): c for c in candidates}
    close = difflib.get_close_matches(name.lower(), list(folded), n=n, cutoff=0.6)
    if not close:      # a part of a name ('I_wheel') is worth showing too
        close = [c for c in folded if name.lower() in c][:n]
    if close:
        return f"did you mean {', '.join(folded[c] for c in close)}?"
    described = [c for c in candidates if c in _BY_NAME and name.lower() in _BY_NAME[c].description.lower()]
    if described:      # a word of the description ('stiffness', 'damping')
        return f"did you mean {', '.join(described[:n + 2])} (their descriptions say '{name}')?"
    return f"none of the {len(candidates)} names is close (castor params lists them)"


def in_range(var: Variable, value: float) -> bool:
    """True when the finite ``value`` lies in the variable's allowed range (for a model selector, when
    it is one of its choices, whatever the range says)."""
    if not math.isfinite(value):
        return False
    if var.choices:
        return value in range(len(var.choices))
    if var.low is not None and value < var.low:
        return False
    if var.high is not None and value > var.high:
        return False
    return True


def range_text(var: Variable) -> str:
    """The allowed range as words, for error messages: '0 < m_arm <= 1e+05 kg'; for a model
    selector its choices: 'a tyre model: 0 (rigid) or 1 (elastic)'."""
    if var.choices:
        named = [f"{i} ({choice})" for i, choice in enumerate(var.choices)]
        return f"a {var.name} model: {', '.join(named[:-1])} or {named[-1]}" if len(named) > 1 else \
            f"a {var.name} model: {named[0]}"
    unit = "" if var.unit in ("1", "-") else f" {var.unit.replace('.', ' ')}"
    low = "" if var.low is None else f"{var.low:g} <= "
    high = "" if var.high is None else f" <= {var.high:g}"
    if not low and not high:
        return "a finite number"
    return f"{low}{var.name}{high}{unit}"


def allowed_text(var: Variable) -> str:
    """What a refusal of a number for ``var`` says is allowed (the FMUs' messages are generated from
    it, castor.native.layout): 'true or false', 'an integer, 0 <= n <= 3', or the range."""
    if var.is_boolean:
        return "true or false"
    if var.is_integer and not var.choices:
        return f"an integer, {range_text(var)}"
    return range_text(var)


def typed_value(var: Variable, value: object) -> float | int | bool:
    """``value`` (a number, a numpy scalar or text) as the variable's type; ValueError naming it.

    Boolean: a bool, 0 or 1, or the text true/false/1/0 (any case). Integer: an integral number or
    its text. Real: anything float() takes. The range is not checked here (`in_range`).
    """
    if var.is_boolean:
        if isinstance(value, str):
            text = value.strip().lower()
            if text in ("true", "1", "false", "0"):
                return text in ("true", "1")
        elif isinstance(value, (int, float)) or hasattr(value, "dtype"):
            if value in (0, 1):
                return bool(value)
        raise ValueError(f"Boolean '{var.name}' = {value!r} is invalid: allowed true, false, 1 or 0")
    try:
        # any object: float() decides, and its TypeError is the answer below
        number = float(value.strip() if isinstance(value, str) else value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        kind = "a whole number" if var.is_integer else "a number"
        raise ValueError(f"{var.kind} '{var.name}' = {value!r} is invalid: allowed {kind}") from None
    if var.is_integer:
        if type(value).__name__ in ("bool", "bool_") or not math.isfinite(number) or number != int(number):
            raise ValueError(f"Integer '{var.name}' = {value!r} is invalid: allowed a whole number")
        return int(number)
    return number
