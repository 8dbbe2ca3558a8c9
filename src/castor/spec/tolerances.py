"""Tolerance files: how a gear's parameters spread across a fleet, as TOML (docs/robustness.md).

One table per toleranced parameter, named by its catalogue name, and optionally a correlation::

    description = "drawing 12-345 rev B"      # optional text

    [sigma]                      # steer damping [N m s/rad]
    distribution = "normal"      # normal: mean (default: the gear's value) and sd, truncated to the
    sd = 4.0                     #   catalogue's range of sigma
    # mean = 30.0

    [trail]                      # [m]
    distribution = "uniform"     # uniform: low and high, inside the catalogue's range
    low = 0.095
    high = "0.105 m"             # a string holds a number and its unit, checked, never converted

    [correlation]                # optional: a Gaussian copula of these parameters' ranks
    parameters = ["sigma", "trail"]
    matrix = [[1.0, 0.3],
              [0.3, 1.0]]

A zero sd (or low = high) holds the parameter at that value. Unknown names (with the closest ones),
inputs, switches, a distribution other than normal or uniform, a missing or negative sd, bounds
outside the catalogue's range or in the wrong order, and a correlation matrix that is not
symmetric, has no unit diagonal or is not positive definite are refused, each by name and line.
"""

from __future__ import annotations

import math
import pathlib
import sys
from dataclasses import dataclass, field

from .errors import CastorError
from .gear_files import _line_of, _normal_unit
from .variables import INPUT_NAMES, PARAMETER_NAMES, Variable, by_name, closest_names, in_range, range_text

if sys.version_info >= (3, 11):
    import tomllib
else:                                           # the same parser, before it joined the standard library
    import tomli as tomllib

__all__ = ["Tolerance", "Tolerances", "ToleranceFileError", "read_tolerance_file", "parse_tolerance_text",
           "DISTRIBUTIONS", "MAX_TOLERANCE_FILE_BYTES"]

DISTRIBUTIONS = ("normal", "uniform")
MAX_TOLERANCE_FILE_BYTES = 1_000_000
_KEYS = {"normal": ("distribution", "mean", "sd"), "uniform": ("distribution", "low", "high")}


class ToleranceFileError(CastorError, ValueError):
    """A tolerance file that cannot be read: the message names the file, the line and the parameter."""


@dataclass(frozen=True)
class Tolerance:
    """One parameter's spread, in its catalogue unit: normal(``mean``, ``sd``) truncated to the catalogue's
    range (``mean`` None: the gear's value), or uniform on [``low``, ``high``]."""

    name: str
    distribution: str
    sd: float = 0.0
    mean: float | None = None
    low: float | None = None
    high: float | None = None

    @property
    def fixed(self) -> bool:
        """True when the parameter does not spread (sd 0, or low = high)."""
        return self.sd == 0.0 if self.distribution == "normal" else self.low == self.high


@dataclass(frozen=True)
class Tolerances:
    """A tolerance file's contents: the tolerances in the file's order and the correlation matrix of
    ``correlated`` (the identity when none is given)."""

    source: str
    tolerances: tuple[Tolerance, ...]
    correlated: tuple[str, ...] = ()
    correlation: tuple[tuple[float, ...], ...] = ()
    description: str = ""
    names: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(t.name for t in self.tolerances))


def _number(var: Variable, raw: object, key: str, where: str) -> float:
    """A number of ``var``'s unit: a TOML number or 'NUMBER UNIT' with the catalogue's unit."""
    if isinstance(raw, bool) or not isinstance(raw, (int, float, str)):
        raise ToleranceFileError(f"{where}: [{var.name}] {key} = {raw!r} is invalid: allowed a number")
    if isinstance(raw, str):
        number, _, unit = raw.strip().partition(" ")
        if unit.strip() and _normal_unit(unit) != var.unit:
            raise ToleranceFileError(f"{where}: [{var.name}] {key} = {raw!r}: the unit '{unit.strip()}' is not "
                                     f"{var.name}'s '{var.unit.replace('.', ' ')}': values are not converted")
        try:
            value = float(number)
        except ValueError:
            raise ToleranceFileError(f"{where}: [{var.name}] {key} = {raw!r} is invalid: allowed a number") from None
    else:
        value = float(raw)
    if not math.isfinite(value):
        raise ToleranceFileError(f"{where}: [{var.name}] {key} = {raw!r} is invalid: allowed a finite number")
    return value


def _tolerance(name: str, table: dict, where: str) -> Tolerance:
    var = by_name(name)
    if var.kind != "Real":
        raise ToleranceFileError(f"{where}: [{name}] is a switch ({var.kind}): allowed a real parameter")
    distribution = table.get("distribution")
    if distribution not in DISTRIBUTIONS:
        raise ToleranceFileError(f"{where}: [{name}] distribution = {distribution!r} is invalid: allowed "
                                 f"{' or '.join(repr(d) for d in DISTRIBUTIONS)}")
    extra = sorted(set(table) - set(_KEYS[distribution]))
    if extra:
        raise ToleranceFileError(f"{where}: [{name}] {extra[0]}: not a key of a {distribution} tolerance: allowed "
                                 f"{', '.join(_KEYS[distribution])}")
    if distribution == "normal":
        if "sd" not in table:
            raise ToleranceFileError(f"{where}: [{name}] a normal tolerance needs sd (its standard deviation, "
                                     f"{var.unit.replace('.', ' ')})")
        sd = _number(var, table["sd"], "sd", where)
        if sd < 0:
            raise ToleranceFileError(f"{where}: [{name}] sd = {sd:g} is invalid: allowed sd >= 0")
        mean = _number(var, table["mean"], "mean", where) if "mean" in table else None
        if mean is not None and not in_range(var, mean):
            raise ToleranceFileError(f"{where}: [{name}] mean = {mean:g} is invalid: allowed {range_text(var)}")
        return Tolerance(name, distribution, sd=sd, mean=mean)
    for key in ("low", "high"):
        if key not in table:
            raise ToleranceFileError(f"{where}: [{name}] a uniform tolerance needs low and high")
    low, high = (_number(var, table[k], k, where) for k in ("low", "high"))
    for key, value in (("low", low), ("high", high)):
        if not in_range(var, value):
            raise ToleranceFileError(f"{where}: [{name}] {key} = {value:g} is invalid: allowed {range_text(var)}")
    if low > high:
        raise ToleranceFileError(f"{where}: [{name}] low = {low:g} > high = {high:g}: allowed low <= high")
    return Tolerance(name, distribution, low=low, high=high)


def _correlation(table: object, names: list[str], where: str) -> tuple[tuple[str, ...], tuple[tuple[float, ...], ...]]:
    if not isinstance(table, dict) or set(table) != {"parameters", "matrix"}:
        raise ToleranceFileError(f"{where}: [correlation] is invalid: allowed the keys parameters (a list of "
                                 "toleranced names) and matrix (their correlation matrix)")
    params, matrix = table["parameters"], table["matrix"]
    if not isinstance(params, list) or not all(isinstance(p, str) for p in params) or len(params) < 2:
        raise ToleranceFileError(f"{where}: [correlation] parameters = {params!r} is invalid: allowed a list of at "
                                 "least two toleranced parameters")
    for p in params:
        if p not in names:
            raise ToleranceFileError(f"{where}: [correlation] {p!r} has no tolerance: allowed the toleranced "
                                     f"parameters ({', '.join(names)})")
    if len(set(params)) != len(params):
        raise ToleranceFileError(f"{where}: [correlation] parameters names one twice: allowed each once")
    n = len(params)
    if (not isinstance(matrix, list) or len(matrix) != n
            or not all(isinstance(r, list) and len(r) == n for r in matrix)
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for r in matrix for x in r)):
        raise ToleranceFileError(f"{where}: [correlation] matrix is invalid: allowed {n} rows of {n} numbers")
    m = [[float(x) for x in r] for r in matrix]
    for i in range(n):
        if m[i][i] != 1.0:
            raise ToleranceFileError(f"{where}: [correlation] matrix[{i}][{i}] = {m[i][i]:g}: allowed 1 on the "
                                     "diagonal")
        for j in range(n):
            if m[i][j] != m[j][i] or not -1.0 < m[i][j] < 1.0 and i != j:
                raise ToleranceFileError(f"{where}: [correlation] matrix[{i}][{j}] = {m[i][j]:g} is invalid: allowed "
                                         "a symmetric matrix, -1 < entries < 1 off the diagonal")
    if not _positive_definite(m):
        raise ToleranceFileError(f"{where}: [correlation] matrix is not positive definite: allowed a correlation "
                                 "matrix (its Cholesky factor is the copula's)")
    return tuple(params), tuple(tuple(r) for r in m)


def _positive_definite(m: list[list[float]]) -> bool:
    """Whether the symmetric ``m`` has a Cholesky factor (every pivot > 0); plain Python, this layer has no numpy."""
    n = len(m)
    low = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = m[i][j] - sum(low[i][k] * low[j][k] for k in range(j))
            if i == j:
                if not s > 1e-12:
                    return False
                low[i][i] = math.sqrt(s)
            else:
                low[i][j] = s / low[j][j]
    return True


def parse_tolerance_text(text: str, source: str = "tolerance file") -> Tolerances:
    """The tolerances in the TOML ``text``; ToleranceFileError, one line naming the file, the line and
    the parameter, for anything else (module docstring)."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ToleranceFileError(f"{source}: not TOML: {str(exc).splitlines()[0]}") from None
    lines = text.splitlines()
    tolerances, description = [], ""
    correlation: object = None
    for key, raw in table.items():
        line = _line_of(lines, key) or next((i for i, s in enumerate(lines, 1) if s.strip() == f"[{key}]"), 0)
        where = source + (f" line {line}" if line else "")
        if key == "description":
            if not isinstance(raw, str):
                raise ToleranceFileError(f"{where}: description = {raw!r} is invalid: allowed a string")
            description = raw
        elif key == "correlation":
            correlation = (raw, where)
        elif key in INPUT_NAMES or key == "v":
            raise ToleranceFileError(f"{where}: [{key}] is an input, not a parameter: allowed parameters (hold the "
                                     "inputs with --set or the gear file)")
        elif key not in PARAMETER_NAMES:
            raise ToleranceFileError(f"{where}: unknown parameter '{key}'; "
                                     f"{closest_names(key, PARAMETER_NAMES + ('description', 'correlation'))}")
        elif not isinstance(raw, dict):
            raise ToleranceFileError(f"{where}: {key} = {raw!r}: a tolerance is a table: [{key}] with its "
                                     "distribution on the lines below")
        else:
            tolerances.append(_tolerance(key, raw, where))
    if not tolerances:
        raise ToleranceFileError(f"{source}: no tolerance: allowed one [NAME] table per toleranced parameter")
    names = [t.name for t in tolerances]
    correlated: tuple[str, ...] = ()
    matrix: tuple[tuple[float, ...], ...] = ()
    if correlation is not None:
        raw, where = correlation  # type: ignore[misc]
        correlated, matrix = _correlation(raw, names, where)
    return Tolerances(source, tuple(tolerances), correlated, matrix, description)


def read_tolerance_file(path: str | pathlib.Path) -> Tolerances:
    """The tolerances in the file ``path``; ToleranceFileError for a missing, unreadable or malformed file."""
    path = pathlib.Path(path)
    try:
        if path.stat().st_size > MAX_TOLERANCE_FILE_BYTES:
            raise ToleranceFileError(f"tolerance file {path}: {path.stat().st_size} bytes: allowed at most "
                                     f"{MAX_TOLERANCE_FILE_BYTES}")
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ToleranceFileError(f"tolerance file {path} cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ToleranceFileError(f"tolerance file {path}: not UTF-8 text (TOML is)") from None
    return parse_tolerance_text(text, f"tolerance file {path}")
