#!/usr/bin/env python3
"""Speed of the castor model and of Castor.fmu, measured in one run.

    python benchmarks/run_benchmarks.py [--fmu build/Castor.fmu] [--json out.json]

Figures are best-of-N wall times on this machine; compare them as ratios
within one run (these machines are noisy). Sections:

* one right-hand-side evaluation, C kernel and numpy backend;
* a 1 s simulation of the Fig. 4 case (v = 40 m/s, sigma = 30, rtol 1e-9,
  outputs every 1 ms), both backends;
* one eigenvalue computation (linearization about straight rolling);
* the FMU: fmpy.simulate_fmu of the default experiment (1 s, 1 ms steps),
  the cost per doStep, and the ratio FMU / in-process simulation.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile


import castor
from castor.physics.inputs import PiecewiseInputs
from castor.physics.simulation import Simulator
from timing import best_of

REPO = pathlib.Path(__file__).resolve().parents[1]



def model_figures() -> dict[str, float]:
    p = castor.Parameters()
    out: dict[str, float] = {}
    for backend in ("c", "numpy"):
        sim = Simulator(p, PiecewiseInputs(0.0, 40.0, 0.0, 0.0, 0.0, 0.0), backend=backend)
        s = sim.s.copy()
        out[f"rhs_{backend}_us"] = 1e6 * best_of(lambda: sim.rhs(0.0, s), number=2000 if backend == "c" else 200)
        out[f"sim_1s_{backend}_s"] = best_of(lambda: castor.simulate(p, t_end=1.0, backend=backend),
                                             repeat=5 if backend == "c" else 2)
    out["eigenvalues_ms"] = 1e3 * best_of(lambda: castor.eigenvalues(p, 40.0), number=20)
    out["eigenvalues_numpy_ms"] = 1e3 * best_of(lambda: castor.state_matrix(p, 40.0, backend="numpy"), number=5)
    return out


def fmu_figures(fmu: pathlib.Path) -> dict[str, float]:
    from fmpy import simulate_fmu

    from castor.fmu.runner import CastorFMU
    out: dict[str, float] = {}
    out["fmu_simulate_fmu_s"] = best_of(lambda: simulate_fmu(str(fmu)), repeat=3)
    with CastorFMU(fmu) as inst:
        out["fmu_harness_run_s"] = best_of(lambda: inst.run(), repeat=3)
        inst.initialize({})
        n = 2000

        def steps() -> None:
            for _ in range(n):
                inst.step(1e-3)
        out["fmu_do_step_us"] = 1e6 * best_of(steps, repeat=1) / n
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", type=pathlib.Path, default=None, help="Castor.fmu (default: build a fresh one)")
    parser.add_argument("--json", type=pathlib.Path, default=None, help="write the figures as JSON")
    args = parser.parse_args(argv)
    figures = model_figures()
    with tempfile.TemporaryDirectory() as tmp:
        fmu = args.fmu
        if fmu is None:
            fmu = pathlib.Path(tmp) / "Castor.fmu"
            subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--out", str(fmu)], check=True,
                           capture_output=True)
        figures.update(fmu_figures(fmu))
    figures["ratio_rhs_numpy_over_c"] = figures["rhs_numpy_us"] / figures["rhs_c_us"]
    figures["ratio_sim_numpy_over_c"] = figures["sim_1s_numpy_s"] / figures["sim_1s_c_s"]
    figures["ratio_fmu_over_in_process"] = figures["fmu_simulate_fmu_s"] / figures["sim_1s_c_s"]
    width = max(map(len, figures))
    for name, value in figures.items():
        print(f"{name:<{width}}  {value:10.4g}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
