#!/usr/bin/env python3
"""Speed of the nonlinear-shimmy analyses, measured in one run.

    python benchmarks/bench_limit_cycles.py [--fmu build/Castor.fmu] [--json out.json]

On Somieski's nose gear (castor.analysis.nose_gear) with k = 20 N m s/rad:
* one periodic orbit shot to a residual of 1e-10, from the linear orbit's shape at an amplitude
  off by 10 % (saturated tyre, 40 m/s; goal <= 50 ms);
* a 60-point pseudo-arclength continuation from the Hopf point (goal <= 5 s);
* a 40-speed brute-force diagram through Castor.fmu, 5 s per speed, up and down on 2 workers
  (saturated tyre and 30 N m of dry friction; goal <= 60 s).
Best-of-N wall times for the first two; compare ratios, not absolute figures (noisy machines).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import time

import numpy as np

from castor.analysis.limit_cycles import ReducedSystem, brute_force, continue_branch, hopf_point, shoot
from castor.analysis.nose_gear import somieski_load, somieski_parameters
from castor.analysis.sweep import process_pool
from timing import best_of



def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", default="build/Castor.fmu")
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args()
    p = somieski_parameters(sigma=20.0, alpha_sat=0.05)
    F = somieski_load(p)
    hopf = hopf_point(p, "v", 10.0, 80.0, F_load=F)
    system = ReducedSystem(p, 40.0, F)
    exact = shoot(system, 0.1 * np.imag(hopf.eigenvector), 2 * math.pi / hopf.omega)
    guess = 1.1 * exact.amplitude * np.imag(hopf.eigenvector)
    out = {}
    orbit = shoot(system, guess, 2 * math.pi / hopf.omega)
    out["shoot_s"] = best_of(lambda: shoot(system, guess, 2 * math.pi / hopf.omega))
    out["shoot_iterations"] = orbit.iterations
    out["shoot_residual"] = orbit.residual
    branch = continue_branch(p, "v", 10.0, 80.0, F_load=F, n_points=60, max_step=0.012)
    out["continuation_points"] = len(branch.points) - 1
    out["continuation_s"] = best_of(lambda: continue_branch(p, "v", 10.0, 80.0, F_load=F, n_points=60,
                                                            max_step=0.012), repeat=3)
    friction = somieski_parameters(sigma=20.0, alpha_sat=0.05, M_friction=30.0)
    t0 = time.perf_counter()
    with process_pool(2) as pool:
        rows = brute_force(args.fmu, friction, np.linspace(5.0, 80.0, 40), F_load=somieski_load(friction),
                           duration=5.0, executor=pool)
    out["brute_force_s"] = time.perf_counter() - t0
    out["brute_force_runs"] = len(rows)
    print(f"one orbit, shooting to {orbit.residual:.1e} in {orbit.iterations} iterations: "
          f"{1e3 * out['shoot_s']:.1f} ms (goal <= 50 ms)")
    print(f"continuation, {out['continuation_points']} points: {out['continuation_s']:.2f} s (goal <= 5 s)")
    print(f"brute force, 40 speeds x 5 s up and down on 2 workers: {out['brute_force_s']:.1f} s (goal <= 60 s)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
