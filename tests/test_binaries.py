"""The binaries castor builds and ships: a glibc baseline, and builds that repeat byte for byte.

- Every linux64 binary (the library the Python API loads, CastorNative.so, Castor.fmu's export
  layer and its bundled library, Chassis.so, Vehicle.so) needs no symbol version newer than the
  manylinux2014 policy's: GLIBC_2.17, GLIBCXX_3.4.19, CXXABI_1.3.7, GCC_4.8.0. The versions are read
  from the ELF files' version-needed tables with pyelftools, and a failure names the symbols.
- Two builds of every FMU from fresh caches, in different folders, with different umasks and
  temporary folders, the second with every process's clock ten years later (libfaketime, when
  installed: CI installs it), give the same bytes; with SOURCE_DATE_EPOCH set, again, and the
  modelDescription carries that date. (docs/tooling.md, "Binaries")
"""

from __future__ import annotations

import io
import os
import pathlib
import platform
import re
import shutil
import subprocess
import sys
import zipfile

import pytest


pytestmark = pytest.mark.skipif(sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64"),
                                reason="castor builds linux64 binaries on x86-64 Linux")

# auditwheel's manylinux2014 policy: the newest version of each versioned library's symbols
BASELINE = {"GLIBC": (2, 17), "GLIBCXX": (3, 4, 19), "CXXABI": (1, 3, 7), "GCC": (4, 8, 0)}
VERSION = re.compile(r"^(GLIBC|GLIBCXX|CXXABI|GCC)_([0-9.]+)$")
FAKETIME = pathlib.Path("/usr/lib/x86_64-linux-gnu/faketime/libfaketime.so.1")


def needed_versions(data: bytes) -> dict[str, set[str]]:
    """The symbol versions an ELF shared library needs (its .gnu.version_r), each with the symbols
    bound to it (its .gnu.version over .dynsym)."""
    from elftools.elf.elffile import ELFFile
    elf = ELFFile(io.BytesIO(data))
    verneed = elf.get_section_by_name(".gnu.version_r")
    versym = elf.get_section_by_name(".gnu.version")
    dynsym = elf.get_section_by_name(".dynsym")
    assert verneed is not None and versym is not None and dynsym is not None, "not a versioned shared library"
    index = {aux["vna_other"]: aux.name for _, auxes in verneed.iter_versions() for aux in auxes}
    found: dict[str, set[str]] = {name: set() for name in index.values()}
    for i, symbol in enumerate(dynsym.iter_symbols()):
        ndx = versym.get_symbol(i)["ndx"]
        if isinstance(ndx, int) and (ndx & 0x7fff) in index:
            found[index[ndx & 0x7fff]].add(symbol.name)
    return found


def above_baseline(data: bytes) -> list[str]:
    """'VERSION: symbols' for each needed version newer than the baseline's (none: [])."""
    problems = []
    for version, symbols in sorted(needed_versions(data).items()):
        match = VERSION.match(version)
        assert match, f"a symbol version outside the policy's libraries: {version} ({sorted(symbols)})"
        if tuple(int(part) for part in match.group(2).split(".")) > BASELINE[match.group(1)]:
            problems.append(f"{version}: {', '.join(sorted(symbols))}")
    return problems


@pytest.mark.c_host
def test_the_reader_finds_a_version_above_the_baseline():
    """The checker can fail: this Python's own libc (glibc 2.36 on the development machine, at least
    2.17 anywhere) has the default versions of its own symbols, and a library built here that calls a
    function glibc versioned after 2.17 (getentropy, 2.25) is reported with that symbol."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        source = pathlib.Path(tmp) / "probe.c"
        source.write_text("#include <unistd.h>\nint probe(void *b) { return getentropy(b, 8); }\n")
        subprocess.run([cc, "-shared", "-fPIC", "-O2", str(source), "-o", str(source.with_suffix(".so"))],
                       check=True, capture_output=True)
        data = source.with_suffix(".so").read_bytes()
    assert above_baseline(data) == ["GLIBC_2.25: getentropy"]


def test_the_python_apis_library_needs_glibc_2_17_at_most():
    """The castor library the Python API loads (and Castor.fmu bundles): its sin, cos, tan, atan, tanh,
    pow and hypot are castor's own (castor_libm.c), so no pow@GLIBC_2.29 or hypot@GLIBC_2.35."""
    from castor.native.library import library_bytes
    _, data = library_bytes()
    assert above_baseline(data) == []
    imported = set().union(*needed_versions(data).values())
    assert imported.isdisjoint({"sin", "cos", "sincos", "tan", "atan", "tanh", "pow", "hypot"}), sorted(imported)


def _linux_binaries(fmu: pathlib.Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as archive:
        return {name: archive.read(name) for name in archive.namelist()
                if name.endswith(".so") and (name.startswith("binaries/linux64/") or name.startswith("resources/"))}


@pytest.mark.slow
@pytest.mark.parametrize("fixture", ["castor_fmu", "native_fmu", "chassis_fmu", "vehicle_fmu"])
def test_every_linux64_binary_of_every_fmu_needs_glibc_2_17_at_most(fixture, request):
    """binaries/linux64/*.so and the libraries under resources/ of each FMU: no symbol version above
    manylinux2014's; the export layer needs no libstdc++ at all (linked in, hidden)."""
    fmu = request.getfixturevalue(fixture)
    binaries = _linux_binaries(fmu)
    assert any(name.startswith("binaries/linux64/") for name in binaries), sorted(binaries)
    for name, data in binaries.items():
        assert above_baseline(data) == [], f"{fmu.name}: {name} needs newer versions than manylinux2014's"
        if fixture != "native_fmu" and name.startswith("binaries/"):
            assert not any(v.startswith(("GLIBCXX", "CXXABI")) for v in needed_versions(data)), name


# ------------------------------------------------------------------ reproducible builds

BUILD_ALL = """
import sys
from castor.build.builder import build_chassis_fmu, build_fmu, build_native_fmu, build_vehicle_fmu
out = sys.argv[1]
for build, name in ((build_fmu, "Castor"), (build_native_fmu, "CastorNative"), (build_chassis_fmu, "Chassis"),
                    (build_vehicle_fmu, "Vehicle")):
    build(f"{out}/{name}.fmu")
"""
FMUS = ("Castor.fmu", "CastorNative.fmu", "Chassis.fmu", "Vehicle.fmu")


def _build_all(where: pathlib.Path, cache: pathlib.Path, depth: int, umask: int, later: bool,
               epoch: str | None) -> pathlib.Path:
    """Every FMU built in a subprocess working in ``where``, with the cache ``cache``, its own
    temporary folder, the output ``depth`` folders down; with ``later``, under libfaketime ten years on."""
    out = where.joinpath(*[f"level{i}" for i in range(depth)], "out")
    out.mkdir(parents=True, exist_ok=True)
    (where / "tmp").mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k not in ("SOURCE_DATE_EPOCH", "LD_PRELOAD", "FAKETIME")}
    env.update(CASTOR_CACHE_DIR=str(cache), TMPDIR=str(where / "tmp"))
    if epoch is not None:
        env["SOURCE_DATE_EPOCH"] = epoch
    if later:
        env.update(LD_PRELOAD=str(FAKETIME), FAKETIME="+3650d")
    proc = subprocess.run([sys.executable, "-c", BUILD_ALL, str(out)], cwd=where, env=env, capture_output=True,
                          text=True, timeout=900, preexec_fn=lambda: os.umask(umask))
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def _differences(a: pathlib.Path, b: pathlib.Path) -> list[str]:
    """The members (and archive headers) in which two FMUs differ."""
    if a.read_bytes() == b.read_bytes():
        return []
    with zipfile.ZipFile(a) as za, zipfile.ZipFile(b) as zb:
        names = sorted(set(za.namelist()) | set(zb.namelist()))
        found = [name for name in names if name not in za.namelist() or name not in zb.namelist()
                 or za.read(name) != zb.read(name)]
        found += [f"{i.filename} (header)" for i, j in zip(za.infolist(), zb.infolist())
                  if (i.filename, i.date_time, i.external_attr) != (j.filename, j.date_time, j.external_attr)]
    return found or ["the archives (same members)"]


@pytest.fixture(scope="module")
def two_builds(tmp_path_factory) -> tuple[pathlib.Path, pathlib.Path, pathlib.Path, pathlib.Path]:
    """Every FMU built twice from fresh caches: in different folders, umasks 022 and 077, the second with
    the clock ten years later; the caches are kept for the SOURCE_DATE_EPOCH builds."""
    if not FAKETIME.is_file():
        pytest.skip("libfaketime is not installed (Debian: faketime; CI installs it)")
    first, second = tmp_path_factory.mktemp("build_a"), tmp_path_factory.mktemp("elsewhere") / "b"
    second.mkdir()
    out_a = _build_all(first, first / "cache", 0, 0o022, later=False, epoch=None)
    out_b = _build_all(second, second / "cache", 2, 0o077, later=True, epoch=None)
    return first, second, out_a, out_b


@pytest.mark.slow
def test_two_builds_from_fresh_caches_at_different_times_are_byte_identical(two_builds):
    """Every file of every FMU, the win64 DLL included (no PE time stamp, a fixed preferred base), the
    same bytes: nothing depends on the folder, the cache, the umask or the clock."""
    _, _, out_a, out_b = two_builds
    for name in FMUS:
        assert (out_a / name).is_file(), name
        assert _differences(out_a / name, out_b / name) == [], name
    with zipfile.ZipFile(out_a / "CastorNative.fmu") as archive:
        members = archive.namelist()
    if shutil.which("x86_64-w64-mingw32-gcc"):
        assert "binaries/win64/CastorNative.dll" in members


@pytest.mark.slow
def test_builds_with_source_date_epoch_are_identical_and_carry_its_date(two_builds):
    """SOURCE_DATE_EPOCH = 1700000000 in both (the caches warm): the same bytes again, and each
    modelDescription's generationDateAndTime is that moment (without it there is none)."""
    first, second, out_a, _ = two_builds
    epoch_a = _build_all(first / "epoch", first / "cache", 0, 0o022, later=False, epoch="1700000000")
    epoch_b = _build_all(second / "epoch", second / "cache", 1, 0o077, later=True, epoch="1700000000")
    for name in FMUS:
        assert _differences(epoch_a / name, epoch_b / name) == [], name
        with zipfile.ZipFile(epoch_a / name) as archive:
            text = archive.read("modelDescription.xml").decode()
        with zipfile.ZipFile(out_a / name) as archive:
            undated = archive.read("modelDescription.xml").decode()
        assert 'generationDateAndTime="2023-11-14T22:13:20Z"' in text, name
        assert "generationDateAndTime" not in undated, name
