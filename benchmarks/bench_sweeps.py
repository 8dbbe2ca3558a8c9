#!/usr/bin/env python3
"""Sweep speed for the paper's figures 6-13 (24 curves x 41 speeds), in one run.

    python benchmarks/bench_sweeps.py [--fmu build/Castor.fmu] [--workers 2] [--skip-fit]

Reports the linearized method for all figures, the FMU fit method for all
figures serially and on a process pool, and the pool's speed-up (a ratio
measured in this run).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time

from castor.analysis.figures import FIGURE_NUMBERS, PAPER_SPEEDS, figure_spec
from castor.analysis.sweep import process_pool, sweep
from castor.spec.defaults import DEFAULT_FMU_PATH


def all_figures(method: str, workers: int, fmu: pathlib.Path | None) -> tuple[float, int, int]:
    """Wall time [s] (pool start-up included), points and refused points of figures 6-13."""
    t0 = time.perf_counter()
    points = refused = 0
    pool = process_pool(workers) if workers > 1 else None
    try:
        for n in FIGURE_NUMBERS:
            spec = figure_spec(n)
            r = sweep(parameter=spec.parameter, values=spec.values, speeds=PAPER_SPEEDS, method=method,
                      curves=spec.curves, fmu_path=fmu, executor=pool)
            points += len(r.rows)
            refused += sum(not row.ok for row in r.rows)
    finally:
        if pool is not None:
            pool.shutdown()
    return time.perf_counter() - t0, points, refused


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", type=pathlib.Path, default=DEFAULT_FMU_PATH)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--skip-fit", action="store_true")
    args = parser.parse_args(argv)
    wall, n, bad = all_figures("eig", 1, None)
    print(f"eig, all figures 6-13:            {wall:8.3f} s  ({n} points, {bad} without an oscillatory mode)")
    if args.skip_fit:
        return 0
    serial, n, bad = all_figures("fit", 1, args.fmu)
    print(f"fit via Castor.fmu, serial:       {serial:8.3f} s  ({n} points, {bad} refused)")
    pool, n, bad = all_figures("fit", args.workers, args.fmu)
    print(f"fit via Castor.fmu, {args.workers} workers:    {pool:8.3f} s  ({n} points, {bad} refused)")
    print(f"process-pool speed-up:            {serial / pool:8.2f} x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
