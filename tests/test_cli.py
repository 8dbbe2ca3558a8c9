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
    # a plot's name as the CSV --out (it wrote CSV text into x.png)
    (["simulate", "--out", "x.png"], "--out x.png is a plot's name: allowed a CSV file"),
    (["limit-cycle", "--range", "5:80", "--out", "lc.PDF"], "--out lc.PDF is a plot's name"),
    # a step longer than the run (it ran one 1 s step)
    (["simulate", "--step", "2", "--stop-time", "1", "--out", "x.csv"], "--step 2 is longer than --stop-time 1"),
    # the speed is --speeds, not a parameter (it suggested 'rake, friction_rate')
    (["sweep", "--param", "v", "--values", "1", "--out", "x.csv"], "the speed is no parameter of a sweep; "
                                                                    "give the speeds with --speeds"),
])
def test_bad_input_exits_nonzero_with_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("argv,command", [
    (["figure", "6", "--sigma", "10", "--out", "x.csv"], "castor figure"),
    (["sweep", "--param", "sigma", "--values", "1", "--out", "x.csv", "--bogus"], "castor sweep"),
])
def test_an_unrecognized_argument_points_at_its_subcommands_help(argv, command, capsys):
    """argparse reports an unknown option from the top-level parser: the hint named 'castor -h', whose
    help lists no option of the subcommand."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f"{command}: error: unrecognized arguments: "), err
    assert err.endswith(f"(see {command} -h)"), err


def test_castor_report_writes_to_out_unless_told(monkeypatch):
    """castor report's default is ./out/reproduction.md (it overwrote the checkout's docs/reproduction.md);
    --out docs/reproduction.md, the generator docs/development.md names, still writes there."""
    import sys
    import types
    calls = []
    fake = types.ModuleType("castor.analysis.report")
    fake.main = lambda argv: calls.append(argv) or 0            # the report itself: tests/test_report.py
    monkeypatch.setitem(sys.modules, "castor.analysis.report", fake)
    assert main(["report", "--quiet"]) == 0 and main(["report", "--out", "docs/reproduction.md", "--quiet"]) == 0
    assert [argv[:2] for argv in calls] == [["--out", "out/reproduction.md"], ["--out", "docs/reproduction.md"]]


def test_castor_build_with_defaults_writes_build_castor_fmu(tmp_path):
    """The bare 'castor build' of the quick start, in a fresh process (building imports the slave)."""
    import pathlib
    script = pathlib.Path(sys.executable).with_name("castor")
    fmu = tmp_path / "Castor.fmu"
    proc = subprocess.run([str(script), "build", "--out", str(fmu)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert fmu.is_file() and proc.stdout.strip().endswith("Castor.fmu")
    code = ("import argparse, castor.cli as c, castor.build.builder as b; "
            "b.build_fmu = lambda dest: dest; "
            "c.cmd_build(argparse.Namespace(out=None, native=False, chassis=False, fmi=2))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("build/Castor.fmu"), proc.stderr


def test_console_script_is_installed_and_helps():
    """The installed 'castor' entry point (next to this Python), not python -m."""
    import pathlib
    script = pathlib.Path(sys.executable).with_name("castor")
    assert script.is_file(), f"no console script at {script}"
    proc = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "castor figure 6" in proc.stdout


def test_an_input_out_of_range_is_refused_by_the_cli_and_by_the_fmu_in_one_line(castor_fmu, capsys, tmp_path):
    """simulate refuses it before the FMU starts (no file); the FMU's own refusal (a host that sets it) is one
    line with the reason, not pythonfmu's '(in [setReal] PyObject_CallMethod)'."""
    from castor.host.runner import CastorFMU
    assert main(["simulate", "--fmu", str(castor_fmu), "--set", "v=nan", "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "castor: error: input 'v' = nan is invalid: allowed 0 <= v <= 150 m/s", err
    assert list(tmp_path.iterdir()) == []
    with CastorFMU(castor_fmu) as fmu:
        result = fmu.run(inputs={"v": float("nan")}, stop_time=0.01, step_size=1e-3)
    text = str(result.error)
    assert not result.ok and len(text.splitlines()) == 1, text
    assert "input 'v' = nan is invalid: allowed 0 <= v <= 150 m/s" in text and "PyObject_CallMethod" not in text


@pytest.mark.slow
def test_unreachable_scheduler_is_a_one_line_error_after_the_connect_timeout(capsys, tmp_path):
    import time
    t0 = time.perf_counter()
    code = main(["sweep", "--param", "sigma", "--values", "30", "--speeds", "10,20", "--out",
                 str(tmp_path / "s.csv"), "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "2", "--quiet"])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "no Dask scheduler reachable at tcp://127.0.0.1:9" in err
    assert elapsed < 20, elapsed


def test_refused_points_are_summarized(capsys, tmp_path):
    """Fig. 6's sigma = 0 curve diverges fast through the FMU fit; the CLI says how many and why."""
    from castor.analysis.sweep import SweepResult, SweepRow
    from castor.cli import _print_refusals
    rows = [SweepRow(10.0, "sigma", 0.0, "fit", float("nan"), float("nan"), float("nan"), False,
                     "response diverges fast (amplitude x300 across the window)"),
            SweepRow(0.0, "sigma", 30.0, "fit", float("nan"), float("nan"), float("nan"), False,
                     "only 0 zero crossings in the window: fewer than 3 needed"),
            SweepRow(20.0, "sigma", 0.0, "fit", float("nan"), float("nan"), float("nan"), False,
                     "response diverges fast (amplitude x900 across the window)"),
            SweepRow(20.0, "sigma", 30.0, "fit", 20.0, 0.05, 20.0, True)]
    _print_refusals(SweepResult(rows))
    out = capsys.readouterr().out.strip()
    assert out == ("3 of 4 points refused: 2 response diverges fast, 1 only 0 zero crossings in the window "
                   "(see the reason column)")


def test_empty_list_items_are_refused(capsys, tmp_path):
    for argv, message in ((["sweep", "--param", "sigma", "--values", "30,,60"], "empty item"),
                          (["sweep", "--param", "sigma", "--values", "30", "--speeds", "5,,10"], "malformed")):
        assert main([*argv, "--out", str(tmp_path / "s.csv"), "--quiet"]) == 2
        assert message in capsys.readouterr().err


def test_every_option_says_what_it_does():
    from castor.cli import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, command in sub.choices.items():
        for action in command._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"castor {name} {action.option_strings[0]} has no help"
    assert "fit method" not in sub.choices["map"].format_help()


def test_figure_8_draws_the_published_curves_and_the_physical_variant(tmp_path, capsys):
    out = tmp_path / "f8.csv"
    assert main(["figure", "8", "--speeds", "10:40:4", "--out", str(out), "--plot", str(tmp_path / "f8.png"),
                 "--quiet"]) == 0
    rows = list(csv.DictReader(out.open()))
    curves = {(r["parameter"], r["value"]) for r in rows}
    assert curves == {("I_wheel_y", "0.05"), ("I_wheel_y", "0.31"), ("I_wheel_y", "0.7"),
                      ("I_wheel_y, diametral 0.35", "0.7")}
    assert (tmp_path / "f8.png").stat().st_size > 10_000


@pytest.mark.slow
def test_plots_module_selects_no_backend():
    """--show in the examples needs the interactive backend: importing the plots must not force Agg."""
    code = ("import matplotlib; matplotlib.use('template'); import castor.analysis.plots; "
            "print(matplotlib.get_backend())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "template", proc.stderr


def test_simulate_ends_at_the_stop_time_when_it_is_no_multiple_of_the_step(castor_fmu, tmp_path):
    """--stop-time 1 --step 0.003 failed ('the FMU stopped at t = 0.999 s: None'): 333 steps of 3 ms
    and a last one of 1 ms, as fmpy's simulate_fmu does; the end state is the in-process model's."""
    import pathlib
    import numpy as np
    import castor
    from castor.io.csv_files import read_columns
    out = tmp_path / "q.csv"
    script = pathlib.Path(sys.executable).with_name("castor")
    proc = subprocess.run([str(script), "simulate", "--fmu", str(castor_fmu), "--stop-time", "1", "--step", "0.003",
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    table = read_columns(out)
    t = table["time"]
    assert len(t) == 335 and t[-1] == 1.0
    np.testing.assert_allclose(t[:-1], 0.003 * np.arange(334), rtol=0, atol=1e-15)
    # integrator tolerance rtol 1e-9 on a steer amplitude of 1e-2: 1e-10 is a wide margin
    ref = castor.simulate(castor.Parameters(), v=40.0, t_end=1.0, t_eval=np.array([0.0, 0.999, 1.0]))
    np.testing.assert_allclose(table["delta"][-2:], ref["delta"][1:], rtol=0, atol=1e-10)


def test_step_plan_keeps_whole_multiples_exactly():
    from castor.host.runner import plan_steps
    assert plan_steps(0.0, 1.0, 1e-3) == (1000, 0.0)          # 1 / 1e-3 is 999.9999999999999 in floats
    assert plan_steps(0.0, 0.2, 1e-4) == (2000, 0.0)
    n, last = plan_steps(0.0, 1.0, 0.003)
    assert n == 333 and last == pytest.approx(0.001, rel=1e-9)
    assert plan_steps(0.0, 0.0005, 1e-3) == (0, 0.0005)       # shorter than one step: one short step


def test_gear_presets_start_every_command_from_the_same_gear(tmp_path):
    """--gear somieski gives the same numbers as the Python API on castor.spec.presets' gear:
    a sweep's damping ratios (linearization, equal to rounding) with Somieski's normal force, and
    --set changing the gear (sigma) after it."""
    import csv
    from castor.physics.linearization import dominant_mode
    from castor.spec.presets import somieski_load, somieski_parameters
    out = tmp_path / "s.csv"
    assert main(["sweep", "--gear", "somieski", "--param", "sigma", "--values", "20,40", "--speeds", "30,60",
                 "--out", str(out), "--quiet"]) == 0
    rows = list(csv.DictReader(out.open()))
    for row in rows:
        p = somieski_parameters(sigma=float(row["value"]))
        mode = dominant_mode(p, float(row["v"]), F_load=somieski_load(p))
        assert float(row["zeta"]) == pytest.approx(mode.zeta, rel=1e-12, abs=1e-14), row
    assert len(rows) == 4
    assert main(["sweep", "--gear", "boeing", "--param", "sigma", "--values", "1", "--out", str(out)]) == 2


@pytest.mark.slow
def test_a_reader_that_goes_away_ends_the_command_quietly():
    """`castor params | head`: the pipe closed before castor writes is exit 141 (128 + SIGPIPE), no traceback."""
    import signal
    proc = subprocess.Popen([sys.executable, "-m", "castor", "params"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()                  # the reader is gone before castor has started
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGPIPE and err == "", (proc.returncode, err)


@pytest.mark.parametrize("command", [["sweep", "--param", "sigma", "--values", "30", "--out", "x.csv"],
                                     ["map", "--out", "x.csv"], ["planar"], ["critical"],
                                     ["figure", "6", "--out", "x.csv"],
                                     ["atlas", "--vary", "sigma=10:120:3", "--out", "x.nc"]])
@pytest.mark.parametrize("speeds", ["80:0:10", "40,20,5", "10,10"])
def test_speeds_out_of_order_are_refused_by_every_command(command, speeds, capsys, tmp_path, monkeypatch):
    """Speeds are a grid read from low to high: a reversed range or a list out of order (or repeated) is
    refused in one line naming --speeds and the form it takes, by each command that takes --speeds (it
    was sorted silently), before any work."""
    monkeypatch.chdir(tmp_path)
    assert main([*command, "--speeds", speeds]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"--speeds {speeds!r} is invalid: allowed increasing speeds, START:STOP:COUNT with "
                        "START < STOP (e.g. 0:80:9) or a comma-separated list in increasing order"), err
    assert len(err.splitlines()) == 1 and not list(tmp_path.iterdir())
