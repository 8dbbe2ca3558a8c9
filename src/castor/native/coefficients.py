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
    return "\n".join(lines + ["", "#endif", ""])


def main() -> int:
    COEFFICIENTS_HEADER.write_text(coefficients_header_text())
    print(COEFFICIENTS_HEADER)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
