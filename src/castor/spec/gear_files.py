"""Gear files: a castor's parameters and inputs as TOML, in the catalogue's units (docs/gear_files.md).

A gear file is a flat TOML table of catalogue names (``castor params`` lists them)::

    description = "my nose gear, drawing 12-345 rev B"   # optional text
    base = "table1"            # optional: the preset it starts from (default table1, the defaults)
    trail = 0.12               # a number, in the catalogue's unit (m)
    m_arm = "25 kg"            # or a string: the number and its unit, checked against the catalogue's
    sigma = "15 N m s/rad"     # a unit's factors apart by spaces or dots: "N.m.s/rad" is the same
    rigid_lateral = false      # a Boolean; tyre = 1 an Integer
    F_load = "2000 N"          # inputs too

A unit is never converted: one that is not the catalogue's (``"12 cm"`` for trail) is refused, as
are unknown names (with the closest names), values of the wrong type or out of the catalogue's
range, each by name and line. The presets (``--gear table1``, ``--gear somieski``) are gear files
shipped with the package (`castor.spec.presets`).
"""

from __future__ import annotations

import math
import pathlib
import re
import sys
from dataclasses import dataclass, field

from .errors import CastorError
from .variables import (INPUT_NAMES, PARAMETER_NAMES, PARAMETERS, Variable, by_name, closest_names, in_range,
                        range_text, typed_value)

if sys.version_info >= (3, 11):
    import tomllib
else:                                           # the same parser, before it joined the standard library
    import tomli as tomllib

__all__ = ["GearFile", "GearFileError", "read_gear_file", "parse_gear_text", "gear_file_text", "unit_text",
           "RESERVED_KEYS", "GEAR_FILE_SUFFIX"]

GEAR_FILE_SUFFIX = ".toml"
RESERVED_KEYS = ("description", "base")          # the keys that are no catalogue name
MAX_GEAR_FILE_BYTES = 1_000_000                  # far above any gear (a full file is ~5 kB)


class GearFileError(CastorError, ValueError):
    """A gear file that cannot be read as a gear: the message names the file, the line and the name."""


@dataclass(frozen=True)
class GearFile:
    """A gear file's contents: ``parameters`` and ``inputs`` by catalogue name, in the catalogue's units,
    on top of the preset ``base``; ``description`` its text (or '')."""

    source: str
    description: str = ""
    base: str = "table1"
    parameters: dict[str, float | bool] = field(default_factory=dict)
    inputs: dict[str, float] = field(default_factory=dict)


def unit_text(unit: str) -> str:
    """A catalogue unit as written in text: 'N.m.s/rad' as 'N m s/rad', '' for '1' and '-'."""
    return "" if unit in ("1", "-") else unit.replace(".", " ")


def _normal_unit(text: str) -> str:
    """A written unit in the catalogue's spelling: factors apart by dots ('N m s/rad' -> 'N.m.s/rad')."""
    return re.sub(r"\s*[.\s]\s*", ".", re.sub(r"\s*/\s*", "/", text.strip()))


def _line_of(lines: list[str], key: str) -> int:
    """The 1-based line where ``key`` is assigned (0 if it cannot be found: a dotted or quoted form)."""
    pattern = re.compile(rf"^\s*[\"']?{re.escape(key)}[\"']?\s*=")
    for i, line in enumerate(lines, 1):
        if pattern.match(line):
            return i
    return 0


def _value(var: Variable, raw: object, where: str) -> float | bool:
    """The value of ``var`` written as ``raw`` (a TOML number, boolean or 'NUMBER UNIT' string), checked."""
    shown = f"{var.name} = {str(raw).lower() if isinstance(raw, bool) else repr(raw)}"     # as TOML writes it
    if isinstance(raw, str):
        number, _, unit = raw.strip().partition(" ")
        if unit.strip():
            if var.is_boolean:
                raise GearFileError(f"{where}: {shown}: a Boolean takes no unit: allowed true or false")
            if _normal_unit(unit) != var.unit:
                raise GearFileError(f"{where}: {shown}: the unit '{unit.strip()}' is not {var.name}'s "
                                    f"'{unit_text(var.unit) or '1 (dimensionless)'}': values are in the catalogue's "
                                    "units and are not converted")
        raw = number        # without a unit: the number in the catalogue's unit
    elif isinstance(raw, bool) and not var.is_boolean:
        raise GearFileError(f"{where}: {shown} is invalid: {var.name} is a {var.kind}, not a Boolean")
    elif not isinstance(raw, (bool, int, float)):
        raise GearFileError(f"{where}: {shown} is invalid: allowed a number, or a string of a number and its "
                            f"unit ('{unit_text(var.unit) or '1'}')")
    try:
        value = typed_value(var, raw)
    except ValueError as exc:
        raise GearFileError(f"{where}: {exc}") from None
    if not var.is_boolean and not in_range(var, float(value)):
        raise GearFileError(f"{where}: {var.name} = {value!r} is invalid: allowed {range_text(var)}")
    return value


def parse_gear_text(text: str, source: str = "gear file") -> GearFile:
    """The gear in the TOML ``text`` (``source`` names it in errors); GearFileError, one line naming the
    file, the line and the name, for anything that is no gear (module docstring)."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise GearFileError(f"{source}: not TOML: {str(exc).splitlines()[0]}") from None
    lines = text.splitlines()
    parameters: dict[str, float | bool] = {}
    inputs: dict[str, float] = {}
    description, base = "", "table1"
    known = PARAMETER_NAMES + INPUT_NAMES
    for key, raw in table.items():
        line = _line_of(lines, key)
        where = f"{source}" + (f" line {line}" if line else "")
        if isinstance(raw, dict):
            raise GearFileError(f"{where}: [{key}] is a table: a gear file is flat, one 'NAME = VALUE' a line")
        if key in RESERVED_KEYS:
            if not isinstance(raw, str):
                raise GearFileError(f"{where}: {key} = {raw!r} is invalid: allowed a string")
            if key == "description":
                description = raw
            else:
                base = raw
            continue
        if key not in known:
            try:
                kind = by_name(key).causality
                hint = f"'{key}' is an {kind}, not a parameter or input"
            except KeyError:
                hint = f"unknown parameter or input '{key}'; {closest_names(key, known + RESERVED_KEYS)}"
            raise GearFileError(f"{where}: {hint}")
        value = _value(by_name(key), raw, where)
        if key in INPUT_NAMES:
            inputs[key] = float(value)
        else:
            parameters[key] = value
    return GearFile(source, description, base, parameters, inputs)


def read_gear_file(path: str | pathlib.Path) -> GearFile:
    """The gear in the file ``path``; GearFileError for a missing, unreadable or malformed file."""
    path = pathlib.Path(path)
    try:
        if path.stat().st_size > MAX_GEAR_FILE_BYTES:
            raise GearFileError(f"gear file {path}: {path.stat().st_size} bytes: allowed at most "
                                f"{MAX_GEAR_FILE_BYTES} (a gear file is a few kB)")
        data = path.read_bytes()
    except OSError as exc:
        raise GearFileError(f"gear file {path} cannot be read: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise GearFileError(f"gear file {path}: not UTF-8 text (TOML is)") from None
    return parse_gear_text(text, f"gear file {path}")


def _toml_value(var: Variable, value: float | bool) -> str:
    """A value as gear-file TOML: a Boolean or an Integer as itself, a Real as 'NUMBER UNIT' (repr: it
    reads back to the same float), a dimensionless Real as a bare number."""
    if var.is_boolean:
        return "true" if value else "false"
    if var.is_integer:
        return str(int(value))
    number = repr(float(value))
    if not math.isfinite(float(value)):
        raise ValueError(f"{var.name} = {value!r} is no finite number")
    unit = unit_text(var.unit)
    return f'"{number} {unit}"' if unit else number


def gear_file_text(parameters: dict[str, float | bool], inputs: dict[str, float], description: str = "",
                   every_parameter: bool = True) -> str:
    """A gear file of ``parameters`` (every catalogue parameter, the defaults where not given, unless
    ``every_parameter`` is False) and ``inputs``; `parse_gear_text` reads it back to the same values."""
    out = ["# castor gear file: values in the catalogue's units (castor params); a string holds a number and its",
           "# unit, which is checked, never converted. castor COMMAND --gear THIS_FILE runs a command on it."]
    if description:
        out.append(f"description = {_toml_string(description)}")
    for var in PARAMETERS:
        if var.name in parameters or every_parameter:
            value = parameters.get(var.name, var.start)
            assert value is not None            # every parameter has a default
            changed = "" if var.name not in parameters or parameters[var.name] == var.start else " (changed)"
            out.append(f"{var.name} = {_toml_value(var, value)}  # {var.description}{changed}")
    for name, value in inputs.items():
        var = by_name(name)
        out.append(f"{name} = {_toml_value(var, value)}  # input: {var.description}")
    return "\n".join(out) + "\n"


def _toml_string(text: str) -> str:
    """``text`` as a TOML basic string (quotes, backslashes and control characters escaped)."""
    escaped = "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}" for c in text)
    return f'"{escaped}"'
