"""Slices of an atlas (`castor.analysis.atlas`) as report-ready maps: ``castor plot-atlas``.

`atlas_slice` picks a 2-D slice of an atlas dataset: two of its dimensions (a varied parameter or
the speed v) as the axes, every other dimension held at a value (the grid value nearest the one
asked for), and one quantity: ``zeta`` (needs v held, or v as an axis), ``least_zeta`` (the least
over the speeds) or ``v_critical`` (the critical-speed surface). `plot_atlas_slice` draws it as
the stability map is drawn (`castor.analysis.plots`): zeta on a diverging scale with its zeta = 0
contour, the critical speed on a sequential one with labelled contours.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from castor.spec.errors import ArgumentError

from .atlas import SLICE_QUANTITIES

from .labels import gear_label, symbol, unit_text
from .plots import NARROW, _figure, _legend_size, _save, _title

__all__ = ["AtlasSlice", "atlas_slice", "plot_atlas_slice", "COLOUR_BAR"]

# the colour bar's label of each quantity a slice can show (castor.analysis.atlas.SLICE_QUANTITIES)
COLOUR_BAR = {"zeta": r"$\zeta$ of the dominant mode [-]",
              "least_zeta": r"least $\zeta$ over the speeds [-]",
              "v_critical": "critical speed [m/s]"}


@dataclass(frozen=True)
class AtlasSlice:
    """A 2-D slice: ``values`` of shape (len(x_values), len(y_values)) and what was held (``held``)."""

    quantity: str
    x: str
    y: str
    x_values: np.ndarray
    y_values: np.ndarray
    values: np.ndarray
    held: dict[str, float]
    gear: str
    gear_parameters: dict


def _axis_label(name: str) -> str:
    unit = unit_text(name)
    return f"{symbol(name)} [{unit}]" if unit else symbol(name)


def atlas_slice(ds, x: str, y: str, at: Mapping[str, float] | None = None, quantity: str | None = None) -> AtlasSlice:
    """The slice of the atlas dataset ``ds`` over (``x``, ``y``), the other dimensions held at ``at``
    (name: value, the nearest grid value taken); ``quantity`` default: zeta when v is held or an axis,
    else least_zeta. ArgumentError naming the option for a dimension the atlas has not, one not held,
    or a quantity that does not fit."""
    at = dict(at or {})
    dims = list(ds["zeta"].dims)                      # the varied parameters, then v
    for option, name in (("--x", x), ("--y", y)):
        if name not in dims:
            raise ArgumentError(f"{option} {name}: not a dimension of this atlas: allowed {', '.join(dims)}")
    if x == y:
        raise ArgumentError(f"--x and --y are both {x}: allowed two different dimensions")
    for name in at:
        if name not in dims or name in (x, y):
            raise ArgumentError(f"--at {name}: allowed a dimension of this atlas other than --x and --y "
                                f"({', '.join(d for d in dims if d not in (x, y)) or 'none'})")
    if quantity is None:
        quantity = "zeta" if ("v" in at or "v" in (x, y)) else "least_zeta"
    if quantity not in SLICE_QUANTITIES:
        raise ArgumentError(f"--of {quantity}: allowed {', '.join(SLICE_QUANTITIES)}")
    if quantity != "zeta" and ("v" in at or "v" in (x, y)):
        raise ArgumentError(f"--of {quantity} has no speed axis: drop v from --x, --y and --at (or --of zeta)")
    needed = [d for d in dims if d not in (x, y) and (quantity == "zeta" or d != "v")]
    missing = [d for d in needed if d not in at]
    if missing:
        ranges = ", ".join(f"{d} in {float(ds[d].min()):g} ... {float(ds[d].max()):g}" for d in missing)
        raise ArgumentError(f"--at {missing[0]}=VALUE is needed: a 2-D slice holds every other dimension ({ranges})")
    data = ds[quantity].sel({d: at[d] for d in needed}, method="nearest")
    held = {d: float(data[d]) for d in needed}
    data = data.transpose(x, y)
    return AtlasSlice(quantity, x, y, np.asarray(ds[x].values), np.asarray(ds[y].values), np.asarray(data.values),
                      held, str(ds.attrs.get("gear", "")), json.loads(ds.attrs.get("gear_parameters", "{}")))


def plot_atlas_slice(s: AtlasSlice, title: str | None = None, path: str | pathlib.Path | None = None,
                     keep: bool = False, width: float | None = None):
    """The slice as a map: zeta (or least zeta) red to blue about 0 with the zeta = 0 contour; the critical
    speed on a sequential scale with labelled contours (white: stable over the atlas's speeds)."""
    fig, ax = _figure((8, 5), width)
    X, Y = np.meshgrid(s.x_values, s.y_values, indexing="ij")
    values = s.values
    finite = np.isfinite(values)
    handles = []
    if s.quantity == "v_critical":
        mesh = ax.pcolormesh(X, Y, values, cmap="viridis_r", shading="auto")
        if finite.sum() > 3 and np.ptp(values[finite]) > 0 and min(values.shape) > 1:
            lines = ax.contour(X, Y, values, levels=6, colors="k", linewidths=0.8)
            ax.clabel(lines, fontsize=7, fmt="%.3g")
    else:
        lim = float(np.nanmax(np.abs(values))) if finite.any() else 1.0
        mesh = ax.pcolormesh(X, Y, values, cmap="RdBu", vmin=-lim, vmax=lim, shading="auto")
        if finite.any() and np.nanmin(values) < 0 < np.nanmax(values) and min(values.shape) > 1:
            ax.contour(X, Y, values, levels=[0.0], colors="k", linewidths=1.2)
            from matplotlib.lines import Line2D
            handles.append(Line2D([], [], color="k", lw=1.2, label=r"$\zeta$ = 0 (stability boundary)"))
    fig.colorbar(mesh, ax=ax, label=COLOUR_BAR[s.quantity])
    ax.set(xlabel=_axis_label(s.x), ylabel=_axis_label(s.y))
    if handles:
        ax.legend(handles=handles, fontsize=_legend_size(width), loc="upper left")
    if title is None:
        held = ", ".join(f"{symbol(n)} = {v:.4g} {unit_text(n)}".rstrip() for n, v in s.held.items())
        what = {"zeta": "ζ of the dominant mode", "least_zeta": "least ζ over the speeds",
                "v_critical": "critical speed (white: stable over the speeds)"}[s.quantity]
        title = f"{gear_label(s.gear or 'table1')}: {what} over ({symbol(s.x)}, {symbol(s.y)})" + (
            f" at {held}" if held else "")
    fig.suptitle(_title(title, fig), fontsize=10 if width is None or width >= NARROW else 8)
    return _save(fig, path, keep)

