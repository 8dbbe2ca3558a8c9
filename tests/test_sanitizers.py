"""The C layer of CastorNative.fmu (castor.native.csrc: the model, DOP853, the component, the
saved-state record and the FMI 2.0 layer) and the library's batched linearization
(tests/c/linearize_fuzz.c) under AddressSanitizer and UndefinedBehaviorSanitizer,
and its sources as warning-free C99 for gcc and mingw-w64.

tests/c/component_fuzz.c drives the FMI 2.0 API as a hostile or careless host would: bad values
of every type for every value reference (unknown ones too) in every state, every call in every
state, NULL components, pointers and arrays, at least 1000 seeded corruptions of real serialized
states (plain truncations and bit flips, and mutations re-signed with zlib's CRC-32 so that the
record's own checks run), the FMU-state handle edges, and long runs with the tyre, friction,
freeplay and the elastic support. It checks every status itself (a refused call is fmi2Error and
leaves the instance's serialized state byte for byte as it was; nothing is fmi2Fatal) and every
log message (no '%' that is not doubled: FMI 2.0 hosts format the message with its varargs).
"""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor

import pytest

from castor.build.builder import NATIVE_IDENTIFIER, VEHICLE_NATIVE_IDENTIFIER, VEHICLE_NATIVE_SOURCES
from castor.native.library import CSRC, FMI3_SOURCES, FMI_SOURCES, SOURCES
from helpers import REPO

# ASan/UBSan builds of the C sources: c_host, and slow (two minutes in all)
pytestmark = [pytest.mark.c_host, pytest.mark.slow]

DRIVER = REPO / "tests" / "c" / "component_fuzz.c"
SANITIZE = ("-fsanitize=address,undefined,float-cast-overflow", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer", "-g")
WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror")
MINGW = "x86_64-w64-mingw32-gcc"
MUTATIONS = 3000          # seeded state corruptions in the default run (the issue asks for >= 1000)
TEST_GUID = "{c0ffee00-0000-4000-8000-00000000fa22}"
# a report of either sanitizer, or of LeakSanitizer at exit
REPORT = re.compile(r"ERROR: (AddressSanitizer|LeakSanitizer)|runtime error:|SUMMARY: (Address|UndefinedBehavior)")


def _gcc() -> str | None:
    return shutil.which("gcc") or shutil.which("cc")


@pytest.fixture(scope="module")
def guid_dir(tmp_path_factory) -> pathlib.Path:
    """A castor_guid.h for the test build (the FMU's is written by the builder)."""
    where = tmp_path_factory.mktemp("guid")
    (where / "castor_guid.h").write_text(f'#define CASTOR_GUID "{TEST_GUID}"\n'
                                         f'#define CASTOR_MODEL_IDENTIFIER "{NATIVE_IDENTIFIER}"\n')
    return where


@pytest.fixture(scope="module")
def fuzz_exe(guid_dir, tmp_path_factory) -> pathlib.Path:
    cc = _gcc()
    if cc is None:
        pytest.skip("no C compiler (gcc or cc)")
    where = tmp_path_factory.mktemp("asan")
    probe = where / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    try:
        subprocess.run([cc, *SANITIZE, str(probe), "-o", str(where / "probe")], check=True, capture_output=True,
                       timeout=120)
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"{cc} cannot build with -fsanitize=address,undefined (libasan/libubsan missing?): "
                    f"{exc.stderr.decode(errors='replace')[-300:]}")
    exe = where / "component_fuzz"
    # the driver includes castor_fmi2.c (white box: its list of live states); the rest links beside it
    sources = [str(CSRC / name) for name in SOURCES]
    proc = subprocess.run([cc, "-std=c99", "-O1", *SANITIZE, "-I", str(guid_dir), "-I", str(CSRC), str(DRIVER),
                           *sources, "-lm", "-o", str(exe)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return exe


def run_fuzz(exe: pathlib.Path, *args: str, timeout: float = 600) -> tuple[subprocess.CompletedProcess, dict]:
    env = dict(os.environ,
               ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:abort_on_error=0:strict_string_checks=1:"
                            "detect_invalid_pointer_pairs=1:check_initialization_order=1",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    proc = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout, env=env)
    summary = {}
    for line in proc.stdout.splitlines():
        if line.startswith("summary "):
            summary = {k: int(v) for k, v in (item.split("=") for item in line.split()[1:])}
    return proc, summary


def assert_clean(proc: subprocess.CompletedProcess, summary: dict) -> None:
    report = REPORT.search(proc.stderr)
    assert report is None, proc.stderr[max(0, report.start() - 200):report.start() + 4000]
    failures = [line for line in proc.stdout.splitlines() if line.startswith("FAIL")]
    assert proc.returncode == 0 and not failures, (proc.returncode, failures[:20], proc.stderr[-2000:])
    assert summary and summary["failures"] == 0 and summary["fatal"] == 0, summary


def test_every_c_file_is_in_the_sanitizer_build():
    """A C file added to csrc but not to the library's lists would ship unchecked (and would be
    missing from the FMU's sources/); the driver must include the FMI layer it tests."""
    assert {p.name for p in CSRC.glob("*.c")} == (set(SOURCES) | set(FMI_SOURCES) | set(FMI3_SOURCES)
                                                  | set(VEHICLE_NATIVE_SOURCES))
    assert FMI_SOURCES == ("castor_fmi2.c",) and '#include "castor_fmi2.c"' in DRIVER.read_text()


def test_fmi_api_under_address_and_undefined_behaviour_sanitizers(fuzz_exe):
    """Bad values, illegal sequences, NULLs, >= 1000 corrupted states, handle edges, long runs and Model
    Exchange (part f):
    exit 0, no sanitizer report (heap, stack, leaks, UB, float-to-int overflow), every refusal
    fmi2Error and harmless, no fmi2Fatal, no log message with an unescaped '%' directive.
    The parts run in two processes at once (the in-range stiff extremes of part a take longest)."""
    with ThreadPoolExecutor(2) as pool:
        runs = list(pool.map(lambda parts: run_fuzz(fuzz_exe, "--seed", "1", "--mutations", str(MUTATIONS),
                                                    "--parts", parts), ["a", "bcdef"]))
    for proc, summary in runs:
        assert_clean(proc, summary)
    (proc_a, values), (proc_b, rest) = runs
    # the checks ran: every value reference in every state, the corruptions, the runs
    assert values["calls"] > 100_000 and values["error"] > 10_000, values
    assert rest["mutations"] == MUTATIONS, rest
    assert 0 < rest["accepted"] < rest["refused"], rest          # re-signed mutations reach the deep checks
    assert rest["runs_after_accept"] == rest["accepted"], rest    # every accepted state was run from
    assert "all refused: yes" in proc_b.stdout, proc_b.stdout      # no unsigned corruption got through
    assert rest["escaped"] >= 1024 and rest["messages"] > 1000, rest   # '%' arrived doubled, and checked
    assert rest["discard"] > 0 and rest["steps"] > 10_000, rest
    runs_out = [line for line in proc_b.stdout.splitlines() if line.startswith("run: ")]
    assert len(runs_out) == 6 and all("2000 steps, OK" in line for line in runs_out[:5]), runs_out
    assert "Discard" in runs_out[5], runs_out
    assert "part f done" in proc_b.stdout, proc_b.stdout          # Model Exchange's calls, runs and states


def test_batched_linearization_under_sanitizers(fuzz_exe, tmp_path):
    """castor_linearize.h's API (castor.physics.batched's) driven by tests/c/linearize_fuzz.c: every
    configuration at in-range and hostile operating points and reduced states, refused arguments,
    corrupted parameter sets: exit 0, no sanitizer report, every promise of the header kept."""
    exe = tmp_path / "linearize_fuzz"
    sources = [str(CSRC / name) for name in SOURCES]
    build = subprocess.run([_gcc() or "cc", "-std=c99", "-O1", *SANITIZE, "-I", str(CSRC),
                            str(REPO / "tests" / "c" / "linearize_fuzz.c"), *sources, "-lm", "-o", str(exe)],
                           capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr[-3000:]
    proc, summary = run_fuzz(exe)
    assert_clean(proc, summary)
    assert summary["points_ok"] > 10_000 and summary["points_failed"] > 100 and summary["refused"] == 10, summary


@pytest.mark.slow
def test_stiff_extremes_and_a_huge_step_under_sanitizers(fuzz_exe):
    """In-range extremes over 5 steps of 1 ms (M_friction = 1e6 spends the integrator's whole
    budget of 1e5 steps in one) and a step of 1e300 s: bounded work, fmi2Discard, no report."""
    proc, summary = run_fuzz(fuzz_exe, "--parts", "ab", "--slow", "1", timeout=1800)
    assert_clean(proc, summary)
    assert summary["discard"] > 50, summary


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 3, 4, 5])
def test_more_seeds_of_state_corruption_under_sanitizers(fuzz_exe, seed):
    """Other seeds, 20000 corruptions each (parts c and d): the same verdicts."""
    proc, summary = run_fuzz(fuzz_exe, "--seed", str(seed), "--mutations", "20000", "--parts", "cd",
                             timeout=1800)
    assert_clean(proc, summary)
    assert summary["mutations"] == 20000 and summary["accepted"] > 0, summary
    assert "all refused: yes" in proc.stdout


LEVELS = ("-O1", "-O2", "-Os")                          # -O2: as shipped; -O1 and -Os once warned
ALL_LEVELS = ("-O0", "-O1", "-O2", "-O3", "-Os", "-Og")


def _warnings(compiler: str, flags: tuple[str, ...], out: pathlib.Path, guid_dir: pathlib.Path,
              levels: tuple[str, ...]) -> dict[str, str]:
    """{level: the compiler's complaint} of the shipped C files, compiled and linked at each level."""
    files = [str(CSRC / name) for name in (*SOURCES, *FMI_SOURCES)]

    def build(level: str) -> tuple[str, subprocess.CompletedProcess]:
        target = out.with_name(f"{out.stem}{level}{out.suffix}")
        return level, subprocess.run([compiler, *WARNINGS, level, *flags, "-I", str(guid_dir), *files, "-lm",
                                      "-o", str(target)], capture_output=True, text=True, timeout=300)

    with ThreadPoolExecutor(2) as pool:
        return {level: proc.stderr[-1500:] for level, proc in pool.map(build, levels) if proc.returncode != 0}


GCC_FLAGS = ("-shared", "-fPIC", "-fvisibility=hidden")
MINGW_FLAGS = ("-shared", "-static", "-static-libgcc")


def test_sources_are_warning_free_c99_with_gcc(guid_dir, tmp_path):
    """The shipped sources compile as C99 with -Wall -Wextra -Wpedantic -Werror (hosts compile
    sources/ with their own flags: at -O1 and -Os they once warned, and -Werror builds failed)."""
    cc = _gcc()
    if cc is None:
        pytest.skip("no C compiler (gcc or cc)")
    assert not _warnings(cc, GCC_FLAGS, tmp_path / "x.so", guid_dir, LEVELS)


def test_sources_are_warning_free_c99_with_mingw(guid_dir, tmp_path):
    """The same for the win64 build (mingw-w64, its runtime linked statically)."""
    if shutil.which(MINGW) is None:
        pytest.skip(f"{MINGW} is not installed (Debian: gcc-mingw-w64-x86-64)")
    assert not _warnings(MINGW, MINGW_FLAGS, tmp_path / "x.dll", guid_dir, LEVELS)


@pytest.mark.slow
@pytest.mark.parametrize("compiler", ["gcc", MINGW])
def test_sources_are_warning_free_at_every_optimization_level(guid_dir, tmp_path, compiler):
    """-O0, -O1, -O2, -O3, -Os and -Og, for both compilers."""
    found = _gcc() if compiler == "gcc" else shutil.which(MINGW)
    if found is None:
        pytest.skip(f"{compiler} is not installed")
    flags, out = (GCC_FLAGS, tmp_path / "x.so") if compiler == "gcc" else (MINGW_FLAGS, tmp_path / "x.dll")
    assert not _warnings(found, flags, out, guid_dir, ALL_LEVELS)


# ------------------------------------------------------------------ VehicleNative.fmu's C

VEHICLE_DRIVER = REPO / "tests" / "c" / "vehicle_fuzz.c"


@pytest.fixture(scope="module")
def vehicle_guid_dir(tmp_path_factory) -> pathlib.Path:
    where = tmp_path_factory.mktemp("vehicle_guid")
    (where / "castor_guid.h").write_text(f'#define CASTOR_GUID "{TEST_GUID}"\n'
                                         f'#define CASTOR_MODEL_IDENTIFIER "{VEHICLE_NATIVE_IDENTIFIER}"\n')
    return where


def test_the_vehicle_under_address_and_undefined_behaviour_sanitizers(fuzz_exe, vehicle_guid_dir, tmp_path):
    """tests/c/vehicle_fuzz.c over VehicleNative.fmu's C (its component, saved state, model and FMI 2.0 glue):
    every call in every phase, bad values for every value reference, NULLs and foreign handles, 3000
    seeded corruptions of a real saved state (half re-signed, so that the record's checks run), a run of
    5000 steps: exit 0, no sanitizer report, every refusal fmi2Error and harmless, no fmi2Fatal, no log
    message with an unescaped '%'. (fuzz_exe: the sanitizers were found to work.)"""
    cc = _gcc()
    exe = tmp_path / "vehicle_fuzz"
    proc = subprocess.run([cc, "-std=c99", "-O1", *SANITIZE, "-I", str(vehicle_guid_dir), "-I", str(CSRC),
                           str(VEHICLE_DRIVER), *(str(CSRC / name) for name in VEHICLE_NATIVE_SOURCES), "-lm",
                           "-o", str(exe)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = subprocess.run([str(exe), "3000", "1"], capture_output=True, text=True, timeout=600,
                         env=dict(os.environ, ASAN_OPTIONS="detect_leaks=1"))
    report = REPORT.search(run.stderr)
    assert report is None, run.stderr[max(0, report.start() - 200):report.start() + 4000]
    assert run.returncode == 0, run.stderr[-3000:]
    ok, checks, mutations, accepted = run.stdout.split()
    assert ok == "ok" and int(checks) > 50_000 and int(mutations) == 3000, run.stdout
    assert 0 < int(accepted) < 3000, run.stdout      # re-signed records reach the deep checks, most refused


@pytest.mark.parametrize("compiler", ["gcc", MINGW])
def test_the_vehicle_sources_are_warning_free_c99(vehicle_guid_dir, tmp_path, compiler):
    """VehicleNative.fmu's own sources as C99 with -Wall -Wextra -Wpedantic -Werror, at -O1, -O2 and -Os, for
    gcc and mingw-w64 (hosts compile sources/ with their own flags; castor_libm.c, which it shares with
    CastorNative.fmu, is checked above)."""
    found = _gcc() if compiler == "gcc" else shutil.which(MINGW)
    if found is None:
        pytest.skip(f"{compiler} is not installed")
    own = [str(CSRC / name) for name in VEHICLE_NATIVE_SOURCES if name != "castor_libm.c"]
    for level in LEVELS:
        proc = subprocess.run([found, *WARNINGS, level, "-c", "-I", str(vehicle_guid_dir), *own],
                              cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, (level, proc.stderr[-2000:])
