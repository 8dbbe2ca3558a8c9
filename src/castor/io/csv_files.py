"""The files the tool writes: CSV tables of plain decimal numbers and JSON metadata.

Every file is written whole or not at all: to a temporary name in the same
folder, then renamed over the target (`replaced_atomically`), so an
interrupt or a full disk never leaves a half-written file. An output path
can be checked before any work is done (`check_output_path`).

Every number is written as ``repr(float(x))``: the shortest decimal that
reads back to the same double (``float()``, the csv module, pandas and
spreadsheets all parse it), whatever numpy's scalar repr is (numpy 2 writes
``np.float64(1.5)``). Non-finite values are ``nan``, ``inf`` and ``-inf``.
Tables of numbers only are `write_columns`; tables of records with text
and flags too (a sweep's rows, a bifurcation diagram's) are `write_rows`.

(Formerly ``castor.io.csv_files``, which still re-exports these names.)
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import pathlib
import secrets
from collections.abc import Iterable, Iterator, Sequence
from typing import IO, Any

import numpy as np

__all__ = ["number_text", "cell_text", "write_columns", "write_rows", "read_columns", "plain_json", "write_json",
           "OutputError", "check_output_path", "replaced_atomically"]


class OutputError(OSError):
    """An output file cannot be written there (a folder, a device, no permission, a full disk)."""


def _temporary_name(path: pathlib.Path) -> pathlib.Path:
    """A hidden, unique name beside ``path`` (same folder: the rename stays on one file system)."""
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.part")


def check_output_path(path: str | pathlib.Path, option: str = "output",
                      suffixes: Sequence[str] | None = None) -> pathlib.Path:
    """``path`` if a file can be written there; else OutputError in one line naming ``option``.

    Checked without side effects, before any work: the path is no folder and no device, its
    suffix is one of ``suffixes`` (e.g. (".csv",); case-insensitive), and a file can be created in
    its folder or, for folders still to be made, in the nearest existing one (a probe file,
    removed at once: the only reliable test, permissions say nothing for root or on /sys).
    """
    p = pathlib.Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise OutputError(f"{option} {str(path)!r} is invalid: allowed a file name")
    if str(path) == "-":
        raise OutputError(f"{option} - is invalid: allowed a file name (castor writes files, not standard output)")
    if p.is_dir():
        raise OutputError(f"{option} {path} is a folder: allowed a file name")
    if p.exists() and not p.is_file():
        raise OutputError(f"{option} {path} is not a regular file (a device, a socket or a pipe): "
                          "allowed a file name")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        listed = " or ".join(suffixes) if len(suffixes) <= 3 else ", ".join(
            s for s in (".png", ".pdf", ".svg") if s in suffixes) + f" ... ({len(suffixes)} kinds)"
        raise OutputError(f"{option} {path} is invalid: allowed a {listed} file (here {p.suffix or 'no suffix'})")
    folder = p.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise OutputError(f"{option} {path} cannot be written: {folder} is not a folder")
    probe = _temporary_name(folder / p.name)
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:
        raise OutputError(f"{option} {path} cannot be written: {exc.strerror} in {folder}") from None
    os.close(fd)
    os.unlink(probe)
    return p


@contextlib.contextmanager
def replaced_atomically(path: str | pathlib.Path, mode: str = "w", newline: str | None = "") -> Iterator[IO]:
    """A file object to write ``path`` through: written under a temporary name in the same folder
    and renamed over ``path`` when the block ends without an exception (os.replace is atomic on
    POSIX and Windows); on any exception, KeyboardInterrupt included, the temporary is removed and
    ``path`` is left as it was. OutputError if the folder cannot take the file."""
    path = pathlib.Path(path)
    if path.exists() and not path.is_file():
        raise OutputError(f"{path} is not a regular file: refusing to replace it")
    tmp = _temporary_name(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)   # the umask applies, as for open()
    except OSError as exc:
        raise OutputError(f"{path} cannot be written: {exc.strerror}") from None
    try:
        kwargs: dict[str, Any] = {} if "b" in mode else {"newline": newline, "encoding": "utf-8"}
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path} could not be written: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def number_text(x: Any) -> str:
    """A number as the shortest decimal text that round-trips (a bool as 1.0 or 0.0)."""
    return repr(float(x))


def cell_text(x: Any) -> str:
    """One cell of a record table: text as it is, a flag as True or False, a number as
    `number_text` (an integer too: ``3.0``)."""
    if isinstance(x, str):
        return x
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    return number_text(x)


def write_columns(path: str | pathlib.Path, names: Sequence[str],
                  columns: Iterable[Sequence[float] | np.ndarray]) -> pathlib.Path:
    """Write equally long numeric columns as CSV with a header row; return the path."""
    path = pathlib.Path(path)
    arrays = [np.asarray(c, dtype=float).ravel() for c in columns]
    if len(arrays) != len(names):
        raise ValueError(f"{len(names)} column names for {len(arrays)} columns")
    if len({len(a) for a in arrays}) > 1:
        raise ValueError("columns have different lengths")
    with replaced_atomically(path) as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for row in zip(*(a.tolist() for a in arrays)):
            writer.writerow([repr(x) for x in row])
    return path


def write_rows(path: str | pathlib.Path, names: Sequence[str], rows: Iterable[Sequence[Any]]) -> pathlib.Path:
    """Write records as CSV with a header row, each cell as `cell_text`; return the path.

    Written whole or not at all (`replaced_atomically`); ValueError for a row whose length
    is not that of ``names`` (the file is then left as it was).
    """
    path = pathlib.Path(path)
    with replaced_atomically(path) as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for row in rows:
            if len(row) != len(names):
                raise ValueError(f"a row of {len(row)} cells for {len(names)} column names")
            writer.writerow([cell_text(x) for x in row])
    return path


def read_columns(path: str | pathlib.Path) -> dict[str, np.ndarray]:
    """The columns of a numeric CSV written by `write_columns`, by header name."""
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
    """Write ``value`` as plain, strict JSON (see `plain_json`)."""
    path = pathlib.Path(path)
    text = json.dumps(plain_json(value), indent=2, allow_nan=False) + "\n"
    with replaced_atomically(path) as f:
        f.write(text)
    return path
