"""Figures of a vehicle's co-simulation: its path seen from above with the castors' steer angle along
it, and the steer angles against time; the error table's convergence figure."""

from __future__ import annotations

import pathlib

import numpy as np

__all__ = ["plot_vehicle_run", "plot_error_table"]


def plot_vehicle_run(result, path: str | pathlib.Path | None = None, title: str = "", axes=None):
    """Left: the mounts' paths from above, coloured by each castor's steer angle delta (and the vehicle's
    centre of mass, grey); right: delta(t) of each castor. ``result``: a VehicleCosimResult (or any object
    with t, vehicle and castors). Returns the figure; saved at ``path`` when given."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), gridspec_kw={"width_ratios": [1.25, 1], "wspace": 0.3})
    else:
        fig = axes[0].figure
    top, side = axes
    deltas = [c["delta"] for c in result.castors]
    scale = max(float(np.abs(d).max()) for d in deltas) or 1.0
    top.plot(result.vehicle["X"], result.vehicle["Y"], color="0.6", lw=1, label="centre of mass")
    line = None
    for k, d in enumerate(deltas, start=1):
        x, y = result.vehicle[f"x_{k}"], result.vehicle[f"y_{k}"]
        points = np.column_stack([x, y]).reshape(-1, 1, 2)
        segments = np.concatenate([points[:-1], points[1:]], axis=1)
        # an (n, 2, 2) array is a list of segments to matplotlib; its annotation asks for a Sequence
        line = LineCollection(segments, cmap="coolwarm", norm=plt.Normalize(-scale, scale),  # type: ignore[arg-type]
                              linewidths=2.5)
        line.set_array(0.5 * (d[:-1] + d[1:]))
        top.add_collection(line)
        top.annotate(f"castor {k}" if len(deltas) > 1 else "castor", (x[-1], y[-1]), fontsize=8)
    top.autoscale()
    top.set_aspect("equal", adjustable="datalim")
    top.set(xlabel="x [m]", ylabel="y [m]", title=(title + ": " if title else "") + "path from above")
    if line is not None:
        fig.colorbar(line, ax=top, label=r"steer angle $\delta$ [rad]", shrink=0.8)
    top.legend(fontsize=8, loc="best")
    for k, d in enumerate(deltas, start=1):
        side.plot(result.t, d, lw=1, label=f"castor {k}" if len(deltas) > 1 else "castor")
    side.set(xlabel="t [s]", ylabel=r"$\delta$ [rad]", title=r"steer angle $\delta(t)$")
    side.grid(alpha=0.3)
    if len(deltas) > 1:
        side.legend(fontsize=8)
    from castor.analysis.plots import _save
    return _save(fig, path, keep=True)        # whole or not at all; the caller keeps the figure


def plot_error_table(table, path: str | pathlib.Path | None = None, ax=None):
    """Error against the communication step H, both axes logarithmic, one line per master (an
    ErrorTable of castor.cosim.masters). Returns the figure; saved at ``path`` when given."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.2, 4.6))
    else:
        fig = ax.figure
    masters = list(dict.fromkeys(r.master for r in table.rows))
    for master in masters:
        h, e = table.steps(master), table.errors(master)
        orders = table.orders(master)
        ax.loglog(np.array(h) * 1e3, e, "o-", label=f"{master} (order {np.mean(orders):.2f})" if orders else master)
    steps = table.steps(masters[0])
    ax.set_xticks([s * 1e3 for s in steps], [f"{s * 1e3:g}" for s in steps])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set(xlabel="communication step H [ms]", ylabel=r"max $|\delta - \delta_{ref}|$ / max $|\delta_{ref}|$",
           title=f"{table.system}: error against the monolithic reference")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    from castor.analysis.plots import _save
    return _save(fig, path, keep=True)
