"""Errors a user meets on the command line, through the installed console script: one line on
stderr naming the option and what is allowed, exit status 2, found before any work is done (no
output file appears), never a traceback; and the small conveniences (--version, python -m castor,
negative list values, closest names, one warning per command)."""

from __future__ import annotations

import csv
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

CASTOR = pathlib.Path(sys.executable).with_name("castor")


def castor(*args: str, cwd: pathlib.Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(CASTOR), *args], capture_output=True, text=True, timeout=120, cwd=cwd)


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.fixture
def text_file(tmp_path) -> pathlib.Path:
    path = tmp_path / "notes.txt"
    path.write_text("not an FMU\n")
    return path


SWEEP = ["sweep", "--param", "sigma", "--values", "30", "--speeds", "10,20", "--quiet"]


USER_ERRORS = [
    # output paths, checked before computing (root may write anywhere else: sysfs and a file as a folder refuse)
    ([*SWEEP, "--out", "/sys/x.csv"], "--out /sys/x.csv cannot be written"),
    ([*SWEEP, "--out", "{text}/x.csv"], "is not a folder"),
    ([*SWEEP, "--out", "."], "--out '.' is invalid: allowed a file name"),
    ([*SWEEP, "--out", "{tmp}"], "is a folder: allowed a file name"),
    (["simulate", "--out", "/dev/full"], "--out /dev/full is not a regular file"),
    ([*SWEEP, "--out", "{tmp}/s.csv", "--plot", "{text}/p.png"], "--plot"),
    ([*SWEEP, "--out", "{tmp}/s.csv", "--plot", "{tmp}/p.xyz"], "--plot {tmp}/p.xyz is invalid: allowed a .png"),
    # castor cosim: every path it writes, before it reads the SSP, builds the FMUs or runs (before: after the run,
    # with tracebacks for --plot and the SSP)
    (["cosim", "{text}", "--out", "/dev/full"], "--out /dev/full is not a regular file"),
    (["cosim", "{text}", "--out", "{tmp}/r.csv", "--plot", "/sys/p.png"], "--plot /sys/p.png cannot be written"),
    (["cosim", "{text}", "--out", "{tmp}/r.csv", "--plot", "{tmp}/p.xyz"],
     "--plot {tmp}/p.xyz is invalid: allowed a .png"),
    (["cosim", "/sys/x.ssp", "--write-system", "Trolley"], "SSP /sys/x.ssp cannot be written"),
    (["cosim", ".", "--write-system", "Trolley"], "SSP '.' is invalid: allowed a file name"),
    (["cosim", "{tmp}", "--write-system", "Trolley"], "SSP {tmp} is a folder: allowed a file name"),
    (["cosim", "{tmp}/n.ssp", "--write-system", "Trolley", "--out", "{tmp}/n.ssp"],
     "--out {tmp}/n.ssp is the SSP's path"),
    # ... and its numbers and input file
    (["cosim", "{text}", "--out", "{tmp}/r.csv"], "notes.txt is not an SSP: not a zip archive"),
    (["cosim", "{tmp}/n.ssp", "--write-system", "NoseGearStable", "--out", "{tmp}/r.csv", "--step", "3e-3"],
     "step = 0.003 s is invalid for stop_time = 7.0 s: allowed a step that divides it"),
    (["cosim", "{tmp}/n.ssp", "--write-system", "NoseGearStable", "--out", "{tmp}/r.csv", "--stop-time", "1e9"],
     "is 1e+12 communication steps: allowed at most 1e+05"),
    (["cosim", "{tmp}/n.ssp", "--write-system", "Trolley", "--out", "{tmp}/r.csv", "--step", "5e-324"],
     "is inf communication steps"),
    (["cosim", "{text}", "--out", "{text}"], "is the SSP's path: allowed another file"),
    (["cosim", "{text}", "--out", "{tmp}/r.csv", "--tolerance", "nan"], "--tolerance nan is invalid"),
    (["cosim", "{text}", "--out", "{tmp}/r.csv", "--max-iterations", "0"], "--max-iterations 0 is invalid"),
    (["cosim", "{text}", "--out", "{tmp}/r.csv", "--iteration", "secant"],
     "--iteration 'secant' is invalid: allowed newton, fixed-point"),
    # the metadata JSON would overwrite the rows
    ([*SWEEP, "--out", "{tmp}/results.json"], "allowed a .csv file (here .json)"),
    (["map", "--speeds", "5,10", "--sigmas", "0,30", "--out", "{tmp}/results.json", "--quiet"],
     "allowed a .csv file"),
    # input files and numbers
    (["simulate", "--fmu", "{text}", "--out", "{tmp}/q.csv"], "is not an FMU: not a zip archive"),
    ([*SWEEP, "--method", "fit", "--fmu", "{text}", "--out", "{tmp}/s.csv"], "is not an FMU"),
    ([*SWEEP, "--connect-timeout", "nan", "--out", "{tmp}/s.csv"],
     "--connect-timeout nan is invalid: allowed a finite"),
    ([*SWEEP, "--connect-timeout", "-1", "--scheduler", "tcp://127.0.0.1:9", "--out", "{tmp}/s.csv"],
     "--connect-timeout -1.0 is invalid: allowed a finite number > 0 [s]"),
    ([*SWEEP, "--workers", "0", "--out", "{tmp}/s.csv"], "--workers 0 is invalid: allowed >= 1"),
    # sizes that cannot finish, saying how big they are
    (["sweep", "--param", "sigma", "--values", "30", "--speeds", "0:40:100000000000", "--out", "{tmp}/s.csv"],
     "--speeds '0:40:100000000000' is too large: 100000000000 values, allowed at most 100000"),
    (["sweep", "--param", "sigma", "--values", "10,20,30", "--speeds", "0:40:100000", "--out", "{tmp}/s.csv"],
     "3 curves x 100000 speeds = 300000 points"),
    (["sweep", "--param", "sigma", "--values", ",".join(["1"] * 20000), "--out", "{tmp}/s.csv"],
     "--values has 20000 values: allowed at most 10000"),
    (["simulate", "--stop-time", "1e9", "--out", "{tmp}/q.csv"], "is 1e+12 communication steps: allowed at most 1e+06"),
    (["simulate", "--step", "1e-9", "--out", "{tmp}/q.csv"], "is 1e+09 communication steps"),
    (["simulate", "--step", "0", "--out", "{tmp}/q.csv"], "--step 0.0 is invalid: allowed a finite number > 0"),
    (["simulate", "--step", "5e-324", "--out", "{tmp}/q.csv"], "is inf communication steps"),   # a subnormal step
    # the right name in the message
    (["map", "--sigmas", "0:150:0", "--out", "{tmp}/m.csv"], "--sigmas '0:150:0' is malformed"),
    (["map", "--sigmas", "0:1e6:3", "--out", "{tmp}/m.csv"], "0 <= sigma <= 100000 N m s/rad"),
    (["sweep", "--param", "sigma", "--values", "30", "--speeds", "0:200:3", "--out", "{tmp}/s.csv"],
     "200 m/s is outside the allowed 0 <= v <= 150 m/s"),
    (["simulate", "--set", "rake=1", "--set", "trail=-5", "--out", "{tmp}/q.csv"],
     "parameter 'trail' = -5.0 is invalid: allowed a value that keeps the hinge above the ground"),
    # inputs out of range: refused before the FMU starts, as parameters are (before: by the FMU at t = 0,
    # leaving a header-only CSV)
    (["simulate", "--set", "v=-1", "--out", "{tmp}/q.csv"], "input 'v' = -1.0 is invalid: allowed 0 <= v <= 150 m/s"),
    (["simulate", "--set", "y_support=nan", "--out", "{tmp}/q.csv"], "input 'y_support' = nan is invalid"),
    (["limit-cycle", "--range", "5:800", "--out", "{tmp}/lc.csv"], "--range '5:800' is invalid: v = 800"),
    (["limit-cycle", "--range", "5:80", "--duration", "0.5", "--out", "{tmp}/lc.csv"],
     "--duration 0.5 is invalid: allowed >= 1 s"),
    (["sweep", "--param", "sigma", "--out", "{tmp}/s.csv"], "the following arguments are required: --values"),
    # a model selector's choices read as what is allowed; the speed is no --fix parameter (before: "did you
    # mean rake, friction_rate, ...")
    (["sweep", "--param", "tyre", "--values", "0,0.5", "--out", "{tmp}/s.csv"],
     "--values '0,0.5' is invalid: tyre = 0.5; allowed a tyre model: 0 (rigid) or 1 (elastic)"),
    (["critical", "--fix", "v", "--out", "{tmp}/c.json"], "--fix v: the speed is no parameter to solve for"),
    # "-" is no standard output (before: a file named "-"); a name far from all points to castor params
    # (before: to docs/fmu_interface.md, which an installed wheel does not have)
    (["simulate", "--out", "-"], "--out - is invalid: allowed a file name"),
    # the FMI version of castor build: 2 or 3, and 3 for the native FMU only
    (["build", "--native", "--fmi", "4"], "argument --fmi: invalid choice: 4 (choose from 2, 3)"),
    (["build", "--fmi", "3"], "--fmi 3 needs --native: Castor.fmu (pythonfmu) is FMI 2.0 only"),
    # an input of a gear file is not said to be --set's (before: "--set v does not apply to a sweep")
    (["critical", "--gear", "{gear}", "--out", "{tmp}/c.json"],
     "the input v (of --set or the --gear file) does not apply to a sweep"),
    (["simulate", "--set", "t_end=1", "--out", "{tmp}/q.csv"], "names is close (castor params lists them)"),
]
# one case of each kind in the fast loop (pytest -m "not slow"); each case is a CLI subprocess of about 0.7 s
FAST_USER_ERRORS = ("--out /sys/x.csv cannot be written", "--out /dev/full is not a regular file",
                    "allowed a .csv file (here .json)", "is not an FMU: not a zip archive", "is too large",
                    "'0:150:0' is malformed", "input 'v' = -1.0", "the following arguments are required")


@pytest.mark.parametrize("args,message", [
    case if any(key in case[1] for key in FAST_USER_ERRORS) else pytest.param(*case, marks=pytest.mark.slow)
    for case in USER_ERRORS])
def test_user_errors_are_one_line_and_found_before_any_work(args, message, tmp_path, text_file):
    gear = tmp_path / "gear.toml"
    gear.write_text('v = "13 m/s"\n')
    fill = {"tmp": str(tmp_path), "text": str(text_file), "gear": str(gear)}
    args = [a.format(**fill) for a in args]
    before = set(tmp_path.iterdir())
    err = one_line_error(castor(*args, cwd=tmp_path))
    assert message.format(**fill) in err, err
    assert set(tmp_path.iterdir()) == before         # nothing written, no temporary left


def test_a_bad_geometry_names_what_the_user_changed(tmp_path):
    err = one_line_error(castor("simulate", "--set", "trail=-5", "--set", "rake=1", "--out", str(tmp_path / "q.csv")))
    assert "'trail'" in err and "'h_arm' =" not in err


def test_an_unknown_name_prints_the_closest_not_the_whole_list(tmp_path):
    err = one_line_error(castor("simulate", "--set", "sgima=3", "--out", str(tmp_path / "q.csv")))
    assert err.endswith("unknown parameter or input 'sgima'; did you mean sigma?") and len(err) < 120, err
    err = one_line_error(castor(*SWEEP[:2], "Kcamber", *SWEEP[3:], "--out", str(tmp_path / "s.csv")))
    assert "did you mean K_camber" in err, err


@pytest.mark.slow
def test_negative_list_values_need_no_equals_sign(tmp_path):
    out = tmp_path / "x.csv"
    proc = castor("sweep", "--param", "x_G0", "--values", "-0.1,0.03", "--speeds", "10,20", "--out", str(out),
                  "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert sorted({float(r["value"]) for r in csv.DictReader(out.open())}) == [-0.1, 0.03]


@pytest.mark.slow
def test_version_and_python_dash_m():
    import importlib.metadata
    version = importlib.metadata.version("castor-shimmy")
    for argv in ([str(CASTOR), "--version"], [sys.executable, "-m", "castor", "--version"]):
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0 and proc.stdout.strip() == f"castor {version}", (argv, proc)
    proc = subprocess.run([sys.executable, "-m", "castor", "planar", "--speeds", "20"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith("planar castor:"), proc.stderr


@pytest.mark.slow
def test_fig8_warns_once_in_one_line(tmp_path):
    """The Fig. 8 preset is no rigid body: 82 lines pointing at dataclasses.py before, one line now."""
    proc = castor("figure", "8", "--speeds", "10:40:4", "--quiet", "--out", str(tmp_path / "f8.csv"))
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("castor: warning: I_wheel_x = 0.19, I_wheel_y = 0.7"), lines


@pytest.mark.slow
def test_a_warning_has_one_castor_prefix(tmp_path):
    """A cache folder others may write and no working compiler: two warnings, one line each with one
    prefix (before: 'castor: warning: castor: not using the cache ...')."""
    cache = tmp_path / "shared-cache"
    cache.mkdir()
    cache.chmod(0o777)
    env = {k: v for k, v in os.environ.items() if k != "CASTOR_KERNEL"}
    env.update(CASTOR_CACHE_DIR=str(cache), CC=shutil.which("false") or "/bin/false")
    proc = subprocess.run([str(CASTOR), "map", "--speeds", "5", "--sigmas", "30", "--out", str(tmp_path / "m.csv"),
                           "--quiet"], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert lines[0] == (f"castor: warning: not using the cache {cache}: {cache} is writable by its group or others "
                        "(mode 777); compiling into a private temporary folder instead"), lines
    assert len(lines) == 2 and lines[1].startswith("castor: warning: using the numpy backend (about 25x"), lines


def test_a_bug_is_not_disguised_as_a_user_error(monkeypatch):
    """main catches the project's own error types only: a ValueError from a bug shows its traceback."""
    import castor.cli as cli

    def broken(args):
        raise ValueError("a bug, not the user's fault")

    monkeypatch.setattr(cli, "cmd_planar", broken)
    with pytest.raises(ValueError, match="a bug"):
        cli.main(["planar"])


def test_a_failed_fmu_write_keeps_the_previous_file_and_leaves_no_temporary(castor_fmu, tmp_path):
    """`castor build --out X` over an existing X where the file cannot be written whole: a full disk,
    simulated by RLIMIT_FSIZE = 400 kB in the castor process (Castor.fmu is about 630 kB; the compile
    cache is warm from the castor_fmu fixture, so nothing else is written but the private copy of the
    compiled library that castor loads, about 210 kB). One line on stderr naming
    X and the reason, exit status 2, no traceback; X keeps its bytes and no .part file is left (the
    archive is written to a temporary file and renamed only when complete)."""
    import resource
    import zipfile
    folder = tmp_path / "out"
    folder.mkdir()
    dest = folder / "Castor.fmu"
    with zipfile.ZipFile(dest, "w") as z:
        z.writestr("previous.txt", "the FMU built before\n")
    before = dest.read_bytes()

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (400_000, 400_000))
    proc = subprocess.run([str(CASTOR), "build", "--out", str(dest)], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path, preexec_fn=limit)
    err = one_line_error(proc)
    assert err.startswith(f"castor: error: {dest} could not be written: ") and "File too large" in err, err
    assert dest.read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == ["Castor.fmu"]


@pytest.mark.slow
@pytest.mark.parametrize("attribute", ['stopTime="abc"', 'stopTime="0"', 'stopTime="inf"'])
def test_an_ssp_with_a_malformed_time_is_a_one_line_error(tmp_path, attribute):
    """The SSP's own stop time (read from its SystemStructure.ssd) is checked like an option: a text that
    is no number, zero or infinite is named in one line, before any run (before: a ValueError traceback)."""
    import zipfile
    ssp = tmp_path / "bad.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", f'<ssd:SystemStructureDescription><ssd:DefaultExperiment {attribute}/>'
                                          "</ssd:SystemStructureDescription>")
    err = one_line_error(castor("cosim", str(ssp), "--out", str(tmp_path / "r.csv"), cwd=tmp_path))
    text = attribute.split("=")[1][1:-1]
    assert f"bad.ssp: its stopTime {text!r} is invalid: allowed a finite time > 0 s" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.ssp"]
