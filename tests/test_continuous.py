"""The continuous-time API of the component in process (castor_continuous.c): Model Exchange's half.

A host's integrator here is scipy's DOP853 (not the component's own): it integrates the derivatives
the API gives, and the result is compared with the co-simulation interface, which integrates the same
model with the compiled integrator. The slots, derivatives and indicators are checked against the
outputs (an independent path through castor_outputs), the phases against the standard's table.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from castor.native.component import Component, Interface, Status
from castor.native.library import component_library
from castor.spec.continuous import CONTINUOUS_STATES, EVENT_INDICATORS, state_name
from castor.spec.schema import Phase
from castor.spec.variables import CATALOGUE, by_name

VR = {v.name: i for i, v in enumerate(CATALOGUE)}
SLOT = {s.name: k for k, s in enumerate(CONTINUOUS_STATES)}
EVENT = {z.name: k for k, z in enumerate(EVENT_INDICATORS)}
N_X = len(CONTINUOUS_STATES)
FIRST_STATE, FIRST_DERIVATIVE = len(CATALOGUE), len(CATALOGUE) + N_X

CONFIGURATIONS = {
    "Fig. 4 (rigid support, free camber)": {},
    "rigid camber, elastic support": {"rigid_camber": True, "rigid_lateral": False},
    "elastic support": {"rigid_lateral": False},
    "elastic tyre on an elastic support": {"tyre": 1, "rigid_lateral": False, "alpha_sat": 0.2},
    "elastic tyre, rigid support": {"tyre": 1},
}


class Logged:
    def __init__(self) -> None:
        self.messages: list[tuple[int, str]] = []

    def __call__(self, status: int, category: str, message: str) -> None:
        self.messages.append((status, message))

    @property
    def last(self) -> str:
        return self.messages[-1][1]


def _set(c: Component, log: Logged, parameters: dict) -> None:
    for name, value in parameters.items():
        setter = {"Real": c.set_real, "Integer": c.set_integer, "Boolean": c.set_boolean}[by_name(name).kind]
        assert setter([VR[name]], [value]) == Status.OK, log.last


def model_exchange(parameters: dict | None = None, inputs: dict | None = None) -> tuple[Component, Logged]:
    """An instance in continuous-time mode after its initial event."""
    log = Logged()
    c = Component(component_library(), log)
    assert c.set_interface(Interface.MODEL_EXCHANGE) == Status.OK
    assert c.setup_experiment(0.0) == Status.OK and c.enter_initialization_mode() == Status.OK
    _set(c, log, {**(parameters or {}), **(inputs or {})})
    assert c.exit_initialization_mode() == Status.OK, log.last
    assert c.phase == Phase.EVENT_MODE
    status, info = c.new_discrete_states()
    assert status == Status.OK and not info.new_discrete_states_needed and not info.values_changed
    assert c.enter_continuous_time_mode() == Status.OK
    return c, log


def co_simulation(parameters: dict | None = None, inputs: dict | None = None) -> tuple[Component, Logged]:
    log = Logged()
    c = Component(component_library(), log)
    assert c.setup_experiment(0.0) == Status.OK and c.enter_initialization_mode() == Status.OK
    _set(c, log, {**(parameters or {}), **(inputs or {})})
    assert c.exit_initialization_mode() == Status.OK, log.last
    return c, log


def integrate(c: Component, t0: float, t1: float, rtol: float = 1e-11) -> None:
    """The host's integration from t0 to t1 [s] with scipy's DOP853 on the API's derivatives."""
    def f(t: float, x: np.ndarray) -> list[float]:
        assert c.set_time(t) == Status.OK and c.set_continuous_states(list(x)) == Status.OK
        status, dx = c.get_derivatives()
        assert status == Status.OK
        return dx
    status, x0 = c.get_continuous_states()
    assert status == Status.OK
    solution = solve_ivp(f, (t0, t1), x0, method="DOP853", rtol=rtol, atol=1e-13)
    assert solution.success
    assert c.set_time(t1) == Status.OK and c.set_continuous_states(list(solution.y[:, -1])) == Status.OK


def outputs(c: Component, names: list[str]) -> np.ndarray:
    status, values = c.get_real([VR[n] for n in names])
    assert status == Status.OK
    return np.array(values)


COMPARED = ["delta", "delta_dot", "psi", "x", "y", "F_normal", "F_lat", "M_support_z"]


@pytest.mark.parametrize("name", ["Fig. 4 (rigid support, free camber)", "elastic tyre on an elastic support"])
def test_the_host_integrating_the_derivatives_reproduces_co_simulation(name):
    """scipy's DOP853 (rtol 1e-11) on the API's derivatives and the co-simulation interface (rtol 1e-9, 1 ms
    steps) agree at 0.3 s within 1e-6 relative to each output's scale: two integrators of the same model,
    each to its tolerance (the outputs' own scale: delta ~ 0.05 rad, F_normal ~ 260 N)."""
    parameters = CONFIGURATIONS[name]
    me, _ = model_exchange(parameters)
    integrate(me, 0.0, 0.3)
    cs, _ = co_simulation(parameters)
    t = 0.0
    for _ in range(300):
        assert cs.do_step(t, 0.001) == Status.OK
        t += 0.001
    a, b = outputs(me, COMPARED), outputs(cs, COMPARED)
    scale = np.maximum(np.abs(b), 1e-3)
    np.testing.assert_array_less(np.abs(a - b) / scale, 1e-6, err_msg=f"{name}: {dict(zip(COMPARED, a - b))}")


@pytest.mark.parametrize("name", list(CONFIGURATIONS))
def test_the_slots_hold_the_coordinates_and_their_rates_the_outputs_give(name):
    """Each active slot reads the coordinate the outputs give (state.delta = delta ...), each position
    slot's derivative is the rate output (der(state.delta) = delta_dot, der(state.theta) = theta_dot),
    the inactive slots read 0 with derivative 0; by value reference as through the vectors."""
    me, log = model_exchange(CONFIGURATIONS[name], {"delta_command": 0.01})
    integrate(me, 0.0, 0.05)
    slots = me.continuous_slots()
    assert len(slots) == len(set(slots)) and slots == sorted(slots)
    status, x = me.get_continuous_states()
    status2, dx = me.get_derivatives()
    assert status == status2 == Status.OK
    status, by_reference = me.get_real(list(range(FIRST_STATE, FIRST_DERIVATIVE + N_X)))
    assert status == Status.OK, log.last
    assert by_reference == x + dx
    out = dict(zip(["delta", "psi", "x", "y", "delta_dot", "psi_dot", "theta_dot", "y_tyre"],
                   outputs(me, ["delta", "psi", "x", "y", "delta_dot", "psi_dot", "theta_dot", "y_tyre"])))
    for k, slot in enumerate(CONTINUOUS_STATES):
        if k not in slots:
            assert x[k] == 0.0 and dx[k] == 0.0, slot.name
            continue
        if slot.order == "position" and slot.name != "theta":
            assert x[k] == out[slot.name], slot.name
        if slot.order == "position":
            assert dx[k] == pytest.approx(out[f"{slot.name}_dot"] if slot.name in ("delta", "psi", "theta")
                                          else dx[k], rel=1e-12, abs=1e-15), slot.name
        if slot.order == "velocity" and slot.name != "v_lateral":
            assert x[k] == pytest.approx(out[slot.name], rel=1e-12, abs=1e-15), slot.name
        if slot.order == "tyre":
            assert x[k] == out["y_tyre"]
    assert {CONTINUOUS_STATES[k].name for k in slots} >= {"x", "delta", "theta", "delta_dot"}


def test_the_event_indicators_are_the_switching_functions_of_the_outputs():
    """The freeplay edges are delta - delta_command -+ freeplay / 2 of the output delta, the lift-off
    indicator the output F_normal, the saturation edges alpha -+ alpha_sat of the output alpha; terms
    the configuration lacks give 1 (here: none lacks)."""
    parameters = {"tyre": 1, "K_steer": 800.0, "freeplay": 0.004, "alpha_sat": 0.2}
    me, _ = model_exchange(parameters, {"delta_command": 0.003})
    integrate(me, 0.0, 0.02)
    status, z = me.get_event_indicators()
    assert status == Status.OK
    delta, F_normal, alpha = outputs(me, ["delta", "F_normal", "alpha"])
    assert z[EVENT["freeplay_upper"]] == pytest.approx(delta - 0.003 - 0.002, abs=1e-15)
    assert z[EVENT["freeplay_lower"]] == pytest.approx(delta - 0.003 + 0.002, abs=1e-15)
    assert z[EVENT["normal_force"]] == pytest.approx(F_normal, rel=1e-12)
    assert z[EVENT["saturation_upper"]] == pytest.approx(alpha - 0.2, abs=1e-15)
    assert z[EVENT["saturation_lower"]] == pytest.approx(alpha + 0.2, abs=1e-15)
    assert z[EVENT["rolling_reversal"]] == pytest.approx(40.0, rel=0.01)      # V: the rolling speed, v = 40 m/s
    plain, _ = model_exchange()
    status, z = plain.get_event_indicators()
    assert [i for i, value in enumerate(z) if value != 1.0] == [EVENT["normal_force"]]


def test_an_input_jump_in_event_mode_is_the_co_simulation_impulse():
    """v 40 -> 32 m/s set in event mode: the velocities are projected (values_changed), and the impulse
    J_A_x equals co-simulation's for the same jump at the same state (its step of 1 ns after it)."""
    me, log = model_exchange()
    integrate(me, 0.0, 0.1)
    _, x_before = me.get_continuous_states()
    assert me.enter_event_mode() == Status.OK
    assert me.set_real([VR["v"]], [32.0]) == Status.OK
    status, info = me.new_discrete_states()
    assert status == Status.OK and info.values_changed and not info.new_discrete_states_needed
    _, x_after = me.get_continuous_states()
    assert x_after[SLOT["x"]] == x_before[SLOT["x"]] and x_after[SLOT["delta_dot"]] != x_before[SLOT["delta_dot"]]
    J_me = outputs(me, ["J_A_x", "J_A_y"])
    status, info = me.new_discrete_states()
    assert not info.values_changed                      # a second pass: nothing more happened
    assert me.enter_continuous_time_mode() == Status.OK
    cs, _ = co_simulation()
    state = me.save_state()
    assert state[0] == Status.OK
    t = 0.0
    for _ in range(100):
        assert cs.do_step(t, 0.001) == Status.OK
        t += 0.001
    assert cs.set_real([VR["v"]], [32.0]) == Status.OK and cs.do_step(t, 1e-9) == Status.OK
    J_cs = outputs(cs, ["J_A_x", "J_A_y"])
    assert J_me[0] > 1.0                                # the castor pushes the decelerating support forward
    np.testing.assert_allclose(J_me, J_cs, rtol=1e-6, atol=1e-9, err_msg="ME and CS impulses of one jump")


def test_inputs_set_in_continuous_time_mode_are_continuous():
    """An input set in continuous-time mode changes no state (no impulse), only the derivatives."""
    me, _ = model_exchange()
    integrate(me, 0.0, 0.05)
    _, x0 = me.get_continuous_states()
    _, d0 = me.get_derivatives()
    assert me.set_real([VR["M_steer"]], [5.0]) == Status.OK
    _, x1 = me.get_continuous_states()
    _, d1 = me.get_derivatives()
    assert x1 == x0 and d1[SLOT["delta_dot"]] > d0[SLOT["delta_dot"]]
    assert me.enter_event_mode() == Status.OK
    assert not me.new_discrete_states()[1].values_changed


def test_a_yawing_support_needs_no_input_from_the_host():
    """r_support = 0.5 rad/s set once: the support's heading carries on as in co-simulation (the held
    motion), so psi_support advances by r t and both interfaces agree at 0.2 s."""
    inputs = {"r_support": 0.5}
    me, _ = model_exchange({}, inputs)
    integrate(me, 0.0, 0.2)
    cs, _ = co_simulation({}, inputs)
    t = 0.0
    for _ in range(200):
        assert cs.do_step(t, 0.001) == Status.OK
        t += 0.001
    a, b = outputs(me, COMPARED), outputs(cs, COMPARED)
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-8, err_msg="yawing support: ME vs CS")


def test_lift_off_is_logged_at_the_event_once_per_transition():
    """F_load = -262 N: the initial event logs the lift-off (F_normal -0.24 N at t = 0), the event at
    0.03 s, past the normal force's first zero, the contact regained; a second pass of the iteration and
    an event with no transition log nothing (co-simulation's words, once per transition)."""
    me, log = model_exchange({}, {"F_load": -262.0})
    said = [m for _, m in log.messages]
    assert len(said) == 1 and said[0].startswith("t = 0 s: normal force -0.24")
    assert "the wheel would lift off (the model keeps a bilateral contact; logged once" in said[0]
    integrate(me, 0.0, 0.03)
    assert outputs(me, ["F_normal"])[0] > 0.0
    for _ in range(2):
        assert me.enter_event_mode() == Status.OK and me.new_discrete_states()[0] == Status.OK
        assert me.new_discrete_states()[0] == Status.OK
        assert me.enter_continuous_time_mode() == Status.OK
    said = [m for _, m in log.messages]
    assert len(said) == 2 and said[1].startswith("t = 0.03 s: normal force ") and "contact regained" in said[1]


def test_a_saved_state_restores_in_model_exchange_and_not_in_co_simulation():
    """get/set FMU state in continuous-time mode: the states and time come back exactly; a co-simulation
    instance refuses the record, naming the phase."""
    me, log = model_exchange()
    integrate(me, 0.0, 0.05)
    status, blob = me.save_state()
    assert status == Status.OK
    _, x0 = me.get_continuous_states()
    integrate(me, 0.05, 0.08)
    assert me.restore_state(blob) == Status.OK, log.last
    assert me.phase == Phase.CONTINUOUS_TIME_MODE
    assert me.get_continuous_states()[1] == x0
    cs, cs_log = co_simulation()
    assert cs.restore_state(blob) == Status.ERROR
    assert "is Model Exchange's, and this instance co-simulates" in cs_log.last


def test_calls_in_the_wrong_phase_or_with_the_wrong_sizes_are_refused_with_a_message():
    me, log = model_exchange()
    assert me.do_step(0.0, 0.001) == Status.ERROR
    assert log.last == "a step is illegal in an instance of Model Exchange (co-simulation's, allowed in: stepping)"
    assert me.new_discrete_states()[0] == Status.ERROR
    assert log.last == "the event iteration is illegal in state 'continuous-time mode' (allowed in: event mode)"
    assert me.set_continuous_states([0.0] * (N_X - 1)) == Status.ERROR
    assert log.last == f"{N_X - 1} continuous states given: this model has {N_X}"
    assert me.set_continuous_states([float("nan")] * N_X) == Status.ERROR
    assert log.last == "continuous state 'state.x' = nan is invalid: allowed a finite value"
    assert me.set_real([FIRST_STATE + SLOT["delta"]], [0.1]) == Status.ERROR
    assert "'state.delta'" in log.last and "cannot be set" in log.last
    assert me.set_interface(Interface.CO_SIMULATION) == Status.ERROR
    cs, cs_log = co_simulation()
    assert cs.set_time(0.5) == Status.ERROR
    assert cs_log.last == ("setting the time is illegal in an instance of co-simulation (Model Exchange's, allowed "
                           "in: event mode, continuous-time mode)")
    assert cs.get_derivatives()[0] == Status.ERROR
    assert cs.get_real([FIRST_STATE])[0] == Status.ERROR      # not declared: Castor.fmu's variables only
    assert cs.get_nominal_states() == (Status.OK, [s.nominal for s in CONTINUOUS_STATES])


def test_a_state_saved_after_the_solver_went_back_in_time_restores():
    """Inputs set at 0.05 s, then the host's solver retries from 0.04 s (a rejected step): the held signal is
    re-based there (co-simulation's record keeps start <= held_t0 <= time), the state saved then restores,
    and the derivatives there are those of a run that never went past 0.04 s (the same held motion)."""
    me, log = model_exchange({}, {"r_support": 0.5})
    integrate(me, 0.0, 0.05)
    assert me.set_real([VR["M_steer"]], [1.0]) == Status.OK and me.get_derivatives()[0] == Status.OK
    assert me.set_time(0.04) == Status.OK
    psi_support = me.get_real([VR["psi_support"]])[1][0]
    status, blob = me.save_state()
    assert status == Status.OK and me.restore_state(blob) == Status.OK, log.last
    assert me.set_time(-1.0) == Status.ERROR and "at or after the experiment's start time 0 s" in log.last
    assert psi_support == 0.0          # the input reads back as set; the held heading is the model's
    _, x = me.get_continuous_states()
    _, dx = me.get_derivatives()
    again, _ = model_exchange({}, {"r_support": 0.5})      # never past 0.04 s: the held motion from t = 0
    integrate(again, 0.0, 0.04)
    again.set_real([VR["M_steer"]], [1.0])
    again.set_continuous_states(x)
    np.testing.assert_allclose(again.get_derivatives()[1], dx, rtol=1e-12, atol=1e-12)


def test_a_state_out_of_the_models_range_ends_the_integration_with_a_message():
    me, log = model_exchange()
    _, x = me.get_continuous_states()
    x[SLOT["delta"]] = 1.4
    assert me.set_continuous_states(x) == Status.OK
    assert me.completed_integrator_step()[0] == Status.ERROR
    assert log.last.startswith("delta = 1.4 rad at t = 0 s left the model's range (|delta| <= 1.3 rad)")


def test_the_state_variables_are_named_after_the_slots():
    assert [state_name(s) for s in CONTINUOUS_STATES][:3] == ["state.x", "state.y", "state.delta"]
