#!/usr/bin/env python3
"""The loop master's cost in doStep calls against one pass (issue 28: Newton at most 1.5 x one pass on
the shipped systems), and what each buys, on the shipped vehicle systems.

    python benchmarks/bench_cosim.py [--step 1e-3] [--stop-time S] [--json out.json]

For each system (castor.cosim.systems.SYSTEMS; Castor.fmu and Vehicle.fmu built into a temporary
folder): the one-pass master, and the loop master with Newton and with fixed-point iteration at the
convergence tolerances 1e-10 (the default) and 1e-8, at one communication step; per run the doStep
calls of all FMUs, their ratio to one pass, the passes per step, the measured loop gain and the error
of delta against the monolithic reference (relative to max |delta_ref|). doStep counts do not depend
on the machine; the wall times printed beside them do (2 shared cores: compare ratios only).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time

import numpy as np

RUNS = (("one-pass", "newton", 1e-10), ("loop", "newton", 1e-10), ("loop", "fixed-point", 1e-10),
        ("loop", "newton", 1e-8), ("loop", "fixed-point", 1e-8))


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--step", type=float, default=1e-3)
    parser.add_argument("--stop-time", type=float, default=None, help="[s] (default: each system's)")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    from castor.build.builder import build_fmu, build_vehicle_fmu
    from castor.cosim.masters import cosimulate_vehicle
    from castor.cosim.systems import SYSTEMS, monolithic, write_vehicle_ssp
    out: dict = {}
    with tempfile.TemporaryDirectory() as folder:
        tmp = pathlib.Path(folder)
        castor_fmu, vehicle_fmu = build_fmu(tmp / "Castor.fmu"), build_vehicle_fmu(tmp / "Vehicle.fmu")
        for name, system in SYSTEMS.items():
            ssp = write_vehicle_ssp(tmp / f"{name}.ssp", system, castor_fmu, vehicle_fmu)
            stop = system.stop_time if args.stop_time is None else args.stop_time
            n = int(round(stop / args.step))
            ref = monolithic(system, np.linspace(0.0, n * args.step, n + 1))
            delta_max = max(float(np.abs(c["delta"]).max()) for c in ref.castors)
            rows, base = [], None
            for master, iteration, tolerance in RUNS:
                t0 = time.perf_counter()
                r = cosimulate_vehicle(ssp, args.step, stop, master, tolerance=tolerance, iteration=iteration)
                wall = time.perf_counter() - t0
                error = max(float(np.abs(c["delta"] - rc["delta"]).max()) for c, rc in zip(r.castors, ref.castors))
                base = base or r.total_do_steps
                rows.append({"master": master, "iteration": iteration if master == "loop" else "",
                             "tolerance": tolerance, "do_steps": r.total_do_steps,
                             "ratio_to_one_pass": r.total_do_steps / base,
                             "passes_per_step": float(r.iterations.mean()),
                             "loop_gain": r.loop_gain, "delta_error": error / delta_max, "wall_s": wall})
            out[name] = rows
            print(f"{name} (H = {args.step:g} s, {stop:g} s)")
            print("| master | iteration | tolerance | doStep calls | / one pass | passes per step | loop gain "
                  "| delta error / max delta | wall [s] |")
            print("|---|---|---|---|---|---|---|---|---|")
            for row in rows:
                print(f"| {row['master']} | {row['iteration']} | {row['tolerance']:g} | {row['do_steps']} | "
                      f"{row['ratio_to_one_pass']:.2f} | {row['passes_per_step']:.2f} | {row['loop_gain']:.3g} | "
                      f"{row['delta_error']:.3g} | {row['wall_s']:.1f} |", flush=True)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
