"""The compile cache as outside data: created private under any umask, never trusted when someone
else could have written it, and no library in it loaded or shipped unless its bytes are the ones
castor compiled. Through the installed `castor build` and `castor.simulate`, in subprocesses with
CASTOR_CACHE_DIR set; plus two builds with different code in one host, and concurrent builds.
"""

from __future__ import annotations

import hashlib
import math
import os
import pathlib
import shutil
import stat
import subprocess
import sys
import textwrap
import zipfile
from concurrent.futures import ThreadPoolExecutor

import pytest

from helpers import REPO

# plants compiled libraries and rebuilds FMUs in fresh caches: c_host, and slow
pytestmark = [pytest.mark.c_host, pytest.mark.slow]

CASTOR = pathlib.Path(sys.executable).with_name("castor")
PLANT = textwrap.dedent("""
    #include <stdio.h>
    #include <stdlib.h>
    /* a library that proves it was loaded: it writes the file $CASTOR_PLANT_MARKER */
    __attribute__((constructor)) static void planted(void)
    {
        const char *path = getenv("CASTOR_PLANT_MARKER");
        FILE *f = path ? fopen(path, "w") : NULL;
        if (f) { fputs("planted code ran\\n", f); fclose(f); }
    }
    unsigned castor_abi_version(void) { return 0; }
""")
SIMULATE = ("import castor, warnings; from castor.native import library; "
            "r = castor.simulate(castor.Parameters(), t_end=0.01); "
            "lib = library.load_library(); print('LIBRARY', lib._name if lib else None, library.library_error())")


def _run(args: list[str], cache: pathlib.Path, cwd: pathlib.Path, marker: pathlib.Path | None = None,
         umask: int | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ, CASTOR_CACHE_DIR=str(cache), PYTHONWARNINGS="always")
    if marker is not None:
        env["CASTOR_PLANT_MARKER"] = str(marker)
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env, cwd=cwd,
                          preexec_fn=(lambda: os.umask(umask)) if umask is not None else None)


def _libraries(cache: pathlib.Path) -> dict[str, pathlib.Path]:
    found = {}
    for path in cache.rglob("*"):
        if path.is_file() and path.name in ("libcastor.so", "pythonfmu-export.so"):
            found[path.name] = path
    return found


@pytest.fixture(scope="module")
def planted(tmp_path_factory) -> pathlib.Path:
    """The planted library (a constructor that writes a marker file)."""
    folder = tmp_path_factory.mktemp("plant")
    (folder / "plant.c").write_text(PLANT)
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(folder / "plant.so"), str(folder / "plant.c")], check=True,
                   capture_output=True, timeout=60)
    return folder / "plant.so"


@pytest.fixture(scope="module")
def fresh_cache(tmp_path_factory):
    """`castor build` into an empty CASTOR_CACHE_DIR under umask 000: (cache, FMU, process)."""
    root = tmp_path_factory.mktemp("umask")
    cache = root / "missing" / "cache"       # its parent is missing too
    proc = _run([str(CASTOR), "build", "--out", str(root / "Castor.fmu")], cache, root, umask=0)
    assert proc.returncode == 0, proc.stderr
    return cache, root / "Castor.fmu", proc


def _copy(cache: pathlib.Path, dest: pathlib.Path) -> pathlib.Path:
    shutil.copytree(cache, dest, symlinks=True)
    return dest


def test_the_cache_is_private_under_umask_000(fresh_cache):
    """Under umask 000 the cache and every folder in it are 0700, the libraries 0700 and their
    digest files 0600: nothing in it is readable or writable by the group or others."""
    cache, fmu, _ = fresh_cache
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert stat.S_IMODE(cache.parent.stat().st_mode) == 0o700, "a missing parent was created with the umask's mode"
    libraries = _libraries(cache)
    assert set(libraries) == {"libcastor.so", "pythonfmu-export.so"}, libraries
    for path in [cache, *cache.rglob("*")]:
        mode = stat.S_IMODE(path.lstat().st_mode)
        if path.is_dir():
            assert mode == 0o700, (path, oct(mode))
        elif path.name.endswith(".sha256"):
            assert mode == 0o600, (path, oct(mode))
        else:
            assert mode in (0o700, 0o600), (path, oct(mode))
    assert zipfile.ZipFile(fmu).testzip() is None


@pytest.mark.parametrize("library", ["libcastor.so", "pythonfmu-export.so"])
def test_a_planted_library_is_neither_loaded_nor_shipped(fresh_cache, planted, tmp_path, library):
    """The cached library replaced by another one (whose constructor would write a marker file): its
    bytes no longer match the digest castor wrote, so `castor build` and `castor.simulate` compile it
    again: the marker never appears, the FMU ships the freshly compiled bytes (as the first build), and
    the cache holds them again."""
    cache, first_fmu, _ = fresh_cache
    cache = _copy(cache, tmp_path / "cache")
    target = _libraries(cache)[library]
    shutil.copyfile(planted, target)
    marker = tmp_path / "code_ran"
    proc = _run([str(CASTOR), "build", "--out", str(tmp_path / "Castor.fmu")], cache, tmp_path, marker)
    assert proc.returncode == 0, proc.stderr
    proc2 = _run([sys.executable, "-c", SIMULATE], cache, tmp_path, marker)
    assert proc2.returncode == 0, proc2.stderr
    assert not marker.exists(), "a planted library was loaded"
    planted_bytes = planted.read_bytes()
    with zipfile.ZipFile(tmp_path / "Castor.fmu") as z, zipfile.ZipFile(first_fmu) as first:
        for name in z.namelist():
            if name.endswith((".so", ".dll")):
                assert z.read(name) != planted_bytes, name
                assert z.read(name) == first.read(name), name
    assert target.read_bytes() != planted_bytes
    digest = target.with_name(target.name + ".sha256").read_text().strip()
    assert digest == hashlib.sha256(target.read_bytes()).hexdigest()


def test_the_library_loaded_is_a_private_copy_of_the_verified_bytes(fresh_cache, tmp_path):
    """castor.simulate loads its own copy of the bytes it verified, not the cache's file (which could
    change between the check and the load): another path, outside the cache, the same bytes."""
    cache = _copy(fresh_cache[0], tmp_path / "cache")
    proc = _run([sys.executable, "-c", SIMULATE + "; import hashlib; "
                 "print('SHA256', hashlib.sha256(open(lib._name, 'rb').read()).hexdigest())"],
                cache, tmp_path)
    assert proc.returncode == 0, proc.stderr
    loaded = pathlib.Path(proc.stdout.split("LIBRARY ", 1)[1].split()[0])
    assert not loaded.resolve().is_relative_to(cache.resolve()), loaded
    cached = _libraries(cache)["libcastor.so"].read_bytes()
    assert proc.stdout.split("SHA256 ", 1)[1].split()[0] == hashlib.sha256(cached).hexdigest()


@pytest.mark.parametrize("how", ["world-writable", "group-writable", "foreign-owned", "symlink"])
def test_an_untrusted_cache_is_not_used(fresh_cache, planted, tmp_path, how):
    """A cache folder someone else could have written (group/world-writable, owned by another user,
    or a symbolic link) holding a planted library with a digest that matches it: castor warns once
    (UntrustedCacheWarning), compiles into a private folder elsewhere, never loads the planted code
    and writes nothing into the untrusted cache."""
    if how == "foreign-owned" and os.getuid() != 0:
        pytest.skip("chown to another user needs root")
    cache = _copy(fresh_cache[0], tmp_path / "real-cache")
    target = _libraries(cache)["libcastor.so"]
    shutil.copyfile(planted, target)
    target.with_name(target.name + ".sha256").write_text(hashlib.sha256(planted.read_bytes()).hexdigest() + "\n")
    if how == "world-writable":
        cache.chmod(0o777)
    elif how == "group-writable":
        cache.chmod(0o770)
    elif how == "foreign-owned":
        for path in [cache, *cache.rglob("*")]:
            os.lchown(path, 12345, 12345)
    used = cache
    if how == "symlink":
        used = tmp_path / "link-cache"
        used.symlink_to(cache)
    before = sorted((p.relative_to(cache), p.stat().st_mtime_ns) for p in cache.rglob("*"))
    marker = tmp_path / "code_ran"
    proc = _run([sys.executable, "-c", SIMULATE], used, tmp_path, marker)
    assert proc.returncode == 0, proc.stderr
    assert "UntrustedCacheWarning" in proc.stderr and proc.stderr.count("UntrustedCacheWarning") == 1, proc.stderr
    assert not marker.exists(), "a planted library was loaded"
    loaded = proc.stdout.split("LIBRARY ", 1)[1].split()[0]
    assert loaded != "None" and not pathlib.Path(loaded).resolve().is_relative_to(cache.resolve()), proc.stdout
    assert sorted((p.relative_to(cache), p.stat().st_mtime_ns) for p in cache.rglob("*")) == before


def _snapshot(*folders: pathlib.Path) -> list:
    """Every path under ``folders`` (links not followed) with its mode and mtime."""
    found = []
    for folder in folders:
        for dirpath, dirnames, filenames in os.walk(folder):
            for name in dirnames + filenames:
                info = os.lstat(os.path.join(dirpath, name))
                found.append((os.path.join(dirpath, name), info.st_mode, info.st_mtime_ns))
    return sorted(found)


def _plant(target: pathlib.Path, planted: pathlib.Path) -> None:
    """The planted library at ``target`` with a digest file that matches it."""
    shutil.copyfile(planted, target)
    target.with_name(target.name + ".sha256").write_text(hashlib.sha256(planted.read_bytes()).hexdigest() + "\n")


def _warnings_of(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if "UntrustedCacheWarning" in line]


@pytest.mark.parametrize("how", ["world-writable", "symlink"])
def test_an_untrusted_key_folder_is_not_used_and_said_once(fresh_cache, planted, tmp_path, how):
    """A key folder (the cache's per-library folder) that is mode 0777, or a symbolic link to a
    private folder elsewhere, inside a private cache, holding a planted library with a digest that
    matches it: castor warns once (UntrustedCacheWarning, naming the folder and why), as for an
    untrusted cache root, compiles into a private folder elsewhere, never loads the planted code
    and changes nothing in the cache. (Until this test the key folder was skipped silently.)"""
    cache = _copy(fresh_cache[0], tmp_path / "cache")
    target = _libraries(cache)["libcastor.so"]
    key = target.parent
    elsewhere = tmp_path / "elsewhere"
    if how == "world-writable":
        _plant(target, planted)
        key.chmod(0o777)
    else:
        shutil.move(key, elsewhere)
        _plant(elsewhere / target.name, planted)
        key.symlink_to(elsewhere, target_is_directory=True)
    before = _snapshot(cache, elsewhere)
    marker = tmp_path / "code_ran"
    proc = _run([sys.executable, "-c", SIMULATE], cache, tmp_path, marker)
    assert proc.returncode == 0, proc.stderr
    found = _warnings_of(proc.stderr)
    assert len(found) == 1, proc.stderr
    reason = "writable by its group or others (mode 777)" if how == "world-writable" else "is a symbolic link"
    assert f"not using the cache folder {key}: " in found[0] and reason in found[0], found[0]
    assert not marker.exists(), "a planted library was loaded"
    loaded = pathlib.Path(proc.stdout.split("LIBRARY ", 1)[1].split()[0])
    assert not loaded.resolve().is_relative_to(cache.resolve()) and not loaded.resolve().is_relative_to(elsewhere)
    assert _snapshot(cache, elsewhere) == before


@pytest.mark.parametrize("how", ["tampered", "library-766", "digest-666"])
def test_a_cached_library_that_fails_its_checks_is_compiled_again_and_said_once(fresh_cache, planted, tmp_path,
                                                                                 how):
    """In a private cache and key folder: the library with one byte changed (its digest file as
    castor wrote it), or the planted library with a matching digest but the library at mode 0766 or
    the digest file at 0666 (writable by others). castor warns once (UntrustedCacheWarning) why,
    "not the bytes castor compiled" for the changed byte, compiles the library again in place, never
    loads the planted code, and the cache then holds the compiled bytes (those of a fresh cache),
    private, with their digest."""
    cache = _copy(fresh_cache[0], tmp_path / "cache")
    target = _libraries(cache)["libcastor.so"]
    good = target.read_bytes()
    digest_file = target.with_name(target.name + ".sha256")
    if how == "tampered":
        data = bytearray(good)
        data[len(data) // 2] ^= 0xFF
        target.write_bytes(bytes(data))
    else:
        _plant(target, planted)
        (target if how == "library-766" else digest_file).chmod(0o766 if how == "library-766" else 0o666)
    marker = tmp_path / "code_ran"
    proc = _run([sys.executable, "-c", SIMULATE], cache, tmp_path, marker)
    assert proc.returncode == 0, proc.stderr
    found = _warnings_of(proc.stderr)
    assert len(found) == 1, proc.stderr
    reason = {"tampered": f"{target} is not the bytes castor compiled",
              "library-766": f"{target} is writable by its group or others (mode 766)",
              "digest-666": f"{digest_file} is writable by its group or others (mode 666)"}[how]
    assert reason in found[0] and "compiling it again" in found[0], found[0]
    assert not marker.exists(), "a planted library was loaded"
    assert target.read_bytes() == good
    assert stat.S_IMODE(target.stat().st_mode) == 0o700 and stat.S_IMODE(digest_file.stat().st_mode) == 0o600
    assert digest_file.read_text().strip() == hashlib.sha256(good).hexdigest()


def test_a_library_without_its_digest_is_compiled_again_silently(fresh_cache, tmp_path):
    """A library whose digest file is missing (a parallel build between its rename and its digest, or
    a cache castor did not finish writing) is not trusted, compiled again and given its digest, with
    no UntrustedCacheWarning: nothing there says someone else wrote it."""
    cache = _copy(fresh_cache[0], tmp_path / "cache")
    target = _libraries(cache)["libcastor.so"]
    digest_file = target.with_name(target.name + ".sha256")
    digest_file.unlink()
    proc = _run([sys.executable, "-c", SIMULATE], cache, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert not _warnings_of(proc.stderr), proc.stderr
    assert digest_file.read_text().strip() == hashlib.sha256(target.read_bytes()).hexdigest()


def _source_copy_with_sigma(dest: pathlib.Path, sigma: float) -> pathlib.Path:
    """The castor package copied with another start value of sigma, its C layout regenerated."""
    import castor
    import importlib.resources
    package = pathlib.Path(castor.__file__).resolve().parent
    shutil.copytree(package, dest / "castor", ignore=shutil.ignore_patterns("__pycache__"))
    slaves = pathlib.Path(str(importlib.resources.files("castor.build.slave_sources")))
    if not (dest / "castor" / "build" / "slave_sources").exists():
        shutil.copytree(slaves, dest / "castor" / "build" / "slave_sources",
                        ignore=shutil.ignore_patterns("__pycache__"))
    # the catalogue holds the one default (Parameters takes it from there)
    path, old = dest / "castor" / "spec" / "variables.py", '_p("sigma", 30.0,'
    text = path.read_text()
    assert text.count(old) == 1, old
    path.write_text(text.replace(old, f'_p("sigma", {sigma!r},'))
    env = dict(os.environ, PYTHONPATH=str(dest))
    subprocess.run([sys.executable, "-m", "castor.native.layout"], check=True, env=env, capture_output=True,
                   timeout=120, cwd=dest)
    return dest


def test_two_builds_with_different_code_run_their_own_code_in_one_host(castor_fmu, tmp_path):
    """Castor.fmu as built, and one built from a copy of the package whose catalogue starts sigma at
    45 N m s/rad: loaded together in one fmpy process, each reports its own sigma and its own motion
    (the second does not run on the first one's bundle, library or slave class)."""
    source = _source_copy_with_sigma(tmp_path / "src", 45.0)
    other = tmp_path / "Other.fmu"
    env = dict(os.environ, PYTHONPATH=str(source))
    proc = subprocess.run([sys.executable, "-c",
                           f"from castor.build.builder import build_fmu; build_fmu({str(other)!r})"],
                          capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    script = textwrap.dedent(f"""
        from castor.host.runner import CastorFMU
        rows = []
        for path in ({str(castor_fmu)!r}, {str(other)!r}, {str(castor_fmu)!r}):
            fmu = CastorFMU(path)
            fmu.initialize()
            for _ in range(20):
                fmu.step(1e-3)
            rows.append((fmu.get(["sigma"])["sigma"], fmu.get(["delta"])["delta"]))
        print("ROWS", rows)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = eval(proc.stdout.split("ROWS ", 1)[1])
    assert [r[0] for r in rows] == [30.0, 45.0, 30.0], rows
    assert rows[0] == rows[2] and rows[1][1] != rows[0][1], rows


def test_concurrent_builds_to_one_destination_never_leave_a_corrupt_zip(castor_fmu, tmp_path):
    """Four builds to one path at once while a reader opens it over and over: every archive the
    reader sees is complete (testzip, and the bytes of a normal build), no temporary file is left."""
    dest = tmp_path / "Castor.fmu"
    expected = castor_fmu.read_bytes()
    code = f"from castor.build.builder import build_fmu; build_fmu({str(dest)!r})"

    def build(_):
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=REPO)

    seen = []
    with ThreadPoolExecutor(4) as pool:
        futures = [pool.submit(build, i) for i in range(4)]
        while not all(f.done() for f in futures):
            if dest.exists():
                data = dest.read_bytes()
                seen.append(data == expected)
        procs = [f.result() for f in futures]
    assert all(p.returncode == 0 for p in procs), [p.stderr[-500:] for p in procs]
    assert seen and all(seen), f"{seen.count(False)} of {len(seen)} reads saw another archive"
    with zipfile.ZipFile(dest) as z:
        assert z.testzip() is None
    assert dest.read_bytes() == expected
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Castor.fmu"]


def test_a_cold_build_says_what_it_compiles(fresh_cache):
    """`castor build` into an empty cache is not silent: one line on stderr per compilation (the
    castor library, the export layer), before each starts; stdout keeps only the FMU's path."""
    cache, fmu, proc = fresh_cache
    lines = [line for line in proc.stderr.splitlines() if line.startswith("castor: compiling")]
    assert len(lines) == 2 and any("export layer" in line for line in lines), proc.stderr
    assert proc.stdout.strip().splitlines()[-1].endswith("Castor.fmu")


@pytest.mark.parametrize("where", ["under-proc", "under-a-file"])
def test_castor_build_with_an_unusable_cache_warns_once_and_still_builds(tmp_path, where):
    """A CASTOR_CACHE_DIR that cannot be created (under /proc, or below a regular file; root writes
    anywhere else, so a read-only folder cannot stand in) does not stop `castor build` (before: an
    OSError traceback): one warning line names the cache and the fallback, the libraries are compiled
    into a private temporary folder, the FMU is written and runs, and nothing is left outside it."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    cache = pathlib.Path("/proc/castor-cache") if where == "under-proc" else blocker / "cache"
    work = tmp_path / "work"
    work.mkdir()
    proc = _run([str(CASTOR), "build"], cache, work)
    assert proc.returncode == 0, proc.stderr
    warnings_ = [line for line in proc.stderr.splitlines() if "not using the cache" in line]
    assert len(warnings_) == 1 and str(cache) in warnings_[0] and "private temporary folder" in warnings_[0], \
        proc.stderr
    assert warnings_[0].startswith("castor: warning: not using the cache"), warnings_[0]
    fmu = work / "build" / "Castor.fmu"
    assert sorted(p.relative_to(work).as_posix() for p in work.rglob("*")) == ["build", "build/Castor.fmu"]
    from castor.host.runner import run_fmu
    result = run_fmu(fmu, stop_time=0.01, step_size=1e-3)
    assert result.error is None and len(result.t) == 11 and all(map(math.isfinite, result.data["delta"]))
