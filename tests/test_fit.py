"""The eq. 23 fit: recovers known signals, refuses what it cannot represent."""

import math

import numpy as np
import pytest

from castor.analysis.fit import fit_damped_sine

T = np.linspace(0.0, 1.0, 1001)
RNG = np.random.default_rng(23)


def damped(t, X=0.01, zeta=0.05, omega_s=50.0, phi=0.3):
    omega_n = omega_s / math.sqrt(1 - zeta**2)
    return X * np.exp(-zeta * omega_n * t) * np.sin(omega_s * t + phi), omega_n


@pytest.mark.parametrize("zeta", [0.07, -0.03])
def test_recovers_noisy_damped_sine_with_decaying_exponential(zeta):
    clean, omega_n = damped(T, zeta=zeta)
    signal = clean + 0.004 * np.exp(-60.0 * T) + RNG.normal(0.0, 1e-7, T.size)   # 1e-5 of the amplitude
    fit = fit_damped_sine(T, signal, window=(0.0, 1.0), transient=True)
    assert fit.ok, fit.reason
    # white noise of 1e-5 relative over 1000 samples: parameter errors ~1e-6, well inside 1e-4
    assert fit.omega_s == pytest.approx(50.0, rel=1e-4)
    assert fit.omega_n == pytest.approx(omega_n, rel=1e-4)
    assert fit.zeta == pytest.approx(zeta, rel=1e-4)
    assert fit.amplitude == pytest.approx(0.01, rel=1e-4)


def test_skipping_the_transient_window_also_recovers_the_sine():
    clean, _ = damped(T)
    fit = fit_damped_sine(T, clean + 0.004 * np.exp(-80.0 * T), window=(0.1, 1.0))
    assert fit.ok
    assert fit.omega_s == pytest.approx(50.0, rel=1e-4) and fit.zeta == pytest.approx(0.05, rel=5e-3)


def test_refuses_two_dominant_harmonics():
    a, _ = damped(T, X=0.01, omega_s=50.0)
    b, _ = damped(T, X=0.008, omega_s=23.0, zeta=0.02, phi=1.0)
    fit = fit_damped_sine(T, a + b)
    assert not fit.ok and "more than one dominant harmonic" in fit.reason
    assert math.isnan(fit.zeta)


def test_refuses_a_diverging_response():
    """Growth x2.2e4 across the window while the peak (2.2e-3 rad) stays in the small-angle range:
    only the growth rule can refuse it."""
    fast, _ = damped(T, X=1e-7, zeta=-0.2)
    assert np.abs(fast).max() < 0.1
    fit = fit_damped_sine(T, fast)
    assert not fit.ok and fit.reason.startswith("response diverges fast (amplitude x")
    assert math.isfinite(fit.misfit)            # it was fitted, then refused


def test_refuses_beyond_the_small_angle_range():
    large, _ = damped(T, X=0.5, zeta=0.05)
    fit = fit_damped_sine(T, large)
    assert not fit.ok and fit.reason.startswith("response leaves the small-angle range (max |delta| = 0.")
    assert math.isnan(fit.misfit)               # refused before any fit


def test_refuses_too_few_periods_and_bad_arrays():
    fit = fit_damped_sine(T, 0.01 * np.exp(-3 * T))
    assert not fit.ok and fit.reason.startswith("only 0 zero crossings in the window: fewer than 3")
    with pytest.raises(ValueError):
        fit_damped_sine(T[:5], T[:5])
    nan = fit_damped_sine(T, np.full_like(T, np.nan))
    assert not nan.ok and nan.reason == "response contains NaN or infinite values"
    zero = fit_damped_sine(T, np.zeros_like(T))
    assert not zero.ok and zero.reason == "response is identically zero"
    narrow = fit_damped_sine(T, damped(T)[0], window=(0.5, 0.503))
    assert not narrow.ok and narrow.reason == "fewer than 8 samples in the fit window"


def test_refuses_a_non_oscillating_tail_that_round_off_makes_cross_zero():
    """Castor.fmu at 130 m/s (sigma 30): the shimmy mode (-92 + 142i /s) dies inside the skipped 0.1 s,
    a real mode (-34 /s) is left, and round-off (1e-13) crosses zero many times at the end. A damped
    sine of ~0.2 rad/s and zeta ~ 1 fits that tail to 0.1 %: the fitted sine itself must be able to
    cross zero 3 times in the window (omega_s > 2 pi / 0.9 s = 6.98 rad/s)."""
    noise = np.random.default_rng(1).normal(0.0, 1e-13, T.size)
    tail = 3e-5 * np.exp(-92.0 * T) * np.sin(142.0 * T) - 2e-5 * np.exp(-34.0 * T) + noise
    fit = fit_damped_sine(T, tail)
    assert not fit.ok and fit.reason.startswith("no oscillation at the fitted frequency: omega_s = ")
    assert "3 needed (above 6.98 rad/s)" in fit.reason
    assert fit.misfit < 0.02                    # it did fit well: only the frequency rule refuses it


def test_frequency_band_follows_the_window_and_the_sampling():
    from castor.analysis.fit import resolvable_band
    low, high = resolvable_band(np.linspace(0.1, 1.0, 901))
    assert low == pytest.approx(2 * math.pi / 0.9, rel=1e-12)       # 3 crossings possible above it
    assert high == pytest.approx(math.pi / 2 / 1e-3, rel=1e-9)      # 4 samples per period at 1 ms
    # just inside the band: a clean sine of 2.1 half periods in the window is accepted (phased to
    # cross zero just after t = 0.1 s, it crosses 3 times) ...
    w = 2.1 * math.pi / 0.9
    slow, _ = damped(T, omega_s=w, zeta=0.01, phi=math.pi - 0.1 * w - 0.05)
    fit = fit_damped_sine(T, slow)
    assert fit.ok, fit.reason
    assert fit.omega_s == pytest.approx(2.1 * math.pi / 0.9, rel=1e-6)
    # ... and one of 3.1 samples per period (2000 rad/s at 1 ms) is refused: beyond the sampling
    fast, _ = damped(T, omega_s=2000.0, zeta=0.001)
    fit = fit_damped_sine(T, fast)
    assert not fit.ok and fit.reason.startswith("fitted frequency beyond the sampling: omega_s = 2e+03 rad/s")


@pytest.mark.slow
def test_high_speed_fit_sweep_agrees_with_the_eigenvalues_or_refuses(castor_fmu, tmp_path):
    """castor sweep --method fit at 120 ... 150 m/s (sigma 30), through the console script: the shimmy
    mode (omega_s 128.7-169.6 rad/s, zeta 0.54) is gone before the window starts. A point marked ok must
    match the linearization (1 %: the fit's own accuracy on a clean response is ~1e-4); a refused one
    must say why in the reason column."""
    import csv
    import pathlib
    import subprocess
    import sys

    import castor
    out = tmp_path / "hf.csv"
    script = pathlib.Path(sys.executable).with_name("castor")
    proc = subprocess.run([str(script), "sweep", "--param", "sigma", "--values", "30", "--speeds", "120:150:7",
                           "--method", "fit", "--workers", "1", "--fmu", str(castor_fmu), "--out", str(out),
                           "--quiet"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 7
    for row in rows:
        mode = castor.dominant_mode(castor.Parameters(sigma=30.0), float(row["v"]))
        assert 128.0 < mode.omega_s < 170.0 and 0.5 < mode.zeta < 0.6
        if row["ok"] == "True":
            assert float(row["omega_s"]) == pytest.approx(mode.omega_s, rel=1e-2), row
            assert float(row["zeta"]) == pytest.approx(mode.zeta, rel=1e-2), row
        else:
            assert row["reason"] and math.isnan(float(row["omega_s"])), row
    refused = [r for r in rows if r["ok"] == "False"]
    assert all(r["reason"].startswith("no oscillation at the fitted frequency") for r in refused), refused
    assert "7 of 7 points refused: 7 no oscillation at the fitted frequency" in proc.stdout
