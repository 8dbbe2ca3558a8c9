"""The reproduction report: the paper, figure by figure, beside this project's results.

``castor report --out docs/reproduction.md`` (or ``python -m castor.analysis.report
--out docs/reproduction.md``) writes the project's ``docs/reproduction.md`` and a small
figure per paper figure under ``docs/reproduction/`` (without ``--out``:
``out/reproduction.md``, so that a user's run never overwrites a checkout's docs);
``tests/test_report.py`` fails when the committed text is stale. Every number comes
from the linearized model (eigenvalues about straight rolling), except the Fig. 4
fit, which fits an in-process run with eq. 23. The paper's words are quoted from its text (de Falco, Di Massa &
Pagano, J. Franklin Inst. 347 (2010) 116-129).
"""

from __future__ import annotations

import argparse
import functools
import math
import pathlib
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from castor.io.csv_files import replaced_atomically
from castor.spec.parameters import TILTED_RAKE, Parameters, announced
from castor.physics.simulation import simulate
from castor.progress import progress_bar

from .figures import figure_spec, figure_sweep, plot_figure
from .findings import Finding, findings, shimmy_mode, speed_index, zeta_trend
from .fit import fit_damped_sine

__all__ = ["build_report", "main", "REPORT_SPEEDS"]

T = TypeVar("T")

REPORT_SPEEDS = (5.0, 10.0, 20.0, 40.0)        # m/s: the table's speeds
# The printed axes (tick labels in the paper's text): omega_s 0-70 rad/s everywhere;
# zeta -0.2 to 0.3 in Figs. 6-10, 0 to 0.3 in Figs. 11-13.
PRINTED_AXES = {n: ((0.0, 70.0), (-0.2, 0.3)) for n in range(6, 11)}
PRINTED_AXES.update({n: ((0.0, 70.0), (0.0, 0.3)) for n in range(11, 14)})
PAPER_TABLE_1 = [("m_arm", "ma", "18 kg"), ("m_wheel", "mw", "8.7 kg"), ("K_camber", "Kc", "45 kN m/rad"),
                 ("rigid_lateral", "Ky", "infinite (rigid)"), ("R_wheel", "R", "0.278 m"), ("trail", "t", "0.0874 m"),
                 ("h_arm", "h", "0.67 m"), ("x_G0", "xG0", "0.03 m"), ("y_G0", "yG0", "0.0 m"),
                 ("z_G0", "zG0", "-0.52 m"), ("I_arm_x", "Iax", "1.13 kg m2"), ("I_arm_y", "Iay", "not given"),
                 ("I_arm_z", "Iaz", "0.26 kg m2"), ("I_wheel_x", "Iwx", "0.19 kg m2"),
                 ("I_wheel_y", "Iwy", "0.31 kg m2"), ("I_wheel_z", "Iwz", "0.19 kg m2")]


def _quiet(make: Callable[[], T]) -> T:
    """make() without InertiaWarnings: the report discusses its presets of no rigid body in its text."""
    with announced():
        return make()


def _verdict(f: Finding) -> str:
    return f"- > {f.quote}\n\n  **{'holds' if f.holds else 'does not hold'}**: {f.numbers}\n"


def _curves(n: int) -> list[tuple[str, Parameters]]:
    spec = _quiet(lambda: figure_spec(n))
    return list(zip(spec.labels, spec.curves))


def _values_table(n: int) -> str:
    lines = ["| curve | " + " | ".join(f"v = {v:g} m/s" for v in REPORT_SPEEDS) + " |",
             "|---|" + "---|" * len(REPORT_SPEEDS)]
    for label, p in _curves(n):
        cells = []
        for v in REPORT_SPEEDS:
            w, z = shimmy_mode(p, v)
            cells.append(f"ω_s {w:.2f}, ζ {z:.3f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _axes_check(n: int) -> str:
    (w_lo, w_hi), (z_lo, z_hi) = PRINTED_AXES[n]
    worst = []
    for label, p in _curves(n):
        z = zeta_trend(p)
        worst.append(f"{label}: ζ from {z.min():.3f} to {z.max():.3f}")
    return (f"Printed axes: ω_s {w_lo:g} to {w_hi:g} rad/s, ζ {z_lo:g} to {z_hi:g}. This model over 1-40 m/s: "
            + "; ".join(worst) + ".")


def _tilted_variants() -> str:
    """The tilted-axis departure: what each plausible convention change gives (Fig. 11, sigma 30/60/120)."""
    def variants(p: Parameters) -> dict[str, Parameters]:
        e = p.rake
        x, z = p.x_G0, p.z_G0
        return {
            "the convention kept (rake > 0: top of the axis backwards; h along the axis; G in arm axes; "
            "d perpendicular to the axis)": p,
            f"opposite rake sign (rake -{e:g}, trail held)": p.replace(rake=-e),
            "h measured vertically (h_axis = h / cos rake)": p.replace(h_arm=p.h_arm / math.cos(e)),
            "G given in axes with a vertical z (rotated into the arm axes)":
                p.replace(x_G0=x * math.cos(e) + z * math.sin(e), z_G0=-x * math.sin(e) + z * math.cos(e)),
        }
    rows = ["| convention | σ = 30: min ζ | σ = 60: min ζ (ζ at 20 m/s) | σ = 120: min ζ |", "|---|---|---|---|"]
    for name in variants(Parameters.tilted_axis()):
        cells = []
        for sigma in (30.0, 60.0, 120.0):
            p = variants(Parameters.tilted_axis(sigma=sigma))[name]
            z = zeta_trend(p)
            cells.append(f"{z.min():.3f}" + (f" ({z[speed_index(20.0)]:.3f})" if sigma == 60.0 else ""))
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    # the stated rake trends under the opposite sign
    base = Parameters().replace(sigma=60.0)
    rakes = figure_spec(13).values
    t_held = [zeta_trend(base.replace(rake=-e), [40.0])[0] for e in rakes]
    rows.append("")
    rows.append("With the opposite sign, the rake trends the paper states change: at constant trail "
                f"(Fig. 13) ζ at 40 m/s is {', '.join(f'{x:.3f}' for x in t_held)} for |rake| = "
                f"{', '.join(f'{e:g}' for e in rakes)} rad.")
    return "\n".join(rows)


def _fig4() -> str:
    p = Parameters()
    r = simulate(p, v=40.0, t_end=1.0)
    window = fit_damped_sine(r.t, r["delta"], window=(0.1, 1.0))
    full = fit_damped_sine(r.t, r["delta"], window=(0.0, 1.0))
    both = fit_damped_sine(r.t, r["delta"], window=(0.0, 1.0), transient=True)
    w, z = shimmy_mode(p, 40.0)

    def row(name: str, fit) -> str:
        if fit.ok:
            return f"| {name} | {fit.omega_s:.3f} | {fit.zeta:.4f} |"
        return f"| {name} | refused | {fit.reason.split(',')[0]} |"
    text = ("The paper's Fig. 4: Table 1, v = 40 m/s, σ = 30 N m s/rad, 1 s of response, a steer amplitude of "
            f"about 0.01 rad (its plot spans -0.005 to 0.01 rad). This project: peak |δ| = "
            f"{np.abs(r['delta']).max():.4f} rad with δ̇(0) = {p.delta_dot_0} rad/s.\n\n"
            "| | ω_s [rad/s] | ζ |\n|---|---|---|\n"
            f"| eigenvalues | {w:.3f} | {z:.4f} |\n"
            + row("eq. 23 fit over [0.1, 1] s (the project's default)", window) + "\n"
            + row("eq. 23 fit over [0, 1] s", full) + "\n"
            + row("eq. 23 plus a decaying exponential, over [0, 1] s", both) + "\n\n")
    if not full.ok:
        text += ("Over the full window a single damped sine does not fit: the fast real mode of the first 0.1 s "
                 "leaves a residual the fit refuses rather than bias ζ. Skipping that part, or modelling it "
                 "with a decaying exponential, recovers the eigenvalue's ζ.")
    else:
        text += (f"Over the full window the single damped sine gives ζ = {full.zeta:.4f} against "
                 f"{window.zeta:.4f} over [0.1, 1] s: the fast real mode biases it.")
    return text


def _arm_y_sensitivity() -> str:
    rows = []
    values = []
    for factor in (0.5, 1.0, 2.0):
        p = _quiet(functools.partial(Parameters, I_arm_y=1.13 * factor))   # a sensitivity probe, not a gear
        values.append((shimmy_mode(p, 20.0)[1], shimmy_mode(p, 40.0)[1]))
        rows.append(f"I_arm_y = {1.13 * factor:.3f} kg m2: ζ at 20 m/s {values[-1][0]:.4f}, at 40 m/s "
                    f"{values[-1][1]:.4f}")
    spread = max(abs(a - b) for x in values for y in values for a, b in zip(x, y))
    return "; ".join(rows) + (f" (ζ changes by at most {spread:.1e}: the arm does not pitch about y' in "
                              "straight rolling, so the linearization does not see it)")


def build_report(figure_dir: pathlib.Path | None = None, relative_dir: str = "reproduction",
                 progress: bool = False) -> str:
    """The report's Markdown; with ``figure_dir``, also one PNG per paper figure there (``progress``:
    a progress bar over the figures on stderr)."""
    parts = ["# Reproduction of de Falco, Di Massa & Pagano (2010), figure by figure",
             "",
             "Generated by `castor report` from the model (eigenvalues of the linearization about "
             "straight rolling, unless said otherwise); `tests/test_report.py` fails when this file is stale. "
             "Quotes are from the paper's text. ω_s [rad/s] is the shimmy frequency, ζ the damping ratio of the "
             "least damped oscillatory mode.",
             "", "## Table 1", "",
             "| paper | value | this project | default |", "|---|---|---|---|"]
    p = Parameters()
    for name, symbol, value in PAPER_TABLE_1:
        parts.append(f"| {symbol} | {value} | `{name}` | {getattr(p, name)!r} |")
    parts += ["", f"σ = 30 N m s/rad and rake 0 by default (the Fig. 4 example). `I_arm_y` is not given: it "
              f"defaults to `I_arm_x` and enters at second order: {_arm_y_sensitivity()}.",
              "", "## Fig. 4: response and fit", "", _fig4(), ""]
    if figure_dir is not None:
        figure_dir.mkdir(parents=True, exist_ok=True)
    with progress_bar(8, progress, "report", unit="figure") as bar:
        for n in range(6, 14):
            spec = _quiet(functools.partial(figure_spec, n))
            parts += [f"## Fig. {n}: {spec.parameter} ({spec.note})", ""]
            for finding in findings(n):
                parts.append(_verdict(finding))
            parts += [_axes_check(n), "", _values_table(n), ""]
            if figure_dir is not None:
                _plot(n, figure_dir / f"fig{n}.png")
            parts += [f"![Fig. {n}]({relative_dir}/fig{n}.png)", ""]
            bar.update()
    parts += ["## Known departures", "",
              "### Fig. 8: a wheel that is no rigid body", "",
              "The paper's I_wheel_y = 0.70 kg m² with diametral inertias of 0.19 breaks the triangle inequality "
              "(0.70 > 0.19 + 0.19). The mass matrix stays positive definite, so the model accepts it with a "
              "warning and draws it as published; the physical variant (diametral 0.35, a thin disk) is the "
              "fourth curve above. Both give the paper's trend.", "",
              "### The tilted axis (Figs. 11-13)", "",
              "The paper prints the ζ axes of Figs. 11-13 from 0 to 0.3, so all its curves would be stable. This "
              f"model gives ζ < 0 in mid-speed for rake {TILTED_RAKE:g} rad (table of Fig. 11 above), "
              "although every stated "
              "trend holds. What the plausible convention changes give (minimum ζ over 1-40 m/s):", "",
              _tilted_variants(), "",
              "What d means for a tilted axis cannot matter in Figs. 11 and 13: their trail fixes the wheel "
              "position through eq. 1 (t = R tan ε - d / cos ε). In Fig. 12 d is held at the value eq. 1 gives "
              f"for rake {TILTED_RAKE:g} rad, so another reading of d only moves that held value. The "
              "project keeps the "
              "convention of its model specification (rake > 0 tilts the top backwards, h along the steer "
              "axis, G in arm axes): the "
              "opposite sign would stabilize the tilted castor but contradicts the paper's stated rake trends.",
              "",
              "### The printed typos the derivation avoids", "",
              "The printed equations contain sign errors and typos (eq. 9's zG line and the sign of its yG line's "
              "zG0 term, eq. 11's α̇ that must be the "
              "wheel spin θ̇, the sign of eq. 12's gravity term, eqs. 15-20). The model derives every expression "
              "from the geometric definitions (`castor.oracle.derivation`, sympy) instead of transcribing them. "
              "The planar model's eq. 3 (σ ≥ m v (r² - l1 l2) / l) is checked against Routh-Hurwitz on both "
              "sides of the bound in `tests/test_planar.py`.", ""]
    return "\n".join(parts)


def _plot(n: int, path: pathlib.Path) -> None:
    """Figure ``n`` by linearization at 0, 2, ..., 40 m/s, as a PNG at ``path``."""
    spec = _quiet(lambda: figure_spec(n))
    result = _quiet(lambda: figure_sweep(spec, np.linspace(0, 40, 21)))
    from .labels import gear_label, symbol
    plot_figure(spec, result, path, title=f"Fig. {n}: influence of {symbol(spec.parameter)}, {gear_label('table1')}")


def main(argv: list[str] | None = None) -> int:
    from castor.spec.defaults import REPORT_PATH
    parser = argparse.ArgumentParser(description="Write the reproduction report and its figures "
                                     "(the project's is docs/reproduction.md).")
    parser.add_argument("--out", default=REPORT_PATH, help=f"Markdown file (default {REPORT_PATH})")
    parser.add_argument("--no-figures", action="store_true", help="write the text only")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    out = pathlib.Path(args.out)
    figures = None if args.no_figures else out.parent / out.stem
    text = build_report(figures, relative_dir=out.stem, progress=not args.quiet)
    with replaced_atomically(out) as f:          # whole or not at all
        f.write(text)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
