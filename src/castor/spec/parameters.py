"""Castor parameters: a frozen, validated dataclass and the paper's presets.

Field names are the parameter names of the FMU (``docs/fmu_interface.md``), so a
user moves between the Python API and Castor.fmu without a translation
table. Defaults are the paper's Table 1 with sigma = 30 N m s/rad and
rake = 0 (the Fig. 4 example of de Falco, Di Massa & Pagano 2010).
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import math
import pathlib
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, fields
from types import FrameType
from typing import Any

from . import rules
from .errors import ParameterError
from .variables import PARAMETERS, allowed_text, in_range, range_text

START: dict[str, Any] = {v.name: v.start for v in PARAMETERS}
"""The catalogue's defaults, the one source of the dataclass's."""

__all__ = ["Parameters", "offset_from_trail", "trail_from_offset", "PARAMETER_UNITS",
           "PARAMETER_DESCRIPTIONS", "blame_the_change", "InertiaWarning", "triangle_violations",
           "announced"]

# False while building a Parameters whose inertias were announced already (see announced())
_ANNOUNCE: contextvars.ContextVar[bool] = contextvars.ContextVar("castor_announce_inertias", default=True)



def offset_from_trail(R_wheel: float, rake: float, trail: float) -> float:
    """Wheel offset d [m] from the trail t [m] (paper eq. 1: t = R tan e - d / cos e; castor.spec.rules.DERIVED)."""
    return float(rules.evaluate("offset", {"R_wheel": R_wheel, "rake": rake, "trail": trail}))


def trail_from_offset(R_wheel: float, rake: float, offset: float) -> float:
    """Trail t [m] from the wheel offset d [m] (paper eq. 1)."""
    return R_wheel * math.tan(rake) - offset / math.cos(rake)


@dataclass(frozen=True)
class Parameters:
    """Physical and numerical parameters of the 3D castor (SI units).

    Construction validates every field and raises `ParameterError`
    (a ``ValueError``) naming the parameter, its value and the allowed range.
    The defaults, units and ranges are the variable catalogue's
    (`castor.spec.variables`, the table in docs/fmu_interface.md).
    """

    m_arm: float = START["m_arm"]         # trailing-arm mass [kg]
    m_wheel: float = START["m_wheel"]     # wheel mass [kg]
    I_arm_x: float = START["I_arm_x"]     # arm inertia about its centre of mass, x' [kg m2]
    I_arm_y: float = START["I_arm_y"]     # arm inertia, y' (not given by the paper: = I_arm_x) [kg m2]
    I_arm_z: float = START["I_arm_z"]     # arm inertia, z' (steer axis) [kg m2]
    I_wheel_x: float = START["I_wheel_x"]  # wheel inertia, diametral, x'' [kg m2]
    I_wheel_y: float = START["I_wheel_y"]  # wheel inertia, polar (spin axis) [kg m2]
    I_wheel_z: float = START["I_wheel_z"]  # wheel inertia, diametral, z'' [kg m2]
    R_wheel: float = START["R_wheel"]     # wheel radius R [m]
    rake: float = START["rake"]           # rake angle e of the steer axis, top backwards > 0 [rad]
    trail: float = START["trail"]         # trail t [m]; the offset d follows from eq. 1
    h_arm: float = START["h_arm"]         # arm height h along the steer axis [m]
    x_G0: float = START["x_G0"]           # arm centre of mass in arm axes, x' [m]
    y_G0: float = START["y_G0"]           # arm centre of mass in arm axes, y' [m]
    z_G0: float = START["z_G0"]           # arm centre of mass in arm axes, z' [m]
    K_camber: float = START["K_camber"]   # camber (flexural) stiffness Kc [N m/rad]
    rigid_lateral: bool = START["rigid_lateral"]  # rigid lateral support (Ky = infinity) when true
    K_lateral: float = START["K_lateral"]  # lateral support stiffness Ky, used when not rigid [N/m]
    sigma: float = START["sigma"]         # steer (anti-shimmy) damping [N m s/rad]
    K_steer: float = START["K_steer"]     # torsional spring about the steer axis [N m/rad]
    M_friction: float = START["M_friction"]  # Coulomb friction moment about the steer axis [N m]
    friction_rate: float = START["friction_rate"]  # width of the friction: M = -M_friction tanh(deltad / rate) [rad/s]
    freeplay: float = START["freeplay"]   # dead band of K_steer: no moment for |delta| < freeplay / 2 [rad]
    rigid_camber: bool = START["rigid_camber"]  # camber locked (psi = 0): yaw-only gear models
    tyre: int = START["tyre"]             # 0 rigid wheel, 1 elastic tyre (docs/model.md section 8)
    sigma_tyre: float = START["sigma_tyre"]  # tyre relaxation length [m]
    a_contact: float = START["a_contact"]  # half contact length [m]
    C_F_alpha: float = START["C_F_alpha"]  # cornering stiffness per newton of normal force [1/rad]
    C_M_alpha: float = START["C_M_alpha"]  # aligning stiffness per newton of normal force [m/rad]
    kappa_tyre: float = START["kappa_tyre"]  # tread-width damping [N m2/rad]
    alpha_sat: float = START["alpha_sat"]  # side-force saturation slip angle, 0: linear [rad]
    g: float = START["g"]                 # gravity [m/s2]
    delta_0: float = START["delta_0"]     # initial steer angle [rad]
    delta_dot_0: float = START["delta_dot_0"]  # initial steer rate [rad/s] (~0.01 rad amplitude at 40 m/s)
    psi_0: float = START["psi_0"]         # initial camber angle [rad]
    y_0: float = START["y_0"]             # initial lateral position of A (elastic support) [m]
    y_tyre_0: float = START["y_tyre_0"]   # initial lateral tyre deflection [m]
    rtol: float = START["rtol"]           # integrator relative tolerance [-]
    atol: float = START["atol"]           # integrator absolute tolerance [-]

    def __post_init__(self) -> None:
        _validate(self)

    # ------------------------------------------------------------------ derived
    @property
    def offset(self) -> float:
        """Wheel offset d [m], positive ahead of the steer axis (paper eq. 1)."""
        return offset_from_trail(self.R_wheel, self.rake, self.trail)

    @property
    def mass(self) -> float:
        """Total castor mass m_arm + m_wheel [kg]."""
        return self.m_arm + self.m_wheel

    @property
    def hinge_height(self) -> float:
        """Height [m] of the hinge A above the ground in straight rolling (castor.spec.rules.DERIVED)."""
        return float(rules.evaluate("hinge_height", self.as_dict()))

    # ------------------------------------------------------------------ changes
    def replace(self, **changes: Any) -> Parameters:
        """A copy with some fields changed; an unknown name is an error."""
        unknown = sorted(set(changes) - set(self.names()))
        if unknown:
            from .variables import closest_names
            raise ParameterError(unknown[0], changes[unknown[0]],
                                 f"a parameter name ({closest_names(unknown[0], self.names())})")
        # the inertias of self were announced when it was made: warn again only if one changes
        unchanged = not any(n in changes for names in INERTIA_TRIPLES.values() for n in names)
        token = _ANNOUNCE.set(False) if unchanged else None
        try:
            return dataclasses.replace(self, **changes)
        except ParameterError as exc:
            raise blame_the_change(exc, changes) from None
        finally:
            if token is not None:
                _ANNOUNCE.reset(token)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The parameter names, in declaration order."""
        return tuple(f.name for f in fields(cls))

    def as_dict(self) -> dict[str, float | bool]:
        """The fields as a plain dictionary."""
        return dataclasses.asdict(self)

    # ------------------------------------------------------------------ presets
    @classmethod
    def table1(cls, **changes: Any) -> Parameters:
        """Paper Table 1 (rigid lateral support), sigma = 30 N m s/rad, rake = 0."""
        return cls().replace(**changes)

    @classmethod
    def tilted_axis(cls, **changes: Any) -> Parameters:
        """The paper's tilted steer axis (Fig. 11): rake = 0.47 rad (`TILTED_RAKE`) with Table 1's
        trail, 0.0874 m (`TILTED_TRAIL`)."""
        return cls(rake=TILTED_RAKE, trail=TILTED_TRAIL).replace(**changes)

    @classmethod
    def with_offset(cls, rake: float, offset: float, **changes: Any) -> Parameters:
        """Table 1 with a given rake [rad] and wheel offset d [m] (trail from eq. 1)."""
        base = cls().replace(**changes)
        return base.replace(rake=rake, trail=trail_from_offset(base.R_wheel, rake, offset))


# The paper's tilted steer axis (Figs. 11-13): this rake with Table 1's trail (the catalogue's default),
# the one source of the presets, the figures' labels and the report.
TILTED_RAKE = 0.47                   # rad
TILTED_TRAIL: float = START["trail"]  # m

PARAMETER_UNITS: dict[str, str] = {v.name: v.unit for v in PARAMETERS}
PARAMETER_DESCRIPTIONS: dict[str, str] = {v.name: v.description for v in PARAMETERS}
INERTIA_TRIPLES = rules.INERTIA_TRIPLES
GEOMETRY = rules.GEOMETRY       # the hinge height h cos(rake) - d sin(rake) + R


class _RuleError(ParameterError):
    """A broken rule of castor.spec.rules: ``rule``, and the ``values`` that broke it."""

    def __init__(self, rule: rules.Rule, values: dict[str, Any], changed: set[str] | None) -> None:
        self.rule, self.values = rule, values
        name = rules.blamed(rule, values, START, changed)
        super().__init__(name, values[name], rules.allowed(rule, values, name))


def blame_the_change(exc: ParameterError, changes: dict) -> ParameterError:
    """An error that names the parameter the caller changed, not another one (a field of the hinge
    geometry, h_arm, trail, rake, R_wheel: castor.spec.rules.blamed, as the FMUs blame)."""
    if exc.name in changes or not isinstance(exc, _RuleError):
        return exc
    return _RuleError(exc.rule, exc.values, set(changes))


@contextlib.contextmanager
def announced() -> Iterator[None]:
    """Parameters built inside this block do not warn about their inertias (InertiaWarning): for
    copies of a set announced already (a preset rebuilt in a worker process, a sweep's points).
    Unlike warnings.catch_warnings it leaves the warning filters alone, whose every change makes
    Python forget which warnings it has shown (so a warning would print again at each point)."""
    token = _ANNOUNCE.set(False)
    try:
        yield
    finally:
        _ANNOUNCE.reset(token)


_PACKAGE = pathlib.Path(__file__).resolve().parents[1]        # src/castor


def _callers_stacklevel() -> int:
    """warnings.warn's stacklevel, seen from _validate, of the first frame outside castor and the
    dataclass machinery (dataclasses.py, the generated __init__ in '<string>'): the user's call."""
    frame: FrameType | None = sys._getframe(2)      # _validate's caller
    level = 2
    while frame is not None:
        name = frame.f_code.co_filename
        generated = name == "<string>" or name.startswith("<dataclass")     # a dataclass's __init__
        inside = generated or name == dataclasses.__file__ or name.startswith(str(_PACKAGE))
        if not inside:
            return level
        frame, level = frame.f_back, level + 1
    return 2


class InertiaWarning(UserWarning):
    """Principal inertias that no rigid body has (the triangle inequality fails).

    The equations stay well-posed (the mass matrix stays positive definite), so
    such inertias are accepted, as the paper's Fig. 8 uses them (I_wheel_y = 0.70
    with diametral inertias of 0.19)."""


def triangle_violations(p: Parameters) -> list[str]:
    """One message per principal inertia that exceeds the sum of the other two (castor.spec.rules.WARNINGS)."""
    return rules.warnings_of(p.as_dict())


def _check_catalogue() -> None:
    """The dataclass's fields are the catalogue's parameters, in its order (their defaults are its own)."""
    declared = [f.name for f in fields(Parameters)]
    catalogue = [v.name for v in PARAMETERS]
    if declared != catalogue:
        raise RuntimeError(f"Parameters and castor.spec.variables disagree: {declared} != {catalogue}")


def _validate(p: Parameters) -> None:
    """Raise ParameterError for the first field outside its allowed range (the catalogue's)."""
    for var in PARAMETERS:
        value = getattr(p, var.name)
        if var.is_boolean:
            if not isinstance(value, bool) and not (isinstance(value, int) and value in (0, 1)):
                raise ParameterError(var.name, value, allowed_text(var))
            continue
        if var.is_integer:
            if isinstance(value, bool) or not isinstance(value, int) or not in_range(var, value):
                raise ParameterError(var.name, value, allowed_text(var))
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(var.name, value, f"a real number, {range_text(var)}")
        if not math.isfinite(value):
            raise ParameterError(var.name, value, f"a finite number, {range_text(var)}")
        if not in_range(var, value):
            raise ParameterError(var.name, value, allowed_text(var))

    if _ANNOUNCE.get():
        for message in triangle_violations(p):
            warnings.warn(message, InertiaWarning, stacklevel=_callers_stacklevel())

    # the combinations (castor.spec.rules: the FMUs check the same table, generated into C); the parameter
    # named is one set to another value than its default, which Parameters.replace refines to the one it
    # changed (blame_the_change)
    values = p.as_dict()
    for rule in rules.RULES:
        if rules.broken(rule, values):
            raise _RuleError(rule, values, None)


_check_catalogue()
