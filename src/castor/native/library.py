"""The compiled castor library of this machine: built from ``csrc/``, cached, verified, loaded.

It holds the model (castor_model.c), the integrator (dop853.c), one castor over time
(castor_sim.c), the batched linearization (castor_linearize.c) and the co-simulation component
(castor_component.c, castor_state.c):
everything but the FMI 2.0 layer of the self-contained FMU. The Python API runs on it
(`castor.physics.kernel`), Castor.fmu carries its bytes, and its C API is the only
one exported (``-fvisibility=hidden``, ``-DCASTOR_EXPORT_API``; ``-Bsymbolic`` binds its
own calls to itself).

``CASTOR_KERNEL=numpy`` keeps the Python API on numpy without trying a compiler.
"""

from __future__ import annotations

import ctypes
import functools
import pathlib
import platform
import sys

from . import layout
from .component import abi_version_of
from .toolchain import CompileError, cached_build, find_compiler, private_copy, run_compiler

__all__ = ["CSRC", "SOURCES", "HEADERS", "FMI_SOURCES", "FMI_HEADERS", "FMI3_SOURCES", "FMI3_HEADERS", "CFLAGS",
           "LIBRARY_NAME", "compile_library", "library_bytes", "load_library", "library_error", "abi_version",
           "component_library"]

CSRC = layout.CSRC
# the component library; the self-contained FMU adds FMI_SOURCES
SOURCES = ("castor_model.c", "dop853.c", "castor_sim.c", "castor_component.c", "castor_state.c", "castor_layout.c",
           "castor_rules.c", "castor_libm.c", "castor_continuous.c", "castor_linearize.c",
           "castor_derivatives.c")
HEADERS = ("castor_model.h", "dop853.h", "castor_sim.h", "castor_component.h", "castor_layout.h", "castor_rules.h",
           "castor_terms.h", "dop853_coefficients.h", "castor_libm.h", "castor_linearize.h")
FMI_SOURCES = ("castor_fmi2.c",)
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
# the FMI 3.0 layer of CastorNative3.fmu, over the same component
FMI3_SOURCES = ("castor_fmi3.c",)
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
CFLAGS = ("-std=c99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-DCASTOR_EXPORT_API")
LIBRARY_NAME = {"win32": "castor.dll", "darwin": "libcastor.dylib"}.get(sys.platform, "libcastor.so")


def _link_flags() -> tuple[str, ...]:
    return ("-Wl,-Bsymbolic",) if sys.platform.startswith("linux") else ()


@functools.lru_cache(maxsize=1)
def abi_version() -> int:
    """The ABI version this package's layout expects of the library (castor.native.layout)."""
    return layout.abi_version()


def compile_library(dest: pathlib.Path) -> pathlib.Path:
    """Compile the component library from ``csrc/`` into ``dest``. Raises CompileError."""
    missing = [name for name in (*SOURCES, *HEADERS) if not (CSRC / name).is_file()]
    if missing:
        raise CompileError(f"the C sources {', '.join(missing)} are missing from {CSRC}: the installation is "
                           "incomplete; reinstall castor-shimmy")
    return run_compiler([find_compiler("c"), *CFLAGS, *SOURCES, *_link_flags(), "-lm"], dest, CSRC,
                        "the castor library", timeout=120)


def _key_parts() -> list[bytes | str]:
    parts: list[bytes | str] = [" ".join(CFLAGS + _link_flags()), platform.machine(), find_compiler("c")]
    for name in (*SOURCES, *HEADERS):
        try:
            parts.append((CSRC / name).read_bytes())
        except OSError as exc:
            raise CompileError(f"the C source {name} is missing ({exc.strerror})") from None
    return parts


def library_bytes() -> tuple[pathlib.Path, bytes]:
    """The library's path in the cache and its verified bytes, compiled there if needed."""
    return cached_build(LIBRARY_NAME, _key_parts(), compile_library)


_LIBRARY: ctypes.CDLL | None = None
_ERROR: str | None = None


def load_library() -> ctypes.CDLL | None:
    """The loaded library (compiled on first use), or None: then `library_error` says why."""
    global _LIBRARY, _ERROR
    if _LIBRARY is not None or _ERROR is not None:
        return _LIBRARY
    try:
        path, data = library_bytes()
        lib = ctypes.CDLL(str(private_copy(LIBRARY_NAME, data)))   # the bytes verified, not the cache's file
        found = abi_version_of(lib)
        if found != abi_version():
            raise OSError(f"the castor library {path} has ABI version {found}, this package {abi_version()}")
        _LIBRARY = lib
    except (CompileError, OSError) as exc:
        _ERROR = str(exc)
    return _LIBRARY


def library_error() -> str | None:
    """Why the compiled library is unavailable (None if it is loaded or not tried yet)."""
    return _ERROR


_COMPONENT_LIBRARY = None


def component_library():
    """The loaded library with the co-simulation component's functions declared
    (`castor.native.component.ComponentLibrary`); CompileError if it is unavailable."""
    global _COMPONENT_LIBRARY
    if _COMPONENT_LIBRARY is None:
        from .component import ComponentLibrary
        lib = load_library()
        if lib is None:
            raise CompileError(f"the compiled castor library is unavailable: {library_error()}")
        _COMPONENT_LIBRARY = ComponentLibrary(lib, abi_version())
    return _COMPONENT_LIBRARY
