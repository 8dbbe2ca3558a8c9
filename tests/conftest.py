"""Shared helpers of the test suite."""

from __future__ import annotations

import numpy as np
from scipy.integrate import simpson

import castor


def work_energy_terms(result: castor.SimulationResult, vy_support, M_steer) -> tuple[float, float, float]:
    """(change of energy, external work, scale) of a run sampled finely enough for Simpson.

    Power into the castor: the support's force (-F_A) times the velocity of
    its point of application (v along x, the support velocity along y,
    zd along z), the steer moment times deltad, minus sigma deltad^2.
    """
    t = result.t
    sigma = result.params.sigma
    vy = np.array([vy_support(ti) for ti in t]) if callable(vy_support) else np.full_like(t, vy_support)
    Ms = np.array([M_steer(ti) for ti in t]) if callable(M_steer) else np.full_like(t, M_steer)
    x_dot, z_dot, dd = result.qd[:, 0], result.qd[:, 2], result["delta_dot"]
    powers = [-result["F_A_x"] * x_dot, -result["F_A_y"] * vy, -result["F_A_z"] * z_dot,
              Ms * dd, -sigma * dd**2]
    works = [simpson(pw, x=t) for pw in powers]
    dE = result["energy"][-1] - result["energy"][0]
    return dE, float(sum(works)), float(sum(abs(w) for w in works))


import pathlib
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]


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


@pytest.fixture(scope="session", params=["Castor", "CastorNative"])
def any_fmu(request) -> pathlib.Path:
    """Each castor FMU in turn: Castor.fmu (pythonfmu) and CastorNative.fmu (C), which must behave alike."""
    return request.getfixturevalue("castor_fmu" if request.param == "Castor" else "native_fmu")


@pytest.fixture(scope="session")
def chassis_fmu(tmp_path_factory) -> pathlib.Path:
    """Chassis.fmu (examples/vehicle_cosim.py's second FMU), built once in a subprocess."""
    path = tmp_path_factory.mktemp("chassis") / "Chassis.fmu"
    code = f"from castor.fmu.builder import build_chassis_fmu; build_chassis_fmu({str(path)!r})"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, capture_output=True, timeout=300)
    return path


@pytest.fixture(scope="session")
def vehicle_fmu(tmp_path_factory) -> pathlib.Path:
    """Vehicle.fmu (examples/taxi_turn.py's vehicle), built once in a subprocess."""
    path = tmp_path_factory.mktemp("vehicle") / "Vehicle.fmu"
    code = f"from castor.fmu.builder import build_vehicle_fmu; build_vehicle_fmu({str(path)!r})"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, capture_output=True, timeout=300)
    return path
