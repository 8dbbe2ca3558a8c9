"""The generated numeric module is the output of the current symbolic derivation."""

import pytest

sympy = pytest.importorskip("sympy")


def test_generated_module_is_current():
    from castor.physics import derivation

    d = derivation.Derivation()
    stale = "is stale: run python -m castor.physics.derivation"
    assert derivation.GENERATED.read_text() == derivation.generate(d), f"_generated.py {stale}"
    assert derivation.GENERATED_C.read_text() == derivation.generate_c(d), f"_kernel_terms.h {stale}"
