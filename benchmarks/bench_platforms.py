#!/usr/bin/env python3
"""CastorNative.fmu's linux64 library against its win64 DLL (under wine), over the parameter space.

    python benchmarks/bench_platforms.py [--native build/CastorNative.fmu] [--steps 1e-4,1e-3,1e-2]
                                         [--json out.json]

For each configuration of `CONFIGURATIONS` (the rigid wheel, the tilted axis, the elastic
support with a yawing support, the elastic tyre, its saturation, dry friction, freeplay, and their
combinations) and each communication step, ``tests/c/fig4_host.c`` runs 1 s of the FMU in the
linux64 library (dlopen) and, cross-compiled with mingw-w64, in the win64 DLL under wine64. It
prints, per configuration and step, how many of the output rows differ in any bit and the largest
difference of each output relative to its largest magnitude. docs/validation.md quotes the result;
``tests/test_native_platforms.py`` asserts it over these configurations at one step.

Needs gcc-mingw-w64-x86-64 and wine64 (Debian), and a CastorNative.fmu built with binaries/win64.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
HOST = REPO / "tests" / "c" / "fig4_host.c"
MINGW = "x86_64-w64-mingw32-gcc"
COLUMNS = ["t", "delta", "delta_dot", "psi", "psi_dot", "F_lat", "F_normal", "M_A_z", "energy"]
STOP_TIME = 1.0   # s

# name -> the variables set before initialization (parameters, and inputs then held); the rest default
CONFIGURATIONS: dict[str, dict[str, float | int | bool]] = {
    "rigid wheel (Fig. 4)": {},
    "rigid wheel, tilted axis, 20 m/s": {"rake": 0.1, "trail": 0.12, "v": 20.0},
    "elastic support": {"rigid_lateral": False, "K_lateral": 2e5, "v": 20.0},
    "elastic support, yawing": {"rigid_lateral": False, "K_lateral": 2e5, "r_support": 0.2, "v": 10.0},
    "tyre": {"tyre": 1, "v": 20.0},
    "tyre, saturation": {"tyre": 1, "alpha_sat": 0.05, "kappa_tyre": 500.0, "sigma": 20.0},
    "dry friction": {"M_friction": 20.0},
    "freeplay": {"K_steer": 5e4, "freeplay": 0.01},
    "friction, freeplay, K_steer": {"K_steer": 5e4, "M_friction": 20.0, "freeplay": 0.01},
    "everything": {"tyre": 1, "alpha_sat": 0.05, "K_steer": 5e4, "M_friction": 20.0, "freeplay": 0.01,
                   "rigid_lateral": False, "K_lateral": 2e5, "r_support": 0.5, "rigid_camber": True},
}


def unpack(fmu: pathlib.Path, where: pathlib.Path) -> tuple[pathlib.Path, str, ET.Element]:
    """The FMU extracted into ``where``: (folder, GUID, model description)."""
    zipfile.ZipFile(fmu).extractall(where)
    root = ET.parse(where / "modelDescription.xml").getroot()
    return where, str(root.get("guid")), root


def wine_program() -> str | None:
    """wine64 (or wine), where installed."""
    for candidate in (shutil.which("wine64"), shutil.which("wine"), "/usr/lib/wine/wine64"):
        if candidate and os.access(candidate, os.X_OK):
            return candidate
    return None


def wine_environment(prefix: pathlib.Path) -> dict[str, str]:
    """A wine prefix of its own (created at the first start, some seconds), quiet."""
    return {"WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "HOME": str(prefix), "PATH": os.environ.get("PATH", ""),
            "WINEDLLOVERRIDES": "mscoree,mshtml="}


def build_hosts(sources: pathlib.Path, where: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    """fig4_host for Linux (dlopen) and, with mingw-w64, for Windows (static), from the FMU's headers."""
    linux, windows = where / "fig4_host", where / "fig4_host.exe"
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-I", str(sources), str(HOST)]
    cc = shutil.which("cc") or shutil.which("gcc") or "cc"
    subprocess.run([cc, *flags, "-ldl", "-o", str(linux)], check=True, capture_output=True, text=True)
    subprocess.run([MINGW, *flags, "-static", "-o", str(windows)], check=True, capture_output=True, text=True)
    return linux, windows


def settings(description: ET.Element, values: dict[str, float | int | bool], step: float) -> list[str]:
    """fig4_host's arguments: h=, n=, and rVR=/iVR=/bVR= for each variable (by its model description)."""
    variables = {v.get("name"): v for v in description.iter("ScalarVariable")}
    args = [f"h={step!r}", f"n={round(STOP_TIME / step)}"]
    for name, value in values.items():
        variable = variables[name]
        kind = next(iter(variable)).tag
        letter = {"Real": "r", "Integer": "i", "Boolean": "b"}[kind]
        text = str(int(value)) if kind != "Real" else repr(float(value))
        args.append(f"{letter}{variable.get('valueReference')}={text}")
    return args


def run_host(command: list[str], env: dict[str, str] | None = None, cwd: pathlib.Path | None = None
             ) -> tuple[list[str], np.ndarray, str]:
    """(the 'set' lines and the 'derivatives' line, the output rows, the 'end' line) of one fig4_host run."""
    proc = subprocess.run(command, capture_output=True, text=True, timeout=900, env=env, cwd=cwd)
    if proc.returncode != 0:
        raise RuntimeError(f"{command[0]} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    lines = [line.rstrip("\r") for line in proc.stdout.splitlines()]
    rows = np.array([[float(x) for x in line.split()] for line in lines if line[:1].isdigit()])
    return [line for line in lines if line.startswith(("set ", "derivatives "))], rows, lines[-1]


def compare(linux: np.ndarray, windows: np.ndarray) -> tuple[int, dict[str, float]]:
    """(rows that differ in any bit, each output's largest difference over its largest magnitude)."""
    if linux.shape != windows.shape:
        raise AssertionError(f"the runs have {linux.shape} and {windows.shape} rows")
    differing = int(np.count_nonzero(np.any(linux != windows, axis=1)))
    relative = {name: float(np.max(np.abs(linux[:, i] - windows[:, i])) / max(np.max(np.abs(linux[:, i])), 1e-300))
                for i, name in enumerate(COLUMNS) if i > 0}
    return differing, relative


class Platforms:
    """Both binaries of one CastorNative.fmu, with their hosts and a wine prefix, for repeated runs."""

    def __init__(self, fmu: pathlib.Path, work: pathlib.Path):
        wine = wine_program()
        if wine is None or shutil.which(MINGW) is None:
            raise RuntimeError(f"needs {MINGW} and wine64 (Debian: gcc-mingw-w64-x86-64 wine64)")
        self.folder, self.guid, self.description = unpack(fmu, work / "fmu")
        self.dll = self.folder / "binaries" / "win64" / "CastorNative.dll"
        if not self.dll.is_file():
            raise RuntimeError(f"{fmu} has no binaries/win64 (built without {MINGW})")
        self.linux_host, self.windows_host = build_hosts(self.folder / "sources", work)
        self.wine, self.env, self.work = wine, wine_environment(work / "wineprefix"), work

    def run(self, values: dict[str, float | int | bool], step: float
            ) -> tuple[tuple[list[str], np.ndarray, str], tuple[list[str], np.ndarray, str]]:
        """The linux64 run and the win64 run of one configuration."""
        args = settings(self.description, values, step)
        linux = run_host([str(self.linux_host), str(self.folder / "binaries" / "linux64" / "CastorNative.so"),
                          self.guid, *args], env={})
        windows_path = "Z:" + str(self.dll).replace("/", "\\")
        windows = run_host([self.wine, str(self.windows_host), windows_path, self.guid, *args], env=self.env,
                           cwd=self.work)
        return linux, windows

    def close(self) -> None:
        server = shutil.which("wineserver") or str(pathlib.Path(self.wine).with_name("wineserver"))
        if os.access(server, os.X_OK):
            subprocess.run([server, "-k"], env=self.env, capture_output=True, timeout=60)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--native", type=pathlib.Path, default=REPO / "build" / "CastorNative.fmu")
    parser.add_argument("--steps", default="1e-4,1e-3,1e-2", help="communication steps [s], comma-separated")
    parser.add_argument("--json", type=pathlib.Path)
    args = parser.parse_args(argv)
    steps = [float(s) for s in args.steps.split(",")]
    results = []
    with tempfile.TemporaryDirectory(prefix="castor_platforms_") as tmp:
        platforms = Platforms(args.native, pathlib.Path(tmp))
        try:
            print(f"{'configuration':34s} {'step':>7s}  {'status':8s} {'rows':>11s}  largest relative difference")
            for name, values in CONFIGURATIONS.items():
                for step in steps:
                    (set_l, rows_l, end_l), (set_w, rows_w, end_w) = platforms.run(values, step)
                    if set_l != set_w or end_l.split()[1] != end_w.split()[1]:
                        raise AssertionError(f"{name}, h = {step}: {set_l} {end_l} against {set_w} {end_w}")
                    differing, relative = compare(rows_l, rows_w)
                    worst = max(relative, key=lambda k: relative[k])
                    print(f"{name:34s} {step:7.0e}  {end_l.split()[1]:8s} {differing:5d}/{len(rows_l):<5d}  "
                          f"{relative[worst]:.1e} ({worst})")
                    results.append({"configuration": name, "step": step, "status": end_l.split()[1],
                                    "rows": len(rows_l), "differing_rows": differing, "relative": relative})
        finally:
            platforms.close()
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
