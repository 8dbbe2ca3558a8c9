"""The generated numeric module is the output of the current symbolic derivation.

Compared numerically at random states, not as text: the printed form depends on the sympy
version, the numbers do not. The C terms (_kernel_terms.h) are held to the numpy module by
test_kernel.py, so a stale header fails there.
"""

import numpy as np
import pytest

sympy = pytest.importorskip("sympy")


def test_generated_module_matches_the_derivation_at_random_states():
    from castor.physics import _generated as gen
    from castor.physics import derivation
    from castor.physics.dynamics import param_vector
    from castor.physics.parameters import Parameters

    d = derivation.Derivation()
    flat = derivation._flatten
    cases = {
        "dynamics_terms": (("qd",), flat(d.M) + flat(d.h) + flat(d.Qg) + flat(d.A) + flat(d.Adot_qd)),
        "contact_rows": ((), flat(d.A)),
        "contact_height": ((), [d.z_P]),
        "geometry": ((), flat(d.P) + flat(d.C) + flat(d.G) + flat(d.e_l) + flat(d.e_t) + flat(d.axle)
                     + flat(d.steer_axis) + flat(d.camber_axis)),
        "energy": (("qd",), [d.T, d.V]),
        "newton_euler": (("qd", "qdd"), flat(d.sum_ma) + flat(d.L_A) + flat(d.sum_m_rho) + flat(d.rho_P)),
    }
    rng = np.random.default_rng(7)
    p = param_vector(Parameters(rake=0.3, y_G0=0.02, I_wheel_x=0.2))
    symbols = {"q": list(d.q), "qd": list(d.qd), "qdd": list(d.qdd)}
    for name, (extra, exprs) in cases.items():
        args = [*symbols["q"], *(s for a in extra for s in symbols[a]), *d.p]
        reference = sympy.lambdify(args, exprs, modules="math")
        for _ in range(4):
            q = np.concatenate([rng.normal(0, 1, 3), rng.uniform(-0.6, 0.6, 2), rng.uniform(0, 6, 1)])
            values = {"q": q, "qd": rng.normal(0, 3, 6), "qdd": rng.normal(0, 30, 6)}
            expected = np.array(reference(*q, *(x for a in extra for x in values[a]), *p), dtype=float)
            got = np.array(getattr(gen, name)(q, *(values[a] for a in extra), p), dtype=float)
            # same expressions, other evaluation order: rounding only
            np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10 * (1 + np.abs(expected).max()),
                                       err_msg=f"_generated.{name} is stale: run python -m castor.physics.derivation")
