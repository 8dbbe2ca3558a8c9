"""The (v, sigma) stability map: the shimmy mode's damping over speed and steer damping.

`stability_map` sweeps the steer damping sigma by linearization
(`castor.analysis.sweep.sweep`, method "eig") and returns a
`StabilityMap`: its rows (`StabilityMap.to_csv`), the zeta grid,
the minimal damping root-found at each speed
(`castor.analysis.stability.minimal_damping`) and, for a vertical steer
axis and a rigid wheel, the planar model's bound (eq. 3). The last three are
computed when first asked for (by a plot).
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from castor.spec.parameters import Parameters
from castor.physics.planar import planar_from_parameters

from .stability import minimal_damping
from .sweep import SweepResult, SweepRow, sweep

__all__ = ["StabilityMap", "stability_map"]


@dataclass
class StabilityMap:
    """zeta of the least damped mode on the grid speeds x sigmas, and the map's boundaries."""

    base: Parameters          # the castor (its sigma is the one varied)
    speeds: np.ndarray        # [m/s]
    sigmas: np.ndarray        # steer damping [N m s/rad]
    F_load: float             # vertical load on A [N]
    sweep: SweepResult        # one row per (sigma, speed), ordered by sigma then speed

    @property
    def rows(self) -> list[SweepRow]:
        return self.sweep.rows

    def refusals(self) -> dict[str, int]:
        """Refused points by reason (see `SweepResult.refusals`)."""
        return self.sweep.refusals()

    def to_csv(self, path: str | pathlib.Path) -> pathlib.Path:
        """The rows as CSV, the metadata as JSON beside it (see `SweepResult.to_csv`)."""
        return self.sweep.to_csv(path)

    @cached_property
    def zeta(self) -> np.ndarray:
        """zeta [-] by speed (rows) and sigma (columns); NaN where a point was refused."""
        return np.array([[r.zeta if r.ok else math.nan for r in self.sweep.rows if r.value == s]
                         for s in self.sigmas]).T

    @cached_property
    def critical_damping(self) -> tuple[np.ndarray, np.ndarray]:
        """(v [m/s], sigma [N m s/rad]): the least steer damping that stabilizes every mode,
        root-found at each speed where some sigma up to the map's largest does."""
        crit_v, crit_s = [], []
        for v in self.speeds:
            try:
                crit_s.append(minimal_damping(self.base, float(v), sigma_max=float(self.sigmas[-1]),
                                              F_load=self.F_load))
                crit_v.append(float(v))
            except ValueError:
                pass
        return np.array(crit_v), np.array(crit_s)

    @cached_property
    def planar_bound(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(v [m/s], sigma [N m s/rad]) of the planar model's eq. 3 on an elastic support, for a
        vertical steer axis and a rigid wheel; None otherwise (the planar model does not apply)."""
        if self.base.rake == 0.0 and not self.base.tyre:
            pl = planar_from_parameters(self.base.replace(rigid_lateral=False))
            return self.speeds, np.array([pl.minimal_damping(float(v)) for v in self.speeds])
        return None


def stability_map(base: Parameters, speeds: Sequence[float] | np.ndarray, sigmas: Sequence[float] | np.ndarray,
                  F_load: float = 0.0, workers: int | None = None, progress: bool = False) -> StabilityMap:
    """The map over ``speeds`` [m/s] and steer dampings ``sigmas`` [N m s/rad] at the load
    ``F_load`` [N], by linearization (``workers`` processes, default 1; ``progress``: a bar)."""
    speed_grid, sigma_grid = np.asarray(speeds), np.asarray(sigmas)
    result = sweep(base, "sigma", list(sigma_grid), list(speed_grid), method="eig", workers=workers,
                   progress=progress, F_load=F_load)
    return StabilityMap(base, speed_grid, sigma_grid, F_load, result)
