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
