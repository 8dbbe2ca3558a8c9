"""Where a gear shimmies (castor.analysis.critical, castor critical): unstable bands, least zeta and the
value of a parameter that meets a margin, against a brute-force scan of castor.eigenvalues and the
planar Routh-Hurwitz closed form. The two gears are used by no other test."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import castor
from castor import Parameters, planar_from_parameters
from castor.analysis.critical import (CriticalReport, NoRequiredValue, critical_report, required_value,
                                      verify_by_fit)
from castor.spec.errors import ArgumentError

# A rigid-wheel gear of its own: heavier, longer trail, softer camber than Table 1
GEAR_A = Parameters(trail=0.15, m_arm=30.0, m_wheel=10.0, sigma=20.0, K_camber=30000.0, z_G0=-0.4)
# The planar castor exactly: rake 0, camber locked, lateral spring (docs/model.md section 6)
GEAR_P = Parameters(trail=0.1, m_arm=20.0, m_wheel=6.0, sigma=10.0, rigid_camber=True, rigid_lateral=False,
                    K_lateral=2e5)
COARSE = np.linspace(0.0, 150.0, 76)      # m/s, 2 m/s apart: enough to bracket these gears' roots
TO_60 = np.linspace(0.0, 60.0, 16)        # m/s: the planar gear's zeta falls with speed, its least at the top


@pytest.fixture(scope="module")
def planar():
    """The planar gear's report and its least sigma up to 60 m/s (computed once: ~1 s)."""
    return critical_report(GEAR_P, COARSE), required_value(GEAR_P, "sigma", 60.0, speeds=TO_60)


def _max_re(p: Parameters, v: float) -> float:
    """Brute force: the largest real part of castor.eigenvalues, the neutral rolling root at v = 0 aside."""
    ev = castor.eigenvalues(p, v)
    if v == 0.0:
        ev = ev[np.abs(ev) > 1e-9]
    return float(ev.real.max())


def test_the_planar_gear_matches_routh_hurwitz(planar):
    """The planar cubic is stable iff sigma l > v m (r^2 - l1 l2): one band from v_c = sigma l / (m (r^2 -
    l1 l2)) to the range's end, and up to U the least sigma m U (r^2 - l1 l2) / l, binding at U. The 3D
    model with the camber locked is that cubic (test_planar), so both agree to the root finder's 1e-9."""
    pl = planar_from_parameters(GEAR_P)
    excess = pl.m * (pl.r_squared - pl.l1 * pl.l2)
    assert excess > 0                                       # a gear that needs damping at speed
    report, req = planar
    (band,) = report.bands
    assert band.onset == pytest.approx(pl.sigma * pl.l / excess, rel=1e-9)
    assert band.open_above and not band.open_below and band.end == 150.0
    assert band.kind == "shimmy" and band.omega_onset > 0
    # at the onset the cubic's pair sits on the imaginary axis at the dominant mode's frequency
    assert band.omega_onset == pytest.approx(abs(pl.roots(band.onset)[0].imag), rel=1e-6)
    assert req.low == pytest.approx(excess * 60.0 / pl.l, rel=1e-6) and req.high is None
    assert req.v_binding_low == pytest.approx(60.0, abs=1e-6)
    assert not req.met and req.unit == "N.m.s/rad"
    assert pl.routh_hurwitz_stable(59.9) is False           # sigma 10 itself fails the cubic there
    stiff = planar_from_parameters(GEAR_P.replace(sigma=1.001 * req.low))
    assert stiff.routh_hurwitz_stable(60.0) and not planar_from_parameters(
        GEAR_P.replace(sigma=0.999 * req.low)).routh_hurwitz_stable(60.0)


@pytest.mark.slow
def test_a_margin_asks_for_more_damping_than_stability(planar):
    """zeta >= 0.01 up to 60 m/s needs more sigma than zeta >= 0, and at that sigma the least zeta over the
    speeds is the margin (the requirement binds). The margin 0.05 is out of reach: more damping than
    about 1500 N m s/rad slows a mode down instead (refused, saying that increasing sigma helps)."""
    stable = planar[1]
    margin = required_value(GEAR_P, "sigma", 60.0, 0.01, TO_60)
    assert margin.low > stable.low
    p = GEAR_P.replace(sigma=margin.low)
    zeta = min(m.zeta for m in castor.modes(p, margin.v_binding_low))
    assert zeta == pytest.approx(0.01, abs=1e-6)
    with pytest.raises(NoRequiredValue, match=r"keeps zeta >= 0.05 up to 60 m/s \(increasing sigma helps up to an "
                                              "optimum inside the range, past which it lowers zeta again: "):
        required_value(GEAR_P, "sigma", 60.0, 0.05, TO_60)


def test_results_are_plain_numbers_with_units(planar):
    report, req = planar
    text = repr(report) + repr(req)
    assert "np." not in text and "-0.0," not in text and "-0.0)" not in text
    data = report.to_dict()
    json.dumps(data, allow_nan=False)                         # plain JSON types
    assert data["units"]["onset"] == "m/s" and data["units"]["omega_onset"] == "rad/s"
    assert data["units"]["changes.K_lateral"] == "N/m"
    assert isinstance(report, CriticalReport) and data["bands"][0]["open_above"] is True


def test_a_stable_gear_has_no_band():
    report = critical_report(GEAR_P.replace(sigma=2000.0), COARSE)
    assert report.stable and report.bands == () and report.least_zeta > 0


@pytest.mark.parametrize("name,changes,message", [
    ("K_lateral", {}, "rigid_lateral = true leaves K_lateral out"),
    ("sigma_tyre", {}, "the rigid wheel (tyre = 0) leaves sigma_tyre out"),
])
def test_a_parameter_that_does_not_move_the_boundary_is_refused_by_name(name, changes, message):
    with pytest.raises(NoRequiredValue, match="does not move the stability boundary") as info:
        required_value(GEAR_A.replace(**changes), name, 60.0, speeds=TO_60)
    assert message in str(info.value) and f"--fix {name}" in str(info.value)


@pytest.mark.parametrize("name,kwargs,message", [
    ("delta_0", {}, "initial condition"),
    ("tyre", {}, "a switch"),
    ("stiffness", {}, "unknown parameter 'stiffness'"),
    ("sigma", {"margin": 1.5}, "--margin 1.5 is invalid"),
    ("sigma", {"up_to": 0.0}, "--up-to 0 m/s is invalid"),
    # above the catalogue's range of v: named as the option (was "operating point 'v' = 200.0 is invalid")
    ("sigma", {"up_to": 200.0}, "--up-to 200 m/s is invalid: allowed 0 <= v <= 150 m/s"),
    ("sigma", {"up_to": float("nan")}, "--up-to nan m/s is invalid"),
    ("y_G0", {}, "y_G0 = 0"),
])
def test_bad_requests_are_refused_by_name(name, kwargs, message):
    args = dict(up_to=60.0, margin=0.0) | kwargs
    with pytest.raises(ArgumentError, match=message.replace("(", r"\(").replace(")", r"\)")):
        required_value(GEAR_P, name, args["up_to"], args["margin"], speeds=TO_60)


def test_too_few_speeds_and_the_tyre_below_its_minimum_speed_are_refused():
    with pytest.raises(ArgumentError, match="at least 2"):
        critical_report(GEAR_P, [10.0])
    with pytest.raises(ArgumentError, match="v >= 1 m/s"):
        critical_report(GEAR_P.replace(tyre=1), [0.0, 10.0])


@pytest.mark.slow
def test_gear_a_bands_and_sigma_agree_with_a_brute_force_scan():
    """Bands: each root-found edge lies in the interval of a 0.1 m/s scan of max Re(castor.eigenvalues)
    where its sign changes (to the grid's spacing). Required sigma up to 100 m/s: bisection on sigma of
    'stable at every speed of a 0.5 m/s grid', to 0.1 % (the grid's maximum of the least sigma over v is
    flat there: its error is of order (0.25 m/s)^2 times the curvature, far below)."""
    report = critical_report(GEAR_A)
    fine = np.arange(0.0, 150.0 + 1e-9, 0.1)
    unstable = np.array([_max_re(GEAR_A, float(v)) > 0 for v in fine])
    changes = np.flatnonzero(unstable[1:] != unstable[:-1])
    edges = [e for b in report.bands for e in (b.onset, b.end) if not (b.open_below and e == b.onset)
             and not (b.open_above and e == b.end)]
    assert len(edges) == len(changes) == 2, (edges, fine[changes])
    for edge, k in zip(edges, changes):
        assert fine[k] <= edge <= fine[k + 1], (edge, fine[k], fine[k + 1])
    # the least zeta over the range: no grid speed below it
    grid_least = min(min(m.zeta for m in castor.modes(GEAR_A, float(v))) for v in fine[1::5])
    assert report.least_zeta <= grid_least + 1e-12 and report.least_zeta > grid_least - 1e-3

    req = required_value(GEAR_A, "sigma", 100.0)
    speeds = np.arange(0.5, 100.0 + 1e-9, 0.5)

    def stable_everywhere(sigma: float) -> bool:
        p = GEAR_A.replace(sigma=sigma)
        return all(_max_re(p, float(v)) < 0 for v in speeds)

    lo, hi = 0.9 * req.low, 1.1 * req.low
    assert not stable_everywhere(lo) and stable_everywhere(hi)
    while hi - lo > 2e-4 * req.low:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if stable_everywhere(mid) else (mid, hi)
    assert req.low == pytest.approx(0.5 * (lo + hi), rel=1e-3)
    # where it binds: the speed of the largest least-sigma, by the eigenvalues at that sigma
    p = GEAR_A.replace(sigma=req.low)
    assert abs(_max_re(p, req.v_binding_low)) < 1e-6


@pytest.mark.slow
def test_a_parameter_that_cannot_meet_the_margin_says_which_way_helps():
    with pytest.raises(NoRequiredValue, match=r"no value in .* keeps zeta >= 0 up to 100 m/s \(decreasing I_arm_z "
                                              "helps: the least zeta is at best"):
        required_value(GEAR_A, "I_arm_z", 100.0)


@pytest.mark.slow
def test_k_steer_and_k_lateral_move_the_boundary():
    """A centring spring stabilizes gear A; an elastic lateral support makes K_lateral a design parameter.
    At the found values the least zeta over the speeds is 0 (the margin), within the root finder's tolerance."""
    for name, p in (("K_steer", GEAR_A), ("K_lateral", GEAR_A.replace(rigid_lateral=False, K_lateral=2e4))):
        try:
            req = required_value(p, name, 60.0, speeds=COARSE)
        except NoRequiredValue as exc:        # a refusal must still name the parameter and a direction
            assert name in str(exc) and "helps" in str(exc)
            continue
        edge, v_bind = (req.low, req.v_binding_low) if req.low is not None else (req.high, req.v_binding_high)
        assert edge is not None and v_bind is not None
        at = p.replace(**{name: edge})
        assert abs(min(m.zeta for m in castor.modes(at, v_bind))) < 1e-6


@pytest.mark.slow
def test_the_fit_confirms_gear_a_band_edges(castor_fmu):
    """Castor.fmu runs 5 % either side of each edge, fitted with eq. 23, have the linearization's sign, and
    the fitted zeta's zero lies within 1 % of the root-found edge (the fit's zeta is ~1e-3 accurate: the
    slope of zeta there, ~0.01 per m/s, makes that about 0.1 m/s)."""
    report = critical_report(GEAR_A, COARSE)
    checks = verify_by_fit(GEAR_A, report, castor_fmu)
    assert len(checks) == 2
    for c in checks:
        assert c.confirmed, c
        assert c.v_fit == pytest.approx(c.v_edge, rel=0.01)


# ---------------------------------------------------------------- the command line
def _castor(*argv: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "castor", *argv], capture_output=True, text=True, timeout=600,
                          cwd=cwd)


@pytest.mark.slow
def test_castor_critical_answers_the_designers_question(tmp_path):
    """The issue's gear (docs/critical.md): unstable from 3.21 to 41.68 m/s, sigma >= 48.7 N m s/rad up to
    80 m/s, binding at 18 m/s; the JSON beside it holds the same numbers with units."""
    out = tmp_path / "critical.json"
    proc = _castor("critical", "--set", "trail=0.12", "--set", "m_arm=25", "--set", "m_wheel=12", "--set", "sigma=15",
                   "--fix", "sigma", "--up-to", "80", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert "3.210432" in text and "41.680896" in text, text
    assert "sigma >= 48.69" in text and "binds at 18.0" in text, text
    data = json.loads(out.read_text())
    (band,) = data["bands"]
    assert band["onset"] == pytest.approx(3.2104, abs=1e-4) and band["end"] == pytest.approx(41.6809, abs=1e-4)
    assert data["requirement"]["low"] == pytest.approx(48.69, abs=0.01)
    assert data["requirement"]["v_binding_low"] == pytest.approx(18.0, abs=0.1)
    assert data["units"]["requirement.low"] == "N.m.s/rad" and data["units"]["onset"] == "m/s"
    assert all(math.isfinite(band[k]) for k in ("omega_onset", "omega_end"))


@pytest.mark.slow
@pytest.mark.parametrize("argv,message", [
    (["--fix", "K_lateral", "--up-to", "60", "--speeds", "0:150:76"], "--fix K_lateral: K_lateral does not move"),
    (["--fix", "stifness"], "unknown parameter 'stifness'"),
    (["--up-to", "80"], "--up-to needs --fix"),
    (["--fix", "sigma", "--margin", "2"], "--margin 2.0 is invalid"),
    (["--speeds", "5"], "at least 2"),
    (["--out", "x.csv"], "--out"),
    (["--verify", "fit", "--fmu", "/nonexistent/Castor.fmu"], "Castor.fmu not found"),
])
def test_castor_critical_refusals_are_one_line(argv, message, tmp_path):
    proc = _castor("critical", *argv, cwd=tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    err = proc.stderr.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err, err


def test_castor_critical_in_process_prints_the_table_and_writes_the_json(tmp_path, capsys):
    """The command on the planar gear, in-process on a coarse grid: the band's edges to 1e-6 m/s in the table
    (its onset the closed form's) and the JSON's numbers (--fix is the slow tests' and the API's)."""
    out = tmp_path / "c.json"
    argv = ["critical", "--set", "trail=0.1", "--set", "m_arm=20", "--set", "m_wheel=6", "--set", "sigma=10",
            "--set", "rigid_camber=true", "--set", "rigid_lateral=false", "--set", "K_lateral=2e5",
            "--speeds", "0:60:7", "--out", str(out)]
    from castor.cli import main
    assert main(argv) == 0
    text = capsys.readouterr().out
    pl = planar_from_parameters(GEAR_P)
    onset = pl.sigma * pl.l / (pl.m * (pl.r_squared - pl.l1 * pl.l2))
    assert f"{onset:.6f}" in text and "60.000000 (range end)" in text, text
    assert "least zeta over 0 ... 60 m/s: " in text and "for zeta" not in text, text
    data = json.loads(out.read_text())
    assert data["requirement"] is None and data["units"]["least_zeta"] == "1"
    assert data["bands"][0]["onset"] == pytest.approx(onset, rel=1e-9) and data["set"][0] == "trail=0.1"


def test_verify_fit_says_when_there_is_no_edge_to_check(castor_fmu, capsys):
    from castor.cli import main
    assert main(["critical", "--set", "sigma=2000", "--speeds", "0:40:5", "--verify", "fit", "--fmu",
                 str(castor_fmu)]) == 0
    out = capsys.readouterr().out
    assert "no unstable speed band" in out and "fit check: no band edge inside the speeds to confirm" in out, out


@pytest.mark.slow
def test_verify_fit_runs_in_process_without_an_fmu_and_agrees_with_one(castor_fmu, tmp_path, monkeypatch, capsys):
    """--verify fit with no --fmu in a directory without build/Castor.fmu: the runs are in process (as
    castor sweep --method fit's), and the planar gear's one edge gets the same check, number for number, as
    through Castor.fmu (the in-process runs are the FMUs' response bit for bit: docs/critical.md)."""
    from castor.cli import main
    monkeypatch.chdir(tmp_path)
    argv = ["critical", "--set", "trail=0.1", "--set", "m_arm=20", "--set", "m_wheel=6", "--set", "sigma=10",
            "--set", "rigid_camber=true", "--set", "rigid_lateral=false", "--set", "K_lateral=2e5",
            "--speeds", "0:60:7", "--verify", "fit", "--out", "c.json"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "(runs in process, eq. 23)" in text and ": confirmed" in text, text
    (in_process,) = json.loads((tmp_path / "c.json").read_text())["fit_checks"]
    assert main([*argv, "--fmu", str(castor_fmu), "--out", "f.json"]) == 0
    assert "(Castor.fmu runs, eq. 23)" in capsys.readouterr().out
    (through_fmu,) = json.loads((tmp_path / "f.json").read_text())["fit_checks"]
    assert in_process == through_fmu and in_process["confirmed"]


def test_the_advice_follows_the_computed_least_zeta():
    """The direction a refusal names (_direction) from the least zeta computed on the scanned values
    (here given): rising to the range's end is "helps"; rising to a value inside the range and falling
    past it says so (not a bare "increasing helps"); falling at first towards the best says that."""
    from castor.analysis.critical import _direction
    values = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
    assert _direction("sigma", values, np.array([-0.5, -0.4, -0.3, -0.2, -0.1]), 1, 4) == "increasing sigma helps"
    assert _direction("sigma", values, np.array([-0.1, -0.2, -0.3, -0.4, -0.5]), 3, 0) == "decreasing sigma helps"
    interior = _direction("sigma", values, np.array([-0.5, -0.4, -0.1, -0.3, -0.6]), 0, 2)
    assert interior == "increasing sigma helps up to an optimum inside the range, past which it lowers zeta again"
    dip = _direction("sigma", values, np.array([-0.3, -0.4, -0.5, -0.2, -0.1]), 0, 4)
    assert dip == "increasing sigma lowers zeta at first, then raises it"
    assert "helps" not in dip
