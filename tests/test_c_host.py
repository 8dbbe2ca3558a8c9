"""Castor.fmu in a host that is not Python (examples/c_host), with the documented preload and PATH."""

import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import zipfile

import numpy as np
import pytest

import castor

REPO = pathlib.Path(__file__).resolve().parents[1]


def libpython() -> pathlib.Path:
    return pathlib.Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")


@pytest.mark.skipif(shutil.which("cc") is None or not libpython().exists() or sys.platform != "linux",
                    reason="needs a C compiler and a shared libpython on Linux")
def test_c_host_runs_the_fmu_and_matches_the_model(castor_fmu, tmp_path):
    exe = tmp_path / "castor_host"
    subprocess.run(["cc", "-o", str(exe), str(REPO / "examples" / "c_host" / "castor_host.c"), "-ldl"],
                   check=True, capture_output=True)
    unzipped = tmp_path / "Castor"
    zipfile.ZipFile(castor_fmu).extractall(unzipped)
    env = dict(os.environ, LD_PRELOAD=str(libpython()),
               PATH=f"{pathlib.Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    proc = subprocess.run([str(exe), str(unzipped), "0.5", "0.001"], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = np.loadtxt(proc.stdout.splitlines())
    reference = castor.simulate(castor.Parameters(), t_end=0.5)
    assert rows.shape == (501, 3)
    np.testing.assert_allclose(rows[:, 1], reference["delta"], atol=1e-9)   # printed with 12 digits
    np.testing.assert_allclose(rows[:, 2], reference["F_lat"], rtol=1e-9, atol=1e-6)
