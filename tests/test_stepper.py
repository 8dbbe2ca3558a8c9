"""The Stepper protocol is the Simulator's whole interface to its integrator: a stepper that is
neither of castor's own (a wrapper that counts its calls) drives a Simulator through communication
steps, dense outputs and every kind of output, and gives bit for bit what the stepper it wraps gives.
A Simulator that asked which stepper it holds would take another path for the wrapper and not call it.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
import pytest

import castor
from castor.physics.simulation import CompiledStepper, ScipyStepper, Simulator
from castor.spec.inputs import InputSchedule, PiecewiseInputs


class Counting:
    """A stepper that forwards every call to another and counts the calls by name."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.calls: Counter[str] = Counter()

    def __getattr__(self, name: str) -> Any:
        value = getattr(self.inner, name)
        if not callable(value):
            return value

        def call(*args: Any, **kwargs: Any) -> Any:
            self.calls[name] += 1
            return value(*args, **kwargs)
        return call


CASES = {
    # held inputs over the compiled library: the compiled stepper
    "compiled": (dict(backend="c"), PiecewiseInputs(0.0, 35.0, 0.0, 0.02, 500.0, 1.0, 0.0), CompiledStepper),
    # inputs that are functions of time: scipy's DOP853 over the numpy dynamics
    "scipy": (dict(backend="numpy"), InputSchedule(v=35.0, M_steer=lambda t: 2.0 * np.sin(30.0 * t)), ScipyStepper),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_stepper_of_its_own_drives_the_simulator(case):
    kwargs, inputs, kind = CASES[case]
    params = castor.Parameters(sigma=45.0, delta_dot_0=1.0)
    plain, wrapped = Simulator(params, inputs, **kwargs), Simulator(params, inputs, **kwargs)
    assert isinstance(plain.stepper, kind)
    wrapped.stepper = Counting(wrapped.stepper)
    for k in range(1, 21):                                  # doStep: a step and its outputs
        assert list(plain.advance_with_outputs(k * 1e-3)) == list(wrapped.advance_with_outputs(k * 1e-3)), k
    assert plain.outputs() == wrapped.outputs()
    assert plain.output_list() == wrapped.output_list()
    times = np.linspace(0.02, 0.05, 7)                      # simulate(): states on a grid, then their outputs
    states = plain.advance_many(times)
    assert np.array_equal(states, wrapped.advance_many(times))
    for a, b in zip(plain.output_rows(times, states), wrapped.output_rows(times, states)):
        assert np.array_equal(a, b)
    assert plain.t == wrapped.t == 0.05 and np.array_equal(plain.s, wrapped.s)
    expected = {"advance_with_outputs": 20, "outputs": 1, "output_list": 1, "advance_many": 1, "output_table": 1}
    assert {name: wrapped.stepper.calls[name] for name in expected} == expected
