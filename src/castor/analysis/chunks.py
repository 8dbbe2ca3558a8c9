"""Many gears over many speeds, chunk by chunk: the evaluation that atlases and tolerance studies share.

A chunk is a block of gears (a base gear with some of its parameters replaced, one row of values per
gear) and a list of speeds. `evaluate_chunk` returns, for every gear and speed, the dominant
(least damped oscillatory) mode's damping ratio zeta [-] and damped frequency omega_s [rad/s], and a
status: `STATUS_OK`, `STATUS_REFUSED` (the gear is no valid gear, loses contact, or the elastic tyre
runs below its minimum speed) or `STATUS_NO_MODE` (no oscillatory mode at that speed). zeta and
omega_s are NaN where the status is not OK.

`run_chunks` evaluates a sequence of chunks serially, on a pool of local processes or on a Dask
cluster, and yields the results in the chunks' order with at most a few chunks in flight (memory
stays bounded whatever the number of chunks). Each chunk's result depends on that chunk alone, so
the three ways give bit-identical results.
"""

from __future__ import annotations

import math
import warnings
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future
from dataclasses import dataclass

import numpy as np

from castor.spec.errors import CastorError, ParameterError
from castor.spec.parameters import Parameters, announced
from castor.spec.variables import by_name, typed_value

__all__ = ["Chunk", "ChunkResult", "evaluate_chunk", "run_chunks", "ChunkRunner", "critical_speed", "STATUS_OK",
           "STATUS_REFUSED", "STATUS_NO_MODE", "STATUS_MEANINGS", "IN_FLIGHT_PER_WORKER"]

STATUS_OK = 0            # the dominant mode's zeta and omega_s are given
STATUS_REFUSED = 1       # no valid gear, no contact, or the elastic tyre below its minimum speed
STATUS_NO_MODE = 2       # the linearization has no oscillatory mode at that speed
STATUS_MEANINGS = ("ok", "refused", "no_oscillatory_mode")
IN_FLIGHT_PER_WORKER = 2  # chunks submitted ahead per worker: enough to keep it busy, few to hold


@dataclass(frozen=True)
class Chunk:
    """A block of gears over speeds: ``base`` (a Parameters dict) with the parameters ``names`` set to
    each row of ``values`` (shape (gears, len(names)), catalogue units), at ``speeds`` [m/s] under the
    vertical load ``F_load`` [N]."""

    base: dict
    names: tuple[str, ...]
    values: np.ndarray
    speeds: np.ndarray
    F_load: float = 0.0


@dataclass(frozen=True)
class ChunkResult:
    """zeta [-], omega_s [rad/s] and status (module docstring), each of shape (gears, speeds)."""

    zeta: np.ndarray
    omega_s: np.ndarray
    status: np.ndarray


def _valid_rows(base: Parameters, names: Sequence[str], values: np.ndarray) -> np.ndarray:
    """Which rows are valid gears (`Parameters` takes them): a rule across parameters can refuse one."""
    ok = np.ones(len(values), dtype=bool)
    for i, row in enumerate(values):
        try:
            with warnings.catch_warnings():          # a grid passes through odd bodies (InertiaWarning)
                warnings.simplefilter("ignore")
                base.replace(**{n: typed_value(by_name(n), float(x)) for n, x in zip(names, row)})
        except (ValueError, CastorError):
            ok[i] = False
    return ok


def evaluate_chunk(chunk: Chunk) -> ChunkResult:
    """The dominant mode of every gear of ``chunk`` at every speed, by the batched linearization about
    straight rolling (`castor.physics.batched.eigenvalues_batch` and its ``dominant``, which equal
    `castor.dominant_mode` point by point). A row that is no valid gear is refused whole."""
    from castor.physics.batched import eigenvalues_batch
    values = np.atleast_2d(np.asarray(chunk.values, dtype=float))
    speeds = np.asarray(chunk.speeds, dtype=float)
    shape = (values.shape[0], speeds.size)
    zeta, omega = np.full(shape, math.nan), np.full(shape, math.nan)
    status = np.full(shape, STATUS_REFUSED, dtype=np.int8)
    with announced():
        base = Parameters(**chunk.base)
    rows = np.arange(len(values))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            batch = eigenvalues_batch(base, speeds, chunk.F_load,
                                      vary={n: values[:, k] for k, n in enumerate(chunk.names)})
    except ParameterError:                         # some rows are no gear: the others alone
        rows = np.flatnonzero(_valid_rows(base, chunk.names, values))
        if not rows.size:
            return ChunkResult(zeta, omega, status)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            batch = eigenvalues_batch(base, speeds, chunk.F_load,
                                      vary={n: values[rows, k] for k, n in enumerate(chunk.names)})
    dominant = batch.dominant()
    zeta[rows], omega[rows] = dominant.zeta, dominant.omega_s
    status[rows] = np.where(dominant.ok, STATUS_OK, np.where(batch.ok, STATUS_NO_MODE, STATUS_REFUSED))
    return ChunkResult(zeta, omega, status)


def critical_speed(speeds: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """The lowest speed [m/s] at which each row of ``zeta`` (gears x speeds) turns unstable: the first
    grid speed with zeta < 0, or, when zeta >= 0 at the grid speed below it, zeta's crossing of 0
    between the two, linearly interpolated (as `castor.analysis.stability.critical_speeds` brackets
    its roots, without the root search). Where zeta is undefined (NaN: no oscillatory mode, refused)
    at the speed below, the first unstable grid speed itself. NaN when zeta is nowhere < 0."""
    z = np.atleast_2d(zeta)
    v = np.asarray(speeds, dtype=float)
    out = np.full(z.shape[0], math.nan)
    if v.size == 0:
        return out
    with np.errstate(invalid="ignore"):
        neg = z < 0
    found = neg.any(axis=1)
    k = neg.argmax(axis=1)
    out[found] = v[k[found]]
    rows = np.flatnonzero(found & (k > 0))
    k = k[rows]
    a, b = z[rows, k - 1], z[rows, k]
    bracket = a >= 0                                 # a defined zeta >= 0 below: the crossing lies between
    rows, k, a, b = rows[bracket], k[bracket], a[bracket], b[bracket]
    out[rows] = v[k - 1] + (v[k] - v[k - 1]) * a / (a - b)
    return out


class ChunkRunner:
    """Where chunks run, held open across many `map` calls (one pool or Dask client for a whole study):
    in this process (``workers`` 1), on a pool of ``workers`` spawned processes
    (`castor.analysis.sweep.process_pool`) or on the Dask cluster at ``scheduler``. A context manager:
    leaving it by an exception (an interrupt) ends the pool's workers at once."""

    def __init__(self, workers: int = 1, scheduler: str | None = None, connect_timeout: float = 10.0) -> None:
        self.workers, self.scheduler, self.connect_timeout = workers, scheduler, connect_timeout
        self._submit: Callable[[Chunk], Future] | None = None
        self._close: Callable[[bool], None] = lambda failed: None
        self._limit = 1

    def __enter__(self) -> ChunkRunner:
        if self.scheduler:
            from .sweep import connect_scheduler
            client = connect_scheduler(self.scheduler, self.connect_timeout)
            self._submit = lambda chunk: client.submit(evaluate_chunk, chunk, pure=False)
            self._close = lambda failed: client.close()
            self._limit = IN_FLIGHT_PER_WORKER * max(1, len(client.scheduler_info().get("workers", {})))
        elif self.workers > 1:
            from .sweep import process_pool
            pool = process_pool(self.workers)
            self._submit = lambda chunk: pool.submit(evaluate_chunk, chunk)
            self._close = lambda failed: pool.shutdown_now() if failed else pool.shutdown()
            self._limit = IN_FLIGHT_PER_WORKER * self.workers
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._close(exc_type is not None)

    def map(self, chunks: Iterable[Chunk]) -> Iterator[ChunkResult]:
        """`evaluate_chunk` of each chunk, in order, at most `IN_FLIGHT_PER_WORKER` per worker in flight."""
        if self._submit is None:
            for chunk in chunks:
                yield evaluate_chunk(chunk)
            return
        pending: deque = deque()
        for chunk in chunks:
            pending.append(self._submit(chunk))
            if len(pending) >= self._limit:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def run_chunks(chunks: Iterable[Chunk], workers: int = 1, scheduler: str | None = None,
               connect_timeout: float = 10.0) -> Iterator[ChunkResult]:
    """`evaluate_chunk` of each chunk, in order, on a `ChunkRunner` of its own."""
    with ChunkRunner(workers, scheduler, connect_timeout) as runner:
        yield from runner.map(chunks)
