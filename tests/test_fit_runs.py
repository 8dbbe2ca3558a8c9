"""The fit method's runs (castor.analysis.fit_runs): in process on the compiled library they are the
FMUs' runs bit for bit, a sweep gives the same rows serially and on forked workers (and on Dask:
tests/test_stability.py), and a worker that cannot start is one clear error, not a hang or a
traceback of the pool."""

from __future__ import annotations

import pathlib
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from castor.analysis import fit_runs
from castor.analysis.sweep import FIT_DELTA_DOT_0, FIT_DURATION, FIT_STEP, sweep
from castor.spec.parameters import Parameters

CASTOR = pathlib.Path(sys.executable).with_name("castor")
# (sigma [N m s/rad], v [m/s]): stable and unstable points, and sigma = 0 at 20 m/s, where the
# castor diverges past the model's range at t = 0.71 s and both runs stop there
POINTS = [(30.0, 10.0), (60.0, 40.0), (30.0, 20.0), (0.0, 20.0)]


def _rows(result) -> list[str]:
    return [repr(r) for r in result.rows]       # repr: a NaN equals a NaN, floats to the last bit


def test_the_run_in_process_is_the_fmus_bit_for_bit(any_fmu):
    """The same castor_sim_advance calls as both FMUs' fmi2DoStep, on the library both carry: the
    times and steer angles equal the FMU's under fmpy exactly (tolerance 0), and a run the FMU stops
    stops at the same communication point."""
    for sigma, v in POINTS:
        p = Parameters(sigma=sigma, delta_dot_0=FIT_DELTA_DOT_0)
        mine = fit_runs.library_run(p, v, 0.0, FIT_DURATION, FIT_STEP)
        theirs = fit_runs.fmu_run(str(any_fmu), p.as_dict(), v, 0.0, FIT_DURATION, FIT_STEP)
        what = f"sigma = {sigma}, v = {v}: in process against {any_fmu.name}"
        assert np.array_equal(mine.t, theirs.t) and np.array_equal(mine.delta, theirs.delta), what
        assert bool(mine.error) == bool(theirs.error), (what, mine.error, theirs.error)
    assert "left the model's range" in mine.error and len(mine.t) < FIT_DURATION / FIT_STEP   # sigma = 0 stopped


def test_the_in_process_sweep_equals_the_fmu_driven_one_and_forked_workers_the_serial_one(castor_fmu):
    """Rows (numbers, verdicts and reasons) of a small fit sweep: in process serially, in process on 2
    forked workers and through Castor.fmu all alike; the metadata names what ran."""
    kwargs = dict(parameter="sigma", values=[0.0, 30.0], speeds=[5.0, 20.0, 40.0], method="fit")
    serial = sweep(workers=1, **kwargs)
    pooled = sweep(workers=2, **kwargs)
    driven = sweep(workers=1, fmu_path=castor_fmu, **kwargs)
    assert _rows(serial) == _rows(pooled) == _rows(driven)
    assert sum(r.ok for r in serial.rows) == 3 and not any(r.ok for r in serial.rows[:3])    # sigma = 0 diverges
    assert serial.metadata["fit"]["runs"].startswith("in process") and "library_sha256" in serial.metadata["fit"]
    assert "fmu_sha256" in driven.metadata["fit"]
    if sys.platform.startswith("linux"):
        assert pooled.metadata["execution"] == "process pool (2 workers, forked)"


def test_without_the_compiled_library_the_fit_in_process_is_one_clear_error(monkeypatch):
    from castor.native import library
    from castor.native.toolchain import CompileError

    def unavailable():
        raise CompileError("no C compiler found (tried cc, gcc, clang)")
    monkeypatch.setattr(library, "component_library", unavailable)
    with pytest.raises(fit_runs.WorkerStartError, match=r"needs the compiled castor library \(no C compiler.*--fmu"):
        sweep(parameter="sigma", values=[30.0, 60.0], speeds=[10.0, 20.0], method="fit", workers=2)


def _with_binary(native_fmu, tmp_path, binary: bytes):
    """CastorNative.fmu with its linux64 binary replaced by ``binary``."""
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(native_fmu) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            dst.writestr(item, binary if item.filename == "binaries/linux64/CastorNative.so" else data)
    return broken


def _cli_sweep(fmu, tmp_path) -> subprocess.CompletedProcess:
    return subprocess.run([str(CASTOR), "sweep", "--param", "sigma", "--values", "30,60", "--speeds", "10,20",
                           "--method", "fit", "--workers", "2", "--fmu", str(fmu), "--out", str(tmp_path / "s.csv"),
                           "--quiet"], capture_output=True, text=True, timeout=120, cwd=tmp_path)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the FMU's linux64 binary is replaced")
def test_workers_that_cannot_open_the_fmu_give_one_line(native_fmu, tmp_path):
    """An FMU path that does not exist is refused before any worker starts; an FMU whose binary does
    not load fails in each spawned worker, and the sweep ends with one line naming the FMU and the
    loader's error (exit 2), within the subprocess's timeout: no hang."""
    missing = _cli_sweep(tmp_path / "nowhere" / "Castor.fmu", tmp_path)
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1, missing.stderr
    assert "not found" in missing.stderr
    broken = _cli_sweep(_with_binary(native_fmu, tmp_path, b"not an ELF file" * 100), tmp_path)
    assert broken.returncode == 2, broken.stderr
    assert broken.stderr.count("\n") == 1 and "Broken.fmu does not open" in broken.stderr, broken.stderr
    assert not (tmp_path / "s.csv").exists()


@pytest.mark.slow
@pytest.mark.c_host
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the FMU's linux64 binary is replaced")
def test_a_worker_that_dies_is_one_error(native_fmu, tmp_path):
    """A binary that aborts its process when loaded: the pool loses its worker, and the sweep raises
    WorkerStartError (not BrokenProcessPool's traceback) instead of waiting."""
    from castor.native.toolchain import find_compiler
    source = tmp_path / "die.c"
    source.write_text("#include <stdlib.h>\n__attribute__((constructor)) static void die(void) { abort(); }\n")
    subprocess.run([find_compiler("c"), "-shared", "-fPIC", "-o", str(tmp_path / "die.so"), str(source)],
                   check=True, capture_output=True, timeout=60)
    fmu = _with_binary(native_fmu, tmp_path, (tmp_path / "die.so").read_bytes())
    with pytest.raises(fit_runs.WorkerStartError, match="ended abruptly"):
        sweep(parameter="sigma", values=[30.0, 60.0], speeds=[10.0, 20.0], method="fit", workers=2, fmu_path=fmu)
