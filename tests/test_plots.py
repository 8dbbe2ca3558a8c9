"""Report-ready plots: their text (titles, legends, axis labels) read from the figure objects, and their
layout (no text outside the figure, no label over another) at the default size and at a journal
column's 3.5 in."""

from __future__ import annotations

import types

import matplotlib

matplotlib.use("Agg")   # noqa: E402  (files only, before pyplot)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from castor import Parameters  # noqa: E402
from castor.analysis import plots  # noqa: E402
from castor.analysis.bifurcation import Diagram  # noqa: E402
from castor.analysis.continuation import BranchPoint  # noqa: E402
from castor.analysis.fit import fit_damped_sine  # noqa: E402
from castor.analysis.labels import gear_changes, gear_label, quantity, unit_text  # noqa: E402
from castor.analysis.sweep import sweep  # noqa: E402
from castor.analysis.vehicle_plots import plot_vehicle_run  # noqa: E402
from castor.spec.variables import by_name  # noqa: E402

COLUMN = 3.5      # in: a journal's single column


def _legend(ax) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def _title(fig) -> str:
    """The figure's title as read (its wrapping and no-break spaces undone)."""
    return " ".join(fig._suptitle.get_text().replace("\u00a0", " ").split())


def _texts(fig) -> list[str]:
    return [t.get_text() for t in fig.findobj(matplotlib.text.Text) if t.get_text()]


def _drawn_texts(fig):
    """The texts that are drawn, tick labels aside (an axes' tight box holds those it draws)."""
    texts = list(fig.texts)
    for ax in fig.axes:
        texts += [*ax.texts, ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label]
        if ax.get_legend() is not None:
            texts += ax.get_legend().get_texts()
    return [t for t in texts if t.get_text() and t.get_visible()]


def _assert_laid_out(fig) -> None:
    """Every text inside the figure (nothing clipped at its edge), and no two axis labels, titles or
    colour-bar labels overlapping (what the co-simulation plot's colour-bar label did to the δ label)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    frame = fig.bbox
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in _drawn_texts(fig)]
    boxes += [(f"the axes {ax.get_ylabel()!r} with its tick labels", ax.get_tightbbox(renderer)) for ax in fig.axes]
    for text, box in boxes:
        assert (box.x0 >= frame.x0 - 1 and box.x1 <= frame.x1 + 1 and box.y0 >= frame.y0 - 1
                and box.y1 <= frame.y1 + 1), f"{text!r} leaves the {fig.get_figwidth():g} in figure"
    labels = [a.xaxis.label for a in fig.axes] + [a.yaxis.label for a in fig.axes] + [a.title for a in fig.axes]
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in labels if t.get_text()]
    for i, (a, box_a) in enumerate(boxes):
        for b, box_b in boxes[i + 1:]:
            assert not box_a.overlaps(box_b), f"{a!r} overlaps {b!r}"


# ---------------------------------------------------------------- the labels
def test_quantities_read_with_their_catalogue_units_and_flags_as_words():
    assert quantity("sigma", 15.0) == "σ = 15 N m s/rad"
    assert quantity("trail", 0.12) == "trail = 0.12 m"
    assert quantity("I_wheel_y", 0.7) == "I_wy = 0.7 kg m²"
    assert quantity("tyre", 0) == "rigid wheel" and quantity("tyre", 1) == "elastic tyre"
    assert quantity("rigid_lateral", False) == "elastic lateral support"
    for name in ("sigma", "K_lateral", "F_load", "v", "m_arm"):       # the catalogue's unit, spaced
        assert unit_text(name) == by_name(name).unit.replace(".", " "), name


def test_the_gear_label_names_the_preset_and_what_differs_from_it():
    reference = {**Parameters().as_dict(), "F_load": 0.0}
    current = {**Parameters(sigma=15.0, trail=0.12).as_dict(), "F_load": 0.0}
    assert gear_changes(reference, current) == {"trail": 0.12, "sigma": 15.0}
    assert gear_label("table1", {"sigma": 15.0, "trail": 0.12}) == "Table 1 castor, σ = 15 N m s/rad, trail = 0.12 m"
    assert gear_label("somieski") == "Somieski's nose gear"
    assert gear_label("gears/my_gear.toml", {"tyre": 1}) == "my_gear.toml, elastic tyre"     # a gear file: its name


def test_the_cli_titles_name_the_gear_and_only_the_changed_values():
    from castor.cli import _gear_title
    from castor.spec.presets import gear
    m_arm = Parameters().m_arm
    args = types.SimpleNamespace(gear="table1", set=["sigma=15", "trail=0.12", f"m_arm={m_arm!r}", "F_load=2000"])
    # in the order given, each with its unit; m_arm at its default is no change
    assert _gear_title(args) == "Table 1 castor, σ = 15 N m s/rad, trail = 0.12 m, F_load = 2000 N"
    own_sigma = Parameters().replace(**gear("somieski")[0]).sigma
    args = types.SimpleNamespace(gear="somieski", set=[f"sigma={own_sigma!r}"])
    assert _gear_title(args) == "Somieski's nose gear"          # the gear's own value is no change


# ---------------------------------------------------------------- the plots
@pytest.fixture(scope="module")
def tyre_sweep():
    return sweep(Parameters(), "tyre", [0, 1], np.linspace(2.0, 40.0, 8), F_load=2000.0)


@pytest.mark.slow           # draws the figure twice (about a second)
@pytest.mark.parametrize("width", [None, COLUMN])
def test_a_sweeps_plot_names_the_gear_the_curves_with_units_and_the_method(tyre_sweep, width):
    fig = plots.plot_stability_figure(tyre_sweep, "Table 1 castor, F_load = 2000 N: shimmy mode against speed",
                                      keep=True, width=width)
    try:
        ax_w, ax_z = fig.axes
        assert _legend(ax_z) == ["rigid wheel (eigenvalues)", "elastic tyre (eigenvalues)"]     # not tyre = 0
        assert _title(fig) == "Table 1 castor, F_load = 2000 N: shimmy mode against speed"
        assert ax_w.get_xlabel() == "v [m/s]" and ax_w.get_ylabel() == r"$\omega_s$ [rad/s]"
        assert ax_z.get_ylabel() == r"$\zeta$ [-]"
        if width is not None:
            assert fig.get_figwidth() == COLUMN and ax_z.get_position().y1 < ax_w.get_position().y0    # stacked
        _assert_laid_out(fig)
    finally:
        plt.close(fig)


def test_refused_eigenvalue_points_are_marked_with_a_legend_entry():
    """The elastic tyre below its minimum speed (1 m/s) refuses v = 0 and 0.5 m/s: the eigenvalue curve has a
    gap there (NaN), and hollow grey markers on the zeta panel's v axis stand at those speeds, named in the
    legend with their count; the other points are drawn."""
    result = sweep(Parameters(), "tyre", [1], [0.0, 0.5, 10.0, 20.0])
    refused = [r.v for r in result.rows if not r.ok]
    assert refused == [0.0, 0.5]
    fig = plots.plot_stability_figure(result, "t", keep=True)
    try:
        ax_z = fig.axes[1]
        marks = [line for line in ax_z.get_lines() if line.get_label().startswith("refused eigenvalue points")]
        assert len(marks) == 1 and marks[0].get_label() == "refused eigenvalue points (2; reasons in the CSV)"
        assert list(marks[0].get_xdata()) == refused and marks[0].get_markerfacecolor() == "none"
        assert marks[0].get_label() in _legend(ax_z)
        curve = next(line for line in ax_z.get_lines() if line.get_label() == "elastic tyre (eigenvalues)")
        z = np.asarray(curve.get_ydata(), dtype=float)
        assert np.isnan(z[:2]).all() and np.isfinite(z[2:]).all()
    finally:
        plt.close(fig)


def test_sigma_curves_carry_their_unit_in_the_legend():
    result = sweep(Parameters(), "sigma", [15.0], [10.0, 20.0])
    fig = plots.plot_stability_figure(result, "t", keep=True)
    assert _legend(fig.axes[1]) == ["σ = 15 N m s/rad (eigenvalues)"]
    plt.close(fig)


@pytest.mark.slow           # draws the figure twice (about a second)
@pytest.mark.parametrize("width", [None, COLUMN])
def test_a_stopped_run_says_so_on_the_plot(width):
    """A diverged run (the FMU refused a step at 0.354 s): the response panel marks where it stopped and
    the error panel, empty, says why and why there is no fit (it was an empty '|fit error|' panel)."""
    t = np.linspace(0.0, 0.354, 355)
    delta = 1e-2 * np.exp(12.0 * t) * np.sin(50.0 * t)          # past eq. 23's small-angle range
    fit = fit_damped_sine(t, delta)
    assert not fit.ok
    fig = plots.plot_response_fit(t, delta, fit, (0.1, 5.0), title="Table 1 castor, σ = 0 N m s/rad: steer response",
                                  keep=True, stopped="the castor diverged (|delta| > 1.3 rad)", width=width)
    try:
        ax, ax_e = fig.axes
        assert "run stopped at t = 0.354 s" in _legend(ax)
        note = " ".join(t.get_text() for t in ax_e.texts).replace("\n", " ")
        assert "run stopped at t = 0.354 s: the castor diverged" in note and f"no fit: {fit.reason[:20]}" in note
        assert ax_e.get_ylabel() == "|fit error| [rad]" and not ax_e.get_lines()
        _assert_laid_out(fig)
    finally:
        plt.close(fig)


def test_a_refused_fit_of_a_whole_run_is_said_in_the_error_panel():
    t = np.linspace(0.0, 1.0, 101)
    fit = fit_damped_sine(t, np.zeros_like(t))
    fig = plots.plot_response_fit(t, np.zeros_like(t), fit, (0.1, 1.0), keep=True)
    assert [x.get_text() for x in fig.axes[1].texts] == [f"no fit: {fit.reason}"[:len(fig.axes[1].texts[0].get_text())]]
    assert not any("run stopped" in s for s in _texts(fig))
    plt.close(fig)


def _orbit(value: float, amplitude: float, stable: bool, kind: str = "orbit") -> BranchPoint:
    return BranchPoint(parameter="v", value=value, amplitude=amplitude, period=0.02, stable=stable,
                       max_multiplier=0.5 if stable else 1.5, kind=kind)


@pytest.mark.slow           # draws the figure twice (about a second)
@pytest.mark.parametrize("width", [None, COLUMN])
def test_the_limit_cycle_plot_says_no_fold_and_why_the_branch_ends(width):
    """Only stable orbits: no 'unstable limit cycle' entry, 'no fold' (the summary read 'folds at none'),
    and the branch's end reason (it stopped at 24.5 m/s without saying why)."""
    diagram = Diagram("v", [_orbit(v, 0.1 + 0.001 * v, True) for v in (40.0, 50.0, 60.0)], [],
                      stop_reason="the 60 points asked for computed")
    fig = plots.plot_bifurcation_diagram(diagram, "Somieski's nose gear, σ = 20 N m s/rad: limit cycles against v",
                                         keep=True, width=width)
    try:
        assert _legend(fig.axes[0]) == ["stable limit cycle", "no fold",
                                        "branch ends: the 60 points asked for computed"]
        assert fig.axes[0].get_xlabel() == "v [m/s]"
        _assert_laid_out(fig)
    finally:
        plt.close(fig)
    folded = Diagram("v", [_orbit(40.0, 0.1, False), _orbit(45.0, 0.2, True, "fold"), _orbit(50.0, 0.3, True)], [])
    fig = plots.plot_bifurcation_diagram(folded, "t", keep=True)
    assert _legend(fig.axes[0]) == ["stable limit cycle", "unstable limit cycle", "fold of limit cycles"]
    plt.close(fig)


def _vehicle_run(castors: int = 2):
    t = np.linspace(0.0, 4.0, 401)
    vehicle = {"X": 1.5 * t, "Y": 0.4 * np.tanh(t - 2.0)}
    for k in range(1, castors + 1):
        vehicle[f"x_{k}"] = vehicle["X"] + 0.5
        vehicle[f"y_{k}"] = vehicle["Y"] + (0.3 if k == 1 else -0.3)
    return types.SimpleNamespace(t=t, vehicle=vehicle,
                                 castors=[{"delta": 0.1 * np.sin(t + k)} for k in range(castors)])


@pytest.mark.slow           # draws the figure twice (about a second)
@pytest.mark.parametrize("width", [None, COLUMN])
def test_the_cosimulation_plots_labels_do_not_overlap(width):
    """The colour-bar label sat on the right panel's δ label and 'castor 1/2' were clipped at the left
    panel's edge: the bar now lies under the path, the names inside the figure."""
    fig = plot_vehicle_run(_vehicle_run(), title="Trolley (loop, H = 0.001 s)", width=width)
    try:
        bar_label = next(t for t in _texts(fig) if t.startswith("steer angle $\\delta$ [rad]"))
        assert bar_label and {"castor 1", "castor 2"} <= set(_texts(fig))
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        bar = next(a for a in fig.axes if a.get_xlabel() == r"steer angle $\delta$ [rad]")
        side = next(a for a in fig.axes if a.get_ylabel() == r"$\delta$ [rad]")
        assert not bar.xaxis.label.get_window_extent(renderer).overlaps(side.yaxis.label.get_window_extent(renderer))
        _assert_laid_out(fig)
    finally:
        plt.close(fig)


@pytest.mark.slow           # draws the figure twice (about a second)
@pytest.mark.parametrize("width", [None, COLUMN])
def test_the_stability_map_fits_a_column(width):
    speeds, sigmas = np.linspace(1, 40, 5), np.linspace(0, 150, 4)
    zeta = np.subtract.outer(np.zeros(5), np.linspace(-0.2, 0.3, 4))
    fig = plots.plot_stability_map(speeds, sigmas, zeta, title="Table 1 castor, m_wheel = 12 kg: ζ over (v, σ)",
                                   keep=True, width=width)
    try:
        assert fig.axes[0].get_ylabel() == r"$\sigma$ [N m s/rad]"
        assert _title(fig) == "Table 1 castor, m_wheel = 12 kg: ζ over (v, σ)"
        _assert_laid_out(fig)
    finally:
        plt.close(fig)


@pytest.mark.slow           # two commands in-process (about 2 s)
def test_the_commands_plots_are_titled_with_the_gear(monkeypatch, tmp_path):
    """castor sweep and castor map title their plots with the gear and the --set values with units
    (they read 'sweep of sigma' and '(v, sigma) stability map', naming neither)."""
    from castor.cli import main
    titles = {}
    monkeypatch.setattr(plots, "plot_stability_figure", lambda result, title, **kw: titles.setdefault("sweep", title))
    monkeypatch.setattr(plots, "plot_stability_map", lambda *a, title, **kw: titles.setdefault("map", title))
    common = ["--set", "sigma=15", "--set", "trail=0.12", "--quiet"]
    assert main(["sweep", "--param", "m_wheel", "--values", "12", "--speeds", "10,20", *common,
                 "--out", str(tmp_path / "s.csv"), "--plot", str(tmp_path / "s.png")]) == 0
    assert main(["map", "--speeds", "10,20", "--sigmas", "10,20", "--set", "trail=0.12", "--quiet",
                 "--out", str(tmp_path / "m.csv"), "--plot", str(tmp_path / "m.png")]) == 0
    assert titles == {
        "sweep": "Table 1 castor, σ = 15 N m s/rad, trail = 0.12 m: shimmy mode against speed, one curve per "
                 "m_wheel [kg]",
        "map": "Table 1 castor, trail = 0.12 m: ζ of the least damped mode over (v, σ), ζ = 0 contour"}


def test_a_vehicle_run_on_the_callers_axes_titles_its_own_row():
    """Drawn into a caller's figure (examples/taxi_turn.py: one row per run), each run's name goes on its
    own path panel, not into one figure title that the next run would overwrite."""
    fig, axes = plt.subplots(2, 2)
    for row, name in zip(axes, ("nose_gear_stable", "trolley")):
        plot_vehicle_run(_vehicle_run(), None, title=name, axes=row)
    assert [row[0].get_title() for row in axes] == ["nose_gear_stable: path from above", "trolley: path from above"]
    assert fig._suptitle is None
    plt.close(fig)
