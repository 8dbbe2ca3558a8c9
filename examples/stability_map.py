#!/usr/bin/env python3
"""A (v, sigma) stability map of the Table 1 castor, with the root-found critical damping and eq. 3.

    python examples/stability_map.py [--out out] [--show]

The planar model's eq. 3 (elastic lateral support, rigid camber, no wheel
spin) is drawn beside the 3D critical-damping curve: the difference is the
camber compliance and the gyroscopic couple that the planar model lacks.
"""

from __future__ import annotations

import pathlib

import numpy as np

import castor
from castor.analysis.plots import plot_stability_map
from castor.analysis.stability import minimal_damping
from castor.analysis.sweep import sweep

from _common import OUT_DIR, run_example, select_backend  # examples/ is on sys.path: the script's folder


SPEEDS = np.linspace(1.0, 40.0, 40)      # m/s
SIGMAS = np.linspace(0.0, 150.0, 31)     # N m s/rad: steer damping


def main(out_dir: str | pathlib.Path = OUT_DIR, show: bool = False, speeds=SPEEDS, sigmas=SIGMAS) -> dict:
    out = pathlib.Path(out_dir)
    select_backend(show)
    base = castor.Parameters()
    result = sweep(base, "sigma", list(sigmas), speeds, method="eig")
    result.to_csv(out / "stability_map.csv")
    zeta = np.array([[r.zeta for r in result.rows if r.value == s] for s in sigmas]).T
    critical = np.array([minimal_damping(base, float(v)) for v in speeds])
    planar_model = castor.planar_from_parameters(base.replace(rigid_lateral=False))
    planar = np.array([planar_model.minimal_damping(float(v)) for v in speeds])
    plot_stability_map(speeds, sigmas, zeta, (speeds, critical), (speeds, planar),
                       title="Table 1 castor: zeta of the shimmy mode", path=out / "stability_map.png", keep=show)
    if show:
        import matplotlib.pyplot as plt
        plt.show()
    k = int(np.argmax(critical))
    figures = {"max_critical_sigma": float(critical[k]), "at_speed": float(speeds[k]),
               "planar_sigma_at_40": float(planar[-1]), "critical_sigma_at_40": float(critical[-1])}
    for name, value in figures.items():
        print(f"{name:22s} {value:.6g}")
    return {"figures": figures, "speeds": speeds, "sigmas": sigmas, "zeta": zeta, "critical": critical,
            "planar": planar}


if __name__ == "__main__":
    run_example(main, __doc__)
