"""The castor command line: worked commands and one-line errors."""

import csv
import subprocess
import sys

import pytest

from castor.cli import main


def test_sweep_eig_writes_csv_and_metadata(tmp_path):
    out = tmp_path / "s.csv"
    assert main(["sweep", "--param", "sigma", "--values", "30,60", "--speeds", "5:40:8", "--method", "eig",
                 "--out", str(out), "--quiet"]) == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 16 and list(rows[0]) == ["v", "parameter", "value", "method", "omega_s", "zeta",
                                                 "omega_n", "ok", "reason"]
    assert out.with_suffix(".json").exists()


def test_simulate_and_figure_through_the_fmu(castor_fmu, tmp_path):
    out = tmp_path / "run.csv"
    assert main(["simulate", "--fmu", str(castor_fmu), "--set", "sigma=60", "--set", "v=30",
                 "--stop-time", "0.2", "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "delta" in header and len(out.read_text().splitlines()) == 202
    fig = tmp_path / "f4.csv"
    assert main(["figure", "4", "--fmu", str(castor_fmu), "--out", str(fig), "--plot",
                 str(tmp_path / "f4.png")]) == 0
    assert (tmp_path / "f4.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv,message", [
    (["sweep", "--param", "stiffness", "--values", "1", "--out", "x.csv"], "unknown parameter 'stiffness'"),
    (["sweep", "--param", "sigma", "--values", "1", "--speeds", "0:40", "--out", "x.csv"], "malformed"),
    (["sweep", "--param", "sigma", "--values", "a,b", "--out", "x.csv"], "malformed"),
    (["simulate", "--set", "bogus=1", "--out", "x.csv"], "unknown parameter or input 'bogus'"),
    (["simulate", "--set", "m_arm=-1", "--out", "x.csv"], "'m_arm'"),
    (["simulate", "--fmu", "/nonexistent/Castor.fmu", "--out", "x.csv"], "Castor.fmu not found"),
    (["figure", "14", "--out", "x.csv"], "figure 14 is invalid"),
])
def test_bad_input_exits_nonzero_with_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_castor_build_with_defaults_writes_build_castor_fmu(tmp_path):
    """The bare 'castor build' of the quick start, in a fresh process (building imports the slave)."""
    import pathlib
    script = pathlib.Path(sys.executable).with_name("castor")
    fmu = tmp_path / "Castor.fmu"
    proc = subprocess.run([str(script), "build", "--out", str(fmu)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert fmu.is_file() and proc.stdout.strip().endswith("Castor.fmu")
    code = ("import argparse, castor.cli as c, castor.fmu.builder as b; "
            "b.build_fmu = lambda dest, compile_kernel: dest; "
            "c.cmd_build(argparse.Namespace(out=None, no_kernel=False, chassis=False))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("build/Castor.fmu"), proc.stderr


def test_console_script_is_installed_and_helps():
    """The installed 'castor' entry point (next to this Python), not python -m."""
    import pathlib
    script = pathlib.Path(sys.executable).with_name("castor")
    assert script.is_file(), f"no console script at {script}"
    proc = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "castor figure 6" in proc.stdout
