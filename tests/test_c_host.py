"""The FMUs in a plain C host (examples/c_host/fmu_host.c) that frees the instance, unloads the
library and returns from main normally, as simulators do.

Castor.fmu and Chassis.fmu (pythonfmu) run with libpython preloaded. With pythonfmu's stock
export layer these runs crashed at exit (heap corruption: the slave module's globals were
released once per instantiation, and the interpreter state was used after its static destructor
ran; see src/castor/build/pythonfmu_export/PATCHES.md). The FMUs built here carry the patched
layer. CastorNative.fmu (C, no Python) runs with an empty environment (env -i: no LD_PRELOAD,
no PATH), also under valgrind. Every run must exit with status 0, whatever the FMU's status:
after a Discard the host terminates and frees, after a Fatal it calls nothing.

The host's logger formats a message (FMI 2.0 passes it as a printf format with varargs) only
when every '%' in it is a "%%"; other messages are printed verbatim, so that an FMU cannot
inject directives (tests/c/printf_fmu.c is such an FMU).
"""

import os
import pathlib
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import castor
from castor.native.library import CSRC
from helpers import REPO

RUNS = 20    # clean exits required of each FMU in a row (the stock layer failed most of them)


def libpython() -> pathlib.Path:
    return pathlib.Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")


# compiles and runs C hosts (valgrind, env -i): c_host, and slow (a minute in all)
pytestmark = [pytest.mark.skipif(shutil.which("cc") is None or sys.platform != "linux",
                                reason="needs a C compiler on Linux"), pytest.mark.c_host, pytest.mark.slow]


def _needs_libpython() -> None:
    if not libpython().exists():
        pytest.skip("Castor.fmu and Chassis.fmu need a shared libpython in the host")


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> pathlib.Path:
    """The example host, built as its comment says: C99, POSIX's dlopen, nothing else."""
    exe = tmp_path_factory.mktemp("host") / "fmu_host"
    proc = subprocess.run(["cc", "-std=c99", "-O1", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-o", str(exe),
                           str(REPO / "examples" / "c_host" / "fmu_host.c"), "-ldl"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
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


def parse_rows(stdout: str) -> tuple[np.ndarray, str]:
    lines = stdout.splitlines()
    end = lines[-1] if lines and lines[-1].startswith("end ") else ""
    return np.array([[float(x) for x in line.split()] for line in lines if not line.startswith("end ")]), end


@pytest.fixture(scope="module")
def castor_dir(castor_fmu, tmp_path_factory) -> pathlib.Path:
    _needs_libpython()
    return _unzip(castor_fmu, tmp_path_factory.mktemp("castor_unzipped"))


@pytest.fixture(scope="module")
def chassis_dir(chassis_fmu, tmp_path_factory) -> pathlib.Path:
    _needs_libpython()
    return _unzip(chassis_fmu, tmp_path_factory.mktemp("chassis_unzipped"))


@pytest.fixture(scope="module")
def native_dir(native_fmu, tmp_path_factory) -> pathlib.Path:
    return _unzip(native_fmu, tmp_path_factory.mktemp("native_unzipped"))


ENV = shutil.which("env") or "/usr/bin/env"
# the Fig. 4 case: defaults (Table 1, sigma = 30 N m s/rad, v = 40 m/s), 1 s in steps of 1 ms
FIG4 = ("1", "0.001")
REAL_OUTPUTS = [name for name in castor.OUTPUT_NAMES if name != "contact_ok"]     # contact_ok is a Boolean


def run_empty_env(host: pathlib.Path, fmu_dir: pathlib.Path, *args: str, wrapper: tuple[str, ...] = ()
                  ) -> subprocess.CompletedProcess:
    """The host with an empty environment: env -i (no LD_PRELOAD, no PATH, no PYTHON*)."""
    return subprocess.run([ENV, "-i", *wrapper, str(host), str(fmu_dir), *args], capture_output=True, text=True,
                          timeout=300)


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
    # a refusal of fmi2Instantiate is fmi2Error (export-layer patch 22), as CastorNative.fmu's are
    assert "slavemodule.txt" in proc.stderr and "log error logStatusError" in proc.stderr
    assert "logStatusFatal" not in proc.stderr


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


@pytest.mark.parametrize("folder", ["dä_ü €", b"lat\xe9n1"], ids=["utf8", "latin1"])
@pytest.mark.parametrize("locale", [None, "C"], ids=["env-i", "LC_ALL=C"])
def test_castor_fmu_in_a_non_ascii_folder_under_any_locale(host, castor_fmu, tmp_path, folder, locale):
    """Castor.fmu extracted to a folder whose name is not ASCII (UTF-8, or Latin-1 bytes that are no
    UTF-8), in a host with an empty environment (env -i: libpython preloaded, nothing else) or with
    LC_ALL=C: the slave imports and the run equals the one from an ASCII folder bit for bit. Before
    export-layer patch 23 fmi2Instantiate failed (UnicodeEncodeError in findClass): the embedded
    interpreter takes ASCII for the file system in the C locale."""
    _needs_libpython()
    root = os.fsencode(tmp_path) + b"/" + (folder.encode() if isinstance(folder, str) else folder)
    unzipped = _unzip(castor_fmu, pathlib.Path(os.fsdecode(root)))
    plain = _unzip(castor_fmu, tmp_path / "plain")
    settings = [f"LD_PRELOAD={libpython()}"] + ([f"LC_ALL={locale}"] if locale else [])
    runs = [subprocess.run([ENV, "-i", *settings, str(host), os.fsencode(where), "0.02", "0.001", "delta,F_lat"],
                           capture_output=True, text=True, timeout=300) for where in (unzipped, plain)]
    for proc in runs:
        assert proc.returncode == 0 and proc.stdout.splitlines()[-1].startswith("end ok"), proc.stderr[-2000:]
    assert runs[0].stdout == runs[1].stdout


# ------------------------------------------------------------------ CastorNative.fmu, no Python

def test_native_fmu_carries_no_python(native_dir):
    """What makes an empty environment enough: no libpython or CPython symbol in the binary, no
    execution tool declared, no library needed beyond libc and libm."""
    binary = native_dir / "binaries" / "linux64" / "CastorNative.so"
    data = binary.read_bytes()
    assert b"libpython" not in data and b"Py_Initialize" not in data and b"_Py_NoneStruct" not in data
    assert 'needsExecutionTool="false"' in (native_dir / "modelDescription.xml").read_text()
    if shutil.which("readelf"):
        needed = re.findall(r"\(NEEDED\).*\[(.+)\]", subprocess.run(["readelf", "-d", str(binary)],
                                                                   capture_output=True, text=True).stdout)
        assert set(needed) <= {"libc.so.6", "libm.so.6"}, needed


def test_native_fmu_twenty_clean_runs_with_an_empty_environment(host, native_dir):
    """20 of 20 runs of the Fig. 4 case under env -i: exit 0, end status ok at t = 1 s, 1001 rows,
    no message logged (nothing went wrong), and the same numbers every time."""
    with ThreadPoolExecutor(2) as pool:
        procs = list(pool.map(lambda _: run_empty_env(host, native_dir, *FIG4, "delta,F_lat,energy"), range(RUNS)))
    assert [p.returncode for p in procs] == [0] * RUNS, [p.stderr[-500:] for p in procs if p.returncode]
    parsed = [parse_rows(p.stdout) for p in procs]
    assert all(end == "end ok t=1.000000000" for _, end in parsed), [end for _, end in parsed]
    assert all(rows.shape == (1001, 4) for rows, _ in parsed)
    assert all(p.stderr == "" for p in procs), procs[0].stderr[-1000:]
    assert all(np.array_equal(rows, parsed[0][0]) for rows, _ in parsed)


def test_native_fmu_in_the_c_host_equals_castor_simulate(host, native_dir):
    """Fig. 4 through the C host equals castor.simulate on the FMU's own communication times,
    bit for bit, for every Real output at every one of the 1001 points.

    The FMU's model time after the step from t_k = k h is t_k + h (the host passes k h), so the
    reference samples at [0, 0 h + h, 1 h + h, ...]. castor.simulate bounds its integrator at its
    last output time while the FMU's integrator is unbounded (its steps span communication points):
    the reference runs to 1.1 s and its first 1001 rows are compared. castor.simulate's default
    call (linspace times, bounded at 1 s) agrees to 1e-11 of each signal's largest magnitude
    (measured: 1.7e-12; its times differ from the FMU's by an ulp at 26 points and its last
    integrator step ends at 1 s), F_A_z, round-off about 0, to 1e-13 N."""
    proc = run_empty_env(host, native_dir, *FIG4, ",".join(REAL_OUTPUTS))
    rows, end = parse_rows(proc.stdout)
    assert proc.returncode == 0 and end.startswith("end ok"), proc.stderr[-2000:]
    h = 0.001
    grid = np.array([0.0] + [k * h + h for k in range(1100)])
    reference = castor.simulate(castor.Parameters(), v=40.0, t_end=grid[-1], t_eval=grid)
    different = {name: int(np.count_nonzero(rows[:, 1 + i] != reference[name][:1001]))
                 for i, name in enumerate(REAL_OUTPUTS)}
    assert not any(different.values()), different
    default = castor.simulate(castor.Parameters(), v=40.0, t_end=1.0)
    for i, name in enumerate(REAL_OUTPUTS):
        scale = max(np.max(np.abs(default[name])), 1e-2)     # F_A_z is round-off (1e-13 N) about 0
        np.testing.assert_allclose(rows[:, 1 + i], default[name], rtol=0, atol=1e-11 * scale, err_msg=name)


def test_native_fmu_equals_castor_fmu_bit_for_bit(host, native_dir, castor_dir):
    """The two FMUs run the same C component: every Real output at every communication point of the
    Fig. 4 case is the same double (CastorNative.fmu under env -i, Castor.fmu with its Python)."""
    proc = run_empty_env(host, native_dir, *FIG4, ",".join(REAL_OUTPUTS))
    native, end = parse_rows(proc.stdout)
    assert proc.returncode == 0 and end.startswith("end ok"), proc.stderr[-2000:]
    python_proc, python_rows, python_end = run_host(host, castor_dir, 1.0, 0.001, ",".join(REAL_OUTPUTS))
    assert python_proc.returncode == 0 and python_end.startswith("end ok"), python_proc.stderr[-2000:]
    assert native.shape == python_rows.shape == (1001, 1 + len(REAL_OUTPUTS))
    different = [name for i, name in enumerate(REAL_OUTPUTS) if not np.array_equal(native[:, 1 + i],
                                                                                 python_rows[:, 1 + i])]
    assert not different, different


def test_native_fmu_under_valgrind_has_no_errors_and_no_leaks(host, native_dir):
    """Memcheck over the whole life cycle of the Fig. 4 case (empty environment): exit 0 (errors
    would give 97), "ERROR SUMMARY: 0 errors", 0 bytes definitely lost, and the same numbers as
    without valgrind."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed (CI installs it with apt)")
    wrapper = (valgrind, "--error-exitcode=97", "--leak-check=full", "--show-leak-kinds=definite",
               "--errors-for-leak-kinds=definite")
    proc = run_empty_env(host, native_dir, *FIG4, "delta,F_lat", wrapper=wrapper)
    assert proc.returncode == 0, proc.stderr[-3000:]
    errors = re.search(r"ERROR SUMMARY: (\d+) errors", proc.stderr)
    assert errors and errors.group(1) == "0", proc.stderr[-3000:]
    lost = re.search(r"definitely lost: ([\d,]+) bytes", proc.stderr)
    assert (lost and lost.group(1) == "0") or "All heap blocks were freed" in proc.stderr, proc.stderr[-3000:]
    rows, end = parse_rows(proc.stdout)
    plain, _ = parse_rows(run_empty_env(host, native_dir, *FIG4, "delta,F_lat").stdout)
    assert end.startswith("end ok") and rows.shape == (1001, 3)
    np.testing.assert_allclose(rows, plain, rtol=1e-12, atol=0)


# ------------------------------------------------------------------ CastorNative.fmu's Model Exchange

@pytest.fixture(scope="module")
def me_host(tmp_path_factory) -> pathlib.Path:
    """The example Model Exchange host (examples/c_host/fmu_me_host.c): C99, dlopen, libm."""
    exe = tmp_path_factory.mktemp("me_host") / "fmu_me_host"
    proc = subprocess.run(["cc", "-std=c99", "-O1", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-o", str(exe),
                           str(REPO / "examples" / "c_host" / "fmu_me_host.c"), "-ldl", "-lm"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def _me_rows(stdout: str) -> tuple[np.ndarray, list[float], str]:
    lines = stdout.splitlines()
    events = [float(line.split()[1]) for line in lines if line.startswith("event ")]
    rows, end = parse_rows("\n".join(line for line in lines if not line.startswith("event ")))
    return rows, events, end


def test_model_exchange_in_the_c_host_agrees_with_co_simulation(host, me_host, native_dir):
    """Fig. 4 under env -i, integrated by the host (classical Runge-Kutta at 1 ms) through Model Exchange,
    against co-simulation in the CS host: delta within 1e-8 rad at every millisecond (RK4's error at 1 ms,
    measured by halving: 6e-10 rad at 1 s; the component's DOP853 at rtol 1e-9), no event, exit 0."""
    proc = run_empty_env(me_host, native_dir, *FIG4, "delta,F_lat")
    rows, events, end = _me_rows(proc.stdout)
    assert proc.returncode == 0 and end == "end ok t=1.000000000" and proc.stderr == "", proc.stderr[-2000:]
    cs, cs_end = parse_rows(run_empty_env(host, native_dir, *FIG4, "delta,F_lat").stdout)
    assert rows.shape == cs.shape == (1001, 3) and events == []
    np.testing.assert_allclose(rows[:, 1], cs[:, 1], rtol=0, atol=1e-8)
    np.testing.assert_allclose(rows[:, 2], cs[:, 2], rtol=0, atol=1e-5 * np.max(np.abs(cs[:, 2])))


ME_EVENTS = ("K_steer=800", "freeplay=0.004", "v@0.2=32")     # freeplay's edges, and an input jump at 0.2 s


def test_model_exchange_events_and_an_input_jump_in_the_c_host_under_valgrind(me_host, native_dir):
    """The event sequence (freeplay's edges, v jumping 40 -> 32 m/s in event mode at 0.2 s) under memcheck
    with an empty environment: exit 0, no error, nothing definitely lost; events at each edge crossing
    (to the step, the host does not locate roots) and at 0.2 s, the same rows as without valgrind."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed (CI installs it with apt)")
    wrapper = (valgrind, "--error-exitcode=97", "--leak-check=full", "--show-leak-kinds=definite",
               "--errors-for-leak-kinds=definite")
    args = ("0.3", "0.001", "delta,v,J_A_x", *ME_EVENTS)
    proc = run_empty_env(me_host, native_dir, *args, wrapper=wrapper)
    assert proc.returncode == 0, proc.stderr[-3000:]
    errors = re.search(r"ERROR SUMMARY: (\d+) errors", proc.stderr)
    assert errors and errors.group(1) == "0", proc.stderr[-3000:]
    lost = re.search(r"definitely lost: ([\d,]+) bytes", proc.stderr)
    assert (lost and lost.group(1) == "0") or "All heap blocks were freed" in proc.stderr, proc.stderr[-3000:]
    rows, events, end = _me_rows(proc.stdout)
    plain_rows, plain_events, _ = _me_rows(run_empty_env(me_host, native_dir, *args).stdout)
    assert end == "end ok t=0.300000000" and np.array_equal(rows, plain_rows) and events == plain_events
    assert 0.2 in events and len(events) >= 5, events
    after = rows[:, 0] >= 0.2
    assert np.all(rows[after, 2] == 32.0) and np.all(rows[~after, 2] == 40.0)
    assert rows[np.argmax(after), 3] > 1.0          # J_A_x: the jump's impulse, reported after the event


# ------------------------------------------------------------------ the host's logger

def test_the_hosts_logger_prints_escaped_messages_formatted_and_others_verbatim(host, tmp_path):
    """An FMU that doubles its '%' is printed formatted; one that passes "%n%s%x..." without
    arguments cannot make the host read them (a crash or leaked stack words before): the text
    arrives as it is, and the host exits normally."""
    root = tmp_path / "printf_fmu"
    (root / "binaries" / "linux64").mkdir(parents=True)
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC", "-I", str(CSRC), "-o",
                    str(root / "binaries" / "linux64" / "PrintfFMU.so"), str(REPO / "tests" / "c" / "printf_fmu.c")],
                   check=True, capture_output=True)
    (root / "modelDescription.xml").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" modelName="PrintfFMU" '
        'guid="{00000000-0000-0000-0000-0000000000aa}">\n  <CoSimulation modelIdentifier="PrintfFMU"/>\n'
        '  <ModelVariables>\n    <ScalarVariable name="y" valueReference="0" causality="output"><Real/>'
        '</ScalarVariable>\n  </ModelVariables>\n</fmiModelDescription>\n')
    proc = run_empty_env(host, root, "0.01", "0.001", "y")
    assert proc.returncode == 0, proc.stderr
    rows, end = parse_rows(proc.stdout)
    assert end == "end ok t=0.010000000" and rows.shape == (11, 2)
    logged = [line.split("]: ", 1)[1] for line in proc.stderr.splitlines() if line.startswith("log ")]
    assert logged == ["unescaped: x_%n%s%n%s_dir %x%x%x %p %s", "escaped: 100% done, %s stays, %n too",
                      "mixed: 50%% and %d", "trailing %", "terminated at 100%"], logged
