"""Evaluation backends of the castor's hot path: compiled C kernel or numpy.

Both implement the same algorithm (coordinate-partitioned state, constraint
projection, Udwadia-Kalaba) from the same generated expressions; the test
suite checks that they agree. The C kernel (``castor_kernel.c`` with the
generated ``_kernel_terms.h``) is found, in order:

1. next to this module (``_castor_kernel.so``; the FMU carries it, compiled
   when the FMU is built);
2. in the user cache ``~/.cache/castor-shimmy/`` (or ``$CASTOR_CACHE_DIR``),
   keyed by a hash of the sources;
3. compiled there on first use with the system C compiler (``$CC`` or cc).

Without a compiler the numpy backend is used. ``CASTOR_KERNEL=numpy`` forces
it, ``CASTOR_KERNEL=c`` makes a missing kernel an error.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import pathlib
import platform
import shutil
import subprocess
import tempfile
import warnings

import numpy as np

from . import _generated as gen
from .dynamics import IDELTA, IPSI, ITHETA, IX, IY, IZ, CastorDynamics
from .errors import IntegrationError
from .inputs import InputValues
from .manifold import Manifold
from .variables import OUTPUT_NAMES

__all__ = ["NumpyKernel", "CKernel", "make_kernel", "load_library", "compile_library", "LIBRARY_NAME",
           "output_values"]

HERE = pathlib.Path(__file__).resolve().parent
SOURCE_NAMES = ("castor_kernel.c", "_kernel_terms.h", "_dop853_coefficients.h")
SOURCES = tuple(HERE / name for name in SOURCE_NAMES)
LIBRARY_NAME = "_castor_kernel.so"
CFLAGS = ("-O2", "-shared", "-fPIC", "-std=c99")
N_OUTPUTS = 27
N_FULL = 24      # q, qd, qdd, and (F_long, F_lat, F_normal, F_x, F_y, M_camber)
N_CFG = 16


def _source_hash() -> str:
    """Key of the cached library: the sources, flags and machine. Raises RuntimeError
    when the sources are missing (an incomplete installation)."""
    h = hashlib.sha256()
    for path in SOURCES:
        try:
            h.update(path.read_bytes())
        except OSError as exc:
            raise RuntimeError(f"the kernel source {path.name} is missing ({exc})") from None
    h.update(" ".join(CFLAGS).encode())
    h.update(platform.machine().encode())
    return h.hexdigest()[:16]


def run_compiler(args: list[str], dest: pathlib.Path, cwd: pathlib.Path, what: str, timeout: float = 600.0
                 ) -> pathlib.Path:
    """Run ``args + ["-o", OUT]`` in ``cwd`` and move OUT to ``dest`` atomically (parallel
    workers never load a partial file). Raises RuntimeError with the compiler's message."""
    dest = pathlib.Path(dest).resolve()
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=dest.parent) as tmp:
        out = pathlib.Path(tmp) / dest.name
        try:
            proc = subprocess.run([*args, "-o", str(out)], capture_output=True, text=True, timeout=timeout,
                                  cwd=cwd)
        except (OSError, subprocess.SubprocessError) as exc:
            raise RuntimeError(f"running the compiler {args[0]!r} failed: {exc}") from None
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {what} failed: {proc.stderr.strip()[-2000:]}")
        os.replace(out, dest)
    return dest


def compile_library(dest: pathlib.Path, source_dir: pathlib.Path = HERE) -> pathlib.Path:
    """Compile the kernel sources of ``source_dir`` into the shared library ``dest``.

    The compiler runs in ``source_dir`` on relative names, so the library does
    not depend on where the sources lie (reproducible FMU builds).
    Raises RuntimeError (no compiler, missing sources, a failed compilation).
    """
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise RuntimeError("no C compiler found (set CC)")
    source_dir = pathlib.Path(source_dir)
    for name in SOURCE_NAMES:
        if not (source_dir / name).is_file():
            raise RuntimeError(f"the kernel source {source_dir / name} is missing")
    return run_compiler([compiler, *CFLAGS, SOURCE_NAMES[0], "-lm"], dest, source_dir, "the castor kernel",
                        timeout=120)


def _cache_dir() -> pathlib.Path:
    base = os.environ.get("CASTOR_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "castor-shimmy")
    return pathlib.Path(base)


_WARNED = False
_LIBRARY: ctypes.CDLL | None = None
_LIBRARY_ERROR: str | None = None


def load_library() -> ctypes.CDLL | None:
    """The compiled kernel, or None (then ``library_error()`` says why)."""
    global _LIBRARY, _LIBRARY_ERROR
    if _LIBRARY is not None or _LIBRARY_ERROR is not None:
        return _LIBRARY
    bundled = HERE / LIBRARY_NAME
    candidates = [bundled] if bundled.exists() else []
    try:
        cached: pathlib.Path | None = _cache_dir() / _source_hash() / LIBRARY_NAME
        candidates.append(cached)
    except RuntimeError as exc:
        cached, _LIBRARY_ERROR = None, str(exc)
    for path in candidates:
        if path.exists():
            try:
                _LIBRARY, _LIBRARY_ERROR = _configure(ctypes.CDLL(str(path))), None
                return _LIBRARY
            except OSError as exc:
                _LIBRARY_ERROR = f"loading {path} failed: {exc}"
    if cached is None:
        return None
    try:
        _LIBRARY = _configure(ctypes.CDLL(str(compile_library(cached))))
        _LIBRARY_ERROR = None
    except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
        _LIBRARY_ERROR = str(exc)
    return _LIBRARY


def library_error() -> str | None:
    """Why the compiled kernel is unavailable (None if it is loaded or not tried)."""
    return _LIBRARY_ERROR


ABI_VERSION = 5
# the buffer sizes Python allocates: n_outputs, n_full, max state, piece, sc, p, cfg, u
ABI_SIZES = (N_OUTPUTS, N_FULL, 10, 7, 10, 16, N_CFG, 7)


def _configure(lib: ctypes.CDLL) -> ctypes.CDLL:
    """Declare the kernel's functions and check that its buffers are the sizes Python allocates
    (an ABI check: a library of another version is refused, never written past)."""
    try:
        version = lib.castor_abi_version
        sizes_fn = lib.castor_abi_sizes
    except AttributeError:
        raise OSError("the kernel library has no ABI information (an older build): recompile it") from None
    version.restype = ctypes.c_int
    sizes = (ctypes.c_int * 8)()
    sizes_fn.argtypes = [ctypes.c_void_p]
    sizes_fn.restype = None
    sizes_fn(sizes)
    if version() != ABI_VERSION or tuple(sizes) != ABI_SIZES:
        raise OSError(f"the kernel library's ABI (version {version()}, buffer sizes {tuple(sizes)}) is not "
                      f"this package's (version {ABI_VERSION}, {ABI_SIZES}): refused")
    ptr = ctypes.c_void_p
    for name, n in (("castor_rhs", 5), ("castor_full_state", 6), ("castor_accelerations", 7),
                    ("castor_outputs", 6)):
        fn = getattr(lib, name)
        fn.argtypes = [ptr] * n
        fn.restype = ctypes.c_int
    adv = lib.castor_dop853_advance
    adv.argtypes = [ptr, ptr, ptr, ctypes.c_int, ptr, ptr, ptr, ptr, ptr, ptr, ctypes.c_double, ctypes.c_double,
                    ctypes.c_double, ptr]
    adv.restype = ctypes.c_int
    many = lib.castor_dop853_advance_many
    many.argtypes = [ptr, ptr, ptr, ctypes.c_int, ptr, ptr, ptr, ptr, ptr, ptr, ptr, ctypes.c_int, ctypes.c_double,
                     ptr, ptr]
    many.restype = ctypes.c_int
    outs = lib.castor_outputs_many
    outs.argtypes = [ptr, ptr, ptr, ptr, ctypes.c_int, ctypes.c_int, ptr, ptr]
    outs.restype = ctypes.c_int
    lib.castor_dop853_advance_ctx.argtypes = [ptr, ctypes.c_double, ctypes.c_double, ctypes.c_double]
    lib.castor_dop853_advance_ctx.restype = ctypes.c_int
    lib.castor_dop853_advance_outputs_ctx.argtypes = [ptr, ctypes.c_double, ctypes.c_double, ctypes.c_double]
    lib.castor_dop853_advance_outputs_ctx.restype = ctypes.c_int
    lib.castor_outputs_ctx.argtypes = [ptr]
    lib.castor_outputs_ctx.restype = ctypes.c_int
    return lib


def output_values(dyn: CastorDynamics, manifold: Manifold, q: np.ndarray, qd: np.ndarray,
                  u: InputValues, y_tyre: float = 0.0) -> dict[str, float]:
    """Outputs at one consistent state (q, qd) with inputs u (and tyre deflection y_tyre [m])."""
    acc = dyn.accelerations(q, qd, u, y_tyre)
    F_A, M_A = dyn.support_wrench(q, qd, acc)
    P = gen.geometry(q, dyn.p)[0:3]
    res_contact, res_slip = manifold.residuals(q, qd)
    F_long, F_lat, F_normal = acc.ground
    tyre = acc.tyre
    return {
        "delta": q[IDELTA], "delta_dot": qd[IDELTA], "psi": q[IPSI], "psi_dot": qd[IPSI],
        "theta_dot": qd[ITHETA], "x": q[IX], "y": q[IY], "z": q[IZ], "x_P": P[0], "y_P": P[1],
        "F_long": F_long, "F_lat": F_lat, "F_normal": F_normal,
        "F_A_x": F_A[0], "F_A_y": F_A[1], "F_A_z": F_A[2],
        "M_A_x": M_A[0], "M_A_y": M_A[1], "M_A_z": M_A[2],
        "residual_contact": res_contact, "residual_slip": res_slip,
        "energy": dyn.energy(q, qd, u), "contact_ok": bool(F_normal >= 0.0),
        "alpha": tyre.alpha if tyre else 0.0, "y_tyre": tyre.y if tyre else 0.0,
        "F_tyre": tyre.F if tyre else 0.0, "M_tyre": tyre.M_align if tyre else 0.0,
    }


def config_vector(pr) -> np.ndarray:
    """The kernel's cfg array (castor_kernel.c) from Parameters."""
    return np.array([pr.K_camber, pr.sigma, pr.K_lateral, 1.0 if pr.rigid_lateral else 0.0, float(pr.tyre),
                     1.0 if pr.rigid_camber else 0.0, pr.K_steer, pr.sigma_tyre, pr.a_contact, pr.C_F_alpha,
                     pr.C_M_alpha, pr.kappa_tyre, pr.alpha_sat, pr.M_friction, pr.friction_rate, pr.freeplay],
                    dtype=float)


def _u_vector(u: InputValues) -> tuple[float, ...]:
    return (u.v, u.v_dot, u.y_s, u.vy_s, u.ay_s, u.F_load, u.M_steer)


class NumpyKernel:
    """The hot path in numpy (the reference backend)."""

    name = "numpy"

    def __init__(self, dynamics: CastorDynamics, manifold: Manifold) -> None:
        self.dyn = dynamics
        self.manifold = manifold

    def rhs(self, s: np.ndarray, u: InputValues) -> np.ndarray:
        man = self.manifold
        q, qd = man.full_state(s, u)
        if man.tyre_index is None:
            qdd = self.dyn.accelerations(q, qd, u).qdd
            return np.concatenate((qd[man.pos_idx], qdd[man.vel_idx]))
        acc = self.dyn.accelerations(q, qd, u, s[man.tyre_index])
        return np.concatenate((qd[man.pos_idx], acc.qdd[man.vel_idx], [acc.tyre.y_dot]))

    def outputs(self, s: np.ndarray, u: InputValues) -> dict[str, float]:
        q, qd = self.manifold.full_state(s, u)
        return output_values(self.dyn, self.manifold, q, qd, u, self.manifold.tyre_deflection(s))

    def full_state(self, s: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray]:
        return self.manifold.full_state(s, u)

    def output_list(self, s: np.ndarray, u: InputValues) -> list[float]:
        """The outputs in OUTPUT_NAMES order as Python floats."""
        return [float(x) for x in self.output_row(s, u)[0]]

    def output_row(self, s: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(outputs in OUTPUT_NAMES order, q, qd) as arrays."""
        q, qd = self.manifold.full_state(s, u)
        out = output_values(self.dyn, self.manifold, q, qd, u, self.manifold.tyre_deflection(s))
        return np.array([float(out[n]) for n in OUTPUT_NAMES]), q, qd


class CKernel:
    """The hot path in compiled C, called through ctypes with preallocated buffers."""

    name = "c"

    def __init__(self, dynamics: CastorDynamics, manifold: Manifold, lib: ctypes.CDLL) -> None:
        self.dyn = dynamics
        self.manifold = manifold
        self._names = OUTPUT_NAMES
        pr = dynamics.params
        self._p = np.array(dynamics.p, dtype=float)
        self._cfg = config_vector(pr)
        self._u = np.zeros(7)
        self._s = np.zeros(manifold.n_state)
        self._sdot = np.zeros(manifold.n_state)
        self._out = np.zeros(N_OUTPUTS)
        self._full = np.zeros(N_FULL)
        self._q = np.zeros(6)
        self._qd = np.zeros(6)
        addr = lambda a: a.ctypes.data  # noqa: E731
        self._args_rhs = (addr(self._p), addr(self._cfg), addr(self._u), addr(self._s), addr(self._sdot))
        self._args_out = (addr(self._p), addr(self._cfg), addr(self._u), addr(self._s), addr(self._out),
                          addr(self._full))
        self._args_full = (addr(self._p), addr(self._cfg), addr(self._u), addr(self._s), addr(self._q),
                           addr(self._qd))
        self.lib = lib
        self._ctx_out = (ctypes.c_void_p * 6)(*self._args_out)     # the outputs' pointers, gathered once
        self._ctx_out_address = ctypes.addressof(self._ctx_out)
        self._outputs_ctx = lib.castor_outputs_ctx
        self._rhs = lib.castor_rhs
        self._outputs = lib.castor_outputs
        self._full_state = lib.castor_full_state

    def rhs(self, s: np.ndarray, u: InputValues) -> np.ndarray:
        self._s[:] = s
        self._u[:] = _u_vector(u)
        if self._rhs(*self._args_rhs):
            raise IntegrationError(f"singular mass matrix or constraints at state {s}")
        return self._sdot.copy()

    def outputs(self, s: np.ndarray, u: InputValues) -> dict[str, float]:
        self._s[:] = s
        self._u[:] = _u_vector(u)
        if self._outputs(*self._args_out):
            raise IntegrationError(f"singular mass matrix or constraints at state {s}")
        out = dict(zip(self._names, self._out.tolist()))
        out["contact_ok"] = bool(out["contact_ok"])
        return out

    def output_list(self, s: np.ndarray, u: InputValues) -> list[float]:
        """The outputs in OUTPUT_NAMES order as Python floats (the FMU's per-step path)."""
        self._s[:] = s
        self._u[:] = _u_vector(u)
        if self._outputs_ctx(self._ctx_out_address):
            raise IntegrationError(f"singular mass matrix or constraints at state {s}")
        return self._out.tolist()

    def output_row(self, s: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(outputs in OUTPUT_NAMES order, q, qd) as arrays (copies)."""
        self._s[:] = s
        self._u[:] = _u_vector(u)
        if self._outputs(*self._args_out):
            raise IntegrationError(f"singular mass matrix or constraints at state {s}")
        return self._out.copy(), self._full[0:6].copy(), self._full[6:12].copy()

    def output_table(self, states: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outputs (n x N_OUTPUTS, OUTPUT_NAMES order), q and qd (n x 6) at n states with inputs U (n x 7)."""
        states = np.ascontiguousarray(states, dtype=float)
        U = np.ascontiguousarray(U, dtype=float)
        n = len(states)
        out, full = np.empty((n, N_OUTPUTS)), np.empty((n, N_FULL))
        code = self.lib.castor_outputs_many(self._args_out[0], self._args_out[1], U.ctypes.data, states.ctypes.data,
                                            states.shape[1], n, out.ctypes.data, full.ctypes.data)
        if code:
            raise IntegrationError(f"singular mass matrix or constraints at state {states[code - 1]}")
        return out, full[:, 0:6], full[:, 6:12]

    def full_state(self, s: np.ndarray, u: InputValues) -> tuple[np.ndarray, np.ndarray]:
        self._s[:] = s
        self._u[:] = _u_vector(u)
        if self._full_state(*self._args_full):
            raise IntegrationError(f"singular velocity constraints at state {s}")
        return self._q.copy(), self._qd.copy()


def make_kernel(dynamics: CastorDynamics, manifold: Manifold, backend: str | None = None
                ) -> NumpyKernel | CKernel:
    """The C kernel when available (or required), else numpy.

    ``backend``: "c", "numpy" or None (from ``$CASTOR_KERNEL``, default: C if possible).
    """
    choice = (backend or os.environ.get("CASTOR_KERNEL") or "auto").lower()
    if choice not in ("auto", "c", "numpy"):
        raise ValueError(f"kernel backend {choice!r} is invalid: allowed 'c', 'numpy' or 'auto'")
    if choice == "numpy":
        return NumpyKernel(dynamics, manifold)
    lib = load_library()
    if lib is None:
        if choice == "c":
            raise RuntimeError(f"the compiled castor kernel is unavailable: {library_error()}")
        global _WARNED
        if not _WARNED:
            _WARNED = True
            warnings.warn(f"castor: using the numpy backend (about 25x slower): the C kernel is unavailable "
                          f"({library_error()}); set CASTOR_KERNEL=numpy to silence this", RuntimeWarning,
                          stacklevel=2)
        return NumpyKernel(dynamics, manifold)
    return CKernel(dynamics, manifold, lib)
