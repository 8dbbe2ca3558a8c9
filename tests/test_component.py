"""The co-simulation component in process (castor.native.component): the semantics both FMUs run.

These are unit tests of the C component through its ctypes binding, without an FMU around it;
tests/test_fmu.py, test_fmi_semantics.py and test_fuzz.py run the same semantics through fmpy.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

import castor
from castor.native.component import Component, Status
from castor.native.library import component_library
from castor.spec.schema import Phase
from castor.spec.errors import ParameterError
from castor.spec.variables import CATALOGUE, by_name, range_text

VR = {v.name: i for i, v in enumerate(CATALOGUE)}


class Logged:
    def __init__(self) -> None:
        self.messages: list[tuple[int, str, str]] = []

    def __call__(self, status: int, category: str, message: str) -> None:
        self.messages.append((status, category, message))

    @property
    def last(self) -> str:
        return self.messages[-1][2]


def new(debug: bool = False) -> tuple[Component, Logged]:
    log = Logged()
    return Component(component_library(), log, debug_logging=debug), log


def initialized(**parameters) -> tuple[Component, Logged]:
    c, log = new()
    assert c.setup_experiment(0.0) == Status.OK and c.enter_initialization_mode() == Status.OK
    for name, value in parameters.items():
        kind = by_name(name).kind
        setter = {"Real": c.set_real, "Integer": c.set_integer, "Boolean": c.set_boolean}[kind]
        assert setter([VR[name]], [value]) == Status.OK, log.last
    assert c.exit_initialization_mode() == Status.OK, log.last
    return c, log


def test_a_refused_value_is_quoted_as_the_python_api_quotes_it():
    """The component and castor.Parameters refuse the same values with the same words: the value as
    Python's repr writes it, the range as castor.spec.variables.range_text does (200 random
    out-of-range values of several parameters; 200.0, 1e-05, 1e+16 and the like included)."""
    rng = random.Random(5)
    names = ["sigma", "m_arm", "R_wheel", "K_camber", "C_M_alpha", "friction_rate", "rtol"]
    values = [200.0 * 1e3, -1.0, 1e16, 2.5e-300, -0.0001, 123456789.0]
    c, log = new()
    for _ in range(200):
        name = rng.choice(names)
        var = by_name(name)
        value = rng.choice(values) if rng.random() < 0.2 else (var.high or 0.0) * (1 + rng.uniform(0.001, 3)) + 1e-3
        if var.low is not None and var.low <= value <= (var.high if var.high is not None else math.inf):
            continue
        assert c.set_real([VR[name]], [value]) == Status.ERROR
        with pytest.raises(ParameterError) as caught:
            castor.Parameters(**{name: value})
        assert f"parameter '{name}' = {value!r} is invalid: allowed {range_text(var)}" in log.last, log.last
        assert str(caught.value) in log.last


@pytest.mark.parametrize("calls,refused", [
    (["exit"], "ending initialization is illegal in state 'instantiated' (allowed in: initialization mode)"),
    (["enter", "enter"], "entering initialization is illegal in state 'initialization mode' (allowed in: "
                         "instantiated)"),
    (["step"], "a step is illegal in state 'instantiated' (allowed in: stepping)"),
    (["enter", "exit", "setup"], "setting up the experiment is illegal in state 'stepping' (allowed in: "
                                 "instantiated)"),
    (["enter", "exit", "terminate", "step"], "a step is illegal in state 'terminated'"),
    (["enter", "exit", "terminate", "terminate"], "terminating is illegal in state 'terminated' (allowed in: "
                                                  "stepping, step failed)"),
])
def test_illegal_calls_are_errors_that_name_the_call_and_the_state(calls, refused):
    """In the component's own words (a glue prefixes its standard's name of the call), with the
    phases its table allows the call in."""
    c, log = new()
    actions = {"enter": c.enter_initialization_mode, "exit": c.exit_initialization_mode,
               "setup": lambda: c.setup_experiment(0.0), "terminate": c.terminate,
               "step": lambda: c.do_step(0.0, 1e-3)}
    statuses = [actions[name]() for name in calls]
    assert statuses[-1] == Status.ERROR and all(s == Status.OK for s in statuses[:-1])
    assert refused in log.last, log.last


def test_a_refused_set_changes_nothing():
    """fmi2SetReal([v, F_load], [30, nan]): refused as a whole, v keeps its value."""
    c, log = initialized()
    assert c.set_real([VR["v"], VR["F_load"]], [30.0, math.nan]) == Status.ERROR
    assert "'F_load'" in log.last
    assert c.get_real([VR["v"], VR["F_load"]]) == (Status.OK, [40.0, 0.0])


def test_init_mode_outputs_are_the_initial_state_of_the_values_set():
    """Outputs read in initialization mode equal castor.Simulator's initial outputs for the same
    parameters (the same C code: equal bit for bit)."""
    c, log = new()
    c.setup_experiment(0.0)
    c.enter_initialization_mode()
    c.set_real([VR["delta_dot_0"], VR["rake"], VR["F_load"]], [2.0, 0.3, 900.0])
    status, values = c.get_real([VR["F_A_y"], VR["energy"], VR["psi_dot"]])
    from castor.spec.inputs import PiecewiseInputs
    reference = castor.Simulator(castor.Parameters(delta_dot_0=2.0, rake=0.3),
                                 PiecewiseInputs(0.0, 40.0, 0.0, 0.0, 900.0, 0.0)).outputs()
    assert status == Status.OK and values == [reference["F_A_y"], reference["energy"], reference["psi_dot"]]


def test_the_step_time_must_be_the_models_within_a_few_ulps():
    """A doStep 2 ns off is refused (fmi2Error) and changes nothing: the next step at the right time
    gives what an instance that never saw the wrong call gives. A step 0.9 ms late at t = 1e6 s is
    refused too (16 ulps of t is 3.7e-9 s there)."""
    a, log = initialized()
    b, _ = initialized()
    for k in range(10):
        a.do_step(k * 1e-3, 1e-3)
        b.do_step(k * 1e-3, 1e-3)
    t = a.last_successful_time
    assert a.do_step(t + 2e-9, 1e-3) == Status.ERROR and "but the model is at" in log.last
    assert a.phase == Phase.STEPPING
    assert a.do_step(t, 1e-3) == Status.OK and b.do_step(t, 1e-3) == Status.OK
    assert a.get_real([VR["delta"]]) == b.get_real([VR["delta"]])
    late, log = new()
    late.setup_experiment(1e6)
    late.enter_initialization_mode()
    late.exit_initialization_mode()
    assert late.do_step(1e6 + 9e-4, 1e-3) == Status.ERROR and "but the model is at" in log.last


def test_a_discarded_step_leaves_the_model_at_its_last_good_time():
    """Divergence: fmi2Discard with the reason, the time and state those before the step, further
    steps refused until a saved state is restored; the restored instance runs on."""
    c, log = initialized(sigma=0.0, delta_dot_0=2.0)
    c.set_real([VR["v"]], [20.0])
    t, saved, status = 0.0, None, Status.OK
    while status == Status.OK and t < 10.0:
        if saved is None and t > 0.05:
            saved, at = c.save_state()[1], t
        status = c.do_step(t, 1e-2)
        if status == Status.OK:
            t += 1e-2
    assert status == Status.DISCARD and "diverged" in log.last and log.messages[-1][1] == "logStatusDiscard"
    assert c.phase == Phase.STEP_FAILED and c.last_successful_time == pytest.approx(t, abs=1e-12)
    assert c.do_step(t, 1e-2) == Status.ERROR
    assert c.restore_state(saved) == Status.OK and c.do_step(at, 1e-2) == Status.OK


def test_restored_states_continue_bit_for_bit_and_refused_ones_change_nothing():
    c, log = initialized(tyre=1, M_friction=1.0, K_steer=300.0, rigid_lateral=False)
    times = [k * 1e-3 for k in range(400)]
    for t in times[:200]:
        c.do_step(t, 1e-3)
    _, blob = c.save_state()
    for t in times[200:]:
        c.do_step(t, 1e-3)
    first = c.get_real([VR["delta"], VR["y_tyre"], VR["F_A_y"]])
    assert c.restore_state(blob[:-1]) == Status.ERROR and "truncated" in log.last
    assert c.get_real([VR["delta"], VR["y_tyre"], VR["F_A_y"]]) == first      # untouched
    assert c.restore_state(blob) == Status.OK
    for t in times[200:]:
        c.do_step(t, 1e-3)
    assert c.get_real([VR["delta"], VR["y_tyre"], VR["F_A_y"]]) == first


def test_the_geometry_refusal_blames_the_parameter_the_master_set():
    """A hinge below the ground, h_arm set to its default and trail and rake changed: the message
    names a changed one (trail), not h_arm, in the words of castor.Parameters."""
    c, log = new()
    c.setup_experiment(0.0)
    c.enter_initialization_mode()
    c.set_real([VR["rake"], VR["trail"], VR["h_arm"]], [1.5, -9.0, 0.67])
    assert c.exit_initialization_mode() == Status.ERROR
    with pytest.raises(ParameterError) as caught:
        castor.Parameters(rake=1.5, trail=-9.0)
    assert log.last == str(caught.value)
    assert c.phase == Phase.ERROR
    assert c.reset() == Status.OK and c.phase == Phase.INSTANTIATED


def test_every_message_is_plain_text_for_the_fmi_layers_to_escape():
    """The component's messages hold no format directive except what it prints itself: a '%' only
    appears where the text quotes one (none of its own messages does)."""
    c, log = new(debug=True)
    c.setup_experiment(0.0)
    c.enter_initialization_mode()
    c.set_real([VR["sigma"]], [-1.0])
    c.set_boolean([VR["delta"]], [True])
    c.exit_initialization_mode()
    for t in np.arange(0.0, 0.01, 1e-3):
        c.do_step(float(t), 1e-3)
    assert log.messages and not any("%" in m for _, _, m in log.messages)


@pytest.mark.parametrize("parameters", [{}, {"tyre": 1}, {"rigid_lateral": False}, {"rigid_camber": True, "tyre": 1},
                                        {"trail": 0.005, "rake": 0.3}])
def test_states_after_the_largest_input_jumps_are_accepted(parameters):
    """The impulse bound of a restored state (castor_state.c, impulse_bound) refuses no state a run
    reaches: the support reversed sideways, stopped and sped up to the ends of the input ranges, turned
    by pi and its yaw rate reversed, at several steer angles, several jumps between two steps (which add
    up) and the impulse then held by the next step. Every such state saves and restores (fmi2OK), and
    the impulses are of the momentum's size (|J| > 1 N s: a bound of 0 would refuse them)."""
    rng = random.Random(30)
    jumps = [{"v": 150.0, "vy_support": 100.0}, {"v": 0.0, "vy_support": -100.0, "r_support": 10.0},
             {"v": 150.0, "psi_support": math.pi, "r_support": -10.0}, {"vy_support": 100.0, "ay_support": 1e4}]
    largest = 0.0
    for delta_0 in (-1.0, 0.0, 0.6):
        c, log = initialized(delta_0=delta_0, **parameters)
        t = 0.0
        for jump in rng.sample(jumps, len(jumps)):
            assert c.set_real([VR[n] for n in jump], list(jump.values())) == Status.OK, log.last
            c.get_real([VR["delta"]])                         # applies the jump now: a pending impulse
            status, blob = c.save_state()
            assert status == Status.OK and c.restore_state(blob) == Status.OK, log.last
            if c.do_step(t, 1e-4) != Status.OK:               # the step holds the impulse
                break
            t += 1e-4
            _, J = c.get_real([VR["J_A_x"], VR["J_A_y"]])
            largest = max(largest, math.hypot(*J))
            status, blob = c.save_state()
            assert status == Status.OK and c.restore_state(blob) == Status.OK, (parameters, delta_0, J, log.last)
    assert largest > 1.0


def test_the_library_is_declared_once_from_one_table():
    """Every function the C headers export (CASTOR_API) has one row in castor.native.component.SIGNATURES,
    with as many argument types as its C prototype has parameters, the table names no other; and no other
    module of castor (nor the slaves) declares a library function (ctypes argtypes or restype)."""
    import pathlib
    import re

    from castor.native.component import SIGNATURES
    from castor.native.library import CSRC
    prototypes = {}
    for header in CSRC.glob("castor_*.h"):
        text = re.sub(r"/\*.*?\*/", "", header.read_text(), flags=re.S)
        for name, arguments in re.findall(r"CASTOR_API[^;(]*?\b(castor_\w+)\s*\(([^)]*)\)\s*;", text):
            arguments = arguments.strip()
            prototypes[name] = 0 if arguments in ("", "void") else arguments.count(",") + 1
    assert len(prototypes) > 40
    assert set(SIGNATURES) == set(prototypes), set(SIGNATURES) ^ set(prototypes)
    for name, (argtypes, _) in SIGNATURES.items():
        assert len(argtypes) == prototypes[name], name
    root = pathlib.Path(castor.__file__).parent
    for path in [*root.rglob("*.py"), *root.parents[1].joinpath("fmu_src").glob("*.py")]:
        if path.name != "component.py" or path.parent.name != "native":
            assert not re.search(r"\.(argtypes|restype)\s*=", path.read_text()), path


@pytest.mark.parametrize("changes", [
    dict(rigid_camber=True), dict(rigid_camber=True, tyre=1, psi_0=0.02), dict(rake=1.5, trail=-9.0),
    dict(h_arm=0.1, rake=1.2, trail=-3.0), dict(R_wheel=0.01, rake=-1.4, trail=5.0, h_arm=0.0),
])
def test_the_component_and_parameters_refuse_a_combination_in_the_same_words(changes):
    """Each rule of castor.spec.rules, broken: castor.Parameters (the table evaluated in Python) and the
    component (the table generated into C) name the same parameter, with the same text and numbers, but
    for the value itself, which each writes its own way (True / true)."""
    with pytest.raises(ParameterError) as caught:
        castor.Parameters(**changes)
    c, log = new()
    c.setup_experiment(0.0)
    c.enter_initialization_mode()
    for name, value in changes.items():
        kind = by_name(name).kind
        setter = {"Real": c.set_real, "Integer": c.set_integer, "Boolean": c.set_boolean}[kind]
        assert setter([VR[name]], [value]) == Status.OK, log.last
    assert c.exit_initialization_mode() == Status.ERROR
    error = caught.value
    assert log.last.startswith(f"parameter '{error.name}' = "), (log.last, str(error))
    assert log.last.endswith(f" is invalid: allowed {error.allowed}"), (log.last, str(error))


def test_the_inertia_warning_is_said_alike_by_parameters_and_the_component():
    """The paper's Fig. 8 inertias (I_wheel_y = 0.7 > 0.19 + 0.19): one InertiaWarning in Python, one
    logged warning at initialization, the same text (castor.spec.rules.WARNINGS)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        castor.Parameters(I_wheel_y=0.7)
    said = [str(w.message) for w in caught if "triangle" in str(w.message)]
    c, log = initialized(I_wheel_y=0.7)
    logged = [m for status, _, m in log.messages if status == Status.WARNING]
    assert len(said) == 1 and logged == said, (said, logged)
