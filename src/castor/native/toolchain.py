"""Compilers and the user cache of compiled libraries, for the kernel, the FMUs and the export layer.

The cache (``$CASTOR_CACHE_DIR``, else ``$XDG_CACHE_HOME/castor-shimmy`` or
``~/.cache/castor-shimmy``) holds libraries that castor compiled, one folder per
key (a hash of the sources, flags and compiler). Whatever lies there is outside
data, so a library is used only when

- the cache folder and the key folder belong to this user and are writable by
  nobody else (castor creates them with mode 0700, whatever the umask);
- the library belongs to this user, is writable by nobody else, and its bytes
  have the SHA-256 written beside it when castor compiled it.

A cache folder or key folder that fails these checks is not used: castor says so
once (`UntrustedCacheWarning`) and compiles into a private temporary folder
instead. A library that fails them is compiled again, with the same warning when
the file was not private or its bytes are not the ones castor compiled (a library
without its digest, as a parallel build leaves it for a moment, is compiled again
silently). What is loaded is a private copy of the verified bytes (`private_copy`),
so the file checked is the file loaded. The compiler runs in its own process group, so an interrupt or a timeout
stops it and everything it started.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import pathlib
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import warnings
from collections.abc import Callable, Sequence

__all__ = ["CompileError", "run_compiler", "cache_root", "cached_build", "verified_bytes", "private_copy",
           "find_compiler", "UntrustedCacheWarning"]

DIGEST_SUFFIX = ".sha256"
COMPILE_TIMEOUT = 600.0       # s: the export layer's C++ takes about 10 s, the C kernel 2 s
# told "compiling WHAT" before each compilation (the CLI prints it: a cold build is otherwise silent)
announce: Callable[[str], None] | None = None


class CompileError(RuntimeError):
    """A compiler is missing or failed; the message says which and why."""


class UntrustedCacheWarning(UserWarning):
    """A cache folder or a cached library is not private to this user, or a library is not the bytes
    castor compiled: castor does not use it (it compiles elsewhere, or again)."""


def find_compiler(kind: str = "c") -> str:
    """The C (``$CC``, cc, gcc) or C++ (``$CXX``, c++, g++) compiler; CompileError if none."""
    names = ("CC", "cc", "gcc") if kind == "c" else ("CXX", "c++", "g++")
    found = os.environ.get(names[0]) or shutil.which(names[1]) or shutil.which(names[2])
    if not found:
        raise CompileError(f"no {'C' if kind == 'c' else 'C++'} compiler found (install one or set {names[0]})")
    return found


def run_compiler(args: Sequence[str], dest: pathlib.Path, cwd: pathlib.Path, what: str,
                 timeout: float = COMPILE_TIMEOUT) -> pathlib.Path:
    """Run ``args + ["-o", OUT]`` in ``cwd`` and move OUT to ``dest`` atomically (a parallel reader
    never sees a partial file). The compiler runs in a process group of its own: on an interrupt or
    after ``timeout`` seconds the whole group is killed. Raises CompileError with its message."""
    dest = pathlib.Path(dest)
    if announce is not None:
        announce(f"compiling {what} (once: the result is cached)")
    with tempfile.TemporaryDirectory(dir=dest.parent, prefix=".compile-") as tmp:
        out = pathlib.Path(tmp) / dest.name
        try:
            proc = subprocess.Popen([*args, "-o", str(out)], cwd=cwd, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True, start_new_session=True)
        except OSError as exc:
            raise CompileError(f"running the compiler {args[0]!r} failed: {exc}") from None
        try:
            _, stderr = proc.communicate(timeout=timeout)
        except BaseException as exc:          # KeyboardInterrupt, timeout: no orphaned compiler
            _kill_group(proc)
            if isinstance(exc, subprocess.TimeoutExpired):
                raise CompileError(f"compiling {what} took more than {timeout:g} s: stopped") from None
            raise
        if proc.returncode != 0:
            raise CompileError(f"compiling {what} failed: {stderr.strip()[-2000:]}")
        os.chmod(out, 0o700)
        os.replace(out, dest)
    return dest


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError, AttributeError):
        proc.kill()
    proc.wait()


# ------------------------------------------------------------------ the cache

_PRIVATE: pathlib.Path | None = None      # the per-process fallback when the cache is not trusted
_WARNED: set[str] = set()


def _configured_root() -> pathlib.Path:
    base = os.environ.get("CASTOR_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "castor-shimmy")
    return pathlib.Path(base)


def _private_problem(path: pathlib.Path, want_dir: bool) -> str | None:
    """Why ``path`` is not private to this user (None: it is). Symbolic links are not followed."""
    try:
        info = os.lstat(path)
    except OSError as exc:
        return f"{path} cannot be read ({exc.strerror})"
    if stat.S_ISLNK(info.st_mode):
        return f"{path} is a symbolic link"
    if want_dir and not stat.S_ISDIR(info.st_mode):
        return f"{path} is not a directory"
    if not want_dir and not stat.S_ISREG(info.st_mode):
        return f"{path} is not a regular file"
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        return f"{path} belongs to another user (uid {info.st_uid})"
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"{path} is writable by its group or others (mode {stat.S_IMODE(info.st_mode):o})"
    return None


def _make_private_dir(path: pathlib.Path) -> str | None:
    """Create ``path`` with mode 0700 (whatever the umask) if it is missing; None, or why it is not
    usable (an existing folder is used only if it is already private)."""
    missing = []
    for folder in (path, *path.parents):       # the missing ancestors too get 0700, not the umask's mode
        if os.path.lexists(folder):
            break
        missing.append(folder)
    try:
        for folder in reversed(missing):
            try:
                os.mkdir(folder, 0o700)
                os.chmod(folder, 0o700)
            except FileExistsError:        # made meanwhile by a parallel process
                pass
    except OSError as exc:
        return f"{path} cannot be created ({exc.strerror})"
    return _private_problem(path, want_dir=True)


def _private_fallback() -> pathlib.Path:
    global _PRIVATE
    if _PRIVATE is None:
        _PRIVATE = pathlib.Path(tempfile.mkdtemp(prefix="castor-shimmy-"))   # mode 0700
        atexit.register(shutil.rmtree, _PRIVATE, True)
    return _PRIVATE


def cache_root() -> pathlib.Path:
    """The cache folder to use: the configured one if it is private to this user, else a private
    temporary folder of this process (with a warning, once)."""
    root = _configured_root()
    problem = _make_private_dir(root)
    if problem is None:
        return root
    _warn_once(f"not using the cache {root}: {problem}; compiling into a private temporary folder instead")
    return _private_fallback()


def _warn_once(message: str) -> None:
    """An UntrustedCacheWarning, once per process for each text."""
    if message not in _WARNED:
        _WARNED.add(message)
        warnings.warn(message, UntrustedCacheWarning, stacklevel=4)


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


_NO_DIGEST = "no digest"


def _checked_bytes(library: pathlib.Path) -> tuple[bytes | None, str | None]:
    """(the library's bytes, None) when it and its folder are private to this user and match the
    digest castor wrote when it compiled them; else (None, why), the reason _NO_DIGEST when only
    the digest file is missing."""
    problem = _private_problem(library.parent, want_dir=True) or _private_problem(library, want_dir=False)
    if problem:
        return None, problem
    record = library.with_name(library.name + DIGEST_SUFFIX)
    if not os.path.lexists(record):
        return None, _NO_DIGEST
    problem = _private_problem(record, want_dir=False)
    if problem:
        return None, problem
    try:
        data = library.read_bytes()
        expected = record.read_text().strip()
    except OSError as exc:
        return None, f"{library} cannot be read ({exc.strerror})"
    found = _digest(data)
    if found != expected:
        return None, (f"{library} is not the bytes castor compiled (SHA-256 {found[:16]}..., its digest file "
                      f"says {expected[:16]}...)")
    return data, None


def verified_bytes(library: pathlib.Path) -> bytes | None:
    """The library's bytes when it and its folder are private to this user and match the digest
    castor wrote when it compiled them; None otherwise."""
    return _checked_bytes(library)[0]


def private_copy(name: str, data: bytes) -> pathlib.Path:
    """``data`` written to a file ``name`` of this process's private temporary folder (mode 0700),
    for loading: the bytes loaded are the bytes verified, whatever happens to the cache meanwhile."""
    folder = _private_fallback() / f"loaded-{_digest(data)[:20]}"
    path = folder / name
    if not path.is_file():
        folder.mkdir(mode=0o700, exist_ok=True)
        tmp = folder / f".{name}.{os.getpid()}"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o700)
        with os.fdopen(fd, "wb") as out:
            out.write(data)
        os.replace(tmp, path)
    return path


def cached_build(name: str, key_parts: Sequence[bytes | str], build: Callable[[pathlib.Path], object]
                 ) -> tuple[pathlib.Path, bytes]:
    """The library ``name`` for ``key_parts`` from the cache, compiled there by ``build(dest)`` if it
    is missing or fails verification. Returns its path and its verified bytes (ship these, not a
    re-read of the file). Raises CompileError."""
    h = hashlib.sha256()
    for part in key_parts:
        h.update(part if isinstance(part, bytes) else part.encode())
        h.update(b"\0")
    h.update(sys.platform.encode())
    folder = cache_root() / h.hexdigest()[:20]
    problem = _make_private_dir(folder)
    if problem is not None:
        _warn_once(f"not using the cache folder {folder}: {problem}; compiling into a private "
                   "temporary folder instead")
        folder = _private_fallback() / folder.name
        folder.mkdir(mode=0o700, exist_ok=True)
    library = folder / name
    if os.path.lexists(library):
        data, problem = _checked_bytes(library)
        if data is not None:
            return library, data
        if problem != _NO_DIGEST:
            _warn_once(f"not using the cached library: {problem}; compiling it again")
    build(library)
    data = library.read_bytes()
    record = library.with_name(library.name + DIGEST_SUFFIX)
    tmp = record.with_name(f".{record.name}.{os.getpid()}")
    tmp.write_text(_digest(data) + "\n")
    os.chmod(tmp, 0o600)
    os.replace(tmp, record)
    return library, data
