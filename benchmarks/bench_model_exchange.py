#!/usr/bin/env python3
"""CastorNative.fmu's Model Exchange under fmpy's CVode against its co-simulation interface.

    python benchmarks/bench_model_exchange.py [--native build/CastorNative.fmu] [--runs 15] [--json out.json]

Issue 28, "Speed": ME under fmpy's CVode within 3x of the co-simulation interface on the Fig. 4 case
(the default experiment: v = 40 m/s, 1 s). Both run through fmpy's ``simulate_fmu`` with outputs every
1 ms (the default experiment's step), all outputs recorded: co-simulation with its own DOP853 (rtol
1e-9), Model Exchange with CVode at fmpy's default relative tolerance 1e-5 and at 1e-8 (which brings
it within 6e-8 rad of co-simulation in delta). The runs interleave, ``--runs`` turns after one
warm-up each; times are medians, a ratio the median of the ratios of one turn. The accuracy column is
the largest |delta_ME - delta_CS| over the run.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import time

import numpy as np
from fmpy import simulate_fmu

REPO = pathlib.Path(__file__).resolve().parents[1]
STOP, INTERVAL = 1.0, 1e-3
RUNS = {
    "co-simulation (DOP853, rtol 1e-9)": dict(fmi_type="CoSimulation"),
    "Model Exchange, CVode rtol 1e-5": dict(fmi_type="ModelExchange", relative_tolerance=1e-5),
    "Model Exchange, CVode rtol 1e-8": dict(fmi_type="ModelExchange", relative_tolerance=1e-8),
}


def run(fmu: str, options: dict) -> tuple[float, np.ndarray]:
    start = time.perf_counter()
    result = simulate_fmu(fmu, stop_time=STOP, output_interval=INTERVAL, record_events=False, **options)
    return time.perf_counter() - start, result["delta"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--native", default=str(REPO / "build" / "CastorNative.fmu"))
    parser.add_argument("--runs", type=int, default=15)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    times: dict[str, list[float]] = {name: [] for name in RUNS}
    deltas = {name: run(args.native, options)[1] for name, options in RUNS.items()}      # warm-up
    names = list(RUNS)
    for turn in range(args.runs):
        for name in names[turn % len(names):] + names[:turn % len(names)]:
            times[name].append(run(args.native, RUNS[name])[0])
    cs = names[0]
    rows = {}
    for name in names:
        ratio = statistics.median(t / c for t, c in zip(times[name], times[cs]))
        error = float(np.max(np.abs(deltas[name] - deltas[cs])))
        rows[name] = {"median_s": statistics.median(times[name]), "best_s": min(times[name]), "ratio": ratio,
                      "max_delta_difference_rad": error}
        print(f"{name:38s} {1e3 * rows[name]['median_s']:7.1f} ms (best {1e3 * rows[name]['best_s']:6.1f})  "
              f"{ratio:5.2f}x co-simulation  |delta - delta_CS| <= {error:.2g} rad")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
