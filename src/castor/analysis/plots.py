"""Plots of the paper's figures and of stability maps (matplotlib).

No backend is chosen here: a caller that only writes files selects one
without a display (the CLI does, ``matplotlib.use("Agg")``), and one that
shows the plots keeps the interactive default. With a path, a figure is
written; it is closed too unless it is meant to be shown (``keep=True``).
"""

from __future__ import annotations

import functools
import pathlib
import re
import textwrap
from collections.abc import Callable
from typing import Any

import matplotlib.pyplot as plt
from matplotlib.lines import Line2D
import numpy as np

from castor.io.csv_files import replaced_atomically

from .fit import FitResult
from .labels import quantity, symbol, unit_text
from .sweep import SweepResult

__all__ = ["plot_stability_figure", "plot_response_fit", "plot_residuals", "plot_stability_map",
           "plot_somieski_boundary", "plot_limit_cycle", "plot_bifurcation_diagram", "plot_formats"]

STYLES = (":", "-", "--", "-.")
COLORS = ("tab:blue", "tab:orange", "tab:green", "k")
TITLE_WIDTH = 95      # characters per title line at 8 in (a long note would widen the PNG)
METHOD_NAMES = {"eig": "eigenvalues", "fit": "FMU fit"}
REFUSED_NAMES = {"eig": "eigenvalue", "fit": "fit"}     # the legend's "refused ... points"


def _save(fig: plt.Figure, path: str | pathlib.Path | None, keep: bool = False) -> plt.Figure:
    if path is not None:
        path = pathlib.Path(path)
        # whole or not at all (a temporary name, then a rename); the format from the suffix, as savefig
        with replaced_atomically(path, "wb") as f:
            fig.savefig(f, dpi=120, bbox_inches="tight", format=path.suffix[1:].lower() or "png")
        if not keep:
            plt.close(fig)
    return fig


def plot_formats() -> tuple[str, ...]:
    """The file suffixes matplotlib writes ('.png', '.pdf', '.svg', ...), for checking a path up front."""
    from matplotlib.backend_bases import FigureCanvasBase
    return tuple(f".{ext}" for ext in sorted(FigureCanvasBase.get_supported_filetypes()))


def _title(text: str, fig: plt.Figure | None = None) -> str:
    """``text`` wrapped to the figure's width (TITLE_WIDTH characters per 8 in), so that a long title
    (the gear and its changes) never widens the PNG; a quantity (``σ = 15 N m s/rad``) stays on one line."""
    width = TITLE_WIDTH if fig is None else max(30, int(TITLE_WIDTH * fig.get_figwidth() / 8.0))
    text = re.sub(r" = (\S+)((?: (?:[A-Za-z]+[²]?|[A-Za-z]*/[A-Za-z²]+))*)",
                  lambda m: "\u00a0=\u00a0" + m.group(1) + m.group(2).replace(" ", "\u00a0"), text)
    text = re.sub(r"\[[^\]]*\]", lambda m: m.group(0).replace(" ", "\u00a0"), text)     # a unit in brackets
    return "\n".join(textwrap.wrap(text, width))


NARROW = 5.0          # in; a figure narrower than this (a journal's column, 3.5 in) stacks side-by-side panels


def _figure(size: tuple[float, float], width: float | None, nrows: int = 1, ncols: int = 1,
            **subplots) -> tuple[plt.Figure, Any]:
    """A figure of ``size`` [in], or ``width`` [in] wide (a journal's column: 3.5 in), with constrained
    layout (no label overlaps another or leaves the figure). Below NARROW inches, panels side by side
    are stacked, each at the aspect of one panel of the default size."""
    if width is not None:
        if ncols > 1 and width < NARROW:
            panel_aspect = size[1] / (size[0] / ncols)
            nrows, ncols = ncols, 1
            size = (width, width * panel_aspect * nrows + 0.4)
        elif width < NARROW:                # one panel: not flatter than a column's figure
            size = (width, width * max(size[1] / size[0], 0.75))
        else:
            size = (width, size[1] * width / size[0])
    return plt.subplots(nrows, ncols, figsize=size, layout="constrained", **subplots)


def _column_fonts(plot: Callable[..., plt.Figure]) -> Callable[..., plt.Figure]:
    """A plot function drawn with a journal column's font sizes (7 pt, legends 6 pt) when its ``width``
    is below NARROW inches, so that its text keeps its proportion to the panels."""
    @functools.wraps(plot)
    def drawn(*args: Any, **kwargs: Any) -> plt.Figure:
        width = kwargs.get("width")
        if width is None or width >= NARROW:
            return plot(*args, **kwargs)
        with plt.rc_context({"font.size": 7, "legend.fontsize": 6, "axes.titlesize": 7, "figure.titlesize": 8}):
            return plot(*args, **kwargs)
    return drawn


def _legend_size(width: float | None, size: float = 8) -> float | str:
    """A legend's font size: ``size`` at the default width, the column's rc size when narrow."""
    return size if width is None or width >= NARROW else "small"


def _note(fig: plt.Figure, ax: plt.Axes, text: str) -> None:
    """A note in the middle of a panel that holds no data (why not), wrapped to the panel's width."""
    width_in = fig.get_figwidth() * ax.get_position().width
    lines = []
    for part in text.splitlines():              # a long FMU message: its start (stderr has it all)
        lines += textwrap.wrap(part, max(24, int(width_in * 13)), max_lines=4, placeholder=" ...")
    ax.text(0.5, 0.5, "\n".join(lines), transform=ax.transAxes, ha="center", va="center", fontsize=7,
            bbox=dict(boxstyle="round", fc="white", ec="0.6"))
    ax.set_yticks([])


@_column_fonts
def plot_stability_figure(result: SweepResult, title: str, labels: list[str] | None = None,
                          path: str | pathlib.Path | None = None, keep: bool = False,
                          width: float | None = None) -> plt.Figure:
    """The paper's two panels: omega_s vs v and zeta vs v, one curve per (parameter, value).

    Linearized results are lines, fitted ones markers (both when present), the legend naming the
    method ("eigenvalues", "FMU fit") and each curve's value with its unit (castor.analysis.labels).
    Refused points are marked on the v axis of the zeta panel, the curve's own lines having a gap
    there: fit points by grey crosses, eigenvalue points by hollow grey triangles, each with a
    legend entry that counts them (the reasons are in the CSV). A curve whose
    parameter name differs from the first (a variant, e.g. Fig. 8's physical wheel) is drawn in
    black. ``width`` [in]: e.g. 3.5 for a journal's column (the panels then stacked).
    """
    keys = result.curve_keys()
    methods = list(dict.fromkeys(r.method for r in result.rows))
    fig, (ax_w, ax_z) = _figure((11, 4.4), width, 1, 2)
    for i, (name, value) in enumerate(keys):
        label = labels[i] if labels and i < len(labels) else quantity(name, value)
        style, color = STYLES[i % 4], COLORS[i % 4]
        for method in methods:
            v, w, z = result.curve(value, method, name)
            kw = dict(color=color)
            text = f"{label} ({METHOD_NAMES.get(method, method)})"
            if method == "eig":
                ax_w.plot(v, w, style, label=text, **kw)
                ax_z.plot(v, z, style, label=text, **kw)
            else:
                ax_w.plot(v, w, "o", ms=4, mfc="none", label=text, **kw)
                ax_z.plot(v, z, "o", ms=4, mfc="none", label=text, **kw)
    refused = {method: [r for r in result.rows if not r.ok and r.method == method] for method in ("fit", "eig")}
    finite = [r for r in result.rows if r.ok and np.isfinite(r.zeta)]
    w_max = max([70.0] + [r.omega_s * 1.05 for r in finite])
    z_lo = min([-0.2] + [r.zeta - 0.02 for r in finite])
    z_hi = max([0.3] + [r.zeta + 0.02 for r in finite])
    ax_w.set(xlabel="v [m/s]", ylabel=r"$\omega_s$ [rad/s]", xlim=(0, None), ylim=(0, w_max))
    ax_z.set(xlabel="v [m/s]", ylabel=r"$\zeta$ [-]", xlim=(0, None), ylim=(z_lo, z_hi))
    ax_z.axhline(0.0, color="k", lw=0.6)
    for method, marker, extra in (("fit", "x", {}), ("eig", "^", {"mfc": "none"})):
        if refused[method]:
            rows = refused[method]
            # a row just above the axis, not clipped: a refusal at v = 0 sits on the left edge (xlim starts there)
            ax_z.plot([r.v for r in rows], [z_lo + 0.04 * (z_hi - z_lo)] * len(rows), marker, color="0.5", ms=5,
                      ls="none", label=f"refused {REFUSED_NAMES[method]} points ({len(rows)}; reasons in the CSV)",
                      clip_on=False, **extra)
    for ax in (ax_w, ax_z):
        ax.grid(alpha=0.3)
    ax_z.legend(fontsize=_legend_size(width, 7), loc="best")
    fig.suptitle(_title(title, fig), fontsize=10 if width is None or width >= NARROW else 8)
    return _save(fig, path, keep)


@_column_fonts
def plot_response_fit(t: np.ndarray, delta: np.ndarray, fit: FitResult, window: tuple[float, float],
                      title: str = "Fig. 4: steer response and eq. 23 fit",
                      path: str | pathlib.Path | None = None, keep: bool = False,
                      stopped: str | None = None, width: float | None = None) -> plt.Figure:
    """Response, fitted damped sine and |fit error| on a log scale (the paper's Fig. 4).

    ``stopped``: why the run ended before its stop time (e.g. the FMU refused a step as the castor
    diverged), said on both panels; a refused fit is said in the error panel, which is then empty.
    ``width`` [in]: e.g. 3.5 for a journal's column.
    """
    fig, (ax, ax_e) = _figure((8, 6) if width is None or width >= NARROW else (3.5, 4.2), width, 2, 1, sharex=True)
    ax.plot(t, delta, label=r"$\delta(t)$ (Castor.fmu)")
    if stopped:
        end = float(t[-1]) if len(t) else 0.0
        ax.axvline(end, color="tab:red", lw=1.0, ls="--", label=f"run stopped at t = {end:.4g} s")
        _note(fig, ax_e, f"run stopped at t = {end:.4g} s: {stopped}" + ("" if fit.ok else f"\nno fit: {fit.reason}"))
    elif not fit.ok:
        _note(fig, ax_e, f"no fit: {fit.reason}")
    if fit.ok:
        ax.plot(t, fit.model(t), "--", label=(rf"fit: $\omega_s$ = {fit.omega_s:.3f} rad/s, "
                                              rf"$\zeta$ = {fit.zeta:.4f}"))
        inside = (t >= window[0]) & (t <= window[1])
        err = np.abs(delta[inside] - fit.model(t[inside]))
        ax_e.semilogy(t[inside], np.maximum(err, 1e-18))
    ax.axvspan(0, window[0], color="0.9", label="excluded from the fit")
    ax.set(ylabel=r"$\delta$ [rad]")
    ax.legend(fontsize=_legend_size(width))
    ax_e.set(xlabel="t [s]", ylabel="|fit error| [rad]")
    for a in (ax, ax_e):
        a.grid(alpha=0.3)
    fig.suptitle(_title(title, fig), fontsize=10 if width is None or width >= NARROW else 8)
    return _save(fig, path, keep)


@_column_fonts
def plot_residuals(t: np.ndarray, contact: np.ndarray, slip: np.ndarray,
                   title: str = "Fig. 5: constraint residuals", path: str | pathlib.Path | None = None,
                   keep: bool = False, width: float | None = None) -> plt.Figure:
    """|z_P| and the slip speed of the contact point over time (the paper's Fig. 5).

    A residual that is exactly zero at every sample (z solved from z_P = 0) is said so in
    the legend rather than drawn at a log axis's floor.
    """
    fig, ax = _figure((8, 3.6), width)
    floor = 1e-20
    for values, label in ((contact, r"$|z_P|$ [m]"), (slip, "slip speed at P [m/s]")):
        values = np.asarray(values, dtype=float)
        if np.all(values == 0.0):
            ax.plot([], [], " ", label=f"{label}: exactly 0 at every sample")
        else:
            ax.semilogy(t, np.maximum(values, floor), label=label)
    ax.set_yscale("log")
    ax.set(xlabel="t [s]", ylabel="residual", ylim=(floor, 1e-6))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=_legend_size(width))
    fig.suptitle(_title(title, fig), fontsize=10 if width is None or width >= NARROW else 8)
    return _save(fig, path, keep)


@_column_fonts
def plot_stability_map(speeds: np.ndarray, sigmas: np.ndarray, zeta: np.ndarray,
                       critical: tuple[np.ndarray, np.ndarray] | None = None,
                       planar: tuple[np.ndarray, np.ndarray] | None = None,
                       title: str = "Stability map", path: str | pathlib.Path | None = None,
                       keep: bool = False, planar_label: str = "planar model, eq. 3",
                       width: float | None = None) -> plt.Figure:
    """zeta over (v, sigma) with its zeta = 0 contour; optional critical-damping and a second
    (by default the planar model's eq. 3) curve. ``width`` [in]: e.g. 3.5 for a journal's column."""
    fig, ax = _figure((8, 5), width)
    V, S = np.meshgrid(speeds, sigmas, indexing="ij")
    lim = np.nanmax(np.abs(zeta))
    mesh = ax.pcolormesh(V, S, zeta, cmap="RdBu", vmin=-lim, vmax=lim, shading="auto")
    fig.colorbar(mesh, ax=ax, label=r"$\zeta$ of the least damped mode [-]")
    ax.contour(V, S, zeta, levels=[0.0], colors="k", linewidths=1.2)
    handles = [Line2D([], [], color="k", lw=1.2, label=r"$\zeta$ = 0 (stability boundary)")]
    if critical is not None:
        ax.plot(*critical, "o", color="lime", mec="k", mew=0.5, ms=4, label=r"minimal damping (root-found)")
    if planar is not None:
        ax.plot(*planar, "m--", label=planar_label)
    ax.set(xlabel="v [m/s]", ylabel=r"$\sigma$ [N m s/rad]", ylim=(float(np.min(sigmas)), float(np.max(sigmas))))
    fig.suptitle(_title(title, fig), fontsize=10 if width is None or width >= NARROW else 8)
    ax.legend(handles=handles + ax.get_legend_handles_labels()[0], fontsize=_legend_size(width), loc="upper left")
    return _save(fig, path, keep)


def plot_somieski_boundary(points, path: str | pathlib.Path | None = None, keep: bool = False) -> plt.Figure:
    """Somieski's stability boundary: critical steer damping against speed, 3D castor (line) and
    his 3-state model (markers); below the curve the gear shimmies."""
    V = np.array([p.V for p in points])
    k3 = np.array([p.k_castor for p in points])
    kr = np.array([p.k_reduced for p in points])
    fig, ax = plt.subplots(figsize=(6.5, 4.2), layout="constrained")
    ax.fill_between(V, 0.0, k3, color="tab:red", alpha=0.12, label="unstable (shimmy)")
    ax.plot(V, k3, "-", color="k", label="3D castor, elastic tyre")
    ax.plot(V, kr, "o", mfc="none", color="tab:blue", label="Somieski's 3-state model")
    ax.set_xlabel("speed V [m/s]")
    ax.set_ylabel("critical steer damping k [N m s/rad]")
    ax.set_title(_title("Nose-gear stability boundary (Somieski 1997): K = 1e5 N m/rad, e = 0.1 m, "
                        "F_z = 9 kN, sigma_t = 0.3 m, a = 0.1 m"))
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path, keep)


def plot_limit_cycle(t: np.ndarray, delta_linear: np.ndarray, delta_saturated: np.ndarray, alpha: np.ndarray,
                     title: str, path: str | pathlib.Path | None = None, keep: bool = False) -> plt.Figure:
    """A linear tyre's divergence beside a saturated tyre's limit cycle: steer angle against time,
    and the saturated run's phase portrait (slip angle against steer angle)."""
    fig, (ax_t, ax_p) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    n = len(delta_linear)
    ax_t.plot(t[:n], delta_linear, color="tab:red", lw=0.8, label="linear tyre (diverges)")
    ax_t.plot(t, delta_saturated, color="k", lw=0.8, label="saturated tyre (limit cycle)")
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel("steer angle delta [rad]")
    ax_t.legend(loc="lower left")
    ax_t.grid(True, alpha=0.3)
    late = t > t[-1] * 0.5
    ax_p.plot(delta_saturated[late], alpha[late], color="k", lw=0.6)
    ax_p.set_xlabel("steer angle delta [rad]")
    ax_p.set_ylabel("slip angle alpha [rad]")
    ax_p.set_title("saturated run, second half")
    ax_p.grid(True, alpha=0.3)
    fig.suptitle(_title(title))
    return _save(fig, path, keep)


@_column_fonts
def plot_bifurcation_diagram(diagram, title: str, path: str | pathlib.Path | None = None,
                             keep: bool = False, width: float | None = None) -> plt.Figure:
    """Limit-cycle amplitude against the parameter: stable orbits solid, unstable dashed, Hopf points
    and folds marked, brute-force Castor.fmu points (up and down sweeps) overlaid.

    The legend lists only what is drawn (no "unstable limit cycle" on a branch without one), says
    "no fold" when the branch has none, and why the branch ends (``diagram.stop_reason``).
    ``width`` [in]: e.g. 3.5 for a journal's column."""
    fig, ax = _figure((8, 4.8), width)
    orbits = [p for p in diagram.points if p.kind != "hopf"]
    x = np.array([p.value for p in orbits])
    a = np.array([p.amplitude for p in orbits])
    stable = np.array([p.stable for p in orbits])
    for k in range(len(orbits) - 1):        # one segment per pair, styled by the pair's stability
        both = stable[k] and stable[k + 1]
        ax.plot(x[k:k + 2], a[k:k + 2], "-" if both else "--", color="k", lw=1.6 if both else 1.1)
    pairs = [bool(stable[k] and stable[k + 1]) for k in range(len(orbits) - 1)]
    handles = []
    if any(pairs):
        handles.append(Line2D([], [], color="k", lw=1.6, label="stable limit cycle"))
    if not all(pairs):
        handles.append(Line2D([], [], color="k", ls="--", lw=1.1, label="unstable limit cycle"))
    hopf = [p for p in diagram.points if p.kind == "hopf"]
    if hopf:
        ax.plot([p.value for p in hopf], [0.0] * len(hopf), "o", color="tab:red", ms=7, zorder=5)
        handles.append(Line2D([], [], marker="o", color="tab:red", ls="", label="Hopf point"))
    folds = [p for p in orbits if p.kind == "fold"]
    if folds:
        ax.plot([p.value for p in folds], [p.amplitude for p in folds], "s", color="tab:purple", ms=7, zorder=5)
        handles.append(Line2D([], [], marker="s", color="tab:purple", ls="", label="fold of limit cycles"))
    else:
        handles.append(Line2D([], [], ls="", label="no fold"))
    doubling = [p for p in orbits if p.kind == "period-doubling"]
    if doubling:
        ax.plot([p.value for p in doubling], [p.amplitude for p in doubling], "D", color="tab:green", zorder=5)
        handles.append(Line2D([], [], marker="D", color="tab:green", ls="", label="period doubling"))
    for label, marker, color in (("brute-force-up", "^", "tab:blue"), ("brute-force-down", "v", "tab:orange")):
        pts = [p for p in diagram.brute_force if p.kind == label and np.isfinite(p.amplitude)]
        if pts:
            ax.plot([p.value for p in pts], [p.amplitude for p in pts], marker, color=color, mfc="none", ms=6)
            handles.append(Line2D([], [], marker=marker, color=color, mfc="none", ls="",
                                  label=f"Castor.fmu runs, speed stepped {label.split('-')[-1]}"))
    if getattr(diagram, "stop_reason", ""):
        handles.append(Line2D([], [], ls="", label=f"branch ends: {diagram.stop_reason}"))
    unit = unit_text(diagram.parameter)
    ax.set_xlabel(f"{symbol(diagram.parameter)} [{unit}]" if unit else symbol(diagram.parameter))
    ax.set_ylabel(r"steer amplitude max $|\delta|$ [rad]")
    fig.suptitle(_title(title, fig), fontsize=10 if width is None or width >= NARROW else 8)
    ax.grid(True, alpha=0.3)
    ax.set_ylim(bottom=-0.005)
    ax.legend(handles=handles, fontsize=_legend_size(width), loc="best")
    return _save(fig, path, keep)
