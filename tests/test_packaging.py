"""What a user installs: the package's own files, reproducible FMUs, and the path without a compiler."""

from __future__ import annotations

import hashlib
import importlib.resources
import json
import os
import pathlib
import subprocess
import sys
import zipfile

import pytest

import castor
from castor.build.builder import CHASSIS_SCRIPT, SLAVE_SCRIPT, slave_script
from helpers import REPO


def _sha256(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_the_package_carries_what_building_needs():
    """The C sources, the slave scripts, and pythonfmu's export layer as upstream files plus castor's
    patch series (not a patched tree) are package resources (in the wheel too)."""
    from castor.native.library import FMI3_HEADERS, FMI3_SOURCES, FMI_HEADERS, FMI_SOURCES, HEADERS, SOURCES
    csrc = importlib.resources.files("castor.native") / "csrc"
    for name in (*SOURCES, *HEADERS, *FMI_SOURCES, *FMI_HEADERS, *FMI3_SOURCES, *FMI3_HEADERS):
        assert (csrc / name).is_file(), name
    for name in (SLAVE_SCRIPT, CHASSIS_SCRIPT):
        assert slave_script(name).read_text().startswith('"""'), name
    layer = importlib.resources.files("castor.build") / "pythonfmu_export"
    listed = [line.split()[1] for line in (layer / "UPSTREAM.sha1").read_text().splitlines()
              if line and not line.startswith("#")]
    assert "pythonfmu/fmi2.cpp" in listed and "LICENSE" in listed
    for rel in listed:
        assert (layer / "upstream" / rel).is_file(), rel
    assert (layer / "patches" / "0001-borrowed-globals.patch").is_file() and (layer / "PATCHES.md").is_file()
    assert (layer / "glibc_baseline.cpp").is_file()     # castor's own part, compiled beside upstream's
    assert not (layer / "pythonfmu").is_dir() and not (layer / "fmi").is_dir()     # no patched copy


def test_castor_is_imported_from_the_installation_under_test():
    """In CI (CASTOR_EXPECT_INSTALLED=1) the tests run against the installed wheel, not src/."""
    where = pathlib.Path(castor.__file__).resolve()
    if os.environ.get("CASTOR_EXPECT_INSTALLED") == "1":
        assert REPO / "src" not in where.parents, f"castor was imported from the source tree: {where}"
        assert "site-packages" in where.parts
    else:
        assert where.name == "__init__.py"


def _build(kind: str, dest: pathlib.Path, env: dict | None = None) -> subprocess.CompletedProcess:
    builder = "build_chassis_fmu" if kind == "chassis" else "build_fmu"
    code = f"from castor.build.builder import {builder}; print({builder}({str(dest)!r}))"
    return subprocess.run([sys.executable, "-W", "always", "-c", code], capture_output=True, text=True,
                          timeout=300, env=env, cwd=dest.parent)


@pytest.mark.slow
def test_builds_are_byte_identical(castor_fmu, chassis_fmu, tmp_path):
    """The same sources give the same bytes: sorted members, fixed dates, a content-derived GUID."""
    for kind, first in (("castor", castor_fmu), ("chassis", chassis_fmu)):
        again = tmp_path / kind / first.name
        again.parent.mkdir()
        proc = _build(kind, again)
        assert proc.returncode == 0, proc.stderr
        assert _sha256(again) == _sha256(first), kind
    md = zipfile.ZipFile(castor_fmu).read("modelDescription.xml").decode()
    assert "generationDateAndTime" not in md and 'guid="{00000000' not in md


def test_guid_follows_the_content(castor_fmu):
    """The GUID is the hash of the members (the GUID file aside, with the placeholder in the XML):
    recomputed from the built FMU it is the same, and one changed byte changes it."""
    from castor.build.builder import GUID_FILE, GUID_PLACEHOLDER, _content_guid
    with zipfile.ZipFile(castor_fmu) as z:
        members = {name: z.read(name) for name in z.namelist()}
    guid = members.pop(GUID_FILE).decode()
    members["modelDescription.xml"] = members["modelDescription.xml"].replace(guid.encode(),
                                                                              GUID_PLACEHOLDER.encode())
    assert _content_guid(members) == guid and len(guid) == 38
    members["resources/slavemodule.txt"] += b" "
    assert _content_guid(members) != guid


def test_source_date_epoch_sets_the_generation_date(tmp_path):
    dest = tmp_path / "Chassis.fmu"
    proc = _build("chassis", dest, env=dict(os.environ, SOURCE_DATE_EPOCH="1765756800"))
    assert proc.returncode == 0, proc.stderr
    md = zipfile.ZipFile(dest).read("modelDescription.xml").decode()
    assert 'generationDateAndTime="2025-12-15T00:00:00Z"' in md


SIMULATE = """
import json, warnings, sys
import castor
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    a = castor.simulate(castor.Parameters(), t_end=0.2)
    b = castor.simulate(castor.Parameters(), t_end=0.2)
    castor.eigenvalues(castor.Parameters(), 20.0)
from castor.native.library import library_error
print(json.dumps({"delta": a["delta"].tolist(), "same": bool((a["delta"] == b["delta"]).all()),
                  "warnings": [str(w.message) for w in caught], "error": library_error()}))
"""


@pytest.mark.slow
def test_without_a_compiler_everything_falls_back_to_numpy_with_one_warning(tmp_path):
    """The real path: CC points nowhere and the kernel cache is empty (no CASTOR_KERNEL override)."""
    env = {k: v for k, v in os.environ.items() if k != "CASTOR_KERNEL"}
    env.update(CC="/nonexistent", CASTOR_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-c", SIMULATE], capture_output=True, text=True, env=env,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert len(out["warnings"]) == 1 and "numpy backend" in out["warnings"][0], out["warnings"]
    assert "/nonexistent" in out["error"] and out["same"]
    reference = castor.simulate(castor.Parameters(), t_end=0.2, backend="c")
    # same algorithm, other evaluation order: rounding-level differences only
    assert max(abs(x - y) for x, y in zip(out["delta"], reference["delta"])) < 1e-10
    assert not any((tmp_path / "cache").rglob("*.so"))

    fmu = tmp_path / "Castor.fmu"
    proc = _build("castor", fmu, env=env)
    # the FMU runs its semantics in C: without a compiler the build stops, saying why, and writes nothing
    assert proc.returncode != 0 and "CompileError" in proc.stderr and "/nonexistent" in proc.stderr
    assert not fmu.exists() and not list(tmp_path.glob(".Castor.fmu.*"))


def test_a_built_fmu_never_compiles_in_the_host(castor_fmu, tmp_path):
    """Castor.fmu run where no compiler works and the cache is empty: it loads its own bundled library,
    computes the same numbers as the package, and writes nothing into the host user's cache."""
    env = {k: v for k, v in os.environ.items() if k != "CASTOR_KERNEL"}
    env.update(CC="/nonexistent", CXX="/nonexistent", CASTOR_CACHE_DIR=str(tmp_path / "cache"))
    code = ("import sys; from fmpy import simulate_fmu; "
            "r = simulate_fmu(sys.argv[1], stop_time=0.2, output=['delta']); print(repr(float(r['delta'][-1])))")
    proc = subprocess.run([sys.executable, "-c", code, str(castor_fmu)], capture_output=True, text=True, env=env,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    reference = castor.simulate(castor.Parameters(), t_end=0.2, backend="c")
    assert float(proc.stdout) == pytest.approx(reference["delta"][-1], abs=1e-12)
    assert not (tmp_path / "cache").exists()


FAKE_COMPILER = """#!/bin/sh
echo "$0 $*" >> "$CASTOR_FAKE_CC_MARKER"
exit 1
"""


def _with_member(fmu: pathlib.Path, dest: pathlib.Path, suffix: str, change) -> pathlib.Path:
    """A copy of ``fmu`` whose member ending in ``suffix`` is ``change(bytes)`` (same names, order)."""
    with zipfile.ZipFile(fmu) as z, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as out:
        changed = [info.filename for info in z.infolist() if info.filename.endswith(suffix)]
        assert len(changed) == 1, changed
        for info in z.infolist():
            data = z.read(info)
            out.writestr(info, change(data) if info.filename in changed else data)
    return dest


@pytest.mark.slow
def test_a_built_fmu_whose_bundled_library_fails_to_load_fails_cleanly(castor_fmu, tmp_path):
    """Castor.fmu with its bundled libcastor.so cut to 64 bytes, or overwritten with zeros: in a host
    where castor is importable, every compiler name (cc, gcc, c++, g++, clang, $CC, $CXX) is a fake
    that records its call, HOME is empty and CASTOR_CACHE_DIR points to a missing folder,
    fmi2Instantiate returns NULL with one message naming the library and why it did not load
    (the bundle has no fallback that compiles or reads a cache): no compiler runs, no cache
    folder appears. The control: castor itself, in the same environment, does call the fake."""
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "cc").write_text(FAKE_COMPILER)
    (fake / "cc").chmod(0o755)
    for name in ("gcc", "c++", "g++", "clang", "x86_64-linux-gnu-gcc"):
        (fake / name).symlink_to("cc")
    home, cache, marker = tmp_path / "home", tmp_path / "cache", tmp_path / "compiler_ran"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("CASTOR_KERNEL", "XDG_CACHE_HOME")}
    env.update(PATH=f"{fake}{os.pathsep}{env.get('PATH', '')}", HOME=str(home), CC=str(fake / "cc"),
               CXX=str(fake / "c++"), CASTOR_CACHE_DIR=str(cache), CASTOR_FAKE_CC_MARKER=str(marker))
    probe = REPO / "tests" / "hostile_probe.py"
    for label, change in (("truncated", lambda data: data[:64]), ("zeros", lambda data: bytes(len(data)))):
        broken = _with_member(castor_fmu, tmp_path / f"{label}.fmu", "/libcastor.so", change)
        proc = subprocess.run([sys.executable, str(probe), "instantiate", str(broken)], capture_output=True,
                              text=True, env=env, timeout=120, cwd=tmp_path)
        assert proc.returncode == 0, (label, proc.stderr[-2000:])
        r = json.loads(proc.stdout.split("RESULT ", 1)[1])
        assert r["null"], (label, r)
        assert len(r["records"]) == 1, (label, r["records"])
        status, category, text = r["records"][0]
        assert status in (3, 4) and category in ("logStatusError", "logStatusFatal"), (label, r["records"])
        assert "OSError" in text and "libcastor.so" in text, (label, text)
        assert not marker.exists(), (label, marker.read_text())
        assert not cache.exists() and not list(home.iterdir()), (label, list(home.rglob("*")))
    control = subprocess.run([sys.executable, "-c", "from castor.native import library; "
                              "library.load_library(); print(library.library_error())"],
                             capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
    assert control.returncode == 0 and marker.exists(), (control.stdout, control.stderr[-1000:])


def test_license_file_matches_the_metadata():
    import tomllib
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert meta["license"] == "MIT" and (REPO / "LICENSE").read_text().startswith("MIT License")
    pins = [d for d in meta["dependencies"] if "==" in d]
    # ranges, so that castor-shimmy installs beside other packages; the one pin: pythonfmu, whose
    # Python package Castor.fmu carries beside the C++ export layer compiled from 0.7.0's sources
    assert pins == ["pythonfmu==0.7.0"], f"run-time dependencies must be ranges, not pins: {pins}"


def test_the_extras_fit_their_users_and_ci_installs_them_all():
    """pip install castor-shimmy[test] brings what the tests import unconditionally (pytest, sympy for the
    derivation's tests, pyelftools for the glibc baseline's) and what the README's test command runs
    (pytest-xdist: -n 2 --dist loadfile); the checkers and the docs site come from
    [dev], Dask from [dask]; .ci/run installs every extra, so that no test skips there for a missing
    package."""
    import re
    import tomllib
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    names = {extra: {re.split(r"[\[<>=!~ ]", d)[0] for d in deps} for extra, deps in extras.items()}
    assert names["test"] == {"pytest", "sympy", "pyelftools", "pytest-xdist"}, names["test"]
    assert {"mypy", "ruff"} <= names["dev"] and names["docs"] == {"mkdocs", "mkdocstrings"}
    assert "castor-shimmy" in names["dev"], "dev brings the docs extra"
    assert names["dask"] == {"dask"}
    install = next(line for line in (REPO / ".ci" / "run").read_text().splitlines() if '"${WHEEL}[' in line)
    installed = set(re.search(r'"\$\{WHEEL\}\[([^\]]*)\]"', install).group(1).split(","))
    assert installed >= set(extras) - {"docs"}, f".ci/run installs {sorted(installed)} of {sorted(extras)}"


def test_the_fmus_carry_the_patched_export_layer(castor_fmu, chassis_fmu):
    """Both FMUs ship the layer compiled from pythonfmu_export/upstream/ with patches/ applied, not
    pythonfmu's stock binary (the test machines have a C++ compiler and the Python headers)."""
    from castor.build.export_layer import export_layer_bytes
    patched = export_layer_bytes()
    import importlib.metadata
    # the installed distribution's file (the module 'pythonfmu' may be an FMU's bundled copy here)
    stock = pathlib.Path(importlib.metadata.distribution("pythonfmu").locate_file(
        "pythonfmu/resources/binaries/linux64/libpythonfmu-export.so")).read_bytes()
    assert patched != stock
    for fmu in (castor_fmu, chassis_fmu):
        model = fmu.stem
        assert zipfile.ZipFile(fmu).read(f"binaries/linux64/{model}.so") == patched, fmu.name


def test_the_pythonfmu_fmus_ship_linux64_only_and_no_stock_binary(castor_fmu, chassis_fmu, vehicle_fmu):
    """Castor.fmu, Chassis.fmu and Vehicle.fmu hold one binary, binaries/linux64/<model>.so (the
    patched layer): no binaries/win64 (pythonfmu's stock Castor.dll carried none of the fixes and
    crashes hosts; Windows users get CastorNative.fmu) and no other platform folder, and no member
    has the bytes of a binary that pythonfmu's distribution ships (linux64 .so, win64 .dll)."""
    import importlib.metadata
    stock = [importlib.metadata.distribution("pythonfmu").locate_file(f) for f in
             importlib.metadata.distribution("pythonfmu").files or [] if "/binaries/" in str(f)]
    stock_bytes = {pathlib.Path(path).read_bytes() for path in stock}
    assert {pathlib.PurePath(str(p)).parent.name for p in stock} >= {"linux64", "win64"}, stock
    for fmu in (castor_fmu, chassis_fmu, vehicle_fmu):
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            assert [n for n in names if n.startswith("binaries/")] == [f"binaries/linux64/{fmu.stem}.so"], \
                (fmu.name, names)
            assert not [n for n in names if "win64" in n or n.lower().endswith(".dll")], fmu.name
            assert not [n for n in names if z.read(n) in stock_bytes], fmu.name


def test_every_fmu_carries_the_package_version(castor_fmu, native_fmu, chassis_fmu, vehicle_fmu):
    """One version: each FMU's modelDescription version is castor-shimmy's (the metadata's), the
    builder writing it into the Chassis and Vehicle slaves, which carry no version of their own."""
    from fmpy import read_model_description
    for fmu in (castor_fmu, native_fmu, chassis_fmu, vehicle_fmu):
        assert read_model_description(str(fmu)).version == castor.__version__, fmu.name
    for name in (CHASSIS_SCRIPT, "castor_vehicle_slave.py"):
        assert 'VERSION = "0+unknown"' in slave_script(name).read_text(), name


# ------------------------------------------------------------------ per-build module names

PER_BUILD = r"^(castor_fmu_[0-9a-f]{16}_slave|castor_(chassis|vehicle)_slave_[0-9a-f]{16})$"


def test_every_pythonfmu_fmu_names_its_modules_per_build(castor_fmu, chassis_fmu, vehicle_fmu):
    """Castor.fmu, Chassis.fmu and Vehicle.fmu import their slave (and Vehicle.fmu its equations) under
    names that are a hash of the build (castor.build.builder._per_build_names; Castor.fmu's bundle):
    slavemodule.txt names a per-build module whose script is in resources/, no script keeps a fixed
    name, and Vehicle.fmu's slave imports its equations under theirs."""
    import re
    for fmu in (castor_fmu, chassis_fmu, vehicle_fmu):
        with zipfile.ZipFile(fmu) as z:
            module = z.read("resources/slavemodule.txt").decode()
            assert re.match(PER_BUILD, module), (fmu.name, module)
            assert f"resources/{module}.py" in z.namelist(), fmu.name
            fixed = {"resources/castor_chassis_slave.py", "resources/castor_vehicle_slave.py",
                     "resources/castor_vehicle_equations.py", "resources/castor_fmu_slave.py"}
            assert not fixed & set(z.namelist()), fmu.name
            if fmu == vehicle_fmu:
                suffix = module.rsplit("_", 1)[1]
                assert f"import castor_vehicle_equations_{suffix} as eq" in z.read(f"resources/{module}.py").decode()
                assert f"resources/castor_vehicle_equations_{suffix}.py" in z.namelist()


def test_per_build_names_follow_the_content():
    """The same resources give the same names (builds stay byte for byte reproducible); one byte more in
    any resource (here the equations) gives new names to every module of the build, and the slave's
    imports of the renamed modules follow (import and from-import), other imports untouched."""
    from castor.build.builder import _per_build_names
    members = {"resources/slavemodule.txt": b"castor_vehicle_slave",
               "resources/castor_vehicle_slave.py": b"import math\nimport castor_vehicle_equations as eq\n"
                                                    b"from castor_vehicle_equations import step\n",
               "resources/castor_vehicle_equations.py": b"def step(): pass\n", "modelDescription.xml": b"<x/>"}
    sources = ["castor_vehicle_slave.py", "castor_vehicle_equations.py"]
    first, again = _per_build_names(dict(members), sources), _per_build_names(dict(members), sources)
    changed = _per_build_names({**members, "resources/castor_vehicle_equations.py": b"def step(): pass\n\n"},
                               sources)
    assert first == again
    slave, other = first["resources/slavemodule.txt"].decode(), changed["resources/slavemodule.txt"].decode()
    assert slave != other and slave.startswith("castor_vehicle_slave_") and other.startswith("castor_vehicle_slave_")
    suffix = slave.rsplit("_", 1)[1]
    text = first[f"resources/{slave}.py"].decode()
    assert text == (f"import math\nimport castor_vehicle_equations_{suffix} as eq\n"
                    f"from castor_vehicle_equations_{suffix} import step\n")
    assert first["modelDescription.xml"] == b"<x/>"


@pytest.mark.slow
def test_two_pythonfmu_fmus_in_one_process_import_their_own_modules(chassis_fmu, vehicle_fmu, castor_fmu, tmp_path):
    """Chassis.fmu, Vehicle.fmu and Castor.fmu run in one interpreter (fmpy in a fresh process: pythonfmu's
    layer imports the slaves into it) and each per-build module in sys.modules is the file of its own
    extracted FMU; no fixed slave name is imported."""
    import re
    code = f"""
import json, sys
from fmpy import extract, simulate_fmu
found = {{}}
for fmu in {[str(chassis_fmu), str(vehicle_fmu), str(castor_fmu)]!r}:
    folder = str(extract(fmu))
    simulate_fmu(folder, stop_time=0.002, step_size=0.001)
    module = open(folder + "/resources/slavemodule.txt").read()
    found[module] = (sys.modules[module].__file__, folder)
print(json.dumps([found, sorted(m for m in sys.modules if m.startswith("castor_") and "_slave" in m)]))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    found, imported = json.loads(proc.stdout.splitlines()[-1])
    assert len(found) == 3 and sorted(found) == imported, (found, imported)
    for module, (path, folder) in found.items():
        assert re.match(PER_BUILD, module), module
        assert pathlib.Path(path).resolve().is_relative_to(pathlib.Path(folder).resolve()), (module, path, folder)
