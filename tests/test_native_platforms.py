"""CastorNative.fmu on the platforms it does not ship a binary for, and on win64.

- its sources/ compile alone, as fmpy and other hosts compile them (``cc -shared -fPIC -O2
  sources/*.c -lm``), into a binary that gives the shipped binary's results;
- fmpy's own build of the sources (``fmpy.util.compile_platform_binary`` in older fmpy,
  ``fmpy.build.build_platform_binary`` with CMake since 0.3.23) gives them too;
- binaries/win64/CastorNative.dll, loaded with LoadLibrary by a host cross-compiled with
  mingw-w64 (tests/c/fig4_host.c) under wine, gives the linux64 library's results bit for bit
  over a representative set of configurations (benchmarks/bench_platforms.py's, which measures
  the whole set at several steps), and imports nothing but Windows' own DLLs.

CI installs gcc-mingw-w64-x86-64, wine64 and valgrind (.ci/run); without them these tests skip
and say why.
"""

from __future__ import annotations

import pathlib
import platform
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from helpers import REPO

HOST = REPO / "tests" / "c" / "fig4_host.c"
MINGW = "x86_64-w64-mingw32-gcc"
COLUMNS = ["t", "delta", "delta_dot", "psi", "psi_dot", "F_lat", "F_normal", "M_A_z", "energy"]
FMPY_OUTPUTS = ["delta", "delta_dot", "psi", "F_lat", "F_normal", "M_A_z", "energy"]
# Windows' own DLLs: the kernel and the C runtime (msvcrt, or the UCRT and its API sets)
SYSTEM_DLL = re.compile(r"^(kernel32|msvcrt|ucrtbase|api-ms-win-[a-z0-9-]+)\.dll$", re.IGNORECASE)

# mingw-w64, wine and fmpy's own compile of sources/: c_host, and slow
pytestmark = [pytest.mark.skipif(sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64"),
                                reason="the native FMU's tests run on linux64"), pytest.mark.c_host, pytest.mark.slow]


def _cc() -> str:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    return cc


@pytest.fixture(scope="module")
def unzipped(native_fmu, tmp_path_factory) -> pathlib.Path:
    where = tmp_path_factory.mktemp("native_fmu")
    zipfile.ZipFile(native_fmu).extractall(where)
    return where


@pytest.fixture(scope="module")
def guid(unzipped) -> str:
    return ET.parse(unzipped / "modelDescription.xml").getroot().get("guid")


@pytest.fixture(scope="module")
def linux_host(unzipped, tmp_path_factory) -> pathlib.Path:
    """tests/c/fig4_host.c for Linux (dlopen), from the FMU's own headers."""
    exe = tmp_path_factory.mktemp("fig4_linux") / "fig4_host"
    proc = subprocess.run([_cc(), "-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-I",
                           str(unzipped / "sources"), str(HOST), "-ldl", "-o", str(exe)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def fig4_rows(stdout: str) -> np.ndarray:
    lines = stdout.splitlines()
    assert lines and lines[-1] == "end ok t=1.000000000", lines[-3:]
    rows = np.array([[float(x) for x in line.split()] for line in lines if line[:1].isdigit()])
    assert rows.shape == (1001, len(COLUMNS)), rows.shape
    return rows


def run_fig4(host: pathlib.Path, library: pathlib.Path, guid: str) -> np.ndarray:
    proc = subprocess.run([str(host), str(library), guid], capture_output=True, text=True, timeout=120, env={})
    assert proc.returncode == 0, proc.stderr[-2000:]
    return fig4_rows(proc.stdout)


@pytest.fixture(scope="module")
def linux_rows(linux_host, unzipped, guid) -> np.ndarray:
    return run_fig4(linux_host, unzipped / "binaries" / "linux64" / "CastorNative.so", guid)


def assert_close(rows: np.ndarray, reference: np.ndarray, what: str) -> int:
    """Each column to 1e-12 of its largest magnitude; returns the number of rows not bit-identical."""
    for i, name in enumerate(COLUMNS):
        scale = max(np.max(np.abs(reference[:, i])), 1e-300)
        np.testing.assert_allclose(rows[:, i], reference[:, i], rtol=0, atol=1e-12 * scale, err_msg=f"{what}: {name}")
    return int(np.count_nonzero(np.any(rows != reference, axis=1)))


# ------------------------------------------------------------------ sources/ alone

def test_sources_alone_compile_into_a_binary_with_the_shipped_results(unzipped, linux_host, linux_rows, guid,
                                                                      tmp_path):
    """sources/*.c and nothing else, compiled as fmpy's compile_platform_binary does: the Fig. 4
    case to 1e-12, and bit for bit on x86-64 (the same compiler; no FMA contraction at the
    default -march), in the C host and in fmpy with the binary in place of the shipped one."""
    sources = sorted((unzipped / "sources").glob("*.c"))
    root = ET.parse(unzipped / "modelDescription.xml").getroot()
    listed = [f.get("name") for f in root.find("CoSimulation").iter("File")]
    assert sorted(listed) == [p.name for p in sources], (listed, sources)
    assert [f.get("name") for f in root.find("ModelExchange").iter("File")] == listed     # one binary, both
    built = tmp_path / "CastorNative.so"
    proc = subprocess.run([_cc(), "-shared", "-fPIC", "-O2", *[p.name for p in sources], "-lm", "-o", str(built)],
                          cwd=unzipped / "sources", capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = run_fig4(linux_host, built, guid)
    assert assert_close(rows, linux_rows, "sources compiled alone") == 0
    # the FMU with the compiled binary in place of the shipped one, run by fmpy
    import fmpy
    swapped = tmp_path / "swapped"
    shutil.copytree(unzipped, swapped)
    shutil.copy(built, swapped / "binaries" / "linux64" / "CastorNative.so")
    ours = fmpy.simulate_fmu(str(swapped), stop_time=1.0, step_size=1e-3, output_interval=1e-3, output=FMPY_OUTPUTS)
    shipped = fmpy.simulate_fmu(str(unzipped), stop_time=1.0, step_size=1e-3, output_interval=1e-3,
                                output=FMPY_OUTPUTS)
    assert len(ours) == len(shipped) == 1001
    assert all(np.array_equal(ours[name], shipped[name]) for name in FMPY_OUTPUTS)


def test_fmpys_own_build_of_the_sources_gives_the_shipped_results(native_fmu, unzipped, tmp_path):
    """fmpy compiles sources/ itself (no network): compile_platform_binary (fmpy < 0.3.23) or
    build_platform_binary with CMake (fmpy 0.3.23 on, which writes binaries/linux64 in the
    unzipped FMU). Its binary runs in fmpy with the shipped binary's results, bit for bit on x86-64.
    (Its CMake template links no libm: the binary loads in a process that has libm, as fmpy's.)"""
    import fmpy
    import fmpy.util
    work = tmp_path / "fmpy_build"
    shutil.copytree(unzipped, work)
    shutil.rmtree(work / "binaries")
    if hasattr(fmpy.util, "compile_platform_binary"):
        copy = tmp_path / "CastorNative.fmu"
        with zipfile.ZipFile(native_fmu) as source, zipfile.ZipFile(copy, "w") as target:
            for item in source.infolist():
                if not item.filename.startswith("binaries/"):
                    target.writestr(item, source.read(item))
        fmpy.util.compile_platform_binary(str(copy))
        target_fmu = str(copy)
    else:
        if shutil.which("cmake") is None:
            pytest.skip(f"fmpy {fmpy.__version__} builds sources/ with CMake, which is not installed")
        (tmp_path / "cmake").mkdir()
        proc = subprocess.run([sys.executable, "-c", "import sys; from fmpy.build import build_platform_binary; "
                               "build_platform_binary(sys.argv[1], build_dir=sys.argv[2])", str(work),
                               str(tmp_path / "cmake")], capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, (proc.stdout[-2000:], proc.stderr[-2000:])
        assert (work / "binaries" / "linux64" / "CastorNative.so").is_file()
        target_fmu = str(work)
    theirs = fmpy.simulate_fmu(target_fmu, stop_time=1.0, step_size=1e-3, output_interval=1e-3, output=FMPY_OUTPUTS)
    shipped = fmpy.simulate_fmu(str(unzipped), stop_time=1.0, step_size=1e-3, output_interval=1e-3,
                                output=FMPY_OUTPUTS)
    for name in FMPY_OUTPUTS:
        scale = max(np.max(np.abs(shipped[name])), 1e-300)
        np.testing.assert_allclose(theirs[name], shipped[name], rtol=0, atol=1e-12 * scale, err_msg=name)
    assert all(np.array_equal(theirs[name], shipped[name]) for name in FMPY_OUTPUTS)


# ------------------------------------------------------------------ win64

def _objdump() -> str:
    found = shutil.which("x86_64-w64-mingw32-objdump") or shutil.which("objdump")
    if found is None:
        pytest.skip("no objdump (Debian: binutils-mingw-w64-x86-64, with gcc-mingw-w64-x86-64)")
    return found


def test_win64_dll_imports_only_windows_system_dlls(unzipped):
    """binaries/win64/CastorNative.dll: its runtime linked statically, so a Windows host needs no
    mingw DLL (libgcc_s_seh-1, libwinpthread-1) or MSVC redistributable; and it exports the FMI 2.0
    co-simulation functions."""
    dll = unzipped / "binaries" / "win64" / "CastorNative.dll"
    if not dll.is_file():
        pytest.skip(f"CastorNative.fmu was built without binaries/win64 ({MINGW} missing)")
    dump = subprocess.run([_objdump(), "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    imported = re.findall(r"DLL Name: (\S+)", dump)
    assert imported and all(SYSTEM_DLL.match(name) for name in imported), imported
    exported = set(re.findall(r"\]\s+(fmi2\w+)", dump))
    needed = {"fmi2GetVersion", "fmi2GetTypesPlatform", "fmi2Instantiate", "fmi2FreeInstance", "fmi2SetupExperiment",
              "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset",
              "fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean", "fmi2SetBoolean",
              "fmi2GetString", "fmi2SetString", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
              "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
              "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
              "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "fmi2SetDebugLogging",
              "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives"}
    assert needed <= exported, needed - exported


@pytest.fixture(scope="module")
def platforms(native_fmu, tmp_path_factory):
    """Both binaries with their hosts and a wine prefix of its own (benchmarks/bench_platforms.py)."""
    if shutil.which(MINGW) is None:
        pytest.skip(f"{MINGW} is not installed (Debian: gcc-mingw-w64-x86-64), so no win64 host or DLL")
    sys.path.insert(0, str(REPO / "benchmarks"))
    import bench_platforms
    if bench_platforms.wine_program() is None:
        pytest.skip("wine is not installed (Debian: wine64; CI installs it)")
    both = bench_platforms.Platforms(native_fmu, tmp_path_factory.mktemp("platforms"))
    yield bench_platforms, both
    both.close()


def test_win64_dll_under_wine_gives_the_linux64_bits_in_every_configuration(platforms):
    """Every configuration of bench_platforms.CONFIGURATIONS (rigid wheel, tilted axis, elastic and
    yawing support, tyre, saturation, dry friction, freeplay, all at once), 1 s in steps of 1 ms, in
    the win64 DLL under wine (loaded with LoadLibrary by a host cross-compiled with mingw-w64) and in
    the linux64 library: the same settings bit for bit, both complete (fmi2OK), every output row
    bit-identical, and so the derivatives at the end. Both binaries compute sin, cos, tan, atan, tanh,
    pow and hypot with castor_libm.c and everything else with IEEE 754's exact operations, so there is
    nothing to round differently
    (before castor_libm.c, Windows' maths library made delta differ by up to 1.8e-7 relative with
    friction; docs/validation.md)."""
    bench, both = platforms
    for name, values in bench.CONFIGURATIONS.items():
        (set_l, rows_l, end_l), (set_w, rows_w, end_w) = both.run(values, 1e-3)
        # the settings, then the derivatives at the end (directional and in time): the same bits
        assert set_l == set_w and len(set_l) == len(values) + 3, (name, set_l, set_w)
        assert set_l[-1].startswith("derivatives ") and len(set_l[-1].split()) == 1 + 3 * 8, (name, set_l[-1])
        assert end_l == end_w == "end ok t=1.000000000", (name, end_l, end_w)
        assert rows_l.shape == (1001, len(COLUMNS)), (name, rows_l.shape)
        differing, relative = bench.compare(rows_l, rows_w)
        assert differing == 0, (name, differing, relative)
