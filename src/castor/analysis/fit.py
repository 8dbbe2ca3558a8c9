"""The paper's fit method (eq. 23-24): a damped sine fitted to the steer response.

    delta(t) = X exp(-zeta omega_n t) sin(omega_s t + phi)   (+ B exp(-lambda t))
    omega_n = sqrt(omega_s^2 + (zeta omega_n)^2)

The estimator picks its own initial guess (zero crossings, then linear least
squares for amplitude and phase), fits on a window that skips the initial
fast transient (or models it with the optional exponential term), and gives
a verdict: a fit is refused, with its reason, when the window holds too few
periods (of the response, or of a sine at the fitted frequency: a response
that died out early leaves a non-oscillating tail that a near-zero
frequency fits well), when the fitted frequency is beyond what the samples
resolve, when the response leaves the small-angle range or diverges fast,
or when the residual holds another dominant harmonic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

__all__ = ["FitResult", "fit_damped_sine", "SMALL_ANGLE", "MAX_MISFIT", "MAX_GROWTH", "MIN_HALF_PERIODS",
           "MIN_SAMPLES_PER_PERIOD", "resolvable_band"]

SMALL_ANGLE = 0.1     # rad; beyond this the linear eq. 23 is not a valid model of the response
MAX_MISFIT = 0.02     # normalized RMS misfit above which a single damped sine does not fit
MAX_GROWTH = 100.0    # amplitude growth across the window above which the response diverges fast
MIN_HALF_PERIODS = 3  # zero crossings needed in the window (of the response and of the fitted sine)
MIN_SAMPLES_PER_PERIOD = 4   # samples per period of the fitted sine (2 is Nyquist): a faster one may be aliased


@dataclass(frozen=True)
class FitResult:
    """Outcome of a fit; ``ok`` False means refused (then ``reason`` says why)."""

    omega_s: float      # damped natural frequency [rad/s]
    zeta: float         # damping ratio [-]
    omega_n: float      # natural frequency [rad/s]
    amplitude: float    # X [rad]
    phase: float        # phi [rad]
    misfit: float       # RMS residual / RMS signal in the window [-]
    ok: bool
    reason: str = ""

    def __post_init__(self) -> None:
        # plain Python numbers (a repr without np.float64), and no -0.0 for zeta
        for name in ("omega_s", "omega_n", "amplitude", "phase", "misfit"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "zeta", float(self.zeta) + 0.0)
        object.__setattr__(self, "ok", bool(self.ok))

    def model(self, t: np.ndarray) -> np.ndarray:
        """The fitted damped sine at times t [s] (without the transient term)."""
        decay = self.zeta * self.omega_n
        return self.amplitude * np.exp(-decay * t) * np.sin(self.omega_s * t + self.phase)


def _refused(reason: str, misfit: float = math.nan) -> FitResult:
    nan = math.nan
    return FitResult(nan, nan, nan, nan, nan, misfit, False, reason)


def _zero_crossing_frequency(t: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    sign = np.signbit(y)
    idx = np.nonzero(sign[1:] != sign[:-1])[0]
    if len(idx) < 2:
        return math.nan, len(idx)
    tc = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    return math.pi / float(np.mean(np.diff(tc))), len(idx)


def resolvable_band(t: np.ndarray) -> tuple[float, float]:
    """(lowest, highest) damped frequency [rad/s] that samples at times t [s] can identify.

    Lowest: a sine that can cross zero MIN_HALF_PERIODS times over the span, at some phase:
    omega span / pi > MIN_HALF_PERIODS - 1, the frequency the zero-crossing rule on the data allows.
    Highest: MIN_SAMPLES_PER_PERIOD samples per period at the median spacing
    (Nyquist is 2 samples per period, where frequency and damping are no longer identifiable).
    """
    span = float(t[-1] - t[0])
    dt = float(np.median(np.diff(t)))
    return (MIN_HALF_PERIODS - 1) * math.pi / span, 2 * math.pi / (MIN_SAMPLES_PER_PERIOD * dt)


def _linear_amplitude(t: np.ndarray, y: np.ndarray, decay: float, omega: float) -> tuple[float, float]:
    env = np.exp(-decay * t)
    basis = np.column_stack((env * np.sin(omega * t), env * np.cos(omega * t)))
    (a, b), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return math.hypot(a, b), math.atan2(b, a)


def fit_damped_sine(t: np.ndarray, y: np.ndarray, window: tuple[float, float] | None = (0.1, math.inf),
                    transient: bool = False) -> FitResult:
    """Fit eq. 23 to a response y(t).

    Args:
        t: times [s], increasing. y: steer angle [rad].
        window: (start, end) [s] of the fitted part; the default skips the first
            0.1 s, where a fast real mode dominates the castor's response.
        transient: add a decaying exponential B exp(-lambda t) to the model.

    Returns:
        FitResult; check ``ok`` before using the numbers.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or len(t) < 8:
        raise ValueError("t and y must be 1-D arrays of the same length, at least 8 samples")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        return _refused("response contains NaN or infinite values")
    if window is not None:
        keep = (t >= window[0]) & (t <= window[1])
        t, y = t[keep], y[keep]
    if len(t) < 8:
        return _refused("fewer than 8 samples in the fit window")
    peak = float(np.max(np.abs(y)))
    if peak == 0.0:
        return _refused("response is identically zero")
    if peak > SMALL_ANGLE:
        return _refused(f"response leaves the small-angle range (max |delta| = {peak:.3g} rad > "
                        f"{SMALL_ANGLE} rad): diverging or too large for eq. 23")

    omega0, n_cross = _zero_crossing_frequency(t, y)
    if n_cross < MIN_HALF_PERIODS or not math.isfinite(omega0):
        return _refused(f"only {n_cross} zero crossings in the window: fewer than "
                        f"{MIN_HALF_PERIODS} needed")
    # decay guess from the envelope of the first and last half of the window
    half = len(t) // 2
    a1, a2 = np.max(np.abs(y[:half])), np.max(np.abs(y[half:]))
    decay0 = math.log(a1 / a2) / (t[half] - t[0]) if a1 > 0 and a2 > 0 else 0.0
    t_ref = t[0]
    tt = t - t_ref
    X0, phi0 = _linear_amplitude(tt, y, decay0, omega0)
    scale = peak

    def model(p: np.ndarray) -> np.ndarray:
        X, decay, omega, phi = p[:4]
        out = X * np.exp(-decay * tt) * np.sin(omega * tt + phi)
        if transient:
            out = out + p[4] * np.exp(-p[5] * tt)
        return out

    p0 = [X0, decay0, omega0, phi0] + ([0.0, 5.0 * abs(omega0)] if transient else [])
    sol = least_squares(lambda p: (model(p) - y) / scale, p0, method="lm", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15, max_nfev=2000)
    X, decay, omega, phi = sol.x[:4]
    if X < 0:
        X, phi = -X, phi + math.pi
    omega = abs(omega)
    residual = y - model(sol.x)
    misfit = float(np.sqrt(np.mean(residual**2) / np.mean(y**2)))
    # The data's zero crossings may be round-off around a decayed tail: the fitted sine itself
    # must cross zero often enough in the window, and be slow enough for the samples.
    low, high = resolvable_band(t)
    if omega <= low:
        most = math.ceil(omega * (tt[-1] - tt[0]) / math.pi)
        return _refused(f"no oscillation at the fitted frequency: omega_s = {omega:.3g} rad/s crosses zero at "
                        f"most {most} times in [{t[0]:.3g}, {t[-1]:.3g}] s, {MIN_HALF_PERIODS} needed (above "
                        f"{low:.3g} rad/s): the oscillation died out and the fit follows a non-oscillating tail",
                        misfit)
    if omega > high:
        return _refused(f"fitted frequency beyond the sampling: omega_s = {omega:.3g} rad/s > {high:.3g} "
                        f"rad/s ({MIN_SAMPLES_PER_PERIOD} samples per period)", misfit)
    growth = math.exp(-decay * (tt[-1] - tt[0]))
    if growth > MAX_GROWTH:
        return _refused(f"response diverges fast (amplitude x{growth:.3g} across the window)", misfit)
    if misfit > MAX_MISFIT:
        spectrum = np.abs(np.fft.rfft(residual * np.hanning(len(residual))))
        freqs = 2 * math.pi * np.fft.rfftfreq(len(residual), d=float(np.mean(np.diff(t))))
        second = freqs[int(np.argmax(spectrum[1:])) + 1]
        return _refused(f"more than one dominant harmonic: normalized misfit {misfit:.3g} > "
                        f"{MAX_MISFIT}, residual peaks at {second:.4g} rad/s", misfit)
    omega_n = math.hypot(omega, decay)
    # phase referred to t = 0 (eq. 23 is written from the start of the response)
    X_t0 = X * math.exp(decay * t_ref)
    phi_t0 = (phi - omega * t_ref + math.pi) % (2 * math.pi) - math.pi
    return FitResult(omega, decay / omega_n, omega_n, X_t0, phi_t0, misfit, True)
