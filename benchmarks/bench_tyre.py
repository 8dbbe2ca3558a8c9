#!/usr/bin/env python3
"""Cost of the elastic tyre, and of its code on the rigid wheel, measured in one run.

    python benchmarks/bench_tyre.py [--baseline OLD_SRC] [--json out.json]

For the rigid wheel (Table 1) and for Table 1 on the elastic tyre (tyre = 1)
and Somieski's nose gear: one right-hand-side evaluation through the C kernel,
a 1 s simulation (v = 40 m/s, rtol 1e-9, outputs every 1 ms), one eigenvalue
computation. ``--baseline`` points at the ``src`` folder of an older checkout
(e.g. ``git worktree add /tmp/before 2154c9d``, the last commit before the
tyre); its rigid-wheel figures are measured in a subprocess in the same run,
so that the ratio today / before compares like with like. Best-of-N wall
times; compare the ratios, not the absolute figures (these machines are noisy).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
from timing import best_of

REPEAT = 7



def figures(cases: tuple[str, ...]) -> dict[str, float]:
    """rhs_us, simulate_ms, eig_ms of each case (run with whichever castor is on the path)."""
    import castor
    from castor.spec.inputs import PiecewiseInputs
    from castor.physics.simulation import Simulator
    out: dict[str, float] = {}
    for case in cases:
        F_load = 0.0
        if case == "rigid":
            p = castor.Parameters()
        elif case == "tyre":
            p = castor.Parameters(tyre=1)
        else:
            from castor.analysis.nose_gear import somieski_load, somieski_parameters
            p = somieski_parameters(sigma=40.0, delta_dot_0=1.0)
            F_load = somieski_load(p)
        sim = Simulator(p, PiecewiseInputs(0.0, 40.0, 0.0, 0.0, F_load, 0.0))
        u = sim.inputs.at(0.0)
        s = sim.s.copy()
        out[f"{case}/rhs_us"] = 1e6 * best_of(lambda: sim.kernel.rhs(s, u), REPEAT, 2000)
        out[f"{case}/simulate_ms"] = 1e3 * best_of(lambda: castor.simulate(p, v=40.0, F_load=F_load, t_end=1.0), REPEAT)
        eig = (lambda: castor.eigenvalues(p, 40.0, F_load=F_load)) if case != "rigid" else \
            (lambda: castor.eigenvalues(p, 40.0))
        out[f"{case}/eig_ms"] = 1e3 * best_of(eig, REPEAT, 20)
    return out


def baseline_figures(src: pathlib.Path) -> dict[str, float]:
    """The rigid wheel's figures of an older checkout, measured in a subprocess with its sources first
    on the path and its own kernel cache."""
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[2]); "
            "import bench_tyre; print(json.dumps(bench_tyre.figures(('rigid',))))")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, CASTOR_CACHE_DIR=cache, PYTHONPATH=str(src))
        proc = subprocess.run([sys.executable, "-c", code, str(src), str(pathlib.Path(__file__).parent)],
                              capture_output=True, text=True, env=env, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", type=pathlib.Path, default=None, help="src folder of an older checkout")
    parser.add_argument("--json", type=pathlib.Path, default=None, help="write the figures as JSON")
    args = parser.parse_args()
    result = {"today": figures(("rigid", "tyre", "nose_gear"))}
    if args.baseline is not None:
        result["before"] = baseline_figures(args.baseline.resolve())
    today = result["today"]
    print(f"{'figure':22s} {'rigid':>10s} {'tyre':>10s} {'nose gear':>10s}   tyre/rigid"
          + ("   rigid today/before" if "before" in result else ""))
    for fig in ("rhs_us", "simulate_ms", "eig_ms"):
        line = (f"{fig:22s} {today['rigid/' + fig]:10.3f} {today['tyre/' + fig]:10.3f} "
                f"{today['nose_gear/' + fig]:10.3f}   {today['tyre/' + fig] / today['rigid/' + fig]:10.2f}")
        if "before" in result:
            line += f"   {today['rigid/' + fig] / result['before']['rigid/' + fig]:10.2f}"
        print(line)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
