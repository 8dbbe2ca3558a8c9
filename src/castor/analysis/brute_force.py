"""The brute-force cross-check through Castor.fmu: long runs stepped up and down in speed.

Each speed starts from the FMU state the previous one ended in
(fmi2GetFMUstate / fmi2SetFMUstate). Two amplitudes at one speed are hysteresis.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np

from castor.spec.parameters import Parameters

from .continuation import BranchPoint

__all__ = ["brute_force"]


def _sweep_direction(task: tuple, on_speed: Callable[[], None] | None = None) -> list[tuple[float, float, str]]:
    """One direction of the brute-force sweep in one process: (speed, amplitude, status) per speed;
    ``on_speed`` is called after each speed."""
    fmu_path, params, speeds, F_load, duration, step, window, delta_dot_0 = task
    from castor.host.runner import CastorFMU, FmuError, deferred_interrupts, interrupt_pending
    results = []
    fmu = CastorFMU(fmu_path, instance_name="brute-force")
    state, t = None, 0.0
    n_steps = int(round(duration / step))
    n_window = int(round(window / step))
    # SIGINT between FMI calls only (inside the slave it would become fmi2Fatal, a failed speed)
    with deferred_interrupts():
        try:
            for v in speeds:
                try:
                    if state is None:
                        fmu.initialize(dict(params, delta_dot_0=delta_dot_0), {"v": v, "F_load": F_load},
                                       step_size=step)
                        t = 0.0
                    else:
                        fmu.set_state(state, t)
                    deltas = []
                    vr = fmu.variables["delta"].valueReference
                    for i in range(n_steps):
                        fmu.step(step, {"v": v} if i == 0 else None)
                        interrupt_pending()
                        if i >= n_steps - n_window:
                            deltas.append(fmu._slave.getReal([vr])[0])
                    t = fmu.time
                    if state is not None:
                        fmu.free_state(state)
                    state = fmu.get_state()
                    results.append((float(v), float(np.max(np.abs(deltas))), "ok"))
                except FmuError as exc:
                    results.append((float(v), math.nan, f"FMU run failed: {exc}"))
                    state = None       # start again from a small disturbance at the next speed
                if on_speed is not None:
                    on_speed()
        finally:
            fmu.close()
    return results


def _sweep_direction_queued(task: tuple, done: Any) -> list[tuple[float, float, str]]:
    """`_sweep_direction` in a worker, putting one item on the queue ``done`` after each speed."""
    return _sweep_direction(task, lambda: done.put(1))


def _map_reporting(executor: Executor, tasks: list[tuple], on_speed: Callable[[], None]) -> list:
    """The directions' results on ``executor``, calling ``on_speed`` here as its workers report each speed
    (through a manager's queue: a worker of a process pool cannot take a plain multiprocessing queue)."""
    import multiprocessing
    import queue
    with multiprocessing.get_context("spawn").Manager() as manager:
        done = manager.Queue()
        futures = [executor.submit(_sweep_direction_queued, task, done) for task in tasks]
        while True:
            finished = all(f.done() for f in futures)
            try:
                while True:                       # what the workers reported so far
                    done.get(timeout=0.1 if not finished else 0)
                    on_speed()
            except queue.Empty:
                pass
            if finished:
                return [f.result() for f in futures]


def brute_force(fmu_path: str | pathlib.Path, params: Parameters, speeds: Sequence[float] | np.ndarray,
                F_load: float = 0.0, duration: float = 5.0, step: float = 1e-3, window: float = 1.0,
                small: float = 0.01, large: float | None = None, executor: Executor | None = None,
                on_speed: Callable[[], None] | None = None) -> list[BranchPoint]:
    """Long Castor.fmu runs stepped up, then down, in speed: each speed continues from the FMU state
    the previous one ended in; the amplitude is max |delta| over the last ``window`` seconds.

    ``speeds`` [m/s], the load ``F_load`` [N], each speed's run of ``duration`` [s] in
    communication steps of ``step`` [s]; rows of kind brute-force-up and brute-force-down.

    The up sweep starts from straight rolling disturbed by a steer rate ``small`` [rad/s], the down
    sweep from one of ``large`` [rad/s] at the highest speed (default 20 rad/s, about 0.06 rad of
    steer at a nose gear's 320 rad/s; give a large orbit's amplitude times its frequency to start
    on it). With an executor
    (e.g. `castor.analysis.sweep.process_pool` with 2 workers) the two run in parallel.
    ``on_speed`` (e.g. a progress bar's update) is called in this process after each speed of either
    direction: 2 len(speeds) times.
    """
    speeds = sorted(float(v) for v in speeds)
    if not speeds or speeds[0] < 0:
        raise ValueError("speeds are invalid: allowed a non-empty list of speeds >= 0 m/s")
    if not (0 < window <= duration):
        raise ValueError(f"window = {window!r} is invalid: allowed 0 < window <= duration ({duration})")
    base = params.as_dict()
    large = 20.0 if large is None else large
    tasks = [(str(fmu_path), base, speeds, F_load, duration, step, window, small),
             (str(fmu_path), base, speeds[::-1], F_load, duration, step, window, large)]
    if executor is None:
        results = [_sweep_direction(t, on_speed) for t in tasks]
    elif on_speed is None:
        results = list(executor.map(_sweep_direction, tasks))
    else:
        results = _map_reporting(executor, tasks, on_speed)
    rows = []
    for label, res in zip(("brute-force-up", "brute-force-down"), results):
        for v, amp, status in res:
            rows.append(BranchPoint("v", v, amp, math.nan, status == "ok", math.nan, label))
    return rows


