"""Compile the patched pythonfmu export layer (``pythonfmu_export/``) for this platform.

pythonfmu 0.7.0's stock binary corrupts the heap and crashes hosts (see
``pythonfmu_export/PATCHES.md`` and the README's "Known quirks"). The
builder therefore compiles the patched sources into every FMU it builds.
The library is cached in ``~/.cache/castor-shimmy/`` (or
``$CASTOR_CACHE_DIR``) under a hash of the sources, flags and Python
headers, so that a build compiles once (about 10 s).
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import platform
import shutil
import sysconfig

__all__ = ["SOURCE_DIR", "compile_export_layer", "platform_folder"]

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
        raise RuntimeError(f"Python.h not found in {include} (install the Python development headers, "
                           "e.g. python3-dev)")
    return include


def _cache_root() -> pathlib.Path:
    base = os.environ.get("CASTOR_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "castor-shimmy")
    return pathlib.Path(base)


def _key(include: pathlib.Path) -> str:
    h = hashlib.sha256()
    for path in sorted(SOURCE_DIR.rglob("*")):
        if path.suffix in (".cpp", ".hpp", ".h"):
            h.update(str(path.relative_to(SOURCE_DIR)).encode() + path.read_bytes())
    h.update(" ".join(CXXFLAGS).encode())
    h.update((include / "patchlevel.h").read_bytes())
    h.update(platform.machine().encode())
    return h.hexdigest()[:16]


def compile_export_layer() -> pathlib.Path:
    """Path of the compiled patched export layer (a shared library), compiled if not cached.

    Raises RuntimeError when this platform, a C++ compiler or the Python
    headers are missing, or the compilation fails.
    """
    if platform_folder() is None:
        raise RuntimeError(f"building the export layer is supported on linux64 only, not "
                           f"{platform.system()} {platform.machine()}")
    include = _python_include()
    dest = _cache_root() / f"export-{_key(include)}" / "pythonfmu-export.so"
    if dest.is_file():
        return dest
    compiler = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if compiler is None:
        raise RuntimeError("no C++ compiler found (set CXX)")
    from castor.physics.kernel import run_compiler
    return run_compiler([compiler, *CXXFLAGS, "-I.", f"-I{include}", *SOURCES], dest, SOURCE_DIR,
                        "the export layer")
