#!/usr/bin/env python3
"""Vehicle-level co-simulation: Castor.fmu on a lateral chassis (Chassis.fmu), fmpy master and SSP.

    python examples/vehicle_cosim.py [--out out] [--show]

Chassis.fmu is a nose-gear strut: a lateral mass on a spring and damper,
driven by the castor's support force F_A_y. Castor.fmu (rigid_lateral =
true) follows the chassis through y_support, vy_support, ay_support and v.
The fixed-step master (castor.cosim.masters) runs Jacobi and Gauss-Seidel
couplings at several communication steps against a small-step reference
and measures the order of convergence; the same system is then written as
an SSP (SystemStructure.ssd) and run with fmpy.ssp.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from castor.cosim.masters import cosimulate, simulate_ssp_consistent, write_ssp

from _common import OUT_DIR, ensure_fmu, run_example, select_backend  # examples/ is on sys.path: the script's folder

STOP = 0.5
REFERENCE_STEP = 1e-4
STEPS = (4e-3, 2e-3, 1e-3, 5e-4)


def _error(result, reference, step: float) -> float:
    k = int(round(step / REFERENCE_STEP))
    return max(np.abs(result.castor["delta"] - reference.castor["delta"][::k]).max()
               / np.abs(reference.castor["delta"]).max(),
               np.abs(result.chassis["y"] - reference.chassis["y"][::k]).max()
               / np.abs(reference.chassis["y"]).max())


def main(out_dir: str | pathlib.Path = OUT_DIR, show: bool = False, fmu: str | None = None,
         chassis: str | None = None, steps=STEPS) -> dict:
    castor_fmu, chassis_fmu = ensure_fmu(fmu), ensure_fmu(chassis, chassis=True)
    reference = cosimulate(castor_fmu, chassis_fmu, REFERENCE_STEP, STOP, scheme="gauss-seidel")
    errors = {}
    for scheme in ("jacobi", "gauss-seidel"):
        errors[scheme] = [_error(cosimulate(castor_fmu, chassis_fmu, h, STOP, scheme=scheme), reference, h)
                          for h in steps]
    orders = {s: [math.log(a / b) / math.log(h1 / h2) for a, b, h1, h2 in zip(e, e[1:], steps, steps[1:])]
              for s, e in errors.items()}

    out = pathlib.Path(out_dir)
    reference.to_csv(out / "vehicle_cosim.csv")
    h_ssp = 1e-3
    ssp = write_ssp(out / "nose_gear.ssp", castor_fmu, chassis_fmu, step_size=h_ssp, stop_time=STOP)
    s = simulate_ssp_consistent(ssp, stop_time=STOP, step_size=h_ssp)
    # fmpy.ssp labels each row with the start of its step and records the values at its end
    t_ssp = s["time"] + h_ssp
    ref_delta = np.interp(t_ssp, reference.t, reference.castor["delta"])
    ssp_error = float(np.abs(s["castor.delta"] - ref_delta).max() / np.abs(reference.castor["delta"]).max())

    select_backend(show)
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"wspace": 0.45})
    a1.plot(reference.t, reference.castor["delta"], "k", label=f"reference (H = {REFERENCE_STEP:g} s)")
    a1.plot(t_ssp, s["castor.delta"], "--", label=f"SSP, fmpy.ssp (H = {h_ssp:g} s)")
    a1b = a1.twinx()
    a1b.plot(reference.t, 1e3 * reference.chassis["y"], color="tab:red", lw=0.8)
    a1b.set_ylabel("chassis y [mm]", color="tab:red")
    a1.set(xlabel="t [s]", ylabel=r"$\delta$ [rad]", title="castor on a lateral chassis")
    a1.legend(fontsize=8)
    for scheme, e in errors.items():
        a2.loglog(steps, e, "o-", label=f"{scheme}: order {np.mean(orders[scheme]):.2f}")
    a2.set(xlabel="communication step H [ms]", ylabel="max relative error", title="convergence")
    from matplotlib.ticker import NullFormatter
    a2.set_xticks(list(steps), [f"{h * 1e3:g}" for h in steps])     # one label per step: no overlap
    a2.xaxis.set_minor_formatter(NullFormatter())
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3, which="both")
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "vehicle_cosim.png", dpi=120, bbox_inches="tight")
    if show:
        plt.show()
    plt.close(fig)
    figures = {"errors": errors, "orders": orders, "ssp_error": ssp_error,
               "chassis_y_max": float(np.abs(reference.chassis["y"]).max())}
    for scheme in errors:
        print(f"{scheme:13s} errors {[f'{e:.3g}' for e in errors[scheme]]} orders "
              f"{[f'{o:.2f}' for o in orders[scheme]]}")
    print(f"SSP (fmpy.ssp, Jacobi, H = {h_ssp}): error {ssp_error:.3g}; written to {ssp}")
    return figures


if __name__ == "__main__":
    run_example(main, __doc__)
