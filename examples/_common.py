"""Helpers shared by the examples: where the FMUs are, building them if missing."""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import sys
from collections.abc import Callable

from castor.spec.defaults import DEFAULT_CHASSIS_PATH, DEFAULT_FMU_PATH, DEFAULT_VEHICLE_PATH


def ensure_fmu(path: str | pathlib.Path | None = None, chassis: bool = False, vehicle: bool = False) -> pathlib.Path:
    """The path of Castor.fmu (or Chassis.fmu, Vehicle.fmu), built in a fresh process if it does not exist.

    A fresh process: pythonfmu imports the slave script while building, and
    an FMU must not be loaded in a process that holds an older copy of it.
    """
    default = DEFAULT_VEHICLE_PATH if vehicle else DEFAULT_CHASSIS_PATH if chassis else DEFAULT_FMU_PATH
    target = pathlib.Path(path or default)
    if not target.is_file():
        builder = "build_vehicle_fmu" if vehicle else "build_chassis_fmu" if chassis else "build_fmu"
        code = f"from castor.build.builder import {builder}; {builder}({str(target)!r})"
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return target


OUT_DIR = "out/examples"   # not the quick start's out/: the examples never overwrite its files


def select_backend(show: bool) -> None:
    """A display backend only when the plots are shown; files alone need none."""
    if not show:
        import matplotlib
        matplotlib.use("Agg")


def run_example(main: Callable[..., object], doc: str | None) -> None:
    """Command line of an example: ``--out DIR`` and ``--show`` (plots on screen as well as PNGs)."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=OUT_DIR, help=f"output folder (default {OUT_DIR})")
    parser.add_argument("--show", action="store_true", help="also show the plots on screen")
    args = parser.parse_args()
    main(args.out, args.show)
