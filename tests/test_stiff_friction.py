"""Stiff steer friction is said once (issue 30, item 7): castor_sim_friction_warning.

The friction moment -M_friction tanh(delta_dot / friction_rate) has the slope M_friction /
friction_rate at delta_dot = 0; on the steer inertia it is a mode decaying at lambda [1/s], which
DOP853 (an explicit method) steps stably only with h <= 6.39 / lambda (the stability interval of its
coefficients on the negative real axis). Above 100 steps per communication step the FMUs log a
warning at initialization, and castor.simulate warns (StiffFrictionWarning) with the same text.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import castor
from castor.native.component import Status
from castor.physics.operating_point import StiffFrictionWarning
from castor.spec.presets import FIGURE_NUMBERS, GEARS, figure_presets, gear, somieski_parameters
from castor.spec.variables import PARAMETERS
from test_component import initialized

SAID = "makes the steer stiff"


def friction_warnings(log) -> list[str]:
    return [m for status, _, m in log.messages if SAID in m]


def test_dop853_stability_interval_from_its_coefficients():
    """DOP_REAL_STABILITY (generated into dop853_coefficients.h) is where |R(-x)| of DOP853's stability
    function first exceeds 1, checked here on scipy's tableau on both sides of it; the published
    interval of DOP853 on the negative real axis is about 6.4 (Hairer & Wanner, Solving ODEs I, the
    stability domain of DOP853)."""
    from scipy.integrate._ivp import dop853_coefficients as c

    from castor.native.coefficients import real_stability_limit
    x = real_stability_limit(c.A, c.B, c.N_STAGES)
    a, b = np.asarray(c.A, float)[:c.N_STAGES, :c.N_STAGES], np.asarray(c.B, float)[:c.N_STAGES]

    def amplification(z: float) -> float:
        return abs(1 + z * b @ np.linalg.solve(np.eye(c.N_STAGES) - z * a, np.ones(c.N_STAGES)))

    assert 6.3 < x < 6.5
    assert all(amplification(-z) <= 1 + 1e-12 for z in np.linspace(0, x, 500))
    assert amplification(-x - 1e-4) > 1


def test_stiff_friction_is_said_once_with_the_ratio_and_the_remedy():
    """M_friction = 1e6 N m (in range): one warning at initialization, none at the steps after it; it
    gives the ratio to the 1 ms default communication step and the remedy, whose values, taken, end
    the warning (M_friction lowered to the value it names; friction_rate raised to its value)."""
    c, log = initialized(M_friction=1e6)
    said = friction_warnings(log)
    assert len(said) == 1 and [s for s, _, m in log.messages if SAID in m] == [Status.WARNING], log.messages
    text = said[0]
    assert "integrator steps per 0.001 s" in text and "Lower M_friction to" in text and "friction_rate" in text
    c.do_step(0.0, 1e-6)
    assert len(friction_warnings(log)) == 1                  # once: not again at a step
    moment = float(re.search(r"Lower M_friction to (\S+) N m", text).group(1))
    rate = float(re.search(r"raise friction_rate to (\S+) rad/s", text).group(1))
    for fix in ({"M_friction": moment * 0.99}, {"M_friction": 1e6, "friction_rate": rate * 1.01}):
        _, fixed = initialized(**fix)
        assert not friction_warnings(fixed), (fix, fixed.messages)


def test_the_predicted_step_is_the_integrators():
    """The step the warning predicts, h = 6.39 / lambda, is the one DOP853 then takes: castor.simulate
    over 5 ms with M_friction = 1e4 and 3e4 N m counts 12 right-hand sides per step (n_rhs), and the
    steps per millisecond agree with the warning's to 5 % (the step-size control hovers at the
    stability limit, a little below it; the first steps, from the initial step's guess, add about 1 %)."""
    for M in (1e4, 3e4):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = castor.simulate(castor.Parameters(M_friction=M), t_end=0.005)
        said = [str(w.message) for w in caught if issubclass(w.category, StiffFrictionWarning)]
        assert len(said) == 1, [str(w.message) for w in caught]
        predicted = float(re.search(r": (\d+) integrator steps per 0.001 s", said[0]).group(1))
        taken = result.n_rhs / 12 / 5
        assert abs(taken / predicted - 1) < 0.05, (M, taken, predicted)


def _typed(changes: dict) -> dict:
    """Parameter values as the component's setters take them (Integer, Boolean, Real)."""
    kinds = {v.name: v.kind for v in PARAMETERS}
    cast = {"Integer": int, "Boolean": bool, "Real": float}
    return {name: cast[kinds[name]](value) for name, value in changes.items()}


def _changes(params: castor.Parameters) -> dict:
    start = {v.name: v.start for v in PARAMETERS}
    return _typed({name: value for name, value in vars(params).items() if name in start and value != start[name]})


def test_not_said_for_the_defaults_and_the_shipped_presets():
    """No warning for the defaults, each shipped gear, every curve of Figs. 6-13 and the nonlinear
    example's gear (M_friction = 30 N m, examples/nonlinear_shimmy.py): their friction, if any, is
    far from stiff."""
    cases = [{}] + [_typed(dict(gear(name)[0])) for name in GEARS]
    cases += [_changes(p) for number in FIGURE_NUMBERS for p in figure_presets(number)[2]]
    cases.append(_changes(somieski_parameters(sigma=20.0, alpha_sat=0.05, M_friction=30.0)))
    for changes in cases:
        c, log = initialized(**changes)
        assert not friction_warnings(log), (changes, friction_warnings(log))
    with warnings.catch_warnings():
        warnings.simplefilter("error", StiffFrictionWarning)
        castor.simulate(somieski_parameters(sigma=20.0, alpha_sat=0.05, M_friction=30.0), t_end=0.01)


@pytest.mark.parametrize("which", ["castor_fmu", "native_fmu"])
def test_both_fmus_log_the_components_warning(which, request):
    """Castor.fmu and CastorNative.fmu log the component's text once, as a warning, at
    fmi2ExitInitializationMode (no step is taken: it would take seconds)."""
    from castor.host.runner import CastorFMU
    with CastorFMU(request.getfixturevalue(which)) as fmu:
        f = fmu._fmu
        f.setupExperiment(None, 0.0)
        f.enterInitializationMode()
        fmu._set({"M_friction": 1e6})
        f.exitInitializationMode()
        said = [m for m in fmu.messages if SAID in m]
        f.terminate()
    assert len(said) == 1 and said[0].startswith("[warning]"), fmu.messages
    c, log = initialized(M_friction=1e6)
    assert friction_warnings(log)[0] in said[0]


def test_every_stepper_says_the_librarys_one_text():
    """The Stepper protocol's friction_warning, asked of whichever stepper castor.simulate holds: with inputs
    as functions of time (the scipy stepper over the compiled kernel) castor.simulate warns with the
    compiled stepper's text word for word (the library's castor_sim_friction_warning, called for the same
    state and step: the same DOP853 takes the same stable step); the numpy kernel, with no library to
    ask, says None (nothing to warn) rather than a text of its own. M_friction = 6e3 N m: 163 steps per
    1 ms, just above the 100 that are said, so that the run is short."""
    from castor.physics.simulation import CompiledStepper, ScipyStepper, Simulator
    from castor.spec.inputs import InputSchedule
    p = castor.Parameters(M_friction=6e3)
    compiled = Simulator(p, InputSchedule()).stepper
    assert isinstance(compiled, CompiledStepper)
    text = compiled.friction_warning(1e-3)
    assert SAID in text and "163 integrator steps per 0.001 s" in text
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        castor.simulate(p, t_end=1e-3, v=lambda t: 40.0)
    assert [str(w.message) for w in caught if issubclass(w.category, StiffFrictionWarning)] == [text]
    scipy_c = Simulator(p, InputSchedule(v=lambda t: 40.0)).stepper
    assert isinstance(scipy_c, ScipyStepper) and scipy_c.friction_warning(1e-3) == text
    numpy = Simulator(p, InputSchedule(), backend="numpy").stepper
    assert isinstance(numpy, ScipyStepper) and numpy.friction_warning(1e-3) is None
    assert Simulator(castor.Parameters(), InputSchedule(v=lambda t: 40.0)).stepper.friction_warning(1e-3) == ""
