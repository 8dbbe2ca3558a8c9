#!/usr/bin/env python3
"""A vehicle that turns, carried on castors: an aircraft's castoring nose wheel through an S-turn
(stable at 4 m/s, shimmying at 6.5 m/s) and a trolley on two castors, co-simulated from their SSPs;
the error table of the Jacobi, Gauss-Seidel, one-pass and loop-solving masters against the monolithic
reference.

    python examples/taxi_turn.py [--out out/examples] [--show]

Writes nose_gear_stable.ssp, nose_gear_shimmy.ssp and trolley.ssp (Vehicle.fmu and Castor.fmu, with
OMSimulator's fixed-step annotation), taxi_turn_runs.png (each run's path from above with the steer
angle along it, and delta(t); the loop master at 1 ms), taxi_turn_errors.png (error against H, both
axes logarithmic, one line per master), taxi_turn_errors.md and .csv (the table). docs/cosimulation.md.
"""

from __future__ import annotations

import pathlib

import numpy as np

from castor.cosim.masters import MASTERS, cosimulate_vehicle, error_table
from castor.cosim.systems import NOSE_GEAR_SHIMMY, NOSE_GEAR_STABLE, TROLLEY, write_vehicle_ssp

from _common import OUT_DIR, ensure_fmu, run_example, select_backend  # examples/ is on sys.path: the script's folder

STEPS = (4e-3, 2e-3, 1e-3, 5e-4)
RUN_STEP = 1e-3
SSPS = (("nose_gear_stable.ssp", NOSE_GEAR_STABLE), ("nose_gear_shimmy.ssp", NOSE_GEAR_SHIMMY),
        ("trolley.ssp", TROLLEY))


def main(out_dir: str | pathlib.Path = OUT_DIR, show: bool = False, fmu: str | None = None,
         vehicle: str | None = None, steps: tuple[float, ...] = STEPS, stop_time: float | None = None,
         table_system: str = "nose_gear_stable.ssp") -> dict:
    """The runs and the error table; ``stop_time`` [s] shortens every run (default: each SSP's own),
    ``table_system`` names the SSP the error table is measured on."""
    castor_fmu, vehicle_fmu = ensure_fmu(fmu), ensure_fmu(vehicle, vehicle=True)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ssps = {name: write_vehicle_ssp(out / name, system, castor_fmu, vehicle_fmu) for name, system in SSPS}
    runs = {name: cosimulate_vehicle(path, RUN_STEP, stop_time, "loop") for name, path in ssps.items()}
    table = error_table(ssps[table_system], steps, MASTERS, stop_time)
    (out / "taxi_turn_errors.md").write_text(table.markdown() + "\n")
    import csv
    with open(out / "taxi_turn_errors.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["master", "step", "delta_error", "heading_error", "do_steps", "passes_per_step"])
        writer.writerows([r.master, repr(r.step), repr(r.delta_error), repr(r.heading_error), r.do_steps,
                          repr(r.iterations)] for r in table.rows)

    select_backend(show)
    import matplotlib.pyplot as plt
    from castor.analysis.vehicle_plots import plot_error_table, plot_vehicle_run
    fig, axes = plt.subplots(len(runs), 2, figsize=(13, 4.4 * len(runs)),
                             gridspec_kw={"width_ratios": [1.25, 1], "wspace": 0.3, "hspace": 0.45})
    for row, (name, result) in zip(axes, runs.items()):
        plot_vehicle_run(result, None, title=pathlib.Path(name).stem, axes=row)
    fig.savefig(out / "taxi_turn_runs.png", dpi=110, bbox_inches="tight")
    fig2 = plot_error_table(table, out / "taxi_turn_errors.png")
    if show:
        plt.show()
    plt.close(fig)
    plt.close(fig2)
    stable, shimmy = runs["nose_gear_stable.ssp"], runs["nose_gear_shimmy.ssp"]

    def late_amplitude(result) -> float:        # the steer oscillation in the last 0.5 s, about its trend
        t, d = result.t, result.castors[0]["delta"]
        last = t >= t[-1] - 0.5
        trend = np.polyval(np.polyfit(t[last], d[last], 3), t[last])
        return float(np.abs(d[last] - trend).max())

    figures = {
        "loop_orders": table.orders("loop"), "jacobi_orders": table.orders("jacobi"),
        "gauss_seidel_orders": table.orders("gauss-seidel"),
        "loop_over_jacobi_at_1ms": (table.row("jacobi", 1e-3).delta_error / table.row("loop", 1e-3).delta_error
                                    if 1e-3 in steps else None),
        "stable_late_oscillation": late_amplitude(stable), "shimmy_late_oscillation": late_amplitude(shimmy),
        "trolley_delta_max": float(max(np.abs(c["delta"]).max() for c in runs["trolley.ssp"].castors)),
    }
    print(table.markdown())
    print({k: v for k, v in figures.items()})
    return {"table": table, "runs": runs, "ssps": ssps, "figures": figures}


if __name__ == "__main__":
    run_example(main, __doc__)
