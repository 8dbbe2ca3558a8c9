"""Presets of the paper's figures 6-13: three curves of omega_s and zeta against v.

Each :class:`FigureSpec` names the varied parameter, its three values and
the full :class:`castor.Parameters` of every curve (MODEL.md section 7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from castor.physics.parameters import Parameters
from castor.physics.presets import FIGURE_NUMBERS, figure_presets

__all__ = ["FigureSpec", "figure_spec", "FIGURE_NUMBERS", "PAPER_SPEEDS"]

PAPER_SPEEDS = np.linspace(0.0, 40.0, 41)   # m/s: the paper's abscissa, 1 m/s apart


@dataclass(frozen=True)
class FigureSpec:
    """One paper figure: parameter ``parameter`` takes ``values`` on three curves."""

    number: int
    parameter: str                      # a Parameters field name
    values: tuple[float, float, float]
    curves: tuple[Parameters, ...]
    note: str                           # the other settings, as the paper states them

    @property
    def labels(self) -> list[str]:
        return [f"{self.parameter} = {v:g}" for v in self.values]


def figure_spec(number: int) -> FigureSpec:
    """The preset of figure ``number`` (6 to 13). Raises ValueError for other numbers."""
    name, values, curves, note = figure_presets(number)
    return FigureSpec(number, name, values, curves, note)
