"""DOP853's coefficients for the compiled integrator: ``csrc/dop853_coefficients.h``.

The C integrator (``csrc/dop853.c``) repeats scipy's DOP853 (the Runge-Kutta stages,
the error norm, the step-size control, the initial step, the 7th-order dense output)
with scipy's own coefficients, written into the header by ``python -m
castor.native.coefficients``. That reads scipy's coefficient table (a private module,
``scipy.integrate._ivp.dop853_coefficients``) at generation time only: nothing at run
time depends on scipy's internals. A test keeps the header equal to scipy's table
while scipy provides it.
"""

from __future__ import annotations

import math

import numpy as np

from .layout import CSRC

__all__ = ["COEFFICIENTS_HEADER", "coefficients_header_text"]

COEFFICIENTS_HEADER = CSRC / "dop853_coefficients.h"


def coefficients_header_text() -> str:
    """The C header of scipy's DOP853 coefficients (written by ``python -m castor.native.coefficients``)."""
    from scipy.integrate._ivp import dop853_coefficients as c

    def table(name: str, a: np.ndarray) -> str:
        a = np.asarray(a, dtype=float)
        if a.ndim == 1:
            body = ", ".join(repr(float(x)) for x in a)
        else:
            body = ",\n    ".join("{" + ", ".join(repr(float(x)) for x in row) + "}" for row in a)
            body = "\n    " + body + "\n"
        return f"static const double DOP_{name}{''.join(f'[{d}]' for d in a.shape)} = {{{body}}};"

    lines = ["/* DOP853 coefficients from scipy.integrate._ivp.dop853_coefficients (Hairer, Norsett",
             " * & Wanner's DOP853, as scipy uses them), written by castor.native.coefficients;",
             " * a test keeps them equal to scipy's. */",
             "#ifndef CASTOR_DOP853_COEFFICIENTS_H", "#define CASTOR_DOP853_COEFFICIENTS_H", "",
             f"#define DOP_N_STAGES {c.N_STAGES}", f"#define DOP_N_STAGES_EXTENDED {c.N_STAGES_EXTENDED}",
             f"#define DOP_INTERPOLATOR_POWER {c.INTERPOLATOR_POWER}", ""]
    lines += [table(name, getattr(c, name)) for name in ("A", "B", "C", "E3", "E5", "D")]
    lines += ["", "/* the method's stability on the negative real axis: |R(z)| <= 1 for -DOP_REAL_STABILITY <= z <= 0,",
              " * R(z) = 1 + z b^T (I - z A)^-1 1 (real_stability_limit) */",
              f"#define DOP_REAL_STABILITY {real_stability_limit(c.A, c.B, c.N_STAGES)!r}"]
    return "\n".join(lines + ["", "#endif", ""])


def real_stability_limit(A: np.ndarray, B: np.ndarray, n_stages: int) -> float:
    """The largest x with |R(-x')| <= 1 for all 0 <= x' <= x, R the stability function of the
    explicit Runge-Kutta method (A, B) of n_stages: an eigenvalue -lambda of the Jacobian is stepped
    stably while h lambda <= x. Scanned in steps of 1e-3, then bisected to 1e-12 (DOP853: 6.39)."""
    a = np.asarray(A, dtype=float)[:n_stages, :n_stages]
    b = np.asarray(B, dtype=float)[:n_stages]

    def amplification(x: float) -> float:
        return float(abs(1.0 - x * b @ np.linalg.solve(np.eye(n_stages) + x * a, np.ones(n_stages))))

    x = 0.0
    while amplification(x + 1e-3) <= 1.0:
        x += 1e-3
    low, high = x, x + 1e-3
    while high - low > 1e-12:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if amplification(middle) <= 1.0 else (low, middle)
    return math.floor(low * 1e6) / 1e6          # 6 decimals, not past the limit


def main() -> int:
    COEFFICIENTS_HEADER.write_text(coefficients_header_text())
    print(COEFFICIENTS_HEADER)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
