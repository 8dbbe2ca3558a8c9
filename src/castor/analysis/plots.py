"""Plots of the paper's figures and of stability maps (matplotlib, Agg backend)."""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .fit import FitResult  # noqa: E402
from .sweep import SweepResult  # noqa: E402

__all__ = ["plot_stability_figure", "plot_response_fit", "plot_residuals", "plot_stability_map"]

STYLES = (":", "-", "--")
COLORS = ("tab:blue", "tab:orange", "tab:green")


def _save(fig: plt.Figure, path: str | pathlib.Path | None) -> plt.Figure:
    if path is not None:
        path = pathlib.Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120, bbox_inches="tight")
        plt.close(fig)
    return fig


def plot_stability_figure(result: SweepResult, title: str, labels: list[str] | None = None,
                          path: str | pathlib.Path | None = None) -> plt.Figure:
    """The paper's two panels: omega_s vs v and zeta vs v, one curve per value.

    Linearized results are lines, fitted ones markers (both when present).
    """
    values = list(dict.fromkeys(r.value for r in result.rows))
    methods = list(dict.fromkeys(r.method for r in result.rows))
    fig, (ax_w, ax_z) = plt.subplots(1, 2, figsize=(11, 4.2))
    for i, value in enumerate(values):
        label = labels[i] if labels else f"{result.metadata.get('parameter', '')} = {value:g}"
        for method in methods:
            v, w, z = result.curve(value, method)
            kw = dict(color=COLORS[i % 3])
            if method == "eig":
                ax_w.plot(v, w, STYLES[i % 3], label=f"{label} (eig)", **kw)
                ax_z.plot(v, z, STYLES[i % 3], label=f"{label} (eig)", **kw)
            else:
                ax_w.plot(v, w, "o", ms=4, mfc="none", label=f"{label} (fit)", **kw)
                ax_z.plot(v, z, "o", ms=4, mfc="none", label=f"{label} (fit)", **kw)
    finite = [r for r in result.rows if r.ok and np.isfinite(r.zeta)]
    w_max = max([70.0] + [r.omega_s * 1.05 for r in finite])
    z_lo = min([-0.2] + [r.zeta - 0.02 for r in finite])
    z_hi = max([0.3] + [r.zeta + 0.02 for r in finite])
    ax_w.set(xlabel="v [m/s]", ylabel=r"$\omega_s$ [rad/s]", xlim=(0, None), ylim=(0, w_max))
    ax_z.set(xlabel="v [m/s]", ylabel=r"$\zeta$ [-]", xlim=(0, None), ylim=(z_lo, z_hi))
    ax_z.axhline(0.0, color="k", lw=0.6)
    for ax in (ax_w, ax_z):
        ax.grid(alpha=0.3)
    ax_z.legend(fontsize=7, loc="best")
    fig.suptitle(title)
    return _save(fig, path)


def plot_response_fit(t: np.ndarray, delta: np.ndarray, fit: FitResult, window: tuple[float, float],
                      title: str = "Fig. 4: steer response and eq. 23 fit",
                      path: str | pathlib.Path | None = None) -> plt.Figure:
    """Response, fitted damped sine and |fit error| on a log scale (the paper's Fig. 4)."""
    fig, (ax, ax_e) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax.plot(t, delta, label=r"$\delta(t)$ (Castor.fmu)")
    if fit.ok:
        ax.plot(t, fit.model(t), "--", label=(rf"fit: $\omega_s$ = {fit.omega_s:.3f} rad/s, "
                                              rf"$\zeta$ = {fit.zeta:.4f}"))
        keep = (t >= window[0]) & (t <= window[1])
        err = np.abs(delta[keep] - fit.model(t[keep]))
        ax_e.semilogy(t[keep], np.maximum(err, 1e-18))
    ax.axvspan(0, window[0], color="0.9", label="excluded from the fit")
    ax.set(ylabel=r"$\delta$ [rad]")
    ax.legend(fontsize=8)
    ax_e.set(xlabel="t [s]", ylabel="|fit error| [rad]")
    for a in (ax, ax_e):
        a.grid(alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def plot_residuals(t: np.ndarray, contact: np.ndarray, slip: np.ndarray,
                   title: str = "Fig. 5: constraint residuals", path: str | pathlib.Path | None = None) -> plt.Figure:
    """|z_P| and the slip speed of the contact point over time (the paper's Fig. 5)."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.semilogy(t, np.maximum(contact, 1e-20), label=r"$|z_P|$ [m]")
    ax.semilogy(t, np.maximum(slip, 1e-20), label="slip speed at P [m/s]")
    ax.set(xlabel="t [s]", ylabel="residual", ylim=(1e-20, 1e-6))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def plot_stability_map(speeds: np.ndarray, sigmas: np.ndarray, zeta: np.ndarray,
                       critical: tuple[np.ndarray, np.ndarray] | None = None,
                       planar: tuple[np.ndarray, np.ndarray] | None = None,
                       title: str = "Stability map", path: str | pathlib.Path | None = None) -> plt.Figure:
    """zeta over (v, sigma) with its zeta = 0 contour; optional critical-damping and planar eq. 3 curves."""
    fig, ax = plt.subplots(figsize=(8, 5))
    V, S = np.meshgrid(speeds, sigmas, indexing="ij")
    lim = np.nanmax(np.abs(zeta))
    mesh = ax.pcolormesh(V, S, zeta, cmap="RdBu", vmin=-lim, vmax=lim, shading="auto")
    fig.colorbar(mesh, ax=ax, label=r"$\zeta$ of the least damped mode [-]")
    ax.contour(V, S, zeta, levels=[0.0], colors="k", linewidths=1.2)
    if critical is not None:
        ax.plot(*critical, "o", color="lime", mec="k", mew=0.5, ms=4, label=r"minimal damping (root-found)")
    if planar is not None:
        ax.plot(*planar, "m--", label="planar model, eq. 3")
    ax.set(xlabel="v [m/s]", ylabel=r"$\sigma$ [N m s/rad]", title=title,
           ylim=(float(np.min(sigmas)), float(np.max(sigmas))))
    if critical is not None or planar is not None:
        ax.legend(fontsize=8, loc="upper left")
    return _save(fig, path)
