"""Nonlinear shimmy: periodic orbits, continuation, dry friction, freeplay, the brute-force check."""

from __future__ import annotations

import csv
import math
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import simpson

import castor
from castor import Parameters
from castor.analysis.limit_cycles import (BRANCH_COLUMNS, ReducedSystem, continue_branch, continue_from_orbit,
                                          diagram, hopf_point, shoot)
from castor.analysis.nose_gear import somieski_load, somieski_parameters, stability_boundary
from castor.analysis.stability import critical_speeds
from castor.spec.errors import ParameterError
from helpers import work_energy_terms

SATURATED = dict(sigma=20.0, alpha_sat=0.05)     # Somieski's gear, too little damping, saturated tyre


@pytest.fixture(scope="module")
def saturated_branch():
    p = somieski_parameters(**SATURATED)
    return p, continue_branch(p, "v", 10.0, 80.0, F_load=somieski_load(p), n_points=12)


def test_continuation_starts_at_the_linear_critical_speed(saturated_branch):
    """The Hopf point of the branch, extrapolated from its first two orbits (p = p_h + c A^2), equals
    the critical speed root-found from the eigenvalues to 1e-4 relative."""
    p, branch = saturated_branch
    (root,) = [c for c in critical_speeds(p, 10.0, 80.0, F_load=somieski_load(p)) if c.becomes_unstable]
    o1, o2 = branch.points[1], branch.points[2]
    p_h = (o1.value * o2.amplitude**2 - o2.value * o1.amplitude**2) / (o2.amplitude**2 - o1.amplitude**2)
    assert p_h == pytest.approx(root.v, rel=1e-4)
    assert branch.hopf.value == pytest.approx(root.v, rel=1e-9)
    assert branch.direction == "supercritical"
    assert all(pt.stable for pt in branch.points[1:])      # a stable branch, amplitude growing from 0
    amplitudes = [pt.amplitude for pt in branch.points[1:6]]
    assert amplitudes == sorted(amplitudes)


def test_amplitude_grows_as_the_square_root_near_a_supercritical_hopf(saturated_branch):
    """Orbits shot at v_c + d, d over a decade (0.01 ... 0.1 m/s): the fitted exponent of A ~ d^b
    lies in 0.5 +- 0.05 (the normal form's; the next term shifts it by ~ d / range, far less)."""
    p, branch = saturated_branch
    F = somieski_load(p)
    hopf = branch.hopf
    c = branch.amplitude_coefficient
    ds = np.geomspace(0.01, 0.1, 5)
    amplitudes = []
    for d in ds:
        system = ReducedSystem(p, hopf.value + d, F)
        orbit = shoot(system, math.sqrt(d / c) * np.imag(hopf.eigenvector), 2 * math.pi / hopf.omega,
                      multipliers=False)
        amplitudes.append(orbit.amplitude)
    b = np.polyfit(np.log(ds), np.log(amplitudes), 1)[0]
    assert 0.45 < b < 0.55, b


@pytest.mark.slow
def test_shooting_orbit_is_the_steady_state_of_a_long_fmu_run(castor_fmu):
    """Castor.fmu run for 3 s at 0.1 ms steps (about 195 samples per period): its last 0.5 s agree
    with the shot orbit to 1 % in amplitude and 0.1 % in period."""
    from castor.host.runner import run_fmu
    p = somieski_parameters(**SATURATED)
    F = somieski_load(p)
    hopf = hopf_point(p, "v", 10.0, 80.0, F_load=F)
    orbit = shoot(ReducedSystem(p, 40.0, F), 0.1 * np.imag(hopf.eigenvector), 2 * math.pi / hopf.omega)
    assert orbit.residual < 1e-10 and orbit.stable
    params = {k: v for k, v in p.replace(delta_dot_0=0.5).as_dict().items()}
    run = run_fmu(castor_fmu, parameters=params, inputs={"v": 40.0, "F_load": F}, stop_time=3.0, step_size=1e-4,
                  outputs=["delta"]).raise_for_error()
    t, delta = run.t, run["delta"]
    late = t > 2.5
    assert np.abs(delta[late]).max() == pytest.approx(orbit.amplitude, rel=0.01)
    k = np.nonzero((delta[:-1] < 0) & (delta[1:] >= 0) & late[1:])[0]
    crossings = t[k] - delta[k] * (t[k + 1] - t[k]) / (delta[k + 1] - delta[k])
    period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert period == pytest.approx(orbit.period, rel=1e-3)


@pytest.fixture(scope="module")
def friction_case():
    """Somieski's linear gear at 40 m/s, damping 20 < 32.3 N m s/rad (linearly unstable without
    friction), 60 N m of dry friction; the describing function's unstable cycle A*."""
    V, sigma, M_f = 40.0, 20.0, 60.0
    boundary = stability_boundary([V])[0]
    A_star = 4 * M_f / (math.pi * boundary.omega * (boundary.k_castor - sigma))
    p = somieski_parameters(sigma=sigma, M_friction=M_f)
    return p, V, A_star, boundary


def test_dry_friction_unstable_cycle_by_the_describing_function(friction_case):
    """Started at 0.7 A* the gear comes to rest; at 1.3 A* it grows (shimmy breaks through the
    friction). A* = 4 M_f / (pi omega (sigma_crit - sigma))."""
    p, V, A_star, boundary = friction_case
    F = somieski_load(p)
    omega = boundary.omega
    low = castor.simulate(p.replace(delta_dot_0=0.7 * A_star * omega), v=V, F_load=F, t_end=0.5)
    high = castor.simulate(p.replace(delta_dot_0=1.3 * A_star * omega), v=V, F_load=F, t_end=0.5)
    d_low, d_high = np.abs(low["delta"]), np.abs(high["delta"])
    assert d_low[-200:].max() < 0.01 * d_low[:200].max()
    assert d_high[-200:].max() > 3 * d_high[:200].max()


def test_continued_unstable_orbit_matches_the_describing_function(friction_case):
    """The orbit shot near A*, continued in M_friction (30 ... 120 N m), stays unstable and within
    10 % of A*(M_friction) (the describing function drops the higher harmonics)."""
    p, V, A_star, boundary = friction_case
    F = somieski_load(p)
    hopf = hopf_point(p.replace(M_friction=0.0), "sigma", 0.0, 100.0, v=V, F_load=F)
    orbit = shoot(ReducedSystem(p, V, F), A_star * np.imag(hopf.eigenvector), 2 * math.pi / hopf.omega)
    assert not orbit.stable
    assert orbit.amplitude == pytest.approx(A_star, rel=0.1)
    points = continue_from_orbit(p, "M_friction", 60.0, orbit, (30.0, 120.0), v=V, F_load=F, n_points=8)
    assert len(points) >= 6 and max(q.value for q in points) > 100
    for q in points:
        expected = 4 * q.value / (math.pi * boundary.omega * (boundary.k_castor - 20.0))
        assert not q.stable
        assert q.amplitude == pytest.approx(expected, rel=0.1), q.value


def test_friction_regularization_width_is_small_enough(friction_case):
    """The default friction_rate (0.01 rad/s) against one five times narrower: the unstable orbit's
    amplitude and period agree to 1e-3 (its steer rate is ~6 rad/s, 600 widths)."""
    p, V, A_star, _ = friction_case
    F = somieski_load(p)
    hopf = hopf_point(p.replace(M_friction=0.0), "sigma", 0.0, 100.0, v=V, F_load=F)
    orbits = [shoot(ReducedSystem(p.replace(friction_rate=rate), V, F), A_star * np.imag(hopf.eigenvector),
                    2 * math.pi / hopf.omega, multipliers=False) for rate in (0.01, 0.002)]
    assert orbits[0].amplitude == pytest.approx(orbits[1].amplitude, rel=1e-3)
    assert orbits[0].period == pytest.approx(orbits[1].period, rel=1e-3)


@pytest.mark.slow
def test_fold_and_hysteresis_with_friction_and_saturation():
    """Saturated tyre plus dry friction: no Hopf point (friction holds small motions), a stable large
    cycle that folds back into the unstable friction cycle; at the fold a multiplier passes +1."""
    p = somieski_parameters(sigma=20.0, alpha_sat=0.05, M_friction=30.0)
    d = diagram(p, "v", 5.0, 80.0, F_load=somieski_load(p), n_points=40)
    folds = [q for q in d.points if q.kind == "fold"]
    assert len(folds) == 1 and 25.0 < folds[0].value < 40.0
    fold = folds[0]
    k = d.points.index(fold)
    # the fold is located on the branch: there a Floquet multiplier is +1 (to the corrector's 1e-9
    # and the multipliers' finite differences, 1e-5), the speed is the branch's least, and the
    # stability changes there, the larger cycle stable
    assert min(abs(m - 1) for m in fold.multipliers) < 1e-5
    assert all(q.value >= fold.value for q in d.points)
    stable = [q.stable for q in d.points]
    changes = [i for i in range(1, len(stable)) if stable[i] != stable[i - 1]]
    assert len(changes) == 1 and changes[0] in (k, k + 1), (changes, k)
    assert d.points[k - 1].stable and not d.points[k + 1].stable
    assert d.points[k - 1].amplitude > fold.amplitude > d.points[k + 1].amplitude
    # and it does not depend on where the steps land: a run with steps a third as long finds it to
    # 1e-7 relative (the parameter is quadratic about the fold in the arclength, located to 1e-7)
    finer = [q for q in diagram(p, "v", 5.0, 80.0, F_load=somieski_load(p), n_points=120, max_step=0.07).points
             if q.kind == "fold"]
    assert len(finer) == 1 and finer[0].value == pytest.approx(fold.value, rel=1e-7)


def test_work_energy_balance_with_friction_and_freeplay():
    """dE = external work - damper - friction dissipation, E with the steer spring's dead band:
    closes to 1e-6 of the work terms as the rigid wheel's balance (Simpson at 2e-4 s, rtol 1e-10)."""
    p = Parameters(K_steer=3000.0, freeplay=0.02, M_friction=4.0, friction_rate=0.05, delta_0=0.08,
                   delta_dot_0=2.0, sigma=10.0, rtol=1e-10)
    Ms = lambda t: 40 * np.sin(30 * t)             # noqa: E731
    r = castor.simulate(p, v=lambda t: 20 + 3 * np.sin(2 * t), t_end=1.0, dt_out=2e-4, M_steer=Ms, F_load=800.0)
    dE, W, scale = work_energy_terms(r, 0.0, Ms)
    dd = r["delta_dot"]
    W_friction = simpson(-p.M_friction * np.tanh(dd / p.friction_rate) * dd, x=r.t)
    assert W_friction < 0 and np.abs(r["delta"]).max() > p.freeplay
    assert abs(dE - W - W_friction) < 1e-6 * (scale + abs(W_friction)), (dE, W, W_friction)


def test_freeplay_is_a_dead_band():
    """Inside the band the spring is silent: with freeplay wider than the motion, K_steer changes
    nothing (equal to 1e-12); wider than zero, the moment is K (|delta| - freeplay/2)."""
    from castor.oracle.dynamics import steer_spring_deflection
    a = castor.simulate(Parameters(delta_dot_0=0.5), t_end=0.3)
    b = castor.simulate(Parameters(delta_dot_0=0.5, K_steer=5e4, freeplay=0.5), t_end=0.3)
    np.testing.assert_allclose(b["delta"], a["delta"], rtol=0, atol=1e-12)
    assert steer_spring_deflection(0.03, 0.02) == pytest.approx(0.02)
    assert steer_spring_deflection(-0.03, 0.02) == pytest.approx(-0.02)
    assert steer_spring_deflection(0.009, 0.02) == 0.0


@pytest.mark.parametrize("changes,name", [
    (dict(M_friction=-1.0), "M_friction"), (dict(friction_rate=0.0), "friction_rate"),
    (dict(friction_rate=math.inf), "friction_rate"), (dict(freeplay=-0.01), "freeplay"),
    (dict(freeplay=2.0), "freeplay"),
])
def test_bad_nonlinear_parameters_are_refused_by_name(changes, name):
    with pytest.raises(ParameterError, match=f"'{name}'.*allowed"):
        Parameters(**changes)


@pytest.mark.slow
def test_limit_cycle_command_writes_the_diagram(castor_fmu, tmp_path):
    """castor limit-cycle: the CSV columns of the issue, a fold, and brute-force hysteresis (two
    amplitudes at one speed: the up sweep at rest, the down sweep on the large cycle)."""
    from castor.cli import main
    out, plot = tmp_path / "lc.csv", tmp_path / "lc.png"
    sets = ["tyre=1", "rigid_camber=true", "rake=0", "trail=0.1", "K_steer=1e5", "sigma=20", "alpha_sat=0.05",
            "M_friction=30", "F_load=8900"]
    argv = ["limit-cycle", "--param", "v", "--range", "10:80", "--points", "40", "--brute-force", "6",
            "--duration", "2", "--fmu", str(castor_fmu), "--out", str(out), "--plot", str(plot)]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == BRANCH_COLUMNS
    kinds = {r["kind"] for r in rows}
    assert {"periodic", "fold", "brute-force-up", "brute-force-down"} <= kinds
    up = {float(r["value"]): float(r["amplitude"]) for r in rows if r["kind"] == "brute-force-up"}
    down = {float(r["value"]): float(r["amplitude"]) for r in rows if r["kind"] == "brute-force-down"}
    assert any(up[v] < 1e-6 and down[v] > 0.05 for v in up), (up, down)
    assert plot.stat().st_size > 10_000


@pytest.mark.slow
def test_limit_cycle_command_counts_orbits_and_brute_force_speeds_on_stderr(castor_fmu, tmp_path):
    """Through the installed script: a bar of orbits, then one of the brute-force speeds (up and down);
    before, the brute force printed one line and nothing more for 11-47 s. --quiet: nothing on stderr."""
    castor_script = pathlib.Path(sys.executable).with_name("castor")
    argv = [str(castor_script), "limit-cycle", "--gear", "somieski", "--set", "sigma=20", "--set", "alpha_sat=0.05",
            "--set", "M_friction=30", "--range", "40:80", "--points", "4", "--brute-force", "3", "--duration", "1",
            "--fmu", str(castor_fmu)]
    shown = subprocess.run([*argv, "--out", "lc.csv"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert shown.returncode == 0, shown.stderr
    assert re.search(r"limit cycles: [^|]*\|[^|]*\| *\d+/7 ", shown.stderr), shown.stderr
    assert re.search(r"brute force: 100%\|[^|]*\| 6/6 ", shown.stderr), shown.stderr
    quiet = subprocess.run([*argv, "--out", "quiet.csv", "--quiet"], cwd=tmp_path, capture_output=True, text=True,
                           timeout=300)
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr
    assert quiet.stdout.replace("quiet.csv", "lc.csv") == shown.stdout
    assert (tmp_path / "quiet.csv").read_text() == (tmp_path / "lc.csv").read_text()


def test_limit_cycle_command_refuses_bad_input(tmp_path):
    from castor.cli import main
    out = str(tmp_path / "x.csv")
    assert main(["limit-cycle", "--range", "5", "--out", out]) == 2
    assert main(["limit-cycle", "--param", "sigma", "--range", "0:50", "--out", out]) == 2
    assert main(["limit-cycle", "--param", "nonsense", "--range", "0:50", "--speed", "30", "--out", out,
                 "--brute-force", "0"]) == 2
