"""Presets of the paper's figures 6-13: three curves of omega_s and zeta against v.

Each :class:`FigureSpec` names the varied parameter, its three values and
the full :class:`castor.Parameters` of every curve (MODEL.md section 7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from castor.physics.parameters import Parameters

__all__ = ["FigureSpec", "figure_spec", "FIGURE_NUMBERS", "PAPER_SPEEDS"]

PAPER_SPEEDS = np.linspace(0.0, 40.0, 41)   # m/s: the paper's abscissa, 1 m/s apart
FIGURE_NUMBERS = tuple(range(6, 14))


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
    base = Parameters()                   # Table 1, sigma 30, rake 0
    d47 = Parameters.tilted_axis().offset
    table = {
        6: ("sigma", (0.0, 30.0, 60.0), lambda x: base.replace(sigma=x), "rake 0"),
        7: ("K_camber", (22e3, 45e3, 60e3), lambda x: base.replace(K_camber=x), "rake 0, sigma 30"),
        8: ("I_wheel_y", (0.05, 0.31, 0.70), lambda x: base.replace(
                I_wheel_y=x, I_wheel_x=max(base.I_wheel_x, x / 2), I_wheel_z=max(base.I_wheel_z, x / 2)),
            "rake 0, sigma 30; for I_wheel_y = 0.70 the diametral inertias are raised to 0.35 "
            "(thin disk): the paper's 0.70 with 0.19 breaks the triangle inequality"),
        9: ("I_arm_z", (0.05, 0.26, 0.50), lambda x: base.replace(I_arm_z=x), "rake 0, sigma 30"),
        10: ("z_G0", (-0.25, -0.52, -0.75), lambda x: base.replace(z_G0=x), "rake 0, sigma 30"),
        11: ("sigma", (30.0, 60.0, 120.0), lambda x: Parameters.tilted_axis(sigma=x),
             "rake 0.47 rad, trail 0.0874 m"),
        12: ("rake", (0.3, 0.47, 0.6), lambda x: Parameters.with_offset(x, d47, sigma=60.0),
             f"sigma 60, offset held at d = {d47:.5f} m (its value for rake 0.47, trail 0.0874)"),
        13: ("rake", (0.0, 0.47, 0.7), lambda x: base.replace(rake=x, sigma=60.0),
             "sigma 60, trail 0.0874 m held"),
    }
    if number not in table:
        raise ValueError(f"figure {number!r} is invalid: allowed {FIGURE_NUMBERS[0]} to {FIGURE_NUMBERS[-1]}")
    name, values, make, note = table[number]
    return FigureSpec(number, name, values, tuple(make(x) for x in values), note)
