#!/usr/bin/env python3
"""The paper's Figs. 4 and 5: Castor.fmu's steer response, its eq. 23 fit, the fit error, the residuals.

    python examples/fig4_response.py [--out out] [--show]
"""

from __future__ import annotations

import argparse
import pathlib

import castor
from castor.analysis.fit import fit_damped_sine
from castor.analysis.plots import plot_residuals, plot_response_fit
from castor.host.runner import run_fmu

from _common import OUT_DIR, ensure_fmu, select_backend  # examples/ is on sys.path: the script's folder

WINDOW = (0.1, 1.0)   # s: the first 0.1 s holds a fast real mode


def main(out_dir: str | pathlib.Path = OUT_DIR, show: bool = False, fmu: str | None = None) -> dict:
    """Run the default experiment (v = 40 m/s, sigma = 30), fit, plot; return the figures."""
    select_backend(show)
    out = pathlib.Path(out_dir)
    result = run_fmu(ensure_fmu(fmu), stop_time=1.0, step_size=1e-3).raise_for_error()
    fit = fit_damped_sine(result.t, result["delta"], window=WINDOW)
    mode = castor.dominant_mode(castor.Parameters(), 40.0)
    fig4 = plot_response_fit(result.t, result["delta"], fit, WINDOW, path=out / "fig4.png", keep=show)
    fig5 = plot_residuals(result.t, result["residual_contact"], result["residual_slip"],
                          path=out / "fig5.png", keep=show)
    if show:
        import matplotlib.pyplot as plt
        plt.show()
    del fig4, fig5
    figures = {"omega_s_fit": fit.omega_s, "zeta_fit": fit.zeta, "omega_s_eig": mode.omega_s,
               "zeta_eig": mode.zeta, "misfit": fit.misfit, "amplitude_max": float(abs(result["delta"]).max()),
               "residual_contact_max": float(result["residual_contact"].max()),
               "residual_slip_max": float(result["residual_slip"].max())}
    for name, value in figures.items():
        print(f"{name:22s} {value:.6g}")
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=OUT_DIR)
    parser.add_argument("--show", action="store_true", help="also show the plots on screen")
    parser.add_argument("--fmu", default=None)
    args = parser.parse_args()
    main(args.out, args.show, args.fmu)
