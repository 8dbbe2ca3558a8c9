#!/usr/bin/env python3
"""Nonlinear shimmy of a nose gear: limit cycles, a fold, hysteresis, and the Castor.fmu check.

    python examples/nonlinear_shimmy.py [--out out/examples] [--show]

Somieski's gear (castor.analysis.nose_gear) with too little steer damping
(k = 20 N m s/rad), a saturating tyre (alpha_sat = 0.05 rad) and 30 N m of dry
friction about the steer axis. Friction holds small motions (no Hopf point:
straight rolling stays linearly stable), so the diagram is seeded from a long
run at 80 m/s and continued down in speed: the stable shimmy cycle folds back
into the unstable cycle that the friction creates. Castor.fmu runs stepped up
and down in speed, each from the FMU state the previous one ended in, show the
hysteresis: the up sweep stays at rest, the down sweep stays on the cycle
down to the fold. Progress bars on stderr (under a minute in all); the summary on stdout.
"""

from __future__ import annotations

import pathlib

import numpy as np

from castor.analysis.limit_cycles import brute_force, diagram, write_diagram_csv
from castor.analysis.nose_gear import somieski_load, somieski_parameters
from castor.analysis.plots import plot_bifurcation_diagram
from castor.analysis.sweep import process_pool
from castor.progress import progress_bar

from _common import OUT_DIR, ensure_fmu, run_example, select_backend  # examples/ is on sys.path: the script's folder

SPEEDS = np.linspace(5.0, 80.0, 40)      # m/s: the brute-force runs' speeds
TITLE = ("Somieski's nose gear, k = 20 N m s/rad, alpha_sat = 0.05 rad, M_friction = 30 N m: "
         "limit cycles against speed")


def main(out_dir: str | pathlib.Path = OUT_DIR, show: bool = False, speeds=SPEEDS,
         duration: float = 5.0, fmu: str | pathlib.Path | None = None, n_points: int = 60,
         progress: bool = True) -> dict:
    out = pathlib.Path(out_dir)
    select_backend(show)
    p = somieski_parameters(sigma=20.0, alpha_sat=0.05, M_friction=30.0)
    F_load = somieski_load(p)
    # progress on stderr, as castor limit-cycle shows it (about a minute in all); stdout keeps the summary
    with progress_bar(n_points + 3, progress, "limit cycles", unit="orbit") as bar:
        d = diagram(p, "v", 5.0, 80.0, F_load=F_load, n_points=n_points, on_point=lambda q: bar.update())
    stable = [q for q in d.points if q.stable]
    large = 1.2 * max(2 * np.pi * q.amplitude / q.period for q in stable)
    fmu_path = ensure_fmu(fmu)
    with process_pool(2) as pool, progress_bar(2 * len(speeds), progress, "brute force", unit="speed") as bar:
        d.brute_force = brute_force(fmu_path, p, speeds, F_load=F_load, duration=duration, executor=pool,
                                    large=large, on_speed=bar.update if progress else None)
    write_diagram_csv(d, out / "nonlinear_shimmy.csv")
    plot_bifurcation_diagram(d, TITLE, path=out / "nonlinear_shimmy.png", keep=show)
    if show:
        import matplotlib.pyplot as plt
        plt.show()
    fold = [q for q in d.points if q.kind == "fold"]
    up = {q.value: q.amplitude for q in d.brute_force if q.kind == "brute-force-up"}
    down = {q.value: q.amplitude for q in d.brute_force if q.kind == "brute-force-down"}
    hysteresis = [v for v in up if up[v] < 1e-6 and down[v] > 0.01]
    figures = {"fold_speed": fold[0].value if fold else float("nan"),
               "fold_amplitude": fold[0].amplitude if fold else float("nan"),
               "largest_amplitude": max(q.amplitude for q in d.points),
               "hysteresis_from": min(hysteresis) if hysteresis else float("nan"),
               "hysteresis_to": max(hysteresis) if hysteresis else float("nan")}
    for note in d.notes:
        print(note)
    for name, value in figures.items():
        print(f"{name:20s} {value:.6g}")
    return {"figures": figures, "diagram": d}


if __name__ == "__main__":
    run_example(main, __doc__)
