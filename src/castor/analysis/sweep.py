"""Stability sweeps over speed and a parameter, by linearization or by the paper's fit.

``method="eig"`` uses the linearization (in process, fast); ``method="fit"``
fits eq. 23 over [0.1, 1] s to one run per point from straight rolling with a
small initial steer rate: in process on the compiled castor library by default,
the FMUs' response bit for bit (`castor.analysis.fit_runs`), or through an FMU
under fmpy when its path is given (an FMU-driven sweep).

Execution: serially, on a process pool, or on a Dask distributed cluster given
its scheduler address (an FMU's path must be readable on the workers). A pool
for runs in process forks its workers on Linux, after this process has loaded
what a point needs, so each starts in milliseconds; a pool for FMU-driven runs
spawns them (every pythonfmu FMU in a process shares one interpreter, so each
worker starts clean, opens the FMU once and resets it between runs).
Results are identical whichever way they are computed.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import multiprocessing
import os
import pathlib
import platform
import signal
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

import numpy as np

from castor.io.csv_files import write_json, write_rows
from castor.progress import progress_bar
from castor.spec.errors import ArgumentError, CastorError
from castor.physics.operating_point import check_contact, check_input, tyre_speed_refusal
from castor.spec.parameters import Parameters, announced
from castor.spec.variables import by_name, closest_names, in_range, range_text

from .fit_runs import WorkerStartError  # noqa: F401  (castor.analysis.sweep.WorkerStartError)

# the fit (scipy.optimize) and the linearization (the model and its kernel) are imported where a
# point is evaluated: parsing and checking a sweep's arguments stays light (the CLI's errors are quick)

__all__ = ["SweepRow", "SweepResult", "sweep", "process_pool", "evaluate_point", "parse_speeds", "parse_grid",
           "CSV_COLUMNS", "SchedulerError", "connect_scheduler",
           "WorkerPool", "check_sweep_size", "MAX_GRID", "MAX_POINTS",
           "FIT_DELTA_DOT_0", "FIT_WINDOW", "FIT_DURATION", "FIT_STEP"]

CSV_COLUMNS = ("v", "parameter", "value", "method", "omega_s", "zeta", "omega_n", "ok", "reason")
FIT_DELTA_DOT_0 = 0.01      # rad/s: small initial steer rate (amplitude ~3e-4 rad: deep in the linear range)
FIT_DURATION = 1.0          # s: simulated response
FIT_STEP = 1e-3             # s: communication step of the FMU run
FIT_WINDOW = (0.1, 1.0)     # s: fit window (the first 0.1 s holds a fast real mode)
METHODS = ("eig", "fit")
MAX_GRID = 100_000          # values in one START:STOP:COUNT list (speeds, parameter values)
SPEEDS = np.linspace(0.0, 40.0, 41)     # m/s: sweep's default speeds, 1 m/s apart
# Points of one sweep: a linearized point costs ~0.3 ms, a fitted one a run of ~10 ms in process
# (~25 ms through Castor.fmu) per process, so either limit is about a minute to ten minutes of
# work; split larger studies.
MAX_POINTS = {"eig": 200_000, "fit": 20_000}
POINT_COST_S = {"eig": 3e-4, "fit": 1e-2}
# tasks per worker and pool: small chunks (a fitted point is ~10 ms, a message ~0.1 ms) keep the
# workers busy to the end, the last chunk short
CHUNKS_PER_WORKER = 16


@dataclass(frozen=True)
class SweepRow:
    """One point of a sweep (CSV columns)."""

    v: float
    parameter: str
    value: float
    method: str
    omega_s: float
    zeta: float
    omega_n: float
    ok: bool
    reason: str = ""

    def __post_init__(self) -> None:
        # plain Python types, whatever the computation returned (numpy scalars)
        for name in ("v", "value", "omega_s", "zeta", "omega_n"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "ok", bool(self.ok))
        object.__setattr__(self, "reason", str(self.reason))


@dataclass
class SweepResult:
    """Rows of a sweep plus its metadata (parameters, versions, timings)."""

    rows: list[SweepRow]
    metadata: dict = field(default_factory=dict)

    def select(self, method: str | None = None, value: float | None = None,
               parameter: str | None = None) -> list[SweepRow]:
        return [r for r in self.rows if (method is None or r.method == method)
                and (value is None or r.value == value) and (parameter is None or r.parameter == parameter)]

    def curve_keys(self) -> list[tuple[str, float]]:
        """The (parameter, value) of each curve, in order (a figure may hold two curves of one value)."""
        return list(dict.fromkeys((r.parameter, r.value) for r in self.rows))

    def refusals(self) -> dict[str, int]:
        """Refused points by reason (its text before any numbers), for a summary."""
        counts: dict[str, int] = {}
        for r in self.rows:
            if not r.ok:
                key = r.reason.split("(")[0].split(":")[0].strip() or "refused"
                counts[key] = counts.get(key, 0) + 1
        return counts

    def curve(self, value: float, method: str, parameter: str | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v, omega_s, zeta) arrays of one curve, NaN where the point was refused."""
        rows = sorted(self.select(method, value, parameter), key=lambda r: r.v)
        v = np.array([r.v for r in rows])
        w = np.array([r.omega_s if r.ok else math.nan for r in rows])
        z = np.array([r.zeta if r.ok else math.nan for r in rows])
        return v, w, z

    def to_csv(self, path: str | pathlib.Path) -> pathlib.Path:
        """Write the rows as CSV and the metadata as JSON beside it (same stem, .json).

        Each file is written whole or not at all (a temporary name, then a rename). A path
        ending in .json is refused (ArgumentError): the metadata would overwrite the rows.
        """
        path = pathlib.Path(path)
        if path.suffix.lower() == ".json":
            raise ArgumentError(f"sweep output {path} is invalid: allowed a .csv file (the metadata JSON is "
                                f"written beside it, as {path.stem}.json, and would overwrite the rows)")
        write_rows(path, CSV_COLUMNS, ([r.v, r.parameter, r.value, r.method, r.omega_s, r.zeta, r.omega_n, r.ok,
                                        r.reason] for r in self.rows))
        write_json(path.with_suffix(".json"), self.metadata)
        return path

    @classmethod
    def read_csv(cls, path: str | pathlib.Path) -> SweepResult:
        path = pathlib.Path(path)
        with open(path, newline="") as f:
            rows = [SweepRow(float(d["v"]), d["parameter"], float(d["value"]), d["method"],
                             float(d["omega_s"]), float(d["zeta"]), float(d["omega_n"]), d["ok"] == "True",
                             d["reason"]) for d in csv.DictReader(f)]
        meta_path = path.with_suffix(".json")
        meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
        return cls(rows, meta)


def parse_grid(text: str, option: str = "--speeds", variable: str = "v") -> np.ndarray:
    """Values from 'START:STOP:COUNT' (inclusive, like numpy.linspace) or 'A,B,C', each in the
    catalogue range of ``variable`` (v [m/s] for speeds, a parameter name for its values).

    ArgumentError naming ``option`` if the text is malformed, a value is out of range, or COUNT
    exceeds MAX_GRID (checked before anything is allocated).
    """
    var = by_name(variable)
    unit = "" if var.unit in ("1", "-") else f" {var.unit.replace('.', ' ')}"
    try:
        if ":" in text:
            start, stop, count = text.split(":")
            n = int(count)
            if n < 1:
                raise ValueError
            if n > MAX_GRID:
                raise ArgumentError(f"{option} {text!r} is too large: {n} values, allowed at most {MAX_GRID}")
            values = np.linspace(float(start), float(stop), n)
        else:
            items = text.split(",")
            if any(not x.strip() for x in items):
                raise ValueError
            values = np.array([float(x) for x in items])
    except ArgumentError:
        raise
    except ValueError:
        raise ArgumentError(f"{option} {text!r} is malformed: allowed START:STOP:COUNT (e.g. 0:40:41, COUNT >= 1) "
                            "or a comma-separated list") from None
    if len(values) > MAX_GRID:
        raise ArgumentError(f"{option} {text!r} is too large: {len(values)} values, allowed at most {MAX_GRID}")
    for x in values:
        if not in_range(var, float(x)):
            raise ArgumentError(f"{option} {text!r} is invalid: {x:g}{unit} is outside the allowed "
                                f"{range_text(var)}")
    return values


def parse_speeds(text: str, option: str = "--speeds") -> np.ndarray:
    """Speeds [m/s] from 'START:STOP:COUNT' (inclusive, like numpy.linspace) or 'A,B,C', each in
    the catalogue range of v (see `parse_grid`), in increasing order: a grid over speed, which every
    command that takes it (sweep, figure, map, planar, critical) reads from low to high. A reversed
    range (80:0:10) or a list out of order is refused (ArgumentError naming ``option``), not sorted."""
    values = parse_grid(text, option, "v")
    if np.any(np.diff(values) <= 0.0):
        raise ArgumentError(f"{option} {text!r} is invalid: allowed increasing speeds, START:STOP:COUNT with "
                            "START < STOP (e.g. 0:80:9) or a comma-separated list in increasing order")
    return values


def check_sweep_size(n_curves: int, n_speeds: int, method: str) -> int:
    """The number of points of a sweep; ArgumentError if it exceeds MAX_POINTS[method]."""
    points = n_curves * n_speeds
    limit = MAX_POINTS.get(method, MAX_POINTS["eig"])
    if points > limit:
        hours = points * POINT_COST_S.get(method, POINT_COST_S["eig"]) / 3600
        raise ArgumentError(f"sweep too large: {n_curves} curves x {n_speeds} speeds = {points} points "
                            f"({method}, about {hours:.3g} h in one process); allowed at most {limit} points "
                            "per sweep: split it into several sweeps")
    return points


# ---------------------------------------------------------------- workers
def evaluate_point(params: dict, v: float, method: str, fmu_path: str | None = None, F_load: float = 0.0
                   ) -> tuple[float, float, float, bool, str]:
    """(omega_s, zeta, omega_n, ok, reason) of one point; ``params`` as a Parameters dict,
    F_load [N] the vertical load on A (the tyre forces scale with the normal force). The fit
    method runs in process (``fmu_path`` None) or through the FMU at ``fmu_path``
    (`castor.analysis.fit_runs`), from the initial steer rate FIT_DELTA_DOT_0."""
    if method not in METHODS:
        raise ArgumentError(f"method {method!r} is invalid: allowed {', '.join(METHODS)}")
    if method == "fit":
        params = dict(params, delta_dot_0=FIT_DELTA_DOT_0)
    with announced():      # a preset of no rigid body (Fig. 8) was announced when it was made
        p = Parameters(**params)
    refusal = tyre_speed_refusal(p, v)
    if refusal:
        return math.nan, math.nan, math.nan, False, refusal
    if method == "eig":
        from .stability import linear_point
        pt = linear_point(p, v, F_load)
        return pt.omega_s, pt.zeta, pt.omega_n, pt.ok, pt.reason
    from .fit_runs import fmu_run, library_run
    if fmu_path is None:     # in process, on the compiled library: the FMUs' response bit for bit
        run = library_run(p, v, F_load, FIT_DURATION, FIT_STEP)
        failed = "run failed"
    else:
        run = fmu_run(fmu_path, params, v, F_load, FIT_DURATION, FIT_STEP)
        failed = "FMU run failed"
    t, delta = run.t, run.delta
    if len(t) < 2:
        return math.nan, math.nan, math.nan, False, f"{failed}: {run.error}"
    from .fit import SMALL_ANGLE, fit_damped_sine
    # an unstable castor: fit the part of the response that is still small-angle
    outside = np.nonzero(np.abs(delta) > SMALL_ANGLE)[0]
    t_end = min(FIT_WINDOW[1], float(t[outside[0] - 1]) if len(outside) else float(t[-1]))
    note = ""
    if t_end < FIT_WINDOW[1] - 0.5 * FIT_STEP:
        cause = "left the small-angle range" if len(outside) else f"stopped ({run.error})"
        note = f"fit window truncated to [{FIT_WINDOW[0]}, {t_end:.3f}] s: the response {cause}"
    fit = fit_damped_sine(t, delta, window=(FIT_WINDOW[0], t_end))
    reason = "; ".join(x for x in (fit.reason, note) if x)
    return fit.omega_s, fit.zeta, fit.omega_n, fit.ok, reason


def _linear_points(curves: Sequence[Parameters], speeds: Sequence[float], F_load: float, progress: bool,
                   desc: str) -> list[tuple[float, float, float, bool, str]]:
    """evaluate_point's results of method "eig" at every curve and speed, by the batched
    linearization (castor.physics.batched: the same numbers as castor.dominant_mode, point by
    point), a few thousand points per call; the refusals in evaluate_point's words."""
    from castor.physics.batched import CHUNK, eigenvalues_batch
    out: list[tuple[float, float, float, bool, str]] = []
    per_call = max(1, CHUNK // len(speeds))
    with progress_bar(len(curves) * len(speeds), progress, desc, unit="pt") as bar:
        for start in range(0, len(curves), per_call):
            group = curves[start:start + per_call]
            modes = eigenvalues_batch(group, speeds, F_load).dominant()
            for c, p in enumerate(group):
                for k, v in enumerate(speeds):
                    refusal = tyre_speed_refusal(p, v)
                    if refusal:
                        out.append((math.nan, math.nan, math.nan, False, refusal))
                    elif modes.ok[c, k]:
                        out.append((float(modes.omega_s[c, k]), float(modes.zeta[c, k]) + 0.0,
                                    float(modes.omega_n[c, k]), True, ""))
                    else:
                        out.append((math.nan, math.nan, math.nan, False, str(modes.reason[c, k])))
            bar.update(len(group) * len(speeds))
    return out


def _typed(name: str, value: float):
    """A swept value as its parameter's type (an Integer or Boolean parameter takes 0 or 1)."""
    from castor.spec.variables import by_name, typed_value
    return typed_value(by_name(name), value)


def _evaluate_task(task: tuple) -> tuple:
    return evaluate_point(*task)


def _collect(results: Iterable, total: int, enabled: bool, desc: str) -> list:
    """The results in order, with a progress bar that closes even on an interrupt."""
    out = []
    with progress_bar(total, enabled, desc, unit="pt") as bar:
        for r in results:
            out.append(r)
            bar.update()
    return out


def _versions() -> dict[str, str]:
    import importlib.metadata as md
    out = {"python": platform.python_version()}
    for pkg in ("castor-shimmy", "numpy", "scipy", "fmpy", "pythonfmu"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


class SchedulerError(CastorError, RuntimeError):
    """The Dask scheduler could not be reached."""


def _pool_results(pool: Executor, tasks: list, workers: int, progress: bool, desc: str) -> list:
    """Results of the tasks on a process pool, in order, in chunks of a few points; a worker
    that died (a crash in an FMU's binary) is one WorkerStartError, not a traceback."""
    chunk = max(1, len(tasks) // (CHUNKS_PER_WORKER * workers))
    try:
        return _collect(pool.map(_evaluate_task, tasks, chunksize=chunk), len(tasks), progress, desc)
    except BrokenProcessPool:
        raise WorkerStartError("a worker process of the sweep ended abruptly (a crash in the FMU's binary, or "
                               "killed): run the sweep with one worker to see the failing point") from None


def connect_scheduler(scheduler: str, timeout: float):
    """A dask.distributed Client of the scheduler at ``scheduler`` ("tcp://host:8786"); SchedulerError
    when dask is not installed or no scheduler answers within ``timeout`` seconds."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise SchedulerError("--scheduler needs dask[distributed]: pip install 'castor-shimmy[dask]'") from None
    try:
        return Client(scheduler, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(f"no Dask scheduler reachable at {scheduler} within {timeout:g} s ({exc})") from None


def _dask_results(scheduler: str, tasks: list, progress: bool, desc: str, timeout: float) -> list:
    """Results of the tasks on a Dask cluster, in order, with a progress bar as futures complete."""
    client = connect_scheduler(scheduler, timeout)
    from dask.distributed import as_completed
    with client:
        futures = client.map(_evaluate_task, tasks, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list = [None] * len(tasks)
        with progress_bar(len(tasks), progress, desc, unit="pt") as bar:
            for future in as_completed(futures):
                results[index[future.key]] = future.result()
                bar.update()
    return results


def _ignore_interrupts() -> None:
    """A worker's initializer: SIGINT is the parent's to handle (it ends the workers at once)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class WorkerPool(ProcessPoolExecutor):
    """A process pool whose workers ignore SIGINT and which, left by an exception (an interrupt),
    cancels what is queued and ends its workers at once instead of waiting for their tasks."""

    forked = False       # its workers are forked (`process_pool` with fmu_free): no FMU-driven sweeps

    def __exit__(self, exc_type, exc, tb) -> bool | None:
        if exc_type is not None:
            self.shutdown_now()
            return False
        return super().__exit__(exc_type, exc, tb)

    def shutdown_now(self) -> None:
        """Cancel the queued tasks and terminate the workers (their running tasks are lost)."""
        processes = list((getattr(self, "_processes", None) or {}).values())
        self.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5.0)


def _forks_safely() -> bool:
    """Whether this platform forks workers safely: Linux (macOS's system libraries do not survive
    a fork, Windows has none)."""
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def _preload() -> None:
    """Import and load in this process what a point computed in process needs (the fit's runs, the
    linearization), so that forked workers start with it."""
    from . import fit_runs, stability  # noqa: F401
    fit_runs.preload()


def process_pool(workers: int, fmu_free: bool = False) -> WorkerPool:
    """A pool of ``workers`` processes for `sweep` (use it as a context manager).

    ``fmu_free``: its workers open no FMU (the fit in process, the linearization). On Linux they
    are forked from this process after it has loaded what a point needs (`_preload`), so each
    starts in milliseconds; elsewhere they are spawned. Otherwise (an FMU-driven sweep, or
    `castor.analysis.brute_force`) they are spawned, not forked: every pythonfmu FMU in a
    process shares one interpreter and module cache, so each worker starts clean and opens the
    FMU once (about half a second: an interpreter, numpy, scipy, fmpy and the FMU's Python).
    The workers ignore SIGINT: on Ctrl-C the parent leaves the ``with`` block with
    KeyboardInterrupt, and the pool ends its workers without finishing the queue.
    """
    if workers < 1:
        raise ArgumentError(f"workers = {workers} is invalid: allowed >= 1")
    forked = fmu_free and _forks_safely()
    if forked:
        _preload()
    pool = WorkerPool(max_workers=workers, mp_context=multiprocessing.get_context("fork" if forked else "spawn"),
                      initializer=_ignore_interrupts)
    pool.forked = forked
    return pool


def sweep(base: Parameters | None = None, parameter: str | None = None, values: Sequence[float] = (),
          speeds: Sequence[float] | np.ndarray = SPEEDS, method: str = "eig",
          workers: int | None = None, scheduler: str | None = None, fmu_path: str | pathlib.Path | None = None,
          progress: bool = False, curves: Sequence[Parameters] | None = None,
          executor: Executor | None = None, curve_names: Sequence[str] | None = None,
          connect_timeout: float = 10.0, F_load: float = 0.0) -> SweepResult:
    """Sweep speed and one parameter.

    Args:
        base: parameters of every point (default Table 1).
        parameter: the varied field (any field of `Parameters`); None: one curve of ``base``.
        values: the varied field's values, one curve each.
        speeds: forward speeds [m/s].
        method: "eig" (linearization) or "fit" (a run per point and eq. 23).
        workers: processes (1: serial, in this process). Default: a process pool
            of one worker per core for the fit method (each point is a run),
            serial for "eig" (serially the batched linearization, castor.eigenvalues_batch, a few
            microseconds a point; in workers, castor.dominant_mode at each point, the same numbers).
        scheduler: a Dask scheduler address ("tcp://host:8786"); overrides workers.
        fmu_path: for the fit method, an FMU (Castor.fmu or CastorNative.fmu) to run
            each point through fmpy; None (default): in process, on the compiled castor
            library, the same numbers bit for bit (`castor.analysis.fit_runs`).
        progress: show a progress bar (tqdm).
        curves: explicit Parameters for each value (the paper's figure presets),
            instead of ``base.replace(parameter=value)``.
        executor: a running executor (e.g. `process_pool`) to reuse across
            sweeps; its workers keep their open FMU between sweeps (an FMU-driven
            sweep needs spawned workers: ``process_pool(n)``, not ``fmu_free``).
        curve_names: the ``parameter`` column of each curve (default: ``parameter``
            for all), to tell apart two curves of one value (e.g. a variant).
        connect_timeout: seconds to wait for the Dask scheduler before failing.
        F_load: vertical load on A [N] at every point (the elastic tyre's forces scale
            with the normal force).

    Returns:
        SweepResult: rows ordered by value, then speed, and metadata.
    """
    if method not in METHODS:
        raise ArgumentError(f"method {method!r} is invalid: allowed {', '.join(METHODS)}")
    if workers is None:
        workers = (os.cpu_count() or 1) if method == "fit" else 1
    if workers < 1:
        raise ArgumentError(f"workers = {workers} is invalid: allowed >= 1")
    if not (math.isfinite(connect_timeout) and connect_timeout > 0):
        raise ArgumentError(f"connect_timeout = {connect_timeout!r} is invalid: allowed a finite number of "
                            "seconds > 0")
    base = Parameters() if base is None else base
    speeds = [float(v) for v in speeds]
    if not speeds:
        raise ArgumentError("speeds are empty: allowed at least one speed [m/s]")
    n_curves = 1 if parameter is None else len(curves if curves is not None else list(values))
    check_sweep_size(n_curves, len(speeds), method)
    # the operating point, as castor.eigenvalues and Castor.fmu check it: one error up front,
    # not a refused row per point (the tyre's minimum speed is a refused row: see evaluate_point)
    for v in speeds:
        check_input("v", v)
    F_load = check_input("F_load", F_load)
    if parameter is None:
        parameter, values, curve_params = "-", [math.nan], [base]
    else:
        if parameter not in Parameters.names():
            raise ArgumentError(f"unknown parameter '{parameter}': {closest_names(parameter, Parameters.names())}")
        values = [float(x) for x in values]
        if any(not math.isfinite(x) for x in values):
            raise ArgumentError(f"values {values} are invalid: allowed finite numbers")
        curve_params = list(curves) if curves is not None else [base.replace(**{parameter: _typed(parameter, x)})
                                                                 for x in values]
        if len(curve_params) != len(values):
            raise ArgumentError("curves and values must have the same length")
    for p in curve_params:
        check_contact(p, F_load)
    fmu_path_str: str | None = None
    if method == "fit" and fmu_path is not None:       # FMU-driven
        from castor.host.runner import check_fmu_file
        fmu_path_str = str(check_fmu_file(fmu_path).resolve())
        if getattr(executor, "forked", False):
            raise ArgumentError("executor: its workers are forked (process_pool(n, fmu_free=True)), and an "
                                "FMU-driven sweep needs spawned ones: allowed process_pool(n)")
    elif method == "fit":
        from .fit_runs import library_available
        library_available()           # one clear error here, not one per point in the workers
    fields = [p.as_dict() for p in curve_params]         # once per curve, shared by its points' tasks
    tasks = [(d, v, method, fmu_path_str, float(F_load)) for d in fields for v in speeds]
    names = list(curve_names) if curve_names is not None else [parameter] * len(values)
    if len(names) != len(values):
        raise ArgumentError("curve_names and values must have the same length")
    keys = [(name, x, v) for name, x in zip(names, values) for v in speeds]
    t0 = time.perf_counter()
    desc = f"{method} sweep"
    if scheduler:
        results = _dask_results(scheduler, tasks, progress, desc, connect_timeout)
        mode = f"dask ({scheduler})"
    elif executor is not None:
        n = getattr(executor, "_max_workers", workers)
        results = _pool_results(executor, tasks, n, progress, desc)
        mode = f"process pool ({n} workers, shared)"
    elif method == "eig" and (workers == 1 or len(tasks) < 2 * workers):
        results = _linear_points(curve_params, speeds, float(F_load), progress, desc)
        mode = "serial"
    elif workers == 1 or len(tasks) < 2 * workers:
        results = _collect(map(_evaluate_task, tasks), len(tasks), progress, desc)
        mode = "serial"
    else:
        with process_pool(workers, fmu_free=fmu_path_str is None) as pool:
            results = _pool_results(pool, tasks, workers, progress, desc)
        mode = f"process pool ({workers} workers{', forked' if pool.forked else ''})"
    wall = time.perf_counter() - t0
    rows = [SweepRow(v, name, x, method, *res) for (name, x, v), res in zip(keys, results)]
    metadata = {
        "parameter": parameter, "values": values, "speeds": speeds, "method": method, "F_load": float(F_load),
        "base_parameters": base.as_dict(), "curve_parameters": fields,
        "execution": mode, "wall_time_s": wall, "points": len(rows), "versions": _versions(),
    }
    if method == "fit":
        fit: dict[str, object] = {"delta_dot_0": FIT_DELTA_DOT_0, "duration_s": FIT_DURATION, "step_s": FIT_STEP,
                                  "window_s": FIT_WINDOW}
        if fmu_path_str is not None:
            fit.update(fmu=fmu_path_str, fmu_sha256=hashlib.sha256(pathlib.Path(fmu_path_str).read_bytes()).hexdigest())
        else:
            from castor.native.library import library_bytes
            fit.update(runs="in process, on the compiled castor library",
                       library_sha256=hashlib.sha256(library_bytes()[1]).hexdigest())
        metadata["fit"] = fit
    return SweepResult(rows, metadata)
