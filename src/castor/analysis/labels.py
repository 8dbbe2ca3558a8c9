"""Human labels for plots and reports: a quantity with its symbol and catalogue unit, and the gear.

One place says how a parameter reads on a figure: `quantity` (``σ = 15 N m s/rad``, ``elastic
tyre`` rather than ``tyre = 1``), `unit_text` (the catalogue's unit as a reader writes it) and
`gear_label`, the name a title gives the gear: its preset's name (or a gear file's) and the
parameters and inputs that differ from it, with their units. The units come from the variable
catalogue (``castor.spec.variables``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import PurePath

from castor.spec.variables import by_name

__all__ = ["SYMBOLS", "GEAR_NAMES", "unit_text", "symbol", "quantity", "gear_changes", "gear_label"]

# a parameter's symbol on a figure, where it has a short one (else its catalogue name)
SYMBOLS = {"sigma": "σ", "K_camber": "K_c", "I_wheel_y": "I_wy", "I_arm_z": "I_az", "z_G0": "z_G0",
           "rake": "ε", "v": "v"}
# the flags and the wheel model as words: (false or 0, true or 1)
FLAG_WORDS = {"tyre": ("rigid wheel", "elastic tyre"),
              "rigid_lateral": ("elastic lateral support", "rigid lateral support"),
              "rigid_camber": ("flexible camber", "locked camber")}
# the presets' names on a figure (a gear file is named by its file name)
GEAR_NAMES = {"table1": "Table 1 castor", "somieski": "Somieski's nose gear"}


def unit_text(name: str) -> str:
    """The catalogue unit of ``name`` as a figure writes it: ``N m s/rad``, ``kg m²``; '' for none."""
    unit = by_name(name).unit
    if unit in ("-", "1"):
        return ""
    return unit.replace(".", " ").replace("m2", "m²").replace("s2", "s²")


def symbol(name: str) -> str:
    """The symbol of ``name`` on a figure (``σ`` for sigma), else the name itself."""
    return SYMBOLS.get(name, name)


def quantity(name: str, value: float | bool) -> str:
    """``name = value unit`` as a reader writes it (``σ = 15 N m s/rad``); a flag or the wheel model
    as words (``elastic tyre``, ``rigid lateral support``)."""
    if name in FLAG_WORDS:
        return FLAG_WORDS[name][bool(value)]
    return f"{symbol(name)} = {float(value):g} {unit_text(name)}".rstrip()


def gear_changes(reference: Mapping[str, float | bool], current: Mapping[str, float | bool]) -> dict[str, float | bool]:
    """The entries of ``current`` (parameters and inputs by name) that differ from the gear's
    ``reference`` values, in the order of ``current``."""
    return {name: value for name, value in current.items() if reference.get(name) != value}


def gear_label(gear: str, changes: Mapping[str, float | bool] | None = None) -> str:
    """The gear as a title names it: the preset's name (``Table 1 castor``) or a gear file's (its name
    without the folder), then what differs from it (``Table 1 castor, σ = 15 N m s/rad, elastic tyre``)."""
    name = GEAR_NAMES.get(gear, PurePath(gear).name)
    return ", ".join([name, *(quantity(n, v) for n, v in (changes or {}).items())])
