"""Helpers shared by the examples: where the FMUs are, building them if missing."""

from __future__ import annotations

import pathlib
import subprocess
import sys

from castor.fmu.builder import DEFAULT_CHASSIS_PATH, DEFAULT_FMU_PATH


def ensure_fmu(path: str | pathlib.Path | None = None, chassis: bool = False) -> pathlib.Path:
    """The path of Castor.fmu (or Chassis.fmu), built in a fresh process if it does not exist.

    A fresh process: pythonfmu imports the slave script while building, and
    an FMU must not be loaded in a process that holds an older copy of it.
    """
    target = pathlib.Path(path or (DEFAULT_CHASSIS_PATH if chassis else DEFAULT_FMU_PATH))
    if not target.is_file():
        builder = "build_chassis_fmu" if chassis else "build_fmu"
        code = f"from castor.fmu.builder import {builder}; {builder}({str(target)!r})"
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return target
