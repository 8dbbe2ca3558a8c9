#!/usr/bin/env python3
"""A twin-wheel gear: two Castor.fmu instances in one process under one lateral support.

    python examples/twin_castor.py [--out out] [--show]

The two wheels start with opposite steer rates (mirror images) while the
support moves sideways. Each instance must equal a run of its own (the
instances are independent); the support carries the sum of their lateral
forces, in which the mirrored shimmy cancels and only the reaction to the
support motion remains.
"""

from __future__ import annotations

import pathlib

import numpy as np

from castor.host.runner import CastorFMU

from _common import OUT_DIR, ensure_fmu, run_example, select_backend  # examples/ is on sys.path: the script's folder

H, STOP = 1e-3, 1.0
AMPLITUDE, OMEGA = 0.002, 8.0          # support motion y_s = A sin(omega t) [m, rad/s]


def support(t: float) -> dict[str, float]:
    return {"y_support": AMPLITUDE * np.sin(OMEGA * t), "vy_support": AMPLITUDE * OMEGA * np.cos(OMEGA * t),
            "ay_support": -AMPLITUDE * OMEGA**2 * np.sin(OMEGA * t)}


def main(out_dir: str | pathlib.Path = OUT_DIR, show: bool = False, fmu: str | None = None) -> dict:
    path = ensure_fmu(fmu)
    rates = (1.4, -1.4)
    names = ["delta", "F_A_y"]
    twins = [CastorFMU(path, f"wheel{i}") for i in range(2)]
    try:
        for inst, rate in zip(twins, rates):
            inst.initialize({"delta_dot_0": rate}, support(0.0))
        hist = [[inst.get(names)] for inst in twins]
        n = int(round(STOP / H))
        for i in range(n):
            u = support(i * H)
            for inst, rows in zip(twins, hist):           # interleaved: one step of each wheel
                inst.step(H, u)
                rows.append(inst.get(names))
    finally:
        for inst in twins:
            inst.close()
    t = np.linspace(0.0, n * H, n + 1)
    twin = [{k: np.array([r[k] for r in rows]) for k in names} for rows in hist]
    with CastorFMU(path, "alone") as alone:
        inputs = {k: (lambda t, k=k: support(t)[k]) for k in ("y_support", "vy_support", "ay_support")}
        single = alone.run(parameters={"delta_dot_0": rates[0]}, inputs=inputs, stop_time=STOP, step_size=H,
                           outputs=names).raise_for_error()
        support_only = alone.run(parameters={"delta_dot_0": 0.0}, inputs=inputs, stop_time=STOP, step_size=H,
                                 outputs=names).raise_for_error()
    total = twin[0]["F_A_y"] + twin[1]["F_A_y"]
    figures = {
        "independence_max_ddelta": float(np.abs(twin[0]["delta"] - single["delta"]).max()),
        "mirror_max_delta_sum": float(np.abs(twin[0]["delta"] + twin[1]["delta"]).max()),
        "single_wheel_F_A_y_max": float(np.abs(twin[0]["F_A_y"]).max()),
        "total_F_A_y_max": float(np.abs(total).max()),
        # small steer angles: superposition holds to the model's nonlinearity
        "sum_vs_twice_support_only": float(np.abs(total - 2 * support_only["F_A_y"]).max()
                                           / np.abs(2 * support_only["F_A_y"]).max()),
    }
    select_backend(show)
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, twin[0]["F_A_y"], label="wheel 1")
    ax.plot(t, twin[1]["F_A_y"], label="wheel 2 (mirrored start)")
    ax.plot(t, total, "k", lw=2, label="support: sum")
    ax.set(xlabel="t [s]", ylabel="F_A_y [N]", title="Twin castor under one moving support")
    ax.legend()
    ax.grid(alpha=0.3)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "twin_castor.png", dpi=120, bbox_inches="tight")
    if show:
        plt.show()
    plt.close(fig)
    for name, value in figures.items():
        print(f"{name:28s} {value:.6g}")
    return {"figures": figures, "t": t, "twin": twin, "total": total}


if __name__ == "__main__":
    run_example(main, __doc__)
