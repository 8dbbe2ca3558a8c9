#!/usr/bin/env python3
"""The fit method at scale (issue 31, deliverable 4): 123 points, 1 and 2 workers, in one run.

    python benchmarks/bench_fit_scale.py [--fmu build/Castor.fmu] [--repeat 5] [--skip-fmu] [--json FILE]

The points are Fig. 6's three curves (sigma = 0, 30, 60 N m s/rad) at 41 speeds from 0 to 40 m/s.
Two ways to run them (castor.analysis.fit_runs): in process on the compiled library (the
default of `castor sweep --method fit`) and through Castor.fmu under fmpy (``--fmu``). For each:

* the cost of a point: a serial sweep's wall time over its points;
* each worker's start-up: from the pool's creation until the worker has finished its first point,
  less its median point (forked workers for the runs in process, spawned ones for the FMU);
* the speed-up from 1 to 2 workers: ``sweep(workers=1)`` against ``sweep(workers=2)`` (the pool
  created and ended inside, as one `castor sweep` does), the two alternated ``--repeat`` times after
  a warm-up in this process; the median ratio and its range;
* how much of their wall time the workers ran (their CPU time over it): below 100 % the machine's
  other load held them, which caps any speed-up (on Linux, with the scheduler's autogroups, a
  session's processes share one fair share of a busy machine however many they are);
* the speed-up the work itself allows on two free cores: the serial sweep's CPU time over the
  busier worker's CPU time on its points (an estimate from CPU times, which the other load does not
  inflate; the measured start-up comes on top).

Every run's rows must equal the first serial run's (the script exits 1 otherwise). Compare the
ratios within a run, and the load average printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import sys
import time

import numpy as np

from castor.analysis.sweep import _evaluate_task, process_pool, sweep
from castor.spec.defaults import DEFAULT_FMU_PATH
from castor.spec.parameters import Parameters

SIGMAS = (0.0, 30.0, 60.0)                # N m s/rad: Fig. 6's curves
SPEEDS = np.linspace(0.0, 40.0, 41)       # m/s


def _timed(task: tuple) -> tuple[int, float, float, float, tuple]:
    """One point in a worker: (pid, start and end [s, epoch], CPU time [s], result)."""
    start, cpu = time.time(), time.process_time()
    result = _evaluate_task(task)
    return os.getpid(), start, time.time(), time.process_time() - cpu, result


def _rows(result) -> list[str]:
    return [repr(r) for r in result.rows]     # repr: NaN equals NaN, floats to the last bit


def _sweep(workers: int, fmu: str | None):
    return sweep(parameter="sigma", values=SIGMAS, speeds=SPEEDS, method="fit", fmu_path=fmu, workers=workers)


def startup(fmu: str | None, workers: int = 2) -> dict:
    """Per-worker start-up [s] and CPU share of a pool of ``workers`` over the 123 points."""
    tasks = [(Parameters(sigma=s).as_dict(), float(v), "fit", fmu, 0.0) for s in SIGMAS for v in SPEEDS]
    t0 = time.time()
    with process_pool(workers, fmu_free=fmu is None) as pool:
        out = list(pool.map(_timed, tasks, chunksize=max(1, len(tasks) // (16 * workers))))
    by_pid: dict[int, list[tuple[float, float, float]]] = {}
    for pid, start, end, cpu, _ in out:
        by_pid.setdefault(pid, []).append((start - t0, end - t0, cpu))
    start_ups, shares = [], []
    for points in by_pid.values():
        points.sort()
        median = statistics.median(end - start for start, end, _ in points)
        start_ups.append(points[0][1] - median)
        shares.append(sum(cpu for *_, cpu in points) / sum(end - start for start, end, _ in points))
    return {"start_up_s": sorted(start_ups), "cpu_share": min(shares), "workers_used": len(by_pid),
            "worker_cpu_s": max(sum(cpu for *_, cpu in points) for points in by_pid.values())}


def speed_up(fmu: str | None, repeat: int) -> dict:
    """Serial and 2-worker sweeps alternated: their wall times [s], the ratios, rows checked equal."""
    reference = _rows(_sweep(1, fmu))                      # warm-up: imports, the library, the FMU
    serial, pooled, ratios, cpu, equal = [], [], [], [], True
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        r1 = _sweep(1, fmu)
        t1 = time.perf_counter()
        cpu.append(time.process_time() - c0)
        r2 = _sweep(2, fmu)
        t2 = time.perf_counter()
        serial.append(t1 - t0)
        pooled.append(t2 - t1)
        ratios.append((t1 - t0) / (t2 - t1))
        equal &= _rows(r1) == reference == _rows(r2)
    return {"serial_s": serial, "two_workers_s": pooled, "ratios": ratios, "equal": equal, "serial_cpu_s": cpu,
            "point_ms": 1e3 * statistics.median(serial) / len(reference)}


def report(label: str, fmu: str | None, repeat: int) -> dict:
    s = speed_up(fmu, repeat)
    w = startup(fmu)
    r = sorted(s["ratios"])
    print(f"{label}:")
    print(f"  a point, serial:          {s['point_ms']:8.2f} ms   (serial sweep median "
          f"{statistics.median(s['serial_s']):.3f} s)")
    print(f"  worker start-up:          {', '.join(f'{1e3 * x:.0f}' for x in w['start_up_s'])} ms "
          f"({w['workers_used']} workers; {100 * max(w['start_up_s']) / statistics.median(s['serial_s']):.1f} % of "
          f"the serial sweep)")
    print(f"  1 -> 2 workers speed-up:  {statistics.median(r):8.2f} x   (range {r[0]:.2f} - {r[-1]:.2f} over {repeat}; "
          f"2-worker sweep median {statistics.median(s['two_workers_s']):.3f} s)")
    print(f"  workers ran               {100 * w['cpu_share']:7.0f} %   of their wall time (the least of the two)")
    print(f"  on two free cores:        {statistics.median(s['serial_cpu_s']) / w['worker_cpu_s']:8.2f} x   (CPU "
          f"times: serial sweep {statistics.median(s['serial_cpu_s']):.3f} s, busier worker {w['worker_cpu_s']:.3f} s)")
    print(f"  rows equal to serial:     {s['equal']}")
    return {"speed_up": s, "start_up": w}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", type=pathlib.Path, default=DEFAULT_FMU_PATH)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--skip-fmu", action="store_true", help="only the runs in process")
    parser.add_argument("--json", type=pathlib.Path)
    args = parser.parse_args(argv)
    print(f"{len(SIGMAS) * len(SPEEDS)} points, {os.cpu_count()} cores, load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())} (1, 5, 15 min)")
    results = {"in_process": report("fit in process (compiled library, forked workers)", None, args.repeat)}
    if not args.skip_fmu:
        results["fmu"] = report(f"fit through {args.fmu.name} (fmpy, spawned workers)", str(args.fmu.resolve()),
                                args.repeat)
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0 if all(r["speed_up"]["equal"] for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
