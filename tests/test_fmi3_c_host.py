"""CastorNative3.fmu in a plain FMI 3.0 C host (tests/c/fmi3_host.c: dlopen, the standard's headers,
nothing else) with an empty environment (env -i) and under valgrind, in co-simulation and Model
Exchange (the host's own Runge-Kutta integrator); its co-simulation numbers are the FMI 2.0 FMU's in
the FMI 2.0 host (examples/c_host/fmu_host.c), bit for bit."""

from __future__ import annotations

import pathlib
import re
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from castor.native.library import CSRC
from helpers import REPO
from test_c_host import FIG4, REAL_OUTPUTS, parse_rows, run_empty_env

# compiles and runs C hosts (valgrind, env -i): c_host, and slow
pytestmark = [pytest.mark.skipif(shutil.which("cc") is None or sys.platform != "linux",
                                reason="needs a C compiler on Linux"), pytest.mark.c_host, pytest.mark.slow]


def _compile(source: pathlib.Path, exe: pathlib.Path) -> pathlib.Path:
    proc = subprocess.run(["cc", "-std=c99", "-O1", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-I", str(CSRC),
                           "-o", str(exe), str(source), "-ldl"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return exe


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> tuple[pathlib.Path, pathlib.Path]:
    """(the FMI 3.0 host, the FMI 2.0 example host)."""
    where = tmp_path_factory.mktemp("hosts3")
    return (_compile(REPO / "tests" / "c" / "fmi3_host.c", where / "fmi3_host"),
            _compile(REPO / "examples" / "c_host" / "fmu_host.c", where / "fmu_host"))


@pytest.fixture(scope="module")
def dirs(native_fmu, native3_fmu, tmp_path_factory) -> tuple[pathlib.Path, pathlib.Path]:
    """(CastorNative3.fmu, CastorNative.fmu), unzipped."""
    where = tmp_path_factory.mktemp("unzipped3")
    zipfile.ZipFile(native3_fmu).extractall(where / "three")
    zipfile.ZipFile(native_fmu).extractall(where / "two")
    return where / "three", where / "two"


def test_fmi3_in_a_c_host_with_an_empty_environment_equals_fmi2(hosts, dirs):
    """The Fig. 4 case (1 s in steps of 1 ms) under env -i: exit 0, end ok at t = 1 s, nothing logged,
    1001 rows; every Real output at every point the FMI 2.0 FMU's double in its own host, and the
    same again with an FMU-state round trip (get, serialize, free, deserialize, set) at 0.5 s."""
    (host3, host2), (three, two) = hosts, dirs
    proc = run_empty_env(host3, three, *FIG4, ",".join(REAL_OUTPUTS))
    rows, end = parse_rows(proc.stdout)
    assert proc.returncode == 0 and end == "end ok t=1.000000000" and proc.stderr == "", proc.stderr[-2000:]
    assert rows.shape == (1001, 1 + len(REAL_OUTPUTS))
    proc2 = run_empty_env(host2, two, *FIG4, ",".join(REAL_OUTPUTS))
    rows2, end2 = parse_rows(proc2.stdout)
    assert proc2.returncode == 0 and end2 == end, proc2.stderr[-2000:]
    different = [name for i, name in enumerate(REAL_OUTPUTS) if not np.array_equal(rows[:, 1 + i], rows2[:, 1 + i])]
    assert not different, different
    proc = run_empty_env(host3, three, *FIG4, ",".join(REAL_OUTPUTS), "state@0.5")
    again, end = parse_rows(proc.stdout)
    assert proc.returncode == 0 and end == "end ok t=1.000000000", proc.stderr[-2000:]
    assert re.fullmatch(r"state round trip at t=0\.500000000: \d+ bytes\n", proc.stderr), proc.stderr
    assert np.array_equal(again, rows)


def test_fmi3_model_exchange_in_a_c_host_agrees_with_co_simulation(hosts, dirs):
    """The Fig. 4 case through Model Exchange under env -i, the host integrating with the classical
    Runge-Kutta method at 2 and 4 steps per millisecond: exit 0, nothing logged, and its distance to the
    co-simulation run (DOP853 inside the FMU) is RK4's error: below 1e-7 of each signal's largest
    magnitude at 4 steps (measured 3e-9) and more than 8x smaller than at 2 (fourth order: 16x; measured
    12x, the co-simulation run's own error a floor)."""
    (host3, _), (three, _) = hosts, dirs
    outputs = ("delta", "F_A_y")
    cs, _ = parse_rows(run_empty_env(host3, three, *FIG4, ",".join(outputs)).stdout)
    errors = []
    for per_interval in (2, 4):
        proc = run_empty_env(host3, three, *FIG4, ",".join(outputs), f"me={per_interval}")
        rows, end = parse_rows(proc.stdout)
        assert proc.returncode == 0 and end == "end ok t=1.000000000" and proc.stderr == "", proc.stderr[-2000:]
        assert rows.shape == cs.shape == (1001, 3)
        np.testing.assert_array_equal(rows[:, 0], cs[:, 0])
        errors.append(max(float(np.max(np.abs(rows[:, i] - cs[:, i])) / np.max(np.abs(cs[:, i]))) for i in (1, 2)))
    assert errors[1] < 1e-7 and errors[0] > 8 * errors[1], errors


def _memcheck(host: pathlib.Path, fmu_dir: pathlib.Path, *args: str) -> subprocess.CompletedProcess:
    """The host under valgrind's memcheck (empty environment), asserted clean: exit 0, "ERROR SUMMARY: 0
    errors", 0 bytes definitely lost."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed (CI installs it with apt)")
    wrapper = (valgrind, "--error-exitcode=97", "--leak-check=full", "--show-leak-kinds=definite",
               "--errors-for-leak-kinds=definite")
    proc = run_empty_env(host, fmu_dir, *args, wrapper=wrapper)
    assert proc.returncode == 0, proc.stderr[-3000:]
    errors = re.search(r"ERROR SUMMARY: (\d+) errors", proc.stderr)
    assert errors and errors.group(1) == "0", proc.stderr[-3000:]
    lost = re.search(r"definitely lost: ([\d,]+) bytes", proc.stderr)
    assert (lost and lost.group(1) == "0") or "All heap blocks were freed" in proc.stderr, proc.stderr[-3000:]
    return proc


def test_fmi3_under_valgrind_has_no_errors_and_no_leaks(hosts, dirs):
    """Memcheck over the whole life cycle of both interfaces, an FMU-state round trip in each: co-simulation
    gives the same numbers as without valgrind; Model Exchange with the steer spring's freeplay passes
    the band's edges (events handled in event mode) on either side of the round trip."""
    (host3, _), (three, _) = hosts, dirs
    args = ("0.1", "0.001", "delta,F_lat", "sigma=45", "state@0.05")
    proc = _memcheck(host3, three, *args)
    rows, end = parse_rows(proc.stdout)
    plain, _ = parse_rows(run_empty_env(host3, three, *args).stdout)
    assert end == "end ok t=0.100000000" and rows.shape == (101, 3)
    np.testing.assert_array_equal(rows, plain)
    proc = _memcheck(host3, three, "0.05", "0.001", "delta", "K_steer=2000", "freeplay=0.01", "delta_dot_0=1", "me=2",
                     "state@0.02")
    rows, end = parse_rows(proc.stdout)
    assert end == "end ok t=0.050000000" and rows.shape == (51, 2)
    events = [float(t) for t in re.findall(r"^event at t=([\d.]+)$", proc.stderr, re.M)]
    assert len(events) >= 2 and min(events) < 0.02 < max(events), proc.stderr[-2000:]


def test_the_fmi3_binary_exports_fmi3_only_and_needs_no_python(dirs):
    """The FMI 3.0 API and nothing else is exported (the component stays internal), and the binary needs
    libc and libm only: what makes env -i enough."""
    binary = dirs[0] / "binaries" / "x86_64-linux" / "CastorNative3.so"
    exported = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True,
                              check=True).stdout
    names = {line.split()[-1] for line in exported.splitlines() if line.strip()}
    assert names and all(n.startswith("fmi3") for n in names), sorted(n for n in names if not n.startswith("fmi3"))
    if shutil.which("readelf"):
        needed = re.findall(r"\(NEEDED\).*\[(.+)\]", subprocess.run(["readelf", "-d", str(binary)],
                                                                   capture_output=True, text=True).stdout)
        assert set(needed) <= {"libc.so.6", "libm.so.6"}, needed

