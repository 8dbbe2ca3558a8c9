"""Castor.fmu is self-contained: it runs in a fresh venv holding only its run-time dependencies."""

import subprocess
import textwrap
import venv

import numpy
import pytest
import scipy

import fmpy

# pip-installs numpy, scipy and fmpy into a fresh venv
pytestmark = [pytest.mark.network, pytest.mark.slow]

SCRIPT = textwrap.dedent("""
    import importlib.util, sys
    assert importlib.util.find_spec("castor") is None, "the castor package must not be installed here"
    assert importlib.util.find_spec("pythonfmu") is None, "pythonfmu travels inside the FMU"
    from fmpy import simulate_fmu
    r = simulate_fmu(sys.argv[1], stop_time=0.2, output=["delta", "residual_slip"])
    assert abs(r["time"][-1] - 0.2) < 1e-9, r["time"][-1]
    print(repr(float(r["delta"][-1])), repr(float(r["residual_slip"].max())))
""")


def test_fmu_runs_in_a_fresh_venv_with_only_numpy_scipy_and_the_host(castor_fmu, tmp_path):
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    pins = [f"numpy=={numpy.__version__}", f"scipy=={scipy.__version__}", f"fmpy=={fmpy.__version__}"]
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", *pins], check=True, timeout=900,
                   capture_output=True)
    (tmp_path / "run.py").write_text(SCRIPT)
    proc = subprocess.run([str(python), str(tmp_path / "run.py"), str(castor_fmu)], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    delta, slip = map(float, proc.stdout.split())
    import castor
    reference = castor.simulate(castor.Parameters(), t_end=0.2)
    assert delta == pytest.approx(reference["delta"][-1], abs=1e-9)
    assert slip < 1e-9
