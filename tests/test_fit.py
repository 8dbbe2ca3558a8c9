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
    fast, _ = damped(T, X=1e-4, zeta=-0.2)              # x e^{10} over the window
    fit = fit_damped_sine(T, fast)
    assert not fit.ok and "diverg" in fit.reason
    large, _ = damped(T, X=0.5, zeta=0.05)              # beyond the small-angle range
    fit = fit_damped_sine(T, large)
    assert not fit.ok and "small-angle" in fit.reason


def test_refuses_too_few_periods_and_bad_arrays():
    fit = fit_damped_sine(T, 0.01 * np.exp(-3 * T))
    assert not fit.ok and "zero crossings" in fit.reason
    with pytest.raises(ValueError):
        fit_damped_sine(T[:5], T[:5])
    assert not fit_damped_sine(T, np.full_like(T, np.nan)).ok
