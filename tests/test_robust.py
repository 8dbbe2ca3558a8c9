"""Shimmy risk under tolerances (castor.analysis.robust, castor.spec.tolerances, castor robust): the
probability of instability against the planar model's exact Gaussian tail, Sobol indices against
closed forms (an additive function, Ishigami's), zero tolerances against the deterministic answer,
the Gaussian copula against its rank correlation, the freeplay's describing function against a
Fourier integral, and the tolerance file's one-line refusals."""

import json
import math

import numpy as np
import pytest
from scipy.stats import norm

import castor
from castor import Parameters, planar_from_parameters
from castor.analysis.freeplay import DF_GAINS, amplitude_ratio, describing_function_gain
from castor.analysis.robust import RobustSpec, robust, unit_to_values, wilson_interval
from castor.cli import main
from castor.spec.tolerances import ToleranceFileError, parse_tolerance_text

# the planar castor exactly (rake 0, camber locked, lateral spring; tests/test_critical.py's GEAR_P at more
# damping): unstable iff sigma < v m (r^2 - l1 l2) / l, so v_c = 18.94 m/s at sigma = 100 N m s/rad
PLANAR = Parameters(trail=0.1, m_arm=20.0, m_wheel=6.0, sigma=100.0, rigid_camber=True, rigid_lateral=False,
                    K_lateral=2e5)
SIGMA_SD = 10.0
TAIL_SPEEDS = np.array([17.0, 19.0, 21.0])


def _tolerances(text: str):
    return parse_tolerance_text(text, "test tolerances")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["qmc", "mc"])
def test_risk_is_the_gaussian_tail_of_the_planar_boundary(method):
    """sigma ~ N(100, 10) (truncation at 0 is 10 sd away): P(unstable at v) = Phi((v m (r^2 - l1 l2) / l - 100)
    / 10), the Routh-Hurwitz boundary's closed form, inside the 95 % interval at each speed (randomized QMC
    replicates; Wilson for MC), and the union up to v equals it (the boundary rises with speed)."""
    pl = planar_from_parameters(PLANAR)
    slope = pl.m * (pl.r_squared - pl.l1 * pl.l2) / pl.l              # N m s/rad per m/s
    exact = norm.cdf((TAIL_SPEEDS * slope - 100.0) / SIGMA_SD)
    spec = RobustSpec(PLANAR, _tolerances(f'[sigma]\ndistribution = "normal"\nsd = {SIGMA_SD}\n'), TAIL_SPEEDS,
                      samples=128, seed=3, method=method, replicates=8)
    r = robust(spec)
    assert ((r.p_unstable_ci[:, 0] <= exact) & (exact <= r.p_unstable_ci[:, 1])).all(), (exact, r.p_unstable_ci)
    assert np.abs(r.p_unstable - exact).max() < 0.1                  # and close: 128 samples
    np.testing.assert_array_equal(r.p_unstable_up_to, r.p_unstable)
    assert ("Wilson" if method == "mc" else "randomized QMC") in r.metadata["confidence_interval"]


def test_zero_tolerances_are_the_deterministic_answer():
    """sd 0 and low = high: every sample is the gear, P(unstable at v) is castor.dominant_mode's verdict
    (0 or 1), the critical speed castor's, and no sensitivity is computed."""
    pytest.importorskip("SALib")
    gear = Parameters(sigma=20.0)
    tol = _tolerances('[sigma]\ndistribution = "normal"\nsd = 0\n[trail]\ndistribution = "uniform"\n'
                      f'low = {gear.trail}\nhigh = {gear.trail}\n')
    speeds = np.array([2.0, 10.0, 25.0, 45.0])
    r = robust(RobustSpec(gear, tol, speeds, samples=4, replicates=2, sobol_samples=16))
    verdict = np.array([castor.dominant_mode(gear, float(v)).zeta < 0 for v in speeds], dtype=float)
    np.testing.assert_array_equal(r.p_unstable, verdict)
    assert verdict.tolist() == [0.0, 1.0, 1.0, 0.0]                 # Table 1's band at sigma 20
    np.testing.assert_array_equal(r.p_unstable_up_to, [0.0, 1.0, 1.0, 1.0])
    z = [castor.dominant_mode(gear, float(v)).zeta for v in speeds[:2]]
    v_c = speeds[0] + (speeds[1] - speeds[0]) * z[0] / (z[0] - z[1])
    assert r.v_critical_quantiles["q05"] == r.v_critical_quantiles["q95"] == pytest.approx(v_c, rel=1e-12)
    assert r.sensitivity is not None and r.sensitivity["indices"] == {}


@pytest.mark.parametrize("method", ["qmc", "mc"])
def test_zero_tolerances_have_a_zero_width_interval_and_a_spread_keeps_its_width(method):
    """No tolerance spreads: every sample is the gear, so the interval is the exact 0 or 1 (not widened to
    +-1/(points per replicate), nor Wilson's); sigma spreading by 10 % about the band's edge keeps a
    non-zero width (at least 1/4 for QMC's 4 points per replicate)."""
    gear = Parameters(sigma=20.0)
    speeds = np.array([2.0, 10.0])                    # stable, unstable (Table 1's band at sigma 20)
    fixed = robust(RobustSpec(gear, _tolerances('[sigma]\ndistribution = "normal"\nsd = 0\n'), speeds,
                              samples=8, replicates=2, method=method, sobol_samples=0))
    np.testing.assert_array_equal(fixed.p_unstable, [0.0, 1.0])
    np.testing.assert_array_equal(fixed.p_unstable_ci, np.stack([fixed.p_unstable] * 2, axis=-1))
    np.testing.assert_array_equal(fixed.p_unstable_up_to_ci, np.stack([fixed.p_unstable_up_to] * 2, axis=-1))
    assert "zero width" in fixed.metadata["confidence_interval"]
    spread = robust(RobustSpec(gear, _tolerances('[sigma]\ndistribution = "normal"\nsd = 2\n'), speeds,
                               samples=8, replicates=2, method=method, sobol_samples=0))
    width = spread.p_unstable_ci[:, 1] - spread.p_unstable_ci[:, 0]
    assert (width >= (0.25 if method == "qmc" else 0.1)).all(), spread.p_unstable_ci


def test_sobol_indices_of_an_additive_function():
    """Y = 1 x1 + 2 x2 + 3 x3 on the unit cube: S1 = ST = a_i^2 / sum a^2 (1/14, 4/14, 9/14), within 0.03
    (4096 base samples; SALib's intervals are about 0.01 there) and within their intervals' 3x."""
    pytest.importorskip("SALib")
    from castor.analysis.robust import sobol_indices
    a = np.array([1.0, 2.0, 3.0])
    si = sobol_indices(["x1", "x2", "x3"], lambda u: u @ a, 4096, seed=5)
    for k, name in enumerate(si):
        exact = a[k] ** 2 / (a ** 2).sum()
        for key in ("S1", "ST"):
            assert si[name][key] == pytest.approx(exact, abs=max(0.03, 3 * si[name][f"{key}_conf"])), (name, key)


def test_sobol_indices_of_ishigami():
    """SALib's Ishigami function (A = 7, B = 0.1 on [-pi, pi]^3): the analytic S1 = 0.3139, 0.4424, 0 and
    ST = 0.5576, 0.4424, 0.2437, within 0.05 at 8192 base samples."""
    pytest.importorskip("SALib")
    from SALib.test_functions import Ishigami
    from castor.analysis.robust import sobol_indices
    si = sobol_indices(["x1", "x2", "x3"], lambda u: Ishigami.evaluate(math.pi * (2 * u - 1)), 8192, seed=2)
    for name, s1, st in (("x1", 0.3139, 0.5576), ("x2", 0.4424, 0.4424), ("x3", 0.0, 0.2437)):
        assert si[name]["S1"] == pytest.approx(s1, abs=0.05) and si[name]["ST"] == pytest.approx(st, abs=0.05)


def test_the_copula_has_its_rank_correlation_and_the_marginals_their_ranges():
    """Gaussian copula rho = 0.6: Spearman's rank correlation 6/pi asin(rho/2) = 0.5847 (to 0.02 on 4096
    Sobol points); the normal truncated to K_lateral's range, the uniform within its bounds."""
    from scipy.stats import qmc, spearmanr
    tol = _tolerances('[sigma]\ndistribution = "normal"\nsd = 40\n[trail]\ndistribution = "uniform"\n'
                      'low = 0.09\nhigh = 0.11\n[correlation]\nparameters = ["sigma", "trail"]\n'
                      'matrix = [[1.0, 0.6], [0.6, 1.0]]\n')
    u = qmc.Sobol(2, scramble=True, seed=np.random.default_rng(1)).random(4096)
    x = unit_to_values(tol, Parameters(sigma=30.0), u)
    assert spearmanr(x[:, 0], x[:, 1])[0] == pytest.approx(6 / math.pi * math.asin(0.3), abs=0.02)
    assert x[:, 0].min() >= 0.0 and (x[:, 0] == 0).sum() == 0       # truncated at sigma's 0, not clipped
    assert 0.09 <= x[:, 1].min() and x[:, 1].max() <= 0.11
    assert wilson_interval(np.array(0), 10)[1] == pytest.approx(0.2775, abs=1e-4)     # 1.96^2 / (10 + 1.96^2)


def test_the_describing_function_of_the_dead_band():
    """N(A/a): the fundamental of the dead-band moment under delta = A sin(t), by a Fourier integral, over
    K A; 0 inside the band, to 1 far outside; amplitude_ratio inverts it."""
    a, K = 0.01, 1.0
    t = np.linspace(0, 2 * np.pi, 200_001)
    for A in (0.005, 0.0101, 0.02, 0.1, 1.0):
        d = A * np.sin(t)
        moment = K * np.where(np.abs(d) > a, d - np.sign(d) * a, 0.0)
        b1 = np.trapezoid(moment * np.sin(t), t) / np.pi
        assert describing_function_gain(A, 2 * a) == pytest.approx(b1 / (K * A), abs=1e-8)
    for g in DF_GAINS[1:-1]:
        assert describing_function_gain(amplitude_ratio(g), 2.0) == pytest.approx(g, abs=1e-10)


def test_freeplay_takes_the_describing_function_path():
    """A toleranced freeplay: a gear with freeplay is unstable where castor.dominant_mode of the gear with
    K_steer g (freeplay 0) is for some g of DF_GAINS; one without, where the gear itself is; the output
    says so."""
    gear = Parameters(sigma=45.0, K_steer=3000.0)
    tol = _tolerances('[freeplay]\ndistribution = "uniform"\nlow = 0\nhigh = 0.02\n')
    speeds = np.array([15.0, 30.0])
    r = robust(RobustSpec(gear, tol, speeds, samples=2, method="mc", sobol_samples=0))
    assert "describing function" in r.metadata["freeplay"]
    worst = [min(castor.dominant_mode(gear.replace(K_steer=3000.0 * g), float(v)).zeta for g in DF_GAINS)
             for v in speeds]
    np.testing.assert_array_equal(r.p_unstable, [float(z < 0) for z in worst])


@pytest.mark.parametrize("text,message", [
    ('[sigmaa]\ndistribution = "normal"\nsd = 1\n', "line 1: unknown parameter 'sigmaa'; did you mean sigma"),
    ('[F_load]\ndistribution = "normal"\nsd = 1\n', "[F_load] is an input"),
    ('[tyre]\ndistribution = "normal"\nsd = 1\n', "[tyre] is a switch"),
    ('[sigma]\ndistribution = "weibull"\n', "distribution = 'weibull' is invalid: allowed 'normal' or 'uniform'"),
    ('[sigma]\ndistribution = "normal"\nsd = -1\n', "sd = -1 is invalid: allowed sd >= 0"),
    ('[sigma]\ndistribution = "normal"\nsd = "1 N m"\n', "the unit 'N m' is not sigma's 'N m s/rad'"),
    ('[trail]\ndistribution = "uniform"\nlow = 0.2\nhigh = 0.1\n', "low = 0.2 > high = 0.1"),
    ('[sigma]\ndistribution = "uniform"\nlow = -1\nhigh = 1\n', "low = -1 is invalid: allowed 0 <= sigma"),
    ('[sigma]\ndistribution = "normal"\nsd = 1\n[trail]\ndistribution = "normal"\nsd = 0.01\n[correlation]\n'
     'parameters = ["sigma", "trail"]\nmatrix = [[1, 0.99999999], [0.2, 1]]\n', "a symmetric matrix"),
    ('[sigma]\ndistribution = "normal"\nsd = 1\n[trail]\ndistribution = "normal"\nsd = 0.01\n[m_arm]\n'
     'distribution = "normal"\nsd = 1\n[correlation]\nparameters = ["sigma", "trail", "m_arm"]\n'
     'matrix = [[1, 0.9, -0.9], [0.9, 1, 0.9], [-0.9, 0.9, 1]]\n', "not positive definite"),
    ('description = "none"\n', "no tolerance"),
])
def test_bad_tolerance_files_are_one_line(text, message):
    with pytest.raises(ToleranceFileError) as info:
        _tolerances(text)
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_castor_robust_writes_json_and_refuses_in_one_line(tmp_path, capsys):
    tol = tmp_path / "tol.toml"
    tol.write_text('[sigma]\ndistribution = "normal"\nsd = 5\n')
    out = tmp_path / "r.json"
    assert main(["robust", "--set", "sigma=60", "--tolerances", str(tol), "--speeds", "10,30", "--samples", "4",
                 "--replicates", "2", "--sobol-samples", "0", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "randomized QMC" in printed and str(out) in printed
    doc = json.loads(out.read_text())
    assert doc["speeds"] == [10.0, 30.0] and len(doc["p_unstable_ci"]) == 2 and doc["units"]["speeds"] == "m/s"
    for argv, message in ((["--samples", "0"], "--samples 0 is invalid"),
                          (["--sobol-samples", "100"], "--sobol-samples 100 is invalid: allowed 0 (none) or a power"),
                          (["--replicates", "1"], "--replicates 1 is invalid"),
                          (["--speeds", "10,300"], "300"),
                          (["--zeta-at", "nan"], "--zeta-at nan is invalid: allowed a speed [m/s]"),
                          (["--zeta-at", "200"], "--zeta-at 200 is invalid: allowed a speed [m/s]")):
        assert main(["robust", "--tolerances", str(tol), *argv, "--out", str(tmp_path / "x.json")]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "x.json").exists()


def test_the_example_tolerance_file_reads():
    """examples/tolerances.toml (docs/robustness.md's): five tolerances and a copula of two."""
    import pathlib
    from castor.spec.tolerances import read_tolerance_file
    root = pathlib.Path(__file__).resolve().parents[1]
    tol = read_tolerance_file(root / "examples" / "tolerances.toml")
    assert tol.names == ("sigma", "trail", "K_camber", "m_arm", "I_arm_z") and tol.correlated == ("m_arm", "I_arm_z")
    assert tol.tolerances[0].sd == 6.0 and tol.tolerances[1].low == 0.115


@pytest.mark.parametrize("versions, refused", [({"SALib": "1.5.1", "pandas": "3.1.2"}, True),
                                               ({"SALib": "1.5.1", "pandas": "2.3.3"}, False),
                                               ({"SALib": "1.6.0", "pandas": "3.1.2"}, False)])
def test_salib_beside_a_pandas_it_cannot_run_with_is_named_before_any_work(monkeypatch, capsys, tmp_path, versions,
                                                                          refused):
    """SALib 1.5 (numpy 1.26's) fails inside pandas 3 (pd.unique of a list): castor robust says so, with
    the remedy, in one line, instead of a traceback after the samples were computed."""
    from importlib import metadata

    from castor.analysis.robust import check_salib
    from castor.cli import main
    monkeypatch.setattr(metadata, "version", lambda name: versions[name])
    if not refused:
        check_salib()
        return
    with pytest.raises(ImportError, match=r"SALib 1\.5\.1 does not run with pandas 3\.1\.2 .*pandas<3"):
        check_salib()
    tol = tmp_path / "tol.toml"
    tol.write_text('[sigma]\ndistribution = "normal"\nsd = 5\n')
    assert main(["robust", "--tolerances", str(tol), "--speeds", "10:20:2", "--samples", "8"]) == 2
    err = capsys.readouterr().err
    assert "pandas<3" in err and "--sobol-samples 0" in err and err.count("\n") == 1


@pytest.mark.slow
def test_castor_robust_netcdf_holds_the_json_with_units_and_names(tmp_path, capsys):
    """--out r.nc (read back with xarray) holds the numbers --out r.json holds for the same seed, and every
    variable and coordinate carries units and a long_name."""
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    tol = tmp_path / "tol.toml"
    tol.write_text('[sigma]\ndistribution = "normal"\nsd = 5\n')
    common = ["robust", "--set", "sigma=60", "--tolerances", str(tol), "--speeds", "10,30", "--samples", "8",
              "--replicates", "2", "--sobol-samples", "16", "--quiet", "--out"]
    assert main([*common, str(tmp_path / "r.json")]) == 0 and main([*common, str(tmp_path / "r.nc")]) == 0
    doc = json.loads((tmp_path / "r.json").read_text())
    with xr.open_dataset(tmp_path / "r.nc", engine="h5netcdf") as ds:
        for name in ds.variables:
            assert ds[name].attrs.get("units") and ds[name].attrs.get("long_name"), name
        assert ds.v.values.tolist() == doc["speeds"] and ds.p_unstable.values.tolist() == doc["p_unstable"]
        assert ds.p_unstable_ci_high.values.tolist() == [hi for _, hi in doc["p_unstable_ci"]]
        assert float(ds.ST.sel(parameter="sigma")) == doc["sensitivity"]["indices"]["sigma"]["ST"]
