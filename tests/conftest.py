"""Session fixtures of the test suite: each FMU built once, in a subprocess (plain helpers: helpers.py)."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import pytest

from helpers import REPO


@pytest.fixture(scope="session")
def castor_fmu(tmp_path_factory) -> pathlib.Path:
    """Castor.fmu built once per test session, in a subprocess.

    pythonfmu imports the slave script while building; loading an FMU in
    the process that built it would reuse those module objects, so the
    build runs in a fresh interpreter.
    """
    path = tmp_path_factory.mktemp("fmu") / "Castor.fmu"
    subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--out", str(path)], check=True,
                   cwd=REPO, capture_output=True, text=True, timeout=300)
    return path


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory) -> pathlib.Path:
    """CastorNative.fmu (the self-contained C build), built once per test session in a subprocess."""
    path = tmp_path_factory.mktemp("native") / "CastorNative.fmu"
    subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--native", "--out", str(path)], check=True,
                   cwd=REPO, capture_output=True, text=True, timeout=300)
    return path


@pytest.fixture(scope="session")
def native3_fmu(tmp_path_factory) -> pathlib.Path:
    """CastorNative3.fmu (the FMI 3.0 build of the same component), built once per test session in a subprocess."""
    path = tmp_path_factory.mktemp("native3") / "CastorNative3.fmu"
    code = f"from castor.build.builder import build_native_fmu3; build_native_fmu3({str(path)!r})"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, capture_output=True, timeout=300)
    return path


@pytest.fixture(scope="session", params=["Castor", "CastorNative"])
def any_fmu(request) -> pathlib.Path:
    """Each castor FMU in turn: Castor.fmu (pythonfmu) and CastorNative.fmu (C), which must behave alike."""
    return request.getfixturevalue("castor_fmu" if request.param == "Castor" else "native_fmu")


@pytest.fixture(scope="session")
def chassis_fmu(tmp_path_factory) -> pathlib.Path:
    """Chassis.fmu (examples/vehicle_cosim.py's second FMU), built once in a subprocess."""
    path = tmp_path_factory.mktemp("chassis") / "Chassis.fmu"
    code = f"from castor.build.builder import build_chassis_fmu; build_chassis_fmu({str(path)!r})"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, capture_output=True, timeout=300)
    return path


@pytest.fixture(scope="session")
def vehicle_fmu(tmp_path_factory) -> pathlib.Path:
    """Vehicle.fmu (examples/taxi_turn.py's vehicle), built once in a subprocess."""
    path = tmp_path_factory.mktemp("vehicle") / "Vehicle.fmu"
    code = f"from castor.build.builder import build_vehicle_fmu; build_vehicle_fmu({str(path)!r})"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, capture_output=True, timeout=300)
    return path


@pytest.fixture(scope="session")
def vehicle_native_fmu(tmp_path_factory) -> pathlib.Path:
    """VehicleNative.fmu (Vehicle.fmu's vehicle in C), built once in a subprocess (its model description
    comes from pythonfmu's builder, which imports the slave script)."""
    path = tmp_path_factory.mktemp("vehicle_native") / "VehicleNative.fmu"
    code = f"from castor.build.builder import build_vehicle_native_fmu; build_vehicle_native_fmu({str(path)!r})"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, capture_output=True, timeout=300)
    return path
