"""The generated numeric module is the output of the current symbolic derivation."""

import pytest

sympy = pytest.importorskip("sympy")


def test_generated_module_is_current():
    from castor.physics import derivation

    assert derivation.GENERATED.read_text() == derivation.generate(), (
        "castor/physics/_generated.py is stale: run python -m castor.physics.derivation")
