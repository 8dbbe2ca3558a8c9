"""The paper's stated trends, figure by figure, checked against the linearized model.

Each of Figs. 6-13 has one check in `FINDINGS` (figure number -> function):
it quotes the paper's words and says whether they hold here, with the numbers
(damping ratios over `TREND_SPEEDS`, read at the speeds of
`speed_index`). `findings` runs the check of one figure; the
reproduction report (`castor.analysis.report`) prints them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from castor.physics.linearization import dominant_mode
from castor.spec.parameters import TILTED_RAKE, Parameters, announced

from .figures import FigureSpec, figure_spec

__all__ = ["Finding", "findings", "FINDINGS", "TREND_SPEEDS", "shimmy_mode", "zeta_trend", "speed_index"]

TREND_SPEEDS = np.linspace(1.0, 40.0, 40)       # m/s: where a trend is checked


@dataclass(frozen=True)
class Finding:
    """One of the paper's statements and this model's verdict on it."""

    quote: str       # the paper's words
    holds: bool
    numbers: str     # the model's numbers behind the verdict


def shimmy_mode(p: Parameters, v: float) -> tuple[float, float]:
    """(omega_s [rad/s], zeta [-]) of the least damped oscillatory mode at v [m/s], no load."""
    m = dominant_mode(p, v)
    return float(m.omega_s), float(m.zeta)


def zeta_trend(p: Parameters, speeds: Sequence[float] | np.ndarray = TREND_SPEEDS) -> np.ndarray:
    """zeta [-] of the shimmy mode at each of ``speeds`` [m/s]."""
    return np.array([shimmy_mode(p, float(v))[1] for v in speeds])


def speed_index(v: float, speeds: Sequence[float] | np.ndarray = TREND_SPEEDS) -> int:
    """The index of the speed v [m/s] in ``speeds`` (ValueError if it is not one of them)."""
    hits = np.nonzero(np.asarray(speeds) == v)[0]
    if not len(hits):
        raise ValueError(f"v = {v:g} m/s is not one of the trend speeds")
    return int(hits[0])


V20, V40 = speed_index(20.0), speed_index(40.0)     # where the trends are read: 20 and 40 m/s

# A check: (the figure's preset, zeta_trend of its first three curves) -> its findings.
Check = Callable[[FigureSpec, list[np.ndarray]], list[Finding]]


def _fmt(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


def _fig6(spec: FigureSpec, z: list[np.ndarray]) -> list[Finding]:
    out = [Finding("if s is equal to zero (dotted curve) the system is always unstable",
                   bool(np.all(z[0] < 0)), f"sigma = 0: max zeta over 1-40 m/s = {_fmt(z[0].max())}")]
    text, ok = [], True
    for i in (1, 2):
        k = int(np.argmin(z[i]))
        ok &= 0 < k < len(TREND_SPEEDS) - 1 and z[i][-1] > z[i][k]
        text.append(f"sigma = {spec.values[i]:g}: minimum zeta {_fmt(z[i][k])} at {TREND_SPEEDS[k]:g} m/s, "
                    f"{_fmt(z[i][-1])} at 40 m/s")
    out.append(Finding("for s different from zero, the stability decreases with the forward velocity up to a "
                       "minimum and then the system has a recovery of stability due to the gyroscopic "
                       "stabilizing couple", ok, "; ".join(text)))
    return out


def _fig7(spec: FigureSpec, z: list[np.ndarray]) -> list[Finding]:
    w = [[shimmy_mode(p, v)[0] for v in (20.0, 40.0)] for p in spec.curves]
    ok_w = all(w[0][j] < w[1][j] < w[2][j] for j in range(2))
    ok_z = all(z[0][k] > z[1][k] > z[2][k] for k in (V20, V40))
    return [Finding("a stiffness increase leads to higher natural frequencies and has a negative effect on "
                    "the stability", ok_w and ok_z,
                    "omega_s at 40 m/s " + " < ".join(_fmt(x[1], 2) for x in w) + " rad/s; zeta at 40 m/s "
                    + ", ".join(_fmt(x[V40]) for x in z) + " for Kc = 22, 45, 60 kN m/rad")]


def _fig8(spec: FigureSpec, z: list[np.ndarray]) -> list[Finding]:
    ok = all(z[0][k] < z[1][k] < z[2][k] for k in (V20, V40))
    phys = zeta_trend(spec.curves[3])
    return [Finding("increasing the Iwy polar wheel inertia the system results more stable as a greater "
                    "gyroscopic couple acts on the system", ok,
                    "zeta at 40 m/s " + ", ".join(_fmt(x[V40]) for x in z) + " for Iwy = 0.05, 0.31, 0.70 "
                    f"(published inertias); the physical 0.70 wheel (diametral 0.35): {_fmt(phys[V40])}")]


def _fig9(spec: FigureSpec, z: list[np.ndarray]) -> list[Finding]:
    ok = bool(np.all(z[0] > z[1]) and np.all(z[1] > z[2]))
    return [Finding("an increase of the Iaz moment of inertia has a negative effect on the system stability",
                    ok, "zeta at 20 m/s " + ", ".join(_fmt(x[V20]) for x in z) + " for Iaz = 0.05, 0.26, "
                    "0.50 kg m2 (lower at every speed 1-40 m/s)" if ok else "not monotone at every speed")]


def _fig10(spec: FigureSpec, z: list[np.ndarray]) -> list[Finding]:
    ok = all(z[0][k] < z[1][k] < z[2][k] for k in (V20, V40))
    return [Finding("higher values of the castor inertia with the respect to the x' axis increases the system "
                    "stability", ok, "zeta at 40 m/s " + ", ".join(_fmt(x[V40]) for x in z)
                    + " for zG0 = -0.25, -0.52, -0.75 m (a lower centre of mass)")]


def _fig11(spec: FigureSpec, z: list[np.ndarray]) -> list[Finding]:
    vertical = zeta_trend(figure_spec(6).curves[1])
    tilted = z[0]
    share = float(np.mean(tilted < vertical))
    return [Finding("The comparison with the e = 0 case (Fig. 6) shows that, fixing the trail value t, an "
                    "increase of the rake angle has mainly a negative effect on the stability",
                    share > 0.5, f"sigma = 30: zeta is lower with rake {TILTED_RAKE:g} rad than with rake 0 at "
                    f"{share:.0%} of the speeds 1-40 m/s (at 20 m/s {_fmt(tilted[V20])} against "
                    f"{_fmt(vertical[V20])})")]


def _rake_at_speed(spec: FigureSpec, z: list[np.ndarray], label: str) -> Finding:
    """Figs. 12 and 13: the rake's effect at 40 m/s."""
    hi = z[0][V40] > z[1][V40] > z[2][V40]
    return Finding(f"In both cases the rake angle makes the system less stable especially at high forward "
                   f"speed velocity ({label})", bool(hi),
                   "zeta at 40 m/s " + ", ".join(_fmt(x[V40]) for x in z)
                   + f" for rake = {', '.join(f'{v:g}' for v in spec.values)} rad")


def _fig12(spec: FigureSpec, z: list[np.ndarray]) -> list[Finding]:
    curves = spec.curves
    lo = zeta_trend(curves[0], [5.0])[0] < zeta_trend(curves[2], [5.0])[0]
    return [_rake_at_speed(spec, z, "with d constant"),
            Finding("Only for a constant offset the stability increases if the velocity is low enough",
                    bool(lo), f"d held: zeta at 5 m/s {_fmt(zeta_trend(curves[0], [5.0])[0])} (rake 0.3) "
                    f"against {_fmt(zeta_trend(curves[2], [5.0])[0])} (rake 0.6)")]


def _fig13(spec: FigureSpec, z: list[np.ndarray]) -> list[Finding]:
    return [_rake_at_speed(spec, z, "with t constant")]


FINDINGS: dict[int, Check] = {6: _fig6, 7: _fig7, 8: _fig8, 9: _fig9, 10: _fig10, 11: _fig11, 12: _fig12,
                              13: _fig13}


def findings(n: int) -> list[Finding]:
    """The paper's statements on figure ``n`` (6 to 13) and this model's verdicts (KeyError for
    another number)."""
    check = FINDINGS[n]
    with announced():            # the report discusses its presets of no rigid body in its text
        spec = figure_spec(n)
    return check(spec, [zeta_trend(p) for p in spec.curves[:3]])
