"""The describing function of the steer spring's freeplay: a dead band as an amplitude-dependent stiffness.

The spring ``K_steer`` with a dead band of width ``freeplay`` (docs/model.md section 9.1) gives no
moment for |delta| < a = freeplay / 2 and ``-K_steer (delta - sign(delta) a)`` beyond. Driven by
delta = A sin(wt), its moment's fundamental harmonic is that of a linear spring of stiffness
``K_steer N(A / a)``, the dead zone's describing function

    N = 1 - (2 / pi) (asin(a / A) + (a / A) sqrt(1 - (a / A)^2))   for A > a,   N = 0 for A <= a,

which rises from 0 (the oscillation inside the band: no spring) to 1 (an oscillation much larger
than the band: the spring as if it had none). The linearization about straight rolling sees the
first: a central difference of 1e-6 rad lies inside any band wider than 2e-6 rad.

By the describing-function (harmonic balance) argument a gear with freeplay can sustain a steer
oscillation of amplitude A when the linear gear with the spring ``K_steer N(A / a)`` is neutrally
stable; it is at risk of freeplay shimmy at a speed when some amplitude's equivalent gear is
unstable there. `castor robust` takes that as its verdict for a gear with freeplay: the least zeta of
the dominant mode over the equivalent stiffnesses ``K_steer g`` for g in `DF_GAINS` (each the gain
of an amplitude, `amplitude_ratio`). The verdict does not depend on the band's width (only the
cycle's amplitude scales with it), which a tolerance study of freeplay shows as zero sensitivity.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

__all__ = ["describing_function_gain", "amplitude_ratio", "DF_GAINS"]

DF_GAINS = (0.0, 0.25, 0.5, 0.75, 1.0)   # K_steer's equivalent fractions the verdict scans (A/a: 1 ... inf)


def describing_function_gain(amplitude: float | np.ndarray, freeplay: float) -> float | np.ndarray:
    """N(A / a): the equivalent stiffness of the dead-band spring over K_steer [-] for a steer oscillation
    of ``amplitude`` A [rad] and a band of width ``freeplay`` [rad] (a = freeplay / 2); 1 without freeplay."""
    A = np.asarray(amplitude, dtype=float)
    if freeplay <= 0.0:
        return np.ones_like(A) if A.ndim else 1.0
    r = np.clip(0.5 * freeplay / np.maximum(A, 1e-300), 0.0, 1.0)
    gain = 1.0 - (2.0 / math.pi) * (np.arcsin(r) + r * np.sqrt(1.0 - r * r))
    return gain if A.ndim else float(gain)


def amplitude_ratio(gain: float) -> float:
    """A / a at which N(A / a) = ``gain`` (0 <= gain < 1): 1 for 0; inf for 1."""
    if not 0.0 <= gain <= 1.0:
        raise ValueError(f"gain = {gain!r} is invalid: allowed 0 <= gain <= 1")
    if gain == 0.0:
        return 1.0
    if gain == 1.0:
        return math.inf
    return float(brentq(lambda x: float(describing_function_gain(x, 2.0)) - gain, 1.0, 1e12, xtol=1e-12))
