"""Castor.fmu under fmpy: validation, agreement with the model, steps, instances, inputs, errors, state."""

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

import castor
from castor import Parameters
from castor.build.model_description import UNITS
from castor.spec.parameters import PARAMETER_UNITS
from castor.physics.simulation import IMPULSE_DESCRIPTIONS, OUTPUT_UNITS
from castor.spec.continuous import CONTINUOUS_STATES, derivative_name, state_name
from castor.spec.variables import INPUT_NAMES, INPUTS
from castor.host.runner import CastorFMU
from castor.oracle.dynamics import CastorDynamics
from castor.oracle.manifold import Manifold


@pytest.fixture(scope="module")
def fmu(any_fmu):
    with CastorFMU(any_fmu) as instance:
        yield instance


def test_fmu_validates_and_declares_units(any_fmu):
    assert validate_fmu(str(any_fmu)) == []
    with zipfile.ZipFile(any_fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    defined = {u.get("name") for u in root.find("UnitDefinitions")}
    variables = list(root.find("ModelVariables"))
    assert len(variables) >= 50
    # the model's own unit tables (parameters, outputs, inputs), not the XML's descriptions
    model_units = {**PARAMETER_UNITS, **OUTPUT_UNITS, **{k: v[0] for k, v in IMPULSE_DESCRIPTIONS.items()},
                   "offset": "m", **{v.name: v.unit for v in INPUTS},
                   **{state_name(s): s.unit for s in CONTINUOUS_STATES},            # Model Exchange's (native)
                   **{derivative_name(s): s.derivative_unit for s in CONTINUOUS_STATES}}
    for sv in variables:
        unit = model_units[sv.get("name")]
        real = sv.find("Real")
        if real is not None and unit not in ("-", "1"):
            assert real.get("unit") == unit and unit in defined, sv.get("name")
            assert set(UNITS[unit]) <= {"kg", "m", "s", "rad"}
        elif real is not None:
            assert real.get("unit") is None, sv.get("name")
    names = {sv.get("name") for sv in variables}
    expected = set(Parameters.names()) | set(castor.OUTPUT_NAMES) | set(INPUT_NAMES) | {"offset"}
    assert expected <= names, expected - names
    experiment = root.find("DefaultExperiment")
    assert (experiment.get("startTime"), experiment.get("stopTime"), experiment.get("stepSize")) == \
        ("0.0", "1.0", "0.001")


def test_default_experiment_reproduces_the_in_process_model(any_fmu):
    result = simulate_fmu(str(any_fmu), output=["delta", "residual_slip"])
    assert result["time"][-1] == pytest.approx(1.0)
    reference = castor.simulate(Parameters(), t_end=1.0, dt_out=1e-3)
    # same code and tolerances on both sides: only rounding differs
    assert np.abs(result["delta"] - reference["delta"]).max() <= 1e-7


def test_results_do_not_depend_on_the_communication_step(fmu):
    runs = {h: fmu.run(step_size=h, outputs=["delta"]).raise_for_error() for h in (1e-4, 1e-3, 1e-2)}
    common = np.linspace(0.0, 1.0, 101)
    # an independent reference: the in-process model at a much tighter tolerance
    ref = castor.simulate(Parameters(rtol=1e-12, atol=1e-15), t_end=1.0, t_eval=common)["delta"]
    for h, r in runs.items():
        idx = np.round(common / h).astype(int)
        # each run is within its integrator tolerance (rtol 1e-9 of a 1e-2 rad signal) of the reference
        np.testing.assert_allclose(r["delta"][idx], ref, rtol=0, atol=1e-9, err_msg=f"step {h}")


@pytest.mark.parametrize("motion", [{"vy_support": 0.05}, {"vy_support": 0.05, "ay_support": 0.3},
                                    {"psi_support": 0.1, "r_support": 0.2, "rd_support": 0.1, "ax_support": -0.5}],
                         ids=["ramp", "accelerating", "yawing"])
def test_constant_support_motion_holds_from_the_start_as_in_castor_simulate(any_fmu, motion):
    # constants that move the support mean the motion held from t = 0 in both APIs: the harness sets
    # them once and the FMU carries the motion on (0.05 m/s for 1 s: the support would stay near y = 0
    # if each step started again from the y_support set)
    with CastorFMU(any_fmu) as fmu:
        run = fmu.run(inputs=dict(motion, v=20.0), outputs=["delta", "x", "y"]).raise_for_error()
    reference = castor.simulate(Parameters(), v=20.0, t_end=1.0, **motion)
    # one integrator, one algorithm: the signal re-based at each step differs from the held one by round-off,
    # which the step-size control turns into ~1e-10 (rtol 1e-9)
    for name in ("x", "y"):
        np.testing.assert_allclose(run[name], reference[name], rtol=0, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(run["delta"], reference["delta"], rtol=0, atol=1e-8)


def test_four_interleaved_instances_equal_separate_runs(any_fmu):
    sigmas = (0.0, 30.0, 60.0, 120.0)
    outputs = ["delta", "F_lat", "M_A_z"]
    separate = {}
    with CastorFMU(any_fmu, "separate") as single:
        for s in sigmas:
            separate[s] = single.run(parameters={"sigma": s}, stop_time=0.5, outputs=outputs).raise_for_error()
    instances = [CastorFMU(any_fmu, f"castor{i}") for i in range(4)]
    try:
        for inst, s in zip(instances, sigmas):
            inst.initialize({"sigma": s})
        histories = {s: [inst.get(outputs)] for inst, s in zip(instances, sigmas)}
        for _ in range(500):
            for inst, s in zip(instances, sigmas):
                inst.step(1e-3)
                histories[s].append(inst.get(outputs))
    finally:
        for inst in instances:
            inst.close()
    for name in outputs:
        # relative to the quantity's scale over all runs: M_A_z is identically 0 for sigma = 0,
        # where only rounding noise (alignment-dependent SIMD sums) is compared
        scale = max(np.abs(separate[s][name]).max() for s in sigmas)
        for s in sigmas:
            got = np.array([row[name] for row in histories[s]])
            np.testing.assert_allclose(got, separate[s][name], rtol=0, atol=1e-12 * scale,
                                       err_msg=f"sigma {s}, {name}")


def test_speed_step_and_support_ramp_keep_constraints_and_energy_balance(fmu):
    """A step of v at 0.3 s (an impulse: energy jumps there) and a ramp of y_support.

    On each side of the step the energy change equals the work of the
    support-force outputs, load and damper (Simpson on 2e-4 s samples).
    """
    h, t_step, rate = 2e-4, 0.3, 0.05
    inputs = {"v": lambda t: 40.0 if t < t_step - h / 2 else 30.0,
              "y_support": lambda t: rate * t, "vy_support": rate, "F_load": 1000.0}
    r = fmu.run(parameters={"sigma": 60.0, "rtol": 1e-10}, inputs=inputs, step_size=h).raise_for_error()
    assert r["residual_contact"].max() < 1e-9 and r["residual_slip"].max() < 1e-9
    k = int(round(t_step / h))
    np.testing.assert_allclose(r["y"], rate * r.t, atol=1e-12)
    from scipy.integrate import simpson
    zdot = np.gradient(r["z"], r.t)
    # output k (t = 0.3 s) ends the last step at 40 m/s; the impulse acts at the start of step k
    for lo, hi, v in ((0, k, 40.0), (k + 1, len(r.t) - 1, 30.0)):
        sl = slice(lo, hi + 1)
        t = r.t[sl]
        power = (-r["F_A_x"][sl] * v - r["F_A_y"][sl] * rate - r["F_A_z"][sl] * zdot[sl]
                 - 60.0 * r["delta_dot"][sl] ** 2)
        work = simpson(power, x=t)
        dE = r["energy"][hi] - r["energy"][lo]
        scale = simpson(np.abs(power), x=t) + abs(dE)
        # zdot by finite differences of z: its error is O(h^2 zddd), tiny against the scale
        assert abs(dE - work) < 1e-5 * scale, (lo, hi, dE, work, scale)
    # the speed step took effect: the wheel spins at v/R after it
    assert r["theta_dot"][-1] == pytest.approx(30.0 / 0.278, rel=1e-3)


def test_wrench_outputs_agree_with_multipliers_and_lagrange_projections():
    """F_A, M_A (Newton-Euler of arm and wheel) vs independent routes.

    Forces: the Udwadia-Kalaba multipliers of the x and y support rows and
    the applied load. Moments: along the steer axis the castor carries the
    damper and steer moment (sigma deltad - M_steer), along the camber axis
    the camber spring (K_camber psi), both from the Lagrange equations.
    """
    from castor.oracle import _generated as gen
    from castor.spec.inputs import InputValues
    from castor.physics.simulation import output_values
    rng = np.random.default_rng(7)
    for rigid in (True, False):
        p = Parameters(rake=0.47, rigid_lateral=rigid)
        dyn = CastorDynamics(p)
        man = Manifold(dyn)
        for _ in range(10):
            u = InputValues(v=rng.uniform(5, 40), v_dot=rng.normal(), y_support=0.01, vy_support=rng.normal(0, 0.1),
                            vy_support_dot=rng.normal(), F_load=rng.uniform(0, 3000), M_steer=rng.normal(0, 20))
            q, qd = man.consistent_initial_state(rng.uniform(-0.3, 0.3), rng.uniform(-0.01, 0.01),
                                                 rng.normal(0, 2), 0.0, u)
            out = output_values(dyn, man, q, qd, u)
            acc = dyn.accelerations(q, qd, u)
            F_A = np.array([out["F_A_x"], out["F_A_y"], out["F_A_z"]])
            M_A = np.array([out["M_A_x"], out["M_A_y"], out["M_A_z"]])
            fy = -acc.lam[4] if rigid else p.K_lateral * (q[1] - u.y_support)
            expected = np.array([-acc.lam[3], fy, u.F_load])
            np.testing.assert_allclose(F_A, expected, rtol=0, atol=1e-6 * np.abs(expected).max() + 1e-9)
            geo = gen.geometry(q, (0.0, 0.0, 0.0), dyn.p)
            steer_axis, camber_axis = np.array(geo[18:21]), np.array(geo[21:24])
            scale = np.linalg.norm(M_A)
            assert M_A @ steer_axis == pytest.approx(p.sigma * qd[3] - u.M_steer, abs=1e-6 * scale)
            assert M_A @ camber_axis == pytest.approx(p.K_camber * q[4], abs=1e-6 * scale)


BAD_PARAMETERS = [("m_arm", -1.0), ("R_wheel", 0.0), ("K_camber", -5.0), ("sigma", float("nan")),
                  ("I_wheel_y", -1.0), ("rake", 2.0), ("h_arm", -3.0), ("g", float("inf"))]


@pytest.mark.parametrize("name,value", BAD_PARAMETERS)
def test_invalid_parameter_is_refused_at_initialization(fmu, name, value):
    r = fmu.run(parameters={name: value}, stop_time=0.01)
    assert not r.ok and r.error is not None
    # refused with fmi2Error when set (its range) or at the end of initialization (combined rules)
    assert r.error.call in ("fmi2SetReal", "fmi2ExitInitializationMode") and r.error.status == 3
    assert f"'{name}'" in str(r.error) and "allowed" in str(r.error)
    assert fmu.run(stop_time=0.01).ok          # fmi2Error, not fatal: the instance is reusable


def test_nan_input_is_refused_when_set_and_keeps_the_partial_result(fmu):
    r = fmu.run(inputs={"F_load": lambda t: 0.0 if t < 0.2 else float("nan")}, stop_time=0.5)
    assert not r.ok and r.error.status == 3 and r.error.call == "fmi2SetReal"
    assert "'F_load'" in str(r.error) and "allowed" in str(r.error)
    assert r.t[-1] == pytest.approx(0.2) and np.all(np.isfinite(r["delta"]))
    # the instance is reusable after a reset
    assert fmu.run(stop_time=0.01).ok


def test_diverging_castor_is_a_discard_with_its_reason(fmu):
    r = fmu.run(parameters={"sigma": 0.0, "delta_dot_0": 2.0}, inputs={"v": 20.0}, stop_time=5.0,
                step_size=1e-2)
    assert not r.ok and r.error.status == 2 and "diverged" in str(r.error)


def test_state_save_restore_and_serialize(any_fmu):
    outputs = ["delta", "psi", "F_lat"]
    with CastorFMU(any_fmu, "a") as a, CastorFMU(any_fmu, "b") as b:
        a.initialize({"sigma": 45.0})
        for _ in range(500):
            a.step(1e-3)
        state, t_saved = a.get_state(), a.time     # t_saved: the master's own (rounded) clock
        blob = a.serialize_state(state)

        def run_on(inst):
            rows = []
            for _ in range(500):
                inst.step(1e-3)
                rows.append(list(inst.get(outputs).values()))
            return np.array(rows)

        first = run_on(a)
        a.set_state(state, t_saved)
        second = run_on(a)
        b.initialize({})
        b.set_state(b.deserialize_state(blob), t_saved)
        third = run_on(b)
    assert np.array_equal(first, second)
    assert np.array_equal(first, third)


@pytest.mark.parametrize("value,expected", [(True, True), (False, False), (0, False), (1, True), ("false", False),
                                            ("TRUE", True), ("0", False)])
def test_harness_parses_booleans_strictly(value, expected):
    from castor.host.runner import parse_boolean
    assert parse_boolean("rigid_lateral", value) is expected


@pytest.mark.parametrize("value", ["no", float("nan"), 0.5, 2, None, "yes please"])
def test_harness_refuses_what_is_not_a_boolean(fmu, value):
    from castor.host.runner import parse_boolean
    with pytest.raises(ValueError, match="'rigid_lateral'.*allowed true, false, 1 or 0"):
        parse_boolean("rigid_lateral", value)
    with pytest.raises(ValueError, match="rigid_lateral"):
        fmu.run(parameters={"rigid_lateral": value}, stop_time=0.01)


def test_inertias_of_no_rigid_body_run_with_a_logged_warning(fmu):
    """The paper's Fig. 8 wheel: accepted, and the FMU says why it is unusual (an FMI warning)."""
    r = fmu.run(parameters={"I_wheel_y": 0.70}, stop_time=0.05)
    assert r.ok
    assert any(m.startswith("[warning]") and "triangle inequality" in m for m in r.messages), r.messages
