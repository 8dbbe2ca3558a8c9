#!/usr/bin/env python3
"""The paper's Figs. 6-13: omega_s and zeta against speed, three curves each.

    python examples/paper_figures.py [--out out] [--method eig|fit|both] [--figures 6,7] [--fmu F] [--show]

The fit method runs in process on the compiled castor library (the FMUs' numbers, bit for bit);
``--fmu build/Castor.fmu`` runs it through that FMU instead (built when missing).
"""

from __future__ import annotations

import argparse
import pathlib

from castor.analysis.figures import FIGURE_NUMBERS, PAPER_SPEEDS, figure_spec, figure_title
from castor.analysis.plots import plot_stability_figure
from castor.analysis.sweep import SweepResult, sweep

from _common import OUT_DIR, ensure_fmu, select_backend  # examples/ is on sys.path: the script's folder


def main(out_dir: str | pathlib.Path = OUT_DIR, show: bool = False, method: str = "eig",
         figures=FIGURE_NUMBERS, speeds=PAPER_SPEEDS, fmu: str | None = None) -> dict[int, SweepResult]:
    """Sweep each figure's three curves; write CSV, JSON and PNG per figure; return the results."""
    select_backend(show)
    out = pathlib.Path(out_dir)
    methods = ["eig", "fit"] if method == "both" else [method]
    fmu_path = ensure_fmu(fmu) if "fit" in methods and fmu is not None else None   # None: in process
    results = {}
    for n in figures:
        spec = figure_spec(n)
        rows = []
        for m in methods:
            rows += sweep(parameter=spec.parameter, values=spec.values, speeds=speeds, method=m,
                          curves=spec.curves, fmu_path=fmu_path, curve_names=spec.curve_names).rows
        result = SweepResult(rows, {"figure": n, "parameter": spec.parameter, "note": spec.note})
        result.to_csv(out / f"fig{n}.csv")
        plot_stability_figure(result, figure_title(spec),
                              labels=spec.labels, path=out / f"fig{n}.png", keep=show)
        results[n] = result
        print(f"Fig. {n}: {len(rows)} points -> {out / f'fig{n}.csv'}")
    if show:
        import matplotlib.pyplot as plt
        plt.show()
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=OUT_DIR)
    parser.add_argument("--method", choices=("eig", "fit", "both"), default="eig")
    parser.add_argument("--figures", default=",".join(map(str, FIGURE_NUMBERS)))
    parser.add_argument("--fmu", default=None, help="an FMU for the fit method (default: in process)")
    parser.add_argument("--show", action="store_true")
    args = parser.parse_args()
    main(args.out, args.show, args.method, [int(x) for x in args.figures.split(",")], fmu=args.fmu)
