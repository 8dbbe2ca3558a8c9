"""Castor.fmu and Chassis.fmu in a plain C host (examples/c_host/fmu_host.c) that frees the
instance, unloads the library and returns from main normally, as simulators do.

With pythonfmu's stock export layer these runs crashed at exit (heap corruption:
the slave module's globals were released once per instantiation, and the
interpreter state was used after its static destructor ran; see
src/castor/fmu/pythonfmu_export/PATCHES.md). The FMUs built here carry the
patched layer. Every run must exit with status 0, whatever the FMU's status:
after a Discard the host terminates and frees, after a Fatal it calls nothing.
"""

import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import castor
from conftest import REPO

RUNS = 20    # clean exits required of each FMU in a row (the stock layer failed most of them)


def libpython() -> pathlib.Path:
    return pathlib.Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")


pytestmark = pytest.mark.skipif(shutil.which("cc") is None or not libpython().exists() or sys.platform != "linux",
                                reason="needs a C compiler and a shared libpython on Linux")


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> pathlib.Path:
    exe = tmp_path_factory.mktemp("host") / "fmu_host"
    subprocess.run(["cc", "-O1", "-Wall", "-Werror", "-o", str(exe), str(REPO / "examples" / "c_host" / "fmu_host.c"),
                    "-ldl", "-lm"], check=True, capture_output=True)
    return exe


def _unzip(fmu: pathlib.Path, where: pathlib.Path) -> pathlib.Path:
    zipfile.ZipFile(fmu).extractall(where)
    return where


def run_host(host: pathlib.Path, fmu_dir: pathlib.Path, stop: float, step: float, outputs: str,
             *settings: str) -> tuple[subprocess.CompletedProcess, np.ndarray, str]:
    env = dict(os.environ, LD_PRELOAD=str(libpython()),
               PATH=f"{pathlib.Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    proc = subprocess.run([str(host), str(fmu_dir), str(stop), str(step), outputs, *settings], env=env,
                          capture_output=True, text=True, timeout=300)
    lines = proc.stdout.splitlines()
    end = lines[-1] if lines and lines[-1].startswith("end ") else ""
    rows = np.array([[float(x) for x in line.split()] for line in lines if not line.startswith("end ")])
    return proc, rows, end


@pytest.fixture(scope="module")
def castor_dir(castor_fmu, tmp_path_factory) -> pathlib.Path:
    return _unzip(castor_fmu, tmp_path_factory.mktemp("castor_unzipped"))


@pytest.fixture(scope="module")
def chassis_dir(chassis_fmu, tmp_path_factory) -> pathlib.Path:
    return _unzip(chassis_fmu, tmp_path_factory.mktemp("chassis_unzipped"))


def test_castor_in_the_c_host_matches_the_model(host, castor_dir):
    proc, rows, end = run_host(host, castor_dir, 0.5, 0.001, "delta,F_lat")
    assert proc.returncode == 0, proc.stderr
    assert end.startswith("end ok")
    reference = castor.simulate(castor.Parameters(), t_end=0.5)
    assert rows.shape == (501, 3)
    # printed with 17 digits; the FMU's steps end at each communication point, the in-process
    # run's do not: they agree to the integrator's tolerance (rtol 1e-9 of a 1e-2 rad signal)
    np.testing.assert_allclose(rows[:, 1], reference["delta"], rtol=0, atol=1e-10)
    # forces come from the accelerations: differences of 1e-9 in the states give ~1e-7 relative
    np.testing.assert_allclose(rows[:, 2], reference["F_lat"], rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("kind", ["castor", "chassis"])
def test_twenty_runs_free_unload_and_exit_cleanly(host, castor_dir, chassis_dir, kind):
    fmu_dir, outputs = (castor_dir, "delta") if kind == "castor" else (chassis_dir, "y")
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda _: run_host(host, fmu_dir, 0.02, 0.001, outputs), range(RUNS)))
    codes = [proc.returncode for proc, _, _ in results]
    assert codes == [0] * RUNS, [p.stderr[-500:] for p, _, _ in results if p.returncode]
    assert all(end.startswith("end ok") and rows.shape == (21, 2) for _, rows, end in results)


@pytest.mark.parametrize("kind,settings,status,message", [
    ("castor", ["sigma=-1"], "error", "sigma"),                  # refused when set: fmi2Error
    ("castor", ["rake=1.2", "trail=-3", "h_arm=0.1"], "error", "hinge above the ground"),  # at exitInit
    ("castor", ["sigma=0"], "discard", "diverged"),              # sigma = 0 diverges at t = 0.57 s
    ("castor", ["v@0.1=nan"], "error", "'v'"),                   # a NaN input during the run
    ("chassis", ["m_chassis=-1"], "fatal", "m_chassis"),         # the chassis raises: fatal
])
def test_discard_and_fatal_end_cleanly_with_the_fmus_own_message(host, castor_dir, chassis_dir, kind, settings,
                                                                  status, message):
    fmu_dir, outputs = (castor_dir, "delta") if kind == "castor" else (chassis_dir, "y")
    proc, rows, end = run_host(host, fmu_dir, 1.0, 0.001, outputs, *settings)
    assert proc.returncode == 0, proc.stderr
    assert end.startswith(f"end {status}"), (end, proc.stderr[-2000:])
    logged = [line for line in proc.stderr.splitlines() if line.startswith("log ") and not line.startswith("log ok")]
    # the category is never NULL (the host's logger dereferences it) and the FMU's reason arrives
    assert any(message in line for line in logged), proc.stderr[-2000:]
    assert all(line.split()[2] not in ("", "[host]:") for line in logged)


def test_instantiate_without_the_resources_returns_null_with_a_reason(host, castor_dir, tmp_path):
    """A resource location that lacks the slave (here: a missing folder) crashed the stock layer."""
    broken = tmp_path / "no_resources"
    shutil.copytree(castor_dir, broken)
    shutil.rmtree(broken / "resources")
    proc, rows, end = run_host(host, broken, 0.01, 0.001, "delta")
    assert proc.returncode == 0, proc.stderr
    assert end.startswith("end fatal") and len(rows) == 0
    assert "slavemodule.txt" in proc.stderr and "log fatal logStatusFatal" in proc.stderr


def test_instantiate_refuses_bad_arguments_without_crashing(castor_fmu, castor_dir, tmp_path):
    """Each of these crashed the stock layer (SIGSEGV or SIGABRT); now NULL, with a logged reason
    where a logger exists, and the host unloads and returns normally."""
    import xml.etree.ElementTree as ET
    exe = tmp_path / "instantiate_edges"
    subprocess.run(["cc", "-Wall", "-Werror", "-o", str(exe), str(REPO / "tests" / "c" / "instantiate_edges.c"),
                    "-ldl"], check=True, capture_output=True)
    guid = ET.fromstring(zipfile.ZipFile(castor_fmu).read("modelDescription.xml")).get("guid")
    env = dict(os.environ, LD_PRELOAD=str(libpython()),
               PATH=f"{pathlib.Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    proc = subprocess.run([str(exe), str(castor_dir), guid], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = dict(line.split() for line in proc.stdout.splitlines())
    assert result == {"fmu_root": "null", "missing_folder": "null", "null_location": "null", "null_name": "null",
                      "non_utf8_name": "null", "null_callbacks": "instance", "valid": "instance"}, proc.stdout
    for reason in ("slavemodule.txt", "fmuResourceLocation is NULL", "instanceName is NULL", "UTF-8"):
        assert reason in proc.stderr, (reason, proc.stderr[-2000:])
