"""Stability figures of the castor: linearized modes, critical speeds, minimal damping.

All results come from the linearization about straight rolling
(`castor.eigenvalues`); critical speeds and damping are root-found,
not read off a grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from castor.spec.errors import ArgumentError, CastorError
from castor.physics.batched import eigenvalues_batch
from castor.physics.linearization import dominant_mode, eigenvalues
from castor.physics.operating_point import check_contact, check_input, tyre_speed_refusal
from castor.spec.parameters import Parameters
from castor.spec.variables import by_name

__all__ = ["StabilityPoint", "linear_point", "CriticalSpeed", "critical_speeds", "minimal_damping",
           "NoStabilizingDamping", "ROOT_XTOL"]

ROOT_XTOL = 1e-10     # m/s or N m s/rad: brentq tolerance of the roots


class NoStabilizingDamping(CastorError, ValueError):
    """No steer damping up to the searched maximum stabilizes the castor at that speed (a result of
    the model, not a bad argument)."""


@dataclass(frozen=True)
class StabilityPoint:
    """omega_s [rad/s], zeta [-], omega_n [rad/s] of the shimmy mode at one speed, with a verdict."""

    omega_s: float
    zeta: float
    omega_n: float
    ok: bool
    reason: str = ""

    def __post_init__(self) -> None:
        # plain Python numbers (a repr without np.float64), and no -0.0 for zeta
        object.__setattr__(self, "omega_s", float(self.omega_s))
        object.__setattr__(self, "zeta", float(self.zeta) + 0.0)
        object.__setattr__(self, "omega_n", float(self.omega_n))
        object.__setattr__(self, "ok", bool(self.ok))


def linear_point(params: Parameters, v: float, F_load: float = 0.0) -> StabilityPoint:
    """The least damped oscillatory mode at speed v [m/s] and load F_load [N].

    ok False, with the reason, if there is none or if the elastic tyre runs below its minimum
    speed; an operating point outside the catalogue's ranges or without contact raises
    OperatingPointError (castor.physics.operating_point).
    """
    v, F_load = check_input("v", v), check_input("F_load", F_load)
    check_contact(params, F_load)
    refusal = tyre_speed_refusal(params, v)
    if refusal:
        return StabilityPoint(math.nan, math.nan, math.nan, False, refusal)
    try:
        m = dominant_mode(params, v, F_load)
    except ValueError as exc:
        return StabilityPoint(math.nan, math.nan, math.nan, False, str(exc))
    return StabilityPoint(m.omega_s, m.zeta, m.omega_n, True)


def _zeta(params: Parameters, v: float, F_load: float = 0.0) -> float:
    return dominant_mode(params, v, F_load).zeta


@dataclass(frozen=True)
class CriticalSpeed:
    """A speed [m/s] where the shimmy mode's damping ratio crosses zero."""

    v: float
    becomes_unstable: bool   # True: zeta goes from > 0 to < 0 with increasing speed
    zeta: float              # zeta at the root (|zeta| ~ 0)

    def __post_init__(self) -> None:
        # plain Python numbers (a repr without np.True_ or np.float64), and no -0.0 for zeta
        object.__setattr__(self, "v", float(self.v))
        object.__setattr__(self, "becomes_unstable", bool(self.becomes_unstable))
        object.__setattr__(self, "zeta", float(self.zeta) + 0.0)


def critical_speeds(params: Parameters, v_min: float = 0.5, v_max: float | None = None,
                    n_grid: int = 300, F_load: float = 0.0) -> list[CriticalSpeed]:
    """All zero crossings of the shimmy mode's zeta for speeds from v_min to v_max [m/s] (default: the
    top of v's catalogue range, 150 m/s; a lower default once hid the end of a band).

    A grid of ``n_grid`` speeds brackets the sign changes (default 0.5 m/s apart); brentq refines
    each to ``ROOT_XTOL``. Crossings closer than the grid spacing can be missed.
    `castor.analysis.critical.critical_report` gives the bands these crossings bound, with a
    real root's divergence too.
    """
    if v_max is None:
        v_max = by_name("v").high
        assert v_max is not None        # v has a range
    v_min, v_max = check_input("v", v_min), check_input("v", v_max)
    if not v_min < v_max:
        raise ArgumentError(f"speed range [{v_min}, {v_max}] is invalid: allowed v_min < v_max")
    if n_grid < 2:
        raise ArgumentError(f"n_grid = {n_grid} is invalid: allowed >= 2")
    F_load = check_input("F_load", F_load)
    check_contact(params, F_load)
    grid = np.linspace(v_min, v_max, n_grid)
    # the grid in one batched linearization: castor.dominant_mode's zeta, NaN where it raises ValueError
    zetas = eigenvalues_batch(params, grid, F_load).dominant().zeta[0].tolist()
    result = []
    for a, b, za, zb in zip(grid[:-1], grid[1:], zetas[:-1], zetas[1:]):
        if math.isfinite(za) and math.isfinite(zb) and za * zb < 0:
            root = brentq(lambda v: _zeta(params, v, F_load), float(a), float(b), xtol=ROOT_XTOL)
            result.append(CriticalSpeed(root, za > 0, _zeta(params, root, F_load)))
    return result


def _max_real(params: Parameters, v: float, sigma: float, F_load: float = 0.0) -> float:
    return float(eigenvalues(params.replace(sigma=sigma), v, F_load).real.max())


def minimal_damping(params: Parameters, v: float, sigma_max: float = 1000.0, F_load: float = 0.0) -> float:
    """Least steer damping sigma [N m s/rad] that makes every mode stable at v [m/s].

    0 if the castor is stable without damping. Scans sigma up to sigma_max,
    then refines the first stabilizing crossing with brentq. Raises
    ValueError if no damping up to sigma_max stabilizes it (for a tilted axis
    too much damping can destabilize again: only the lower bound is returned).
    """
    if _max_real(params, v, 0.0, F_load) < 0:
        return 0.0
    grid = np.concatenate([[0.0], np.geomspace(0.5, sigma_max, 60)])
    # the scan in one batched linearization (the same max Re(s) as _max_real); a sigma the batch refuses
    # (outside its range) goes to _max_real, which raises as the scan point by point did on reaching it
    growth = eigenvalues_batch(params, v, F_load, vary={"sigma": grid[1:]}, invalid="refuse").growth_rate[:, 0]
    previous = 0.0
    for sigma, rate in zip(grid[1:], growth):
        if not math.isfinite(rate):
            rate = _max_real(params, v, float(sigma), F_load)
        if rate < 0:
            return brentq(lambda s: _max_real(params, v, s, F_load), previous, float(sigma), xtol=ROOT_XTOL)
        previous = float(sigma)
    raise NoStabilizingDamping(f"no steer damping up to sigma_max = {sigma_max} N m s/rad stabilizes the castor "
                     f"at v = {v} m/s")
