"""Named parameter presets of the paper's figures 6-13 (docs/model.md section 7).

Each figure varies one parameter over three values; :func:`figure_presets`
gives the three full parameter sets. Table 1 and the tilted axis are the
classmethods ``Parameters.table1`` and ``Parameters.tilted_axis``.
"""

from __future__ import annotations

from typing import Callable

from .parameters import Parameters

__all__ = ["FIGURE_NUMBERS", "figure_presets", "PHYSICAL_WHEEL"]

FIGURE_NUMBERS = tuple(range(6, 14))


def _table() -> dict[int, tuple[str, tuple[float, float, float], Callable[[float], Parameters], str]]:
    base = Parameters()                   # Table 1, sigma 30, rake 0
    d47 = Parameters.tilted_axis().offset

    def wheel(x: float) -> Parameters:
        # as published: 0.70 with diametral 0.19 breaks the triangle inequality (accepted with an
        # InertiaWarning, once, at the caller's line: later copies of the set stay quiet)
        return base.replace(I_wheel_y=x)

    return {
        6: ("sigma", (0.0, 30.0, 60.0), lambda x: base.replace(sigma=x), "rake 0"),
        7: ("K_camber", (22e3, 45e3, 60e3), lambda x: base.replace(K_camber=x), "rake 0, sigma 30"),
        8: ("I_wheel_y", (0.05, 0.31, 0.70), wheel,
            "rake 0, sigma 30; the paper's I_wheel_y = 0.70 with diametral 0.19 is no rigid body "
            "(triangle inequality): drawn as published, and a physical variant with diametral 0.35"),
        9: ("I_arm_z", (0.05, 0.26, 0.50), lambda x: base.replace(I_arm_z=x), "rake 0, sigma 30"),
        10: ("z_G0", (-0.25, -0.52, -0.75), lambda x: base.replace(z_G0=x), "rake 0, sigma 30"),
        11: ("sigma", (30.0, 60.0, 120.0), lambda x: Parameters.tilted_axis(sigma=x),
             "rake 0.47 rad, trail 0.0874 m"),
        12: ("rake", (0.3, 0.47, 0.6), lambda x: Parameters.with_offset(x, d47, sigma=60.0),
             f"sigma 60, offset held at d = {d47:.5f} m (its value for rake 0.47, trail 0.0874)"),
        13: ("rake", (0.0, 0.47, 0.7), lambda x: base.replace(rake=x, sigma=60.0),
             "sigma 60, trail 0.0874 m held"),
    }


PHYSICAL_WHEEL = "I_wheel_y, diametral 0.35"   # Fig. 8's extra curve: a thin disk with I_wheel_y = 0.70


def figure_presets(number: int) -> tuple[str, tuple[float, ...], tuple[Parameters, ...], str, tuple[str, ...]]:
    """(varied parameter, its values, the Parameters of each curve, note, curve names) of figure 6 ... 13.

    Each figure has the paper's three curves; Fig. 8 adds a fourth, the physical variant
    of its I_wheel_y = 0.70 wheel (diametral inertias 0.35), named ``PHYSICAL_WHEEL``.
    """
    table = _table()
    if number not in table:
        raise ValueError(f"figure {number!r} is invalid: allowed {FIGURE_NUMBERS[0]} to {FIGURE_NUMBERS[-1]}")
    name, values, make, note = table[number]
    curves = tuple(make(x) for x in values)
    names = (name,) * len(values)
    if number == 8:
        values = (*values, 0.70)
        curves = (*curves, Parameters().replace(I_wheel_y=0.70, I_wheel_x=0.35, I_wheel_z=0.35))
        names = (*names, PHYSICAL_WHEEL)
    return name, values, curves, note, names
