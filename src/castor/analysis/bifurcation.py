"""The bifurcation diagram: branches of periodic orbits over a parameter range, as CSV rows.

`diagram` seeds the continuation (`castor.analysis.continuation`) at
the Hopf point of the shimmy mode, or from the orbit a long run settles on
(`castor.analysis.orbits.steady_orbit`); the brute-force Castor.fmu points
(`castor.analysis.brute_force`) are added to a `Diagram` by the caller.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from castor.io.csv_files import write_rows
from castor.spec.errors import ArgumentError
from castor.physics.operating_point import check_contact, check_input
from castor.spec.parameters import Parameters

from .continuation import Branch, BranchPoint, HopfPoint, continue_branch, continue_from_orbit, parametrization
from .orbits import steady_orbit

__all__ = ["BRANCH_COLUMNS", "Diagram", "diagram", "write_diagram_csv"]

BRANCH_COLUMNS = ("parameter", "value", "amplitude", "period", "stable", "max_multiplier", "kind")


@dataclass
class Diagram:
    """A bifurcation diagram: branches of orbits (CSV rows), its notes, and the brute-force points."""

    parameter: str
    points: list[BranchPoint]
    notes: list[str]
    brute_force: list[BranchPoint] = field(default_factory=list)
    hopf: HopfPoint | None = None
    direction: str = ""                  # "supercritical" or "subcritical" when seeded at a Hopf point
    stop_reason: str = ""                # why the branch ends (its point count, the range, the amplitude cap ...)

    def rows(self) -> list[BranchPoint]:
        """The CSV rows: the orbits, then the brute-force points."""
        return self.points + self.brute_force

    @property
    def folds(self) -> list[BranchPoint]:
        """The orbits where the parameter turns (a multiplier through +1)."""
        return [p for p in self.points if p.kind == "fold"]

    def down_sweep_rate(self) -> float | None:
        """The steer rate [rad/s] for the brute-force down sweep to start on the largest stable
        orbit: 20 % above its 2 pi A / T; None without a stable orbit (brute_force's default)."""
        stable = [p for p in self.points if p.stable and p.amplitude > 0]
        return 1.2 * max(2 * math.pi * p.amplitude / p.period for p in stable) if stable else None


def diagram(params: Parameters, parameter: str, start: float, stop: float, v: float | None = None,
            F_load: float = 0.0, n_points: int = 60, max_amplitude: float = 1.0, seed: str = "auto",
            seed_disturbance: float = 5.0, on_point: Callable[[BranchPoint], None] | None = None,
            max_step: float = 0.2) -> Diagram:
    """Branches of periodic orbits over [start, stop] of ``parameter``.

    seed: "hopf" (continue from the Hopf point of the shimmy mode), "run" (from the orbit a long
    run settles on at ``stop``, continued both ways, e.g. when dry friction leaves no Hopf point in
    the range), or "auto" (hopf if there is one, else run). ``on_point`` is called with each orbit
    as it is found (a progress bar). ``max_step`` bounds the pseudo-arclength step (scaled variables);
    folds are located on the branch whatever the steps (castor.analysis.continuation).

    The operating point is checked first (castor.physics.operating_point): the speeds of the range
    (or the held speed) and F_load in the catalogue's ranges, the ground pushing the wheel.
    """
    if seed not in ("auto", "hopf", "run"):
        raise ArgumentError(f"seed {seed!r} is invalid: allowed auto, hopf or run")
    for speed in ((start, stop) if parameter == "v" else (() if v is None else (v,))):
        check_input("v", speed)
    F_load = check_input("F_load", F_load)
    check_contact(params, F_load)
    notes: list[str] = []
    if seed in ("auto", "hopf"):
        try:
            branch = continue_branch(params, parameter, start, stop, v, F_load, n_points, max_amplitude,
                                     max_step=max_step, on_point=on_point)
        except ValueError as exc:
            if seed == "hopf":
                raise
            notes.append(f"no Hopf point: {exc}; seeded from a long run at {parameter} = {stop:g}")
        else:
            notes.append(f"Hopf point at {parameter} = {branch.hopf.value:.8g}, {branch.direction}, "
                         f"p - p_c = {branch.amplitude_coefficient:.4g} A^2; stopped: {branch.stop_reason}")
            return Diagram(parameter, branch.points, notes, hopf=branch.hopf, direction=branch.direction,
                           stop_reason=branch.stop_reason)
    at = parametrization(params, parameter, v)
    p_seed, v_seed = at(stop)
    orbit = steady_orbit(p_seed, v_seed, F_load, seed_disturbance)
    notes.append(f"seed orbit at {parameter} = {stop:g}: amplitude {orbit.amplitude:.4g} rad, period "
                 f"{orbit.period:.6g} s, {'stable' if orbit.stable else 'unstable'}")
    span = abs(stop - start)
    reasons: list[str] = []
    points = continue_from_orbit(params, parameter, stop, orbit, (start, stop), v, F_load, n_points,
                                 max_amplitude, max_step=max_step, first_step=-1e-3 * span * np.sign(stop - start),
                                 on_point=on_point, on_stop=reasons.append)
    notes.append(f"stopped: {reasons[0]}")
    return Diagram(parameter, points, notes, stop_reason=reasons[0])


def write_diagram_csv(d: Diagram | Branch, path: str | pathlib.Path) -> pathlib.Path:
    """The diagram's rows (orbits and brute-force points) as CSV with BRANCH_COLUMNS."""
    return write_rows(path, BRANCH_COLUMNS, ([p.parameter, p.value, p.amplitude, p.period, p.stable, p.max_multiplier,
                                              p.kind] for p in d.rows()))       # whole or not at all
