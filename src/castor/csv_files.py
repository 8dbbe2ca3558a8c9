"""The files the tool writes: CSV tables of plain decimal numbers and JSON metadata.

Every number is written as ``repr(float(x))``: the shortest decimal that
reads back to the same double (``float()``, the csv module, pandas and
spreadsheets all parse it), whatever numpy's scalar repr is (numpy 2 writes
``np.float64(1.5)``). Non-finite values are ``nan``, ``inf`` and ``-inf``.
"""

from __future__ import annotations

import csv
import json
import math
import pathlib
from typing import Any, Iterable, Sequence

import numpy as np

__all__ = ["number_text", "write_columns", "read_columns", "plain_json", "write_json"]


def number_text(x: Any) -> str:
    """A number as the shortest decimal text that round-trips (bools as 0/1)."""
    return repr(float(x))


def write_columns(path: str | pathlib.Path, names: Sequence[str],
                  columns: Iterable[Sequence[float] | np.ndarray]) -> pathlib.Path:
    """Write equally long numeric columns as CSV with a header row; return the path."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = [np.asarray(c, dtype=float).ravel() for c in columns]
    if len(arrays) != len(names):
        raise ValueError(f"{len(names)} column names for {len(arrays)} columns")
    if len({len(a) for a in arrays}) > 1:
        raise ValueError("columns have different lengths")
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for row in zip(*(a.tolist() for a in arrays)):
            writer.writerow([repr(x) for x in row])
    return path


def read_columns(path: str | pathlib.Path) -> dict[str, np.ndarray]:
    """The columns of a numeric CSV written by :func:`write_columns`, by header name."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        names = next(reader)
        rows = [[float(x) for x in row] for row in reader if row]
    table = np.array(rows, dtype=float).reshape(len(rows), len(names))
    return {name: table[:, i] for i, name in enumerate(names)}


def plain_json(value: Any) -> Any:
    """``value`` with numpy scalars and arrays, tuples and paths turned into plain JSON types.

    Non-finite floats become None (JSON has no NaN).
    """
    if isinstance(value, dict):
        return {str(k): plain_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain_json(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    return str(value)


def write_json(path: str | pathlib.Path, value: Any) -> pathlib.Path:
    """Write ``value`` as plain, strict JSON (see :func:`plain_json`)."""
    path = pathlib.Path(path)
    path.write_text(json.dumps(plain_json(value), indent=2, allow_nan=False) + "\n")
    return path
