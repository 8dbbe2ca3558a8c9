"""The generated code is the output of its sources: the symbolic derivation and the variable catalogue.

The numeric module is compared with the derivation at random states, not as text: the printed
form depends on the sympy version, the numbers do not. The C terms (castor_terms.h) are held to
the numpy module by test_kernel.py, so a stale header fails there. The C layout
(castor_layout.h/.c) and the DOP853 coefficients are compared as text with what their
generators write.
"""

import numpy as np
import pytest


@pytest.mark.slow
def test_generated_module_matches_the_derivation_at_random_states():
    """Every function the derivation generates (its own table, castor.oracle.derivation.functions)
    against the symbolic expressions evaluated by sympy at random states."""
    sympy = pytest.importorskip("sympy")
    from castor.oracle import _generated as gen
    from castor.oracle import derivation
    from castor.oracle.dynamics import param_vector
    from castor.spec.parameters import Parameters

    d = derivation.Derivation()
    rng = np.random.default_rng(7)
    p = param_vector(Parameters(rake=0.3, y_G0=0.02, I_wheel_x=0.2))
    symbols = {"q": list(d.q), "qd": list(d.qd), "qdd": list(d.qdd), "w": list(d.w)}
    table = derivation.functions(d)
    assert {fn.name for fn in table} == {name for name in dir(gen) if callable(getattr(gen, name))
                                         and not name.startswith("_") and name not in ("sin", "cos", "sqrt", "tan")}
    for fn in table:
        args = [*symbols["q"], *(s for a in fn.extra for s in symbols[a]), *d.p]
        reference = sympy.lambdify(args, fn.exprs, modules="math")
        for _ in range(4):
            q = np.concatenate([rng.normal(0, 1, 3), rng.uniform(-0.6, 0.6, 2), rng.uniform(0, 6, 1)])
            values = {"q": q, "qd": rng.normal(0, 3, 6), "qdd": rng.normal(0, 30, 6),
                      "w": np.array([rng.uniform(-4, 4), rng.normal(0, 1), rng.normal(0, 3)])}
            expected = np.array(reference(*q, *(x for a in fn.extra for x in values[a]), *p), dtype=float)
            got = np.array(getattr(gen, fn.name)(q, *(values[a] for a in fn.extra), p), dtype=float)
            # same expressions, other evaluation order: rounding only
            np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10 * (1 + np.abs(expected).max()),
                                       err_msg=f"_generated.{fn.name} is stale: run "
                                               "python -m castor.oracle.derivation")


def test_the_c_layout_is_generated_from_the_current_catalogue():
    """castor_layout.h, castor_layout.c and the inputs' Python fields are what castor.native.layout writes
    from the catalogue and the schema today (python -m castor.native.layout rewrites them)."""
    from castor.native import layout
    assert layout.HEADER.read_text() == layout.header_text(), "castor_layout.h is stale: python -m castor.native.layout"
    assert layout.TABLES.read_text() == layout.tables_text(), "castor_layout.c is stale: python -m castor.native.layout"
    assert layout.PYTHON_FIELDS.read_text() == layout.python_fields_text(), \
        "castor/spec/input_fields.py is stale: python -m castor.native.layout"


def test_the_c_rules_are_generated_from_the_current_rule_table():
    """castor_rules.h and castor_rules.c are what castor.native.rule_code writes from castor.spec.rules
    today (python -m castor.native.rule_code rewrites them); no other C file holds a rule's text."""
    from castor.native import rule_code
    from castor.native.library import CSRC
    from castor.spec import rules
    assert rule_code.HEADER.read_text() == rule_code.header_text(), \
        "castor_rules.h is stale: python -m castor.native.rule_code"
    assert rule_code.SOURCE.read_text() == rule_code.source_text(), \
        "castor_rules.c is stale: python -m castor.native.rule_code"
    for path in CSRC.glob("*.c"):
        if path.name != "castor_rules.c":
            for rule in (*rules.RULES, *rules.WARNINGS):
                assert rule.allowed[:40] not in path.read_text(), (path.name, rule.name)


def test_no_positional_index_into_the_c_buffers_is_written_by_hand():
    """The C sources index parameters, inputs, outputs and the terms' parts by generated names only:
    no par[<number>], in[<number>], out[<number>], cfg[ or piece[ (the old hand-written layouts)."""
    import re
    from castor.native.layout import CSRC
    pattern = re.compile(r"\b(par|in|out|held|cfg|piece|u|sc)\[\d+\]")
    for path in sorted(CSRC.glob("*.c")):
        if path.name == "castor_layout.c":
            continue
        hits = [line.strip() for line in path.read_text().splitlines() if pattern.search(line)]
        assert not hits, (path.name, hits)


def test_the_vehicle_layout_is_generated_from_the_current_catalogue():
    """VehicleNative.fmu's vehicle_layout.h and vehicle_layout.c are what castor.native.vehicle_layout writes
    from castor.vehicle's catalogue today (python -m castor.native.vehicle_layout rewrites them); no other
    vehicle C file spells a variable's name or range."""
    import re

    from castor.native import vehicle_layout
    from castor.native.library import CSRC
    assert vehicle_layout.HEADER.read_text() == vehicle_layout.header_text(), \
        "vehicle_layout.h is stale: python -m castor.native.vehicle_layout"
    assert vehicle_layout.TABLES.read_text() == vehicle_layout.tables_text(), \
        "vehicle_layout.c is stale: python -m castor.native.vehicle_layout"
    for path in sorted(CSRC.glob("vehicle_*.c")):
        if path.name != "vehicle_layout.c":
            assert not re.search(r"1e-0?3|1e-0?6|\"m_vehicle\"", path.read_text()), path.name
