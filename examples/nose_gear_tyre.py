#!/usr/bin/env python3
"""The elastic tyre: Somieski's nose-gear boundary, a limit cycle, and Table 1 on a tyre.

    python examples/nose_gear_tyre.py [--out out/examples] [--show]

1. Somieski's gear (Aerospace Science and Technology 1 (1997) 545-555) built from
   the 3D castor: the critical steer damping against speed, root-found on the
   castor and on his 3-state model (they agree to rounding).
2. The same gear at 40 m/s with too little damping: the linear tyre diverges,
   a saturated tyre (alpha_sat = 0.05 rad) settles on a limit cycle.
3. The (v, sigma) stability map of the paper's Table 1 castor on an elastic
   tyre (sigma_t = 0.3 m, a = 0.1 m, C_F_alpha = 20, C_M_alpha = 2 per newton,
   1500 N on the hinge), with the rigid wheel's minimal damping beside it.
"""

from __future__ import annotations

import pathlib

import numpy as np

import castor
from castor.analysis.nose_gear import somieski_load, somieski_parameters, stability_boundary
from castor.analysis.plots import plot_limit_cycle, plot_somieski_boundary, plot_stability_map
from castor.analysis.stability import minimal_damping
from castor.analysis.sweep import sweep

from _common import OUT_DIR, run_example, select_backend  # examples/ is on sys.path: the script's folder

TABLE1_LOAD = 1500.0     # N on the hinge: the tyre's forces scale with the normal force
BOUNDARY_SPEEDS = np.linspace(10.0, 80.0, 36)   # m/s: Somieski's stability boundary
MAP_SPEEDS = np.linspace(2.0, 40.0, 20)         # m/s: the (v, sigma) map of the Table 1 castor
MAP_SIGMAS = np.linspace(0.0, 100.0, 21)        # N m s/rad: its steer damping


def main(out_dir: str | pathlib.Path = OUT_DIR, show: bool = False,
         boundary_speeds=BOUNDARY_SPEEDS, map_speeds=MAP_SPEEDS, map_sigmas=MAP_SIGMAS,
         cycle_time: float = 3.0) -> dict:
    out = pathlib.Path(out_dir)
    select_backend(show)

    points = stability_boundary(boundary_speeds)
    plot_somieski_boundary(points, path=out / "nose_gear_boundary.png", keep=show)

    gear = somieski_parameters(sigma=20.0, delta_dot_0=0.5)
    F_load = somieski_load(gear)
    try:
        castor.simulate(gear, v=40.0, F_load=F_load, t_end=cycle_time)
        raise AssertionError("the linear tyre was expected to diverge")
    except castor.IntegrationError as exc:
        diverged_at = float(str(exc).split(" at t = ")[1].split(" s")[0])
    linear = castor.simulate(gear, v=40.0, F_load=F_load, t_end=0.999 * diverged_at)
    saturated = castor.simulate(gear.replace(alpha_sat=0.05), v=40.0, F_load=F_load, t_end=cycle_time)
    plot_limit_cycle(saturated.t, linear["delta"], saturated["delta"], saturated["alpha"],
                     "Somieski's gear at 40 m/s, k = 20 N m s/rad: linear tyre against alpha_sat = 0.05 rad",
                     path=out / "nose_gear_limit_cycle.png", keep=show)

    base = castor.Parameters()
    tyred = base.replace(tyre=1)
    result = sweep(tyred, "sigma", list(map_sigmas), map_speeds, method="eig", F_load=TABLE1_LOAD)
    result.to_csv(out / "tyre_stability_map.csv")
    zeta = np.array([[r.zeta if r.ok else np.nan for r in result.rows if r.value == s] for s in map_sigmas]).T
    crit_tyre = np.array([minimal_damping(tyred, float(v), sigma_max=1e4, F_load=TABLE1_LOAD) for v in map_speeds])
    crit_rigid = np.array([minimal_damping(base, float(v), sigma_max=1e4, F_load=TABLE1_LOAD) for v in map_speeds])
    plot_stability_map(map_speeds, map_sigmas, zeta, (map_speeds, crit_tyre), (map_speeds, crit_rigid),
                       title=f"Table 1 castor on an elastic tyre, F_load = {TABLE1_LOAD:g} N: zeta of the least "
                             "damped mode", planar_label="rigid wheel: minimal damping",
                       path=out / "tyre_stability_map.png", keep=show)
    if show:
        import matplotlib.pyplot as plt
        plt.show()

    cycle = np.abs(saturated["delta"][saturated.t > cycle_time - 0.5])
    figures = {
        "gear_k_crit_at_80": points[-1].k_castor,
        "gear_worst_rel_diff": max(abs(p.k_castor - p.k_reduced) / max(p.k_reduced, 1e-9) for p in points),
        "linear_diverged_at_s": diverged_at,
        "limit_cycle_amplitude": float(cycle.max()),
        "table1_tyre_sigma_at_40": float(crit_tyre[-1]),
        "table1_rigid_sigma_at_40": float(crit_rigid[-1]),
    }
    for name, value in figures.items():
        print(f"{name:26s} {value:.6g}")
    return {"figures": figures, "boundary": points, "saturated": saturated, "zeta": zeta,
            "critical_tyre": crit_tyre, "critical_rigid": crit_rigid}


if __name__ == "__main__":
    run_example(main, __doc__)
