"""Compile pythonfmu's export layer, patched, for this platform.

pythonfmu 0.7.0's stock binary corrupts the heap and crashes hosts (see
``pythonfmu_export/PATCHES.md``). ``pythonfmu_export/upstream/`` holds that release's C++ export
layer exactly as upstream ships it, and ``pythonfmu_export/patches/`` castor's fixes as a numbered
series of ``git format-patch`` files. The builder copies upstream into a temporary folder, applies the
series there with `castor.build.patches` (exact context, no fuzz: a patch that does not apply stops
the build and names itself), and compiles the result into every pythonfmu FMU it builds. It fails with
a clear message when it cannot (no C++ compiler, no Python headers): it never ships the stock binary.
The library is cached by `castor.native.toolchain` under a hash of the upstream files, the
patches, the flags, the compiler and the Python headers, so a build compiles once (about 10 s).

The layer needs no newer glibc than 2.17 and no libstdc++ of the host (manylinux2014; docs/tooling.md):
libstdc++ is linked statically with its symbols hidden, and castor's ``pythonfmu_export/glibc_baseline.cpp``
binds the few glibc functions that libstdc++.a refers to by newer versions to their 2.17 ones
(``--wrap``, `LINK_FLAGS`).
"""

from __future__ import annotations

import pathlib
import platform
import shutil
import sysconfig
import tempfile

from castor.native.toolchain import CompileError, cached_build, find_compiler, run_compiler

from .patches import PatchError, apply_series, series

__all__ = ["LAYER_DIR", "UPSTREAM_DIR", "PATCH_DIR", "export_layer_bytes", "patched_tree", "platform_folder",
           "upstream_files"]

LAYER_DIR = pathlib.Path(__file__).resolve().parent / "pythonfmu_export"
UPSTREAM_DIR = LAYER_DIR / "upstream"
PATCH_DIR = LAYER_DIR / "patches"
BASELINE_SOURCE = LAYER_DIR / "glibc_baseline.cpp"   # castor's own: compiled beside upstream's sources
SOURCES = ("pythonfmu/fmi2.cpp", "pythonfmu/PySlaveInstance.cpp", BASELINE_SOURCE.name)
# Py_LIMITED_API: the stable ABI, as pythonfmu's own CMake build uses it; sections per function, so
# that --gc-sections leaves out the parts of libstdc++.a the layer does not use
CXXFLAGS = ("-std=c++17", "-O2", "-shared", "-fPIC", "-DPy_LIMITED_API", "-ffunction-sections", "-fdata-sections")
# the glibc functions libstdc++.a (GCC 12, glibc 2.36) refers to by versions newer than 2.17
WRAPPED = ("pthread_create", "pthread_join", "pthread_once", "fstat64")
# libstdc++ inside, hidden (a C++ host keeps its own); libpthread.so.0 listed, where glibc < 2.34 keeps
# the pthread functions
LINK_FLAGS = ("-static-libstdc++", "-Wl,--exclude-libs,ALL", "-Wl,--gc-sections",
              "-Wl," + ",".join(f"--wrap={name}" for name in WRAPPED), "-Wl,--no-as-needed", "-l:libpthread.so.0")


def platform_folder() -> str | None:
    """The FMI binaries folder this machine builds for, or None where no build is supported."""
    if platform.system() == "Linux" and platform.machine() in ("x86_64", "AMD64"):
        return "linux64"
    return None


def _python_include() -> pathlib.Path:
    include = pathlib.Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        raise CompileError(f"Python.h not found in {include}: the patched export layer needs the Python "
                           "development headers (Debian: apt-get install python3-dev)")
    return include


def upstream_files() -> list[pathlib.Path]:
    """The files of the pristine upstream tree, relative to ``UPSTREAM_DIR``, sorted."""
    return sorted(path.relative_to(UPSTREAM_DIR) for path in UPSTREAM_DIR.rglob("*") if path.is_file())


def patched_tree(dest: str | pathlib.Path) -> pathlib.Path:
    """Copy the upstream tree into the new folder ``dest`` and apply the patch series to it; returns
    ``dest``. PatchError when the series does not apply (the message names the patch)."""
    dest = pathlib.Path(dest)
    dest.mkdir(parents=True)
    for rel in upstream_files():
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(UPSTREAM_DIR / rel, dest / rel)
    apply_series(dest, series(PATCH_DIR))
    return dest


def export_layer_bytes() -> bytes:
    """The compiled patched export layer (a shared library's bytes), compiled if not cached.

    Raises CompileError when this platform, a C++ compiler or the Python headers are missing, when the
    patch series does not apply to the upstream tree, or when the compilation fails.
    """
    if platform_folder() is None:
        raise CompileError(f"building the export layer is supported on linux64 only, not "
                           f"{platform.system()} {platform.machine()}")
    include = _python_include()
    compiler = find_compiler("c++")
    with tempfile.TemporaryDirectory(prefix="castor-export-layer-") as tmp:
        # applied at every call, cached or not: a series that no longer applies is never hidden by a cache
        try:
            tree = patched_tree(pathlib.Path(tmp) / "src")
            shutil.copyfile(BASELINE_SOURCE, tree / BASELINE_SOURCE.name)
            patches = series(PATCH_DIR)
        except PatchError as exc:
            raise CompileError(f"the export layer's patch series does not apply to pythonfmu's sources "
                               f"(pythonfmu_export/upstream/): {exc}") from None
        parts: list[bytes | str] = [" ".join(CXXFLAGS + LINK_FLAGS), compiler, platform.machine(),
                                    (include / "patchlevel.h").read_bytes(), BASELINE_SOURCE.read_bytes()]
        for rel in upstream_files():
            parts += [f"upstream/{rel.as_posix()}", (UPSTREAM_DIR / rel).read_bytes()]
        for patch in patches:
            parts += [f"patches/{patch.name}", patch.read_bytes()]

        def build(dest: pathlib.Path) -> None:
            run_compiler([compiler, *CXXFLAGS, "-I.", f"-I{include}", *SOURCES, *LINK_FLAGS], dest, tree,
                         "the export layer")

        _, data = cached_build("pythonfmu-export.so", parts, build)
    return data
