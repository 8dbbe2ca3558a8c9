"""The FMI 3.0 glue of CastorNative3.fmu (castor_fmi3.c) under AddressSanitizer and
UndefinedBehaviorSanitizer, and as warning-free C99 for gcc and mingw-w64 (test_sanitizers.py does
the same for the component and the FMI 2.0 glue).

tests/c/fmi3_fuzz.c drives every FMI 3.0 function as a hostile or careless host would: bad values of
every type for every value reference (unknown ones and 'time' too, Boolean bytes other than 0 and 1)
in every state, every call in every state with NULL instances and pointers, seeded corruptions of a
real serialized state, the FMU-state handle edges, a run moved between instances mid-way, and a
Model Exchange host's explicit Euler run with freeplay events and a saved state restored. It
checks every status itself (a refused call is fmi3Error and a refused set leaves the serialized state
byte for byte as it was; nothing is fmi3Fatal) and every log message (it names its FMI 3.0 call).
"""

from __future__ import annotations

import pathlib
import shutil
import subprocess

import pytest

from castor.build.model_description_fmi3 import EVENT_INDICATOR_REFERENCES, TIME_VALUE_REFERENCE
from castor.native.library import CSRC, FMI3_SOURCES, SOURCES
from helpers import REPO
from test_sanitizers import MINGW, SANITIZE, WARNINGS, _gcc, assert_clean, run_fuzz

# ASan/UBSan builds of the C sources: c_host, and slow
pytestmark = [pytest.mark.c_host, pytest.mark.slow]

DRIVER = REPO / "tests" / "c" / "fmi3_fuzz.c"
TEST_GUID = "{c0ffee00-0000-4000-8000-00000000fa33}"
MUTATIONS = 500


@pytest.fixture(scope="module")
def guid_dir(tmp_path_factory) -> pathlib.Path:
    """A castor_guid.h for the test build, as the builder writes CastorNative3.fmu's."""
    where = tmp_path_factory.mktemp("guid3")
    (where / "castor_guid.h").write_text(f'#define CASTOR_GUID "{TEST_GUID}"\n#define CASTOR_MODEL_IDENTIFIER '
                                         f'"CastorNative3"\n#define CASTOR_VR_TIME {TIME_VALUE_REFERENCE}u\n'
                                         f"#define CASTOR_VR_FIRST_INDICATOR {EVENT_INDICATOR_REFERENCES[0]}u\n")
    return where


@pytest.fixture(scope="module")
def fuzz3_exe(guid_dir, tmp_path_factory) -> pathlib.Path:
    cc = _gcc()
    if cc is None:
        pytest.skip("no C compiler (gcc or cc)")
    exe = tmp_path_factory.mktemp("asan3") / "fmi3_fuzz"
    # the driver includes castor_fmi3.c (white box); the component's files link beside it. -O0 builds in a
    # third of -O1's time, with the same checks (test_sanitizers.py runs the component at -O1)
    proc = subprocess.run([cc, "-std=c99", "-O0", *SANITIZE, "-I", str(guid_dir), "-I", str(CSRC), str(DRIVER),
                           *[str(CSRC / name) for name in SOURCES], "-lm", "-o", str(exe)],
                          capture_output=True, text=True, timeout=300)
    if proc.returncode != 0 and "sanitize" in proc.stderr and "cannot find" in proc.stderr:
        pytest.skip(f"{cc} cannot build with the sanitizers: {proc.stderr[-300:]}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return exe


def test_the_driver_includes_the_fmi3_glue():
    assert FMI3_SOURCES == ("castor_fmi3.c",) and '#include "castor_fmi3.c"' in DRIVER.read_text()


def test_fmi3_api_under_address_and_undefined_behaviour_sanitizers(fuzz3_exe):
    """Bad values, every call in every state, NULLs, corrupted states, handle edges, a run moved between
    instances: exit 0, no sanitizer report (heap, stack, leaks, UB), every refusal fmi3Error and
    harmless, no fmi3Fatal, every message prefixed with its FMI 3.0 call."""
    proc, summary = run_fuzz(fuzz3_exe, "--seed", "1", "--mutations", str(MUTATIONS))
    assert_clean(proc, summary)
    assert summary["calls"] > 50_000 and summary["error"] > 10_000, summary
    assert summary["mutations"] == MUTATIONS and summary["accepted"] < MUTATIONS // 50, summary
    assert summary["discard"] > 0 and summary["steps"] > 3000 and summary["messages"] > 10_000, summary
    assert summary["events"] >= 2, summary       # the Model Exchange runs crossed the freeplay band


def _glue_warnings(compiler: str, flags: tuple[str, ...], guid_dir: pathlib.Path, out: pathlib.Path,
                   levels: tuple[str, ...]) -> dict[str, str]:
    """{level: the compiler's complaint} about castor_fmi3.c (the component's files are test_sanitizers.py's)."""
    failures = {}
    for level in levels:
        proc = subprocess.run([compiler, *WARNINGS, level, *flags, "-I", str(guid_dir), "-c",
                               str(CSRC / FMI3_SOURCES[0]), "-o", str(out)], capture_output=True, text=True,
                              timeout=120)
        if proc.returncode != 0:
            failures[level] = proc.stderr[-1500:]
    return failures


def test_the_fmi3_glue_is_warning_free_c99(guid_dir, tmp_path):
    """castor_fmi3.c compiles as C99 with -Wall -Wextra -Wpedantic -Werror at -O1, -O2 and -Os with gcc (hosts
    compile sources/ with their own flags) and, when installed, at -O2 (as shipped) with mingw-w64."""
    cc = _gcc()
    if cc is None:
        pytest.skip("no C compiler (gcc or cc)")
    assert _glue_warnings(cc, ("-fPIC", "-fvisibility=hidden"), guid_dir, tmp_path / "glue.o",
                          ("-O1", "-O2", "-Os")) == {}
    if shutil.which(MINGW):
        assert _glue_warnings(MINGW, (), guid_dir, tmp_path / "glue.obj", ("-O2",)) == {}
