"""Named presets: the gears (Table 1's castor, Somieski's nose gear) and the paper's figures 6-13.

One preset API (docs/model.md section 7):

- `gear` gives a gear's parameters (as changes from the defaults, Table 1) and the inputs
  it runs with, e.g. Somieski's normal force; the command line's ``--gear`` is this. The gears are
  gear files shipped in ``gears/`` (`castor.spec.gear_files`), written from
  `PRESET_SOURCES` by ``python -m castor.spec.presets``; a user's gear file NAME.toml is
  read the same way;
- `figure_presets` gives the curves of a paper figure, each figure varying one
  parameter over three values, on a gear (Table 1 by default);
- ``Parameters.table1``, ``Parameters.tilted_axis`` and ``Parameters.with_offset`` are the
  named constructors of Table 1 and its tilted steer axis.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any

from .gear_files import GEAR_FILE_SUFFIX, GearFile, GearFileError, gear_file_text, parse_gear_text, read_gear_file
from .parameters import TILTED_RAKE, TILTED_TRAIL, Parameters, announced, trail_from_offset

__all__ = ["FIGURE_NUMBERS", "figure_presets", "PHYSICAL_WHEEL", "GEARS", "gear", "gear_file", "SomieskiGear",
           "SOMIESKI", "somieski_parameters", "somieski_load", "PRESET_SOURCES", "preset_text", "write_preset_files"]

FIGURE_NUMBERS = tuple(range(6, 14))


def _table(base: Parameters) -> dict[int, tuple[str, tuple[float, ...], Callable[[float], Parameters], str]]:
    d47 = Parameters.tilted_axis().offset
    rake, trail = TILTED_RAKE, TILTED_TRAIL

    def tilted(**changes) -> Parameters:
        return base.replace(rake=rake, trail=trail, **changes)

    def offset_held(rake: float) -> Parameters:
        return base.replace(rake=rake, trail=trail_from_offset(base.R_wheel, rake, d47), sigma=60.0)

    def wheel(x: float) -> Parameters:
        # as published: 0.70 with diametral 0.19 breaks the triangle inequality (accepted with an
        # InertiaWarning, once, at the caller's line: later copies of the set stay quiet)
        return base.replace(I_wheel_y=x)

    return {
        6: ("sigma", (0.0, 30.0, 60.0), lambda x: base.replace(sigma=x), "rake 0"),
        7: ("K_camber", (22e3, 45e3, 60e3), lambda x: base.replace(K_camber=x), "rake 0, sigma 30"),
        8: ("I_wheel_y", (0.05, 0.31, 0.70), wheel,
            "rake 0, sigma 30; the paper's I_wheel_y = 0.70 with diametral 0.19 is no rigid body "
            "(triangle inequality): drawn as published, and a physical variant with diametral 0.35"),
        9: ("I_arm_z", (0.05, 0.26, 0.50), lambda x: base.replace(I_arm_z=x), "rake 0, sigma 30"),
        10: ("z_G0", (-0.25, -0.52, -0.75), lambda x: base.replace(z_G0=x), "rake 0, sigma 30"),
        11: ("sigma", (30.0, 60.0, 120.0), lambda x: tilted(sigma=x), f"rake {rake:g} rad, trail {trail:g} m"),
        12: ("rake", (0.3, rake, 0.6), offset_held,
             f"sigma 60, offset held at d = {d47:.5f} m (its value for rake {rake:g}, trail {trail:g})"),
        13: ("rake", (0.0, rake, 0.7), lambda x: base.replace(rake=x, sigma=60.0),
             f"sigma 60, trail {trail:g} m held"),
    }


PHYSICAL_WHEEL = "I_wheel_y, diametral 0.35"   # Fig. 8's extra curve: a thin disk with I_wheel_y = 0.70


def figure_presets(number: int, base: Parameters | None = None
                   ) -> tuple[str, tuple[float, ...], tuple[Parameters, ...], str, tuple[str, ...]]:
    """(varied parameter, its values, the Parameters of each curve, note, curve names) of figure 6 ... 13,
    on the parameters ``base`` (default: Table 1, sigma 30, rake 0, the paper's).

    Each figure has the paper's three curves; Fig. 8 adds a fourth, the physical variant
    of its I_wheel_y = 0.70 wheel (diametral inertias 0.35), named ``PHYSICAL_WHEEL``.
    """
    base = Parameters() if base is None else base
    table = _table(base)
    if number not in table:
        raise ValueError(f"figure {number!r} is invalid: allowed {FIGURE_NUMBERS[0]} to {FIGURE_NUMBERS[-1]}")
    name, values, make, note = table[number]
    curves = tuple(make(x) for x in values)
    names = (name,) * len(values)
    if number == 8:
        values = (*values, 0.70)
        curves = (*curves, base.replace(I_wheel_y=0.70, I_wheel_x=0.35, I_wheel_z=0.35))
        names = (*names, PHYSICAL_WHEEL)
    return name, values, curves, note, names


# ---------------------------------------------------------------- gears

@dataclass(frozen=True)
class SomieskiGear:
    """Somieski's gear data (SI units, this project's sign convention)."""

    I: float = 1.0             # yaw inertia about the steer axis [kg m2]
    K: float = 1.0e5           # centring (steer) stiffness [N m/rad]
    e: float = 0.1             # caster length [m]
    F_z: float = 9000.0        # normal force [N]
    sigma_t: float = 0.3       # relaxation length [m]
    a: float = 0.1             # half contact length [m]
    C_F_alpha: float = 20.0    # cornering stiffness per newton [1/rad]
    C_M_alpha: float = 2.0     # aligning stiffness per newton [m/rad] (Somieski's c_M_alpha = -2)
    kappa: float = 270.0       # tread-width damping [N m2/rad]


SOMIESKI = SomieskiGear()

# the castor's own bodies, chosen so that its yaw inertia about the steer axis is I:
# a 1 kg wheel of diametral inertia 1e-3 kg m2 at the caster, spin inertia negligible
_WHEEL_MASS, _WHEEL_DIAMETRAL, _WHEEL_SPIN = 1.0, 1.0e-3, 1.0e-6


def somieski_parameters(gear: SomieskiGear = SOMIESKI, **changes) -> Parameters:
    """The 3D castor built as Somieski's gear: rake 0, rigid_camber, rigid lateral support,
    trail e, yaw inertia I about the steer axis, the elastic tyre with his data.

    Steer damping ``sigma`` is 0 unless given in ``changes``. Apply his normal force with
    ``F_load = somieski_load(params)``.
    """
    I_arm_z = gear.I - _WHEEL_DIAMETRAL - _WHEEL_MASS * gear.e ** 2
    if I_arm_z <= 0:
        raise ValueError(f"I = {gear.I} kg m2 is invalid: allowed > {_WHEEL_DIAMETRAL + _WHEEL_MASS * gear.e**2:g}")
    values: dict[str, Any]      # Parameters' fields (Any: Parameters(**values) is checked against each field)
    values = dict(rake=0.0, trail=gear.e, rigid_camber=True, rigid_lateral=True, tyre=1,
                  m_arm=1.0, m_wheel=_WHEEL_MASS, I_arm_x=1.0, I_arm_y=1.0, I_arm_z=I_arm_z,
                  I_wheel_x=_WHEEL_DIAMETRAL, I_wheel_y=_WHEEL_SPIN, I_wheel_z=_WHEEL_DIAMETRAL,
                  x_G0=0.0, y_G0=0.0, z_G0=-0.3, K_steer=gear.K, sigma=0.0, sigma_tyre=gear.sigma_t,
                  a_contact=gear.a, C_F_alpha=gear.C_F_alpha, C_M_alpha=gear.C_M_alpha, kappa_tyre=gear.kappa,
                  alpha_sat=0.0, delta_dot_0=0.0)
    values.update(changes)
    return Parameters(**values)


def somieski_load(params: Parameters, gear: SomieskiGear = SOMIESKI) -> float:
    """F_load [N] on A that makes the normal force F_z in straight rolling (F_z - m g)."""
    return gear.F_z - params.mass * params.g



def _differences(params: Parameters) -> dict[str, float | bool]:
    defaults = Parameters()
    return {name: getattr(params, name) for name in Parameters.names()
            if getattr(params, name) != getattr(defaults, name)}


# ---------------------------------------------------------------- the gear presets: gear files in gears/
GEAR_FOLDER = "gears"        # package data beside this module: one NAME.toml per preset


# preset name -> (description, its values as (parameter changes from the defaults, inputs), whether its file
# lists every parameter); the gear files in gears/ are written from these (python -m castor.spec.presets;
# tests/test_gear_files.py keeps them current), and the presets are read from those files
PRESET_SOURCES: dict[str, tuple[str, Callable[[], tuple[dict[str, float | bool], dict[str, float]]], bool]] = {
    "table1": ("the paper's Table 1 castor, sigma 30 N m s/rad and rake 0: the catalogue's defaults",
               lambda: ({}, {}), True),
    "somieski": ("Somieski's nose gear (docs/tyre.md): elastic tyre, locked camber, rigid lateral support, his "
                 "normal force 9000 N", lambda: (_differences(somieski_parameters()),
                                                 {"F_load": somieski_load(somieski_parameters())}), False),
}


GEARS: tuple[str, ...] = tuple(PRESET_SOURCES)     # the preset names, "table1" (the defaults) first


def _preset_text(name: str) -> str:
    """The shipped gear file of the preset ``name`` (package data)."""
    path = resources.files(__package__ or "castor.spec") / GEAR_FOLDER / f"{name}{GEAR_FILE_SUFFIX}"
    return path.read_text(encoding="utf-8")


def gear_file(name: str) -> GearFile:
    """The gear file of the preset ``name`` or, for a name ending in .toml, the file at that path (on top
    of the preset it names as its ``base``); ValueError naming the presets for any other name,
    GearFileError for a file that is no gear."""
    if name.endswith(GEAR_FILE_SUFFIX):
        spec = read_gear_file(name)
        if spec.base not in GEARS:
            raise GearFileError(f"gear file {name}: base = {spec.base!r} is invalid: allowed {', '.join(GEARS)}")
        return spec
    if name not in GEARS:
        raise ValueError(f"gear {name!r} is invalid: allowed {', '.join(GEARS)} or a gear file NAME.toml")
    spec = parse_gear_text(_preset_text(name), f"preset {name}")
    assert spec.base == "table1", spec.base             # a preset starts from the defaults
    return spec


def gear(name: str) -> tuple[dict[str, float | bool], dict[str, float]]:
    """(the parameters that differ from the defaults, the inputs) of the gear ``name``: a preset
    (`GEARS`) or a gear file NAME.toml (`gear_file`)."""
    spec = gear_file(name)
    params: dict[str, float | bool] = {}
    inputs: dict[str, float] = {}
    if spec.base != "table1":
        params, inputs = gear(spec.base)
    params, inputs = {**params, **spec.parameters}, {**inputs, **spec.inputs}
    with announced():        # a file may hold a body that breaks the triangle inequality: warned where it is used
        return _differences(Parameters().replace(**params)), inputs


def preset_text(name: str) -> str:
    """The gear file of the preset ``name`` as its source writes it (`PRESET_SOURCES`)."""
    description, values, every_parameter = PRESET_SOURCES[name]
    params, inputs = values()
    return gear_file_text(params, inputs, description, every_parameter=every_parameter)


def write_preset_files(folder: str | pathlib.Path | None = None) -> list[pathlib.Path]:
    """Write every preset's gear file into ``folder`` (default: the package's gears/); the paths."""
    target = pathlib.Path(folder) if folder is not None else pathlib.Path(__file__).with_name(GEAR_FOLDER)
    target.mkdir(parents=True, exist_ok=True)
    written = []
    for name in PRESET_SOURCES:
        path = target / f"{name}{GEAR_FILE_SUFFIX}"
        path.write_text(preset_text(name), encoding="utf-8")
        written.append(path)
    return written


if __name__ == "__main__":
    for written_path in write_preset_files():
        print(written_path)
