"""The paper's figures 6-13: three curves of omega_s and zeta against v, swept and drawn.

Each `FigureSpec` names the varied parameter, its three values and
the full `castor.Parameters` of every curve (docs/model.md section 7).
`figure_sweep` computes a figure's curves and `plot_figure` draws
them, for ``castor figure`` and the reproduction report alike.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from castor.spec.parameters import Parameters
from castor.spec.presets import FIGURE_NUMBERS, figure_presets

from .labels import quantity, symbol
from .sweep import SweepResult, sweep

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["FigureSpec", "figure_spec", "figure_sweep", "figure_title", "plot_figure", "FIGURE_NUMBERS",
           "PAPER_SPEEDS"]

PAPER_SPEEDS = np.linspace(0.0, 40.0, 41)   # m/s: the paper's abscissa, 1 m/s apart


# legend names and units of the varied parameters


@dataclass(frozen=True)
class FigureSpec:
    """One paper figure: parameter ``parameter`` takes ``values`` on its curves."""

    number: int
    parameter: str                      # a Parameters field name
    values: tuple[float, ...]
    curves: tuple[Parameters, ...]
    note: str                           # the other settings, as the paper states them
    curve_names: tuple[str, ...] = ()   # the CSV's parameter column of each curve

    @property
    def labels(self) -> list[str]:
        """Legend labels with symbol and unit, e.g. 'σ = 30 N m s/rad' (castor.analysis.labels)."""
        out = []
        for name, v in zip(self.curve_names or (self.parameter,) * len(self.values), self.values):
            label = quantity(self.parameter, v)
            if name != self.parameter:
                label += f" ({name.split(', ', 1)[-1]}, physical)"
            out.append(label)
        return out


def figure_spec(number: int, base: Parameters | None = None) -> FigureSpec:
    """The preset of figure ``number`` (6 to 13) on the parameters ``base`` (default: Table 1).
    Raises ValueError for other numbers."""
    name, values, curves, note, names = figure_presets(number, base)
    return FigureSpec(number, name, values, curves, note, names)


def figure_sweep(spec: FigureSpec, speeds: Sequence[float] | np.ndarray, methods: Sequence[str] = ("eig",),
                 **options: Any) -> SweepResult:
    """The curves of one paper figure at ``speeds`` [m/s], one sweep per method ("eig": the
    linearization, "fit": Castor.fmu runs and eq. 23), as one result: the rows of each method in
    turn, and the metadata {"figure", "note", "parameter", and each method's sweep metadata}.

    ``options`` go to every `castor.analysis.sweep.sweep` (workers, scheduler, fmu_path,
    executor, progress, connect_timeout, F_load [N]).
    """
    rows, meta = [], {}
    for method in methods:
        r = sweep(parameter=spec.parameter, values=spec.values, speeds=speeds, method=method, curves=spec.curves,
                  curve_names=spec.curve_names, **options)
        rows += r.rows
        meta[method] = r.metadata
    return SweepResult(rows, {"figure": spec.number, "note": spec.note, "parameter": spec.parameter, **meta})


def figure_title(spec: FigureSpec) -> str:
    """'Fig. 6: influence of σ (...)': the figure, its parameter and the paper's other settings."""
    return f"Fig. {spec.number}: influence of {symbol(spec.parameter)} ({spec.note})"


def plot_figure(spec: FigureSpec, result: SweepResult, path: str | pathlib.Path | None = None,
                title: str | None = None) -> Figure:
    """The figure's two panels (omega_s [rad/s] and zeta [-] against v [m/s]) with its legend
    labels, titled ``title`` (default `figure_title`); saved to ``path`` if given."""
    from .plots import plot_stability_figure      # matplotlib only when drawing
    return plot_stability_figure(result, title if title is not None else figure_title(spec), labels=spec.labels,
                                 path=path)
