"""Compile the patched pythonfmu export layer (``pythonfmu_export/``) for this platform.

pythonfmu 0.7.0's stock binary corrupts the heap and crashes hosts (see
``pythonfmu_export/PATCHES.md``). The builder therefore compiles the patched
sources into every pythonfmu FMU it builds, and fails with a clear message when it
cannot (no C++ compiler, no Python headers): it never ships the stock binary. The
library is cached by :mod:`castor.native.toolchain` under a hash of the sources,
flags, compiler and Python headers, so a build compiles once (about 10 s).
"""

from __future__ import annotations

import pathlib
import platform
import sysconfig

from castor.native.toolchain import CompileError, cached_build, find_compiler, run_compiler

__all__ = ["SOURCE_DIR", "export_layer_bytes", "platform_folder"]

SOURCE_DIR = pathlib.Path(__file__).resolve().parent / "pythonfmu_export"
SOURCES = ("pythonfmu/fmi2.cpp", "pythonfmu/PySlaveInstance.cpp")
# Py_LIMITED_API: the stable ABI, as pythonfmu's own CMake build uses it
CXXFLAGS = ("-std=c++17", "-O2", "-shared", "-fPIC", "-DPy_LIMITED_API")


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


def export_layer_bytes() -> bytes:
    """The compiled patched export layer (a shared library's bytes), compiled if not cached.

    Raises CompileError when this platform, a C++ compiler or the Python headers are missing, or the
    compilation fails.
    """
    if platform_folder() is None:
        raise CompileError(f"building the export layer is supported on linux64 only, not "
                           f"{platform.system()} {platform.machine()}")
    include = _python_include()
    compiler = find_compiler("c++")
    parts: list[bytes | str] = [" ".join(CXXFLAGS), compiler, platform.machine(), (include / "patchlevel.h").read_bytes()]
    for path in sorted(SOURCE_DIR.rglob("*")):
        if path.suffix in (".cpp", ".hpp", ".h"):
            parts += [str(path.relative_to(SOURCE_DIR)), path.read_bytes()]

    def build(dest: pathlib.Path) -> None:
        run_compiler([compiler, *CXXFLAGS, "-I.", f"-I{include}", *SOURCES], dest, SOURCE_DIR, "the export layer")

    _, data = cached_build("pythonfmu-export.so", parts, build)
    return data
