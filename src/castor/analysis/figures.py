"""Presets of the paper's figures 6-13: three curves of omega_s and zeta against v.

Each :class:`FigureSpec` names the varied parameter, its three values and
the full :class:`castor.Parameters` of every curve (docs/model.md section 7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from castor.physics.parameters import Parameters
from castor.physics.variables import by_name
from castor.physics.presets import FIGURE_NUMBERS, figure_presets

__all__ = ["FigureSpec", "figure_spec", "FIGURE_NUMBERS", "PAPER_SPEEDS"]

PAPER_SPEEDS = np.linspace(0.0, 40.0, 41)   # m/s: the paper's abscissa, 1 m/s apart


# legend names and units of the varied parameters
SYMBOLS = {"sigma": "σ", "K_camber": "K_c", "I_wheel_y": "I_wy", "I_arm_z": "I_az", "z_G0": "z_G0",
           "rake": "ε"}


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
        """Legend labels with symbol and unit, e.g. 'σ = 30 N m s/rad'."""
        unit = by_name(self.parameter).unit.replace(".", " ").replace("m2", "m²")
        symbol = SYMBOLS.get(self.parameter, self.parameter)
        out = []
        for name, v in zip(self.curve_names or (self.parameter,) * len(self.values), self.values):
            label = f"{symbol} = {v:g} {unit}".rstrip()
            if name != self.parameter:
                label += f" ({name.split(', ', 1)[-1]}, physical)"
            out.append(label)
        return out


def figure_spec(number: int, base: Parameters | None = None) -> FigureSpec:
    """The preset of figure ``number`` (6 to 13) on the parameters ``base`` (default: Table 1).
    Raises ValueError for other numbers."""
    name, values, curves, note, names = figure_presets(number, base)
    return FigureSpec(number, name, values, curves, note, names)
