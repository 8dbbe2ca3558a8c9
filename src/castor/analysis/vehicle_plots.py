"""Figures of a vehicle's co-simulation: its path seen from above with the castors' steer angle along
it, and the steer angles against time; the error table's convergence figure."""

from __future__ import annotations

import pathlib
from typing import Any

import numpy as np

__all__ = ["plot_vehicle_run", "plot_error_table"]


def plot_vehicle_run(result, path: str | pathlib.Path | None = None, title: str = "", axes=None,
                     width: float | None = None):
    """Left: the mounts' paths from above, coloured by each castor's steer angle delta (and the vehicle's
    centre of mass, grey); right: delta(t) of each castor. ``result``: a VehicleCosimResult (or any object
    with t, vehicle and castors). Returns the figure; saved at ``path`` when given. The colour bar lies
    under the path (its label clear of the right panel's), the castors' names inside the path's axes.
    ``width`` [in]: e.g. 3.5 for a journal's column (the panels then stacked, a column's font sizes)."""
    from castor.analysis.plots import _column_fonts
    return _column_fonts(_draw_vehicle_run)(result, path=path, title=title, axes=axes, width=width)


def _draw_vehicle_run(result: Any, path: str | pathlib.Path | None, title: str, axes: Any,
                      width: float | None) -> Any:
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.ticker import MaxNLocator
    from castor.analysis.plots import NARROW, _legend_size
    own = axes is None          # a figure of its own: the title above both panels, else on the path's
    if axes is None:
        if width is not None and width < NARROW:
            fig, axes = plt.subplots(2, 1, figsize=(width, 1.45 * width), layout="constrained",
                                     gridspec_kw={"height_ratios": [1.3, 1]})
        else:
            w = 12.0 if width is None else width
            fig, axes = plt.subplots(1, 2, figsize=(w, 4.6 * w / 12.0), layout="constrained",
                                     gridspec_kw={"width_ratios": [1.25, 1]})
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
        # at the path's end, turned towards the axes' inside (clip: never past the panel)
        top.annotate(f"castor {k}" if len(deltas) > 1 else "castor", (x[-1], y[-1]), fontsize=7,
                     xytext=(-4, 4 if k == 1 else -10), textcoords="offset points", ha="right",
                     annotation_clip=True)
    top.autoscale()
    top.margins(0.06)
    top.set_aspect("equal", adjustable="datalim")
    top.set(xlabel="x [m]", ylabel="y [m]", title=("" if own or not title else f"{title}: ") + "path from above")
    if line is not None:
        bar = fig.colorbar(line, ax=top, label=r"steer angle $\delta$ [rad]", location="bottom", shrink=0.7,
                           aspect=30, pad=0.15 if own else 0.2)      # below the x label in any layout
        bar.locator = MaxNLocator(5)
        bar.update_ticks()
    if title and own:
        from castor.analysis.plots import _title
        fig.suptitle(_title(title, fig), fontsize=10 if width is None or width >= NARROW else 8)
    top.legend(fontsize=_legend_size(width), loc="best")
    for k, d in enumerate(deltas, start=1):
        side.plot(result.t, d, lw=1, label=f"castor {k}" if len(deltas) > 1 else "castor")
    side.set(xlabel="t [s]", ylabel=r"$\delta$ [rad]", title=r"steer angle $\delta(t)$")
    side.grid(alpha=0.3)
    if len(deltas) > 1:
        side.legend(fontsize=_legend_size(width))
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
