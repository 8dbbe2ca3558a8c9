"""What an FMI master relies on beyond the numbers: initialization, feedthrough, declared
dependencies, impulses at input jumps, bounded steps, and logs without floods."""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

import castor
from castor.host.runner import INPUT_NAMES, CastorFMU
from castor.spec.inputs import PiecewiseInputs
from castor.physics.simulation import OUTPUT_NAMES, Simulator

INIT_CASE = {"delta_dot_0": 2.0, "rake": 0.47, "K_camber": 22e3}


def _structure(fmu) -> tuple[dict, dict, dict]:
    root = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    variables = list(root.find("ModelVariables"))
    name = {i: sv.get("name") for i, sv in enumerate(variables, start=1)}
    def deps(section):
        return {name[int(u.get("index"))]: [name[int(d)] for d in u.get("dependencies", "").split()]
                if u.get("dependencies") is not None else None
                for u in root.find("ModelStructure").find(section)}
    return {sv.get("name"): sv for sv in variables}, deps("Outputs"), deps("InitialUnknowns")


def test_the_fmus_validate(castor_fmu, native_fmu, chassis_fmu):
    assert validate_fmu(str(castor_fmu)) == []
    assert validate_fmu(str(native_fmu)) == []
    assert validate_fmu(str(chassis_fmu)) == []


def test_outputs_are_calculated_initial_unknowns_with_parameter_dependencies(any_fmu):
    variables, outputs, initial = _structure(any_fmu)
    for name in (*OUTPUT_NAMES, "J_A_x", "J_A_y"):
        sv = variables[name]
        assert sv.get("causality") == "output" and sv.get("initial") == "calculated", name
        assert next(iter(sv)).get("start") is None, name        # FMI 2.0: no start for calculated
        assert name in initial and initial[name] is not None, name
    assert "delta_dot_0" in initial["delta_dot"] and "rake" in initial["F_A_y"]
    assert initial["delta"] == ["delta_0"] and initial["J_A_x"] == []
    assert set(initial["offset"]) == {"R_wheel", "rake", "trail"}


def test_initialization_mode_reports_the_values_of_the_parameters_set(any_fmu):
    """delta_dot_0 = 2, rake = 0.47, K_camber = 22e3: getReal in initialization mode equals the
    in-process initial state of these parameters, and the values after exitInitializationMode."""
    reference = Simulator(castor.Parameters(**INIT_CASE), PiecewiseInputs(0.0, 40.0, 0, 0, 0, 0)).outputs()
    with CastorFMU(any_fmu) as fmu:
        f = fmu._fmu
        f.setupExperiment(None, 0.0)
        f.enterInitializationMode()
        fmu._set(INIT_CASE)
        names = ["delta_dot", "psi_dot", "theta_dot", "F_normal", "F_A_y", "energy", "z"]
        during = fmu.get(names)
        f.exitInitializationMode()
        after = fmu.get(names)
    for name in names:
        # the same computation in the FMU and in process: equal to rounding
        assert during[name] == pytest.approx(float(reference[name]), rel=1e-12, abs=1e-12), name
        assert after[name] == during[name], name
    assert during["delta_dot"] == 2.0


def test_an_input_change_reaches_the_dependent_outputs_at_once(any_fmu):
    """fmi2SetReal(F_load = 3000) then fmi2GetReal(F_A_z): the load passes straight to the
    support (the vertical motion is constrained), so F_A_z rises by 3000 N at the same time,
    the state does not advance, and the following step equals a step without the read."""
    def run(read_between: bool):
        with CastorFMU(any_fmu) as fmu:
            fmu.initialize()
            for _ in range(20):
                fmu.step(1e-3)
            before = fmu.get(["F_A_z", "delta", "x"])
            fmu._set({"F_load": 3000.0})
            between = fmu.get(["F_A_z", "delta", "x"]) if read_between else None
            fmu.step(1e-3)
            return before, between, fmu.get(["delta", "F_A_z"])
    before, between, after = run(True)
    assert between["F_A_z"] - before["F_A_z"] == pytest.approx(3000.0, abs=1e-6)
    assert between["delta"] == before["delta"] and between["x"] == before["x"]
    assert run(False)[2] == after


def test_a_master_that_sets_one_input_leaves_the_others_held(any_fmu):
    """Inputs are independent (docs/fmu_interface.md, Communication steps): a master sets a moving
    support once (y_support, vy_support) and then F_load only, a new value at every step. The hinge
    of the rigid support follows the ramp y_support + vy_support t at every communication point
    (closed form: the support is never sent back to the y_support set at t = 0); setting F_load
    leaves y, y_P and delta_dot as they were (none declares a dependency on F_load), to rounding;
    and y_support reads back as the value set."""
    _, outputs, _ = _structure(any_fmu)
    watched = ["y", "y_P", "delta_dot"]
    assert all("F_load" not in outputs[n] for n in watched)
    y0, vy, h = 0.002, 0.05, 1e-3
    with CastorFMU(any_fmu) as fmu:
        fmu.initialize(inputs={"y_support": y0, "vy_support": vy, "F_load": 500.0})
        for k in range(1, 201):
            fmu.step(h)
            before = fmu.get([*watched, "F_A_z"])
            # the ramp to rounding: a snap back would be vy t = 5e-5 m per step and more
            assert before["y"] == pytest.approx(y0 + vy * k * h, abs=1e-12), k
            fmu._set({"F_load": 500.0 + 10.0 * k})
            after = fmu.get([*watched, "F_A_z", "y_support"])
            for name in watched:     # the jump's projection: a velocity constraint unchanged, rounding only
                assert after[name] == pytest.approx(before[name], rel=1e-12, abs=1e-15), (k, name)
            assert after["F_A_z"] - before["F_A_z"] == pytest.approx(10.0, abs=1e-6)     # the load applies
            assert after["y_support"] == y0      # each input keeps its last set value


def test_a_held_motion_carried_out_of_its_range_is_refused_by_name(any_fmu):
    """vy_support = 99 m/s and ay_support = 1e4 m/s2 set once: the held motion reaches 109 m/s after
    one step, outside vy_support's range (|vy_support| <= 100 m/s), so the next step is fmi2Error
    naming vy_support and its range, the model stays where it was, and setting vy_support anew
    lets it go on."""
    from castor.host.runner import FmuError
    with CastorFMU(any_fmu) as fmu:
        fmu.initialize({"rigid_lateral": False}, {"vy_support": 99.0, "ay_support": 1e4})
        fmu.step(1e-3)
        x = fmu.get(["x"])["x"]
        with pytest.raises(FmuError):
            fmu.step(1e-3)
        text = "\n".join(fmu.messages)
        assert "vy_support = 109" in text and "-100 <= vy_support <= 100 m/s" in text, text
        assert fmu.get(["x"])["x"] == x
        fmu.step(1e-3, {"vy_support": 99.0})


def test_declared_dependencies_match_what_the_fmu_does(any_fmu):
    """For every input and output: perturb the input at a communication point (from a saved
    FMU state) and read the outputs. An output that changes must be declared dependent, and
    an output declared independent must not change."""
    _, outputs, _ = _structure(any_fmu)
    names = [n for n in OUTPUT_NAMES if n != "contact_ok"]
    with CastorFMU(any_fmu) as fmu:
        # a support at rest off-centre (a moving one is set anew by the master at every step)
        fmu.initialize({"rigid_lateral": True, "y_G0": 0.004}, {"y_support": 0.002, "F_load": 500.0})
        for _ in range(15):
            fmu.step(1e-3)
        state = fmu.get_state()
        base = fmu.get(names)
        current = fmu.get(INPUT_NAMES)
        for name in INPUT_NAMES:
            fmu.set_state(state, fmu.time)
            fmu._set({name: current[name] * 1.05 + 0.01})
            changed = fmu.get(names)
            for out in names:
                moved = abs(changed[out] - base[out]) > 1e-7 * (1 + abs(base[out]))
                if moved:
                    assert name in outputs[out], f"{out} changes with {name} but does not declare it"
    # CastorNative.fmu's outputs list Model Exchange's states too (state.delta ...): its inputs only here
    inputs = {out: [d for d in known if d in INPUT_NAMES] for out, known in outputs.items()}
    assert inputs["delta"] == [] and "F_load" in inputs["F_A_z"] and "v" in inputs["delta_dot"]
    assert outputs["J_A_x"] == [] and outputs["residual_slip"] == []


def test_chassis_acceleration_feeds_the_force_through(chassis_fmu):
    _, outputs, _ = _structure(chassis_fmu)
    assert outputs == {"y": [], "vy": [], "ay": ["F"], "v": []}
    with CastorFMU(chassis_fmu, "chassis") as ch:
        ch.initialize({"m_chassis": 500.0, "k_lateral": 0.0, "c_lateral": 0.0}, {"F": 0.0})
        ch._set({"F": 1000.0})
        assert ch.get(["ay"])["ay"] == pytest.approx(2.0, rel=1e-15)
        # an impulse of 5 N s on 500 kg: vy jumps by 0.01 m/s at the start of the step
        ch.step(1e-3, {"F": 0.0, "J": 5.0})
        assert ch.get(["vy", "y"]) == pytest.approx({"vy": 0.01, "y": 1e-5}, rel=1e-12)


def test_a_speed_step_in_simulate_equals_the_fmu_with_the_same_step(any_fmu):
    """castor.simulate with v = Steps(40, {0.3: 30}) and the FMU with v set to 30 at the
    communication point t = 0.3 s take the same impulse and agree to 1e-9."""
    r = castor.simulate(castor.Parameters(), v=castor.Steps(40.0, {0.3: 30.0}), t_end=0.6)
    with CastorFMU(any_fmu) as fmu:
        run = fmu.run(inputs={"v": lambda t: 40.0 if t < 0.3 - 1e-9 else 30.0}, stop_time=0.6,
                      outputs=["delta", "delta_dot", "x", "J_A_x", "J_A_y", "F_A_x"])
    assert run.ok
    np.testing.assert_allclose(run["delta"], r["delta"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(run["delta_dot"], r["delta_dot"], rtol=0, atol=1e-9 * 2)
    k = int(np.nonzero(run["J_A_x"])[0][0])
    assert run.t[k] == pytest.approx(0.301) and r.t[np.nonzero(r["J_A_x"])[0][0]] == pytest.approx(0.301)
    assert run["J_A_x"][k] == pytest.approx(r["J_A_x"][k], rel=1e-9)
    assert np.count_nonzero(run["J_A_x"]) == 1 and np.count_nonzero(r["J_A_x"]) == 1


@pytest.mark.parametrize("signal,component,jump", [("v", 0, -10.0), ("vy_support", 1, 0.5)])
def test_the_impulse_is_the_limit_of_the_support_force_over_a_short_ramp(signal, component, jump):
    """Independent of the impulse projection: replace the jump by a linear ramp of duration eps
    and integrate the support force F_A over it (minus the same window without the ramp).
    That integral tends to the impulse J_A as eps -> 0."""
    p = castor.Parameters()
    t0 = 0.2
    J = castor.simulate(p, t_end=0.25, dt_out=1e-3, **{signal: castor.Steps(
        40.0 if signal == "v" else 0.0, {t0: (40.0 if signal == "v" else 0.0) + jump})})[
        "J_A_x" if component == 0 else "J_A_y"]
    J = float(J[np.nonzero(J)[0][0]])
    base_value = 40.0 if signal == "v" else 0.0
    errors = []
    for eps in (4e-4, 2e-4, 1e-4):
        def ramp(t, eps=eps):
            return base_value + jump * min(max((t - t0) / eps, 0.0), 1.0)
        kwargs = {signal: ramp}
        if signal == "vy_support":      # the support position follows the ramped velocity
            def position(t, eps=eps):
                if t <= t0:
                    return 0.0
                return jump * ((t - t0) ** 2 / (2 * eps) if t < t0 + eps else (t - t0) - eps / 2)
            kwargs = {"y_support": position, "vy_support": ramp}
        t_eval = np.linspace(t0 - 1e-5, t0 + eps + 1e-5, 401)   # short tails: finite forces add O(tail)
        r = castor.simulate(p, t_end=float(t_eval[-1]), t_eval=np.concatenate([[0.0], t_eval]), **kwargs)
        ref = castor.simulate(p, t_end=float(t_eval[-1]), t_eval=np.concatenate([[0.0], t_eval]))
        force = (r["F_A_x"] if component == 0 else r["F_A_y"])[1:] - (
            ref["F_A_x"] if component == 0 else ref["F_A_y"])[1:]
        errors.append(abs(np.trapezoid(force, t_eval) - J) / abs(J))
    # the state moves during the ramp: an O(eps) difference (measured: 3.8e-3, 1.9e-3, 1.3e-3
    # for the vy_support jump, below 1e-3 for v); a wrong sign, axis or factor would be O(1)
    assert max(errors) < 5e-3 and errors[-1] < 2e-3, errors


def test_lift_off_is_logged_once_not_every_step(any_fmu):
    with CastorFMU(any_fmu) as fmu:
        result = fmu.run(inputs={"F_load": -2.0e4}, stop_time=0.05)     # pulls the wheel up
        lifted = [m for m in fmu.messages if "lift off" in m]
    assert result.ok and not result["contact_ok"].any()
    assert len(lifted) == 1, lifted


def test_a_bounded_step_ends_exactly_at_the_communication_point():
    sim = Simulator(castor.Parameters(), PiecewiseInputs(0.0, 40.0, 0, 0, 0, 0))
    for k in range(1, 6):
        sim.advance(k * 1e-3, bounded=True)
        assert sim.solver_time == k * 1e-3     # the integrator stepped no further


def test_ssp_carries_the_fixed_step_annotation_and_starts_from_consistent_connections(
        any_fmu, chassis_fmu, tmp_path):
    from castor.cosim.masters import OMS_NAMESPACE, simulate_ssp_consistent, write_ssp
    ssp = write_ssp(tmp_path / "gear.ssp", any_fmu, chassis_fmu, step_size=1e-3, stop_time=0.01)
    ssd = ET.fromstring(zipfile.ZipFile(ssp).read("SystemStructure.ssd"))
    master = ssd.find(f".//{{{OMS_NAMESPACE}}}FixedStepMaster")
    assert master is not None and float(master.get("stepSize")) == 1e-3
    names = {c.get("endConnector") for c in ssd.iter("{http://ssp-standard.org/SSP1/SystemStructureDescription}"
                                                         "Connection")}
    assert {"F", "J", "y_support", "vy_support", "ay_support"} <= names
    rows = simulate_ssp_consistent(ssp, stop_time=0.01, step_size=1e-3)
    with CastorFMU(any_fmu) as fmu:
        fmu.initialize({"rigid_lateral": True})
        initial_force = fmu.get(["F_A_y"])["F_A_y"]
    # the chassis (500 kg, at rest, spring unstretched) takes its first step with the castor's
    # initial force: vy = F h / m after it (fmpy.ssp alone would pass F = 0 and give vy = 0)
    assert abs(initial_force) > 1.0 and len(rows) == 10
    assert rows["chassis.vy"][0] == pytest.approx(initial_force * 1e-3 / 500.0, rel=0.02)


# ---------------------------------------------------------------- fmi2SetupExperiment (issue 28 item 8)
def _experiment(fmu: CastorFMU, tolerance, start, stop, parameters: dict | None = None) -> None:
    f = fmu._fmu
    f.setupExperiment(tolerance, start, stop)
    f.enterInitializationMode()
    fmu._set(parameters or {})
    f.exitInitializationMode()
    fmu.time = start


def _delta_after(fmu: CastorFMU, n: int, h: float = 1e-3) -> list[float]:
    out = []
    for _ in range(n):
        fmu._fmu.doStep(fmu.time, h)
        fmu.time += h
        out.append(fmu.get(["delta"])["delta"])
    return out


@pytest.mark.slow
def test_a_defined_stop_time_is_honoured(any_fmu):
    """FMI 2.0: a step past a defined stopTime is an error. Ten 1 ms steps reach stopTime = 0.01 s
    exactly (the last one summed step by step, a rounding past it allowed); the eleventh is fmi2Error,
    its message names stopTime, and the instance is unchanged (it steps on to the stop as before)."""
    with CastorFMU(any_fmu) as fmu:
        _experiment(fmu, None, 0.0, 0.01, {"delta_dot_0": 0.5})
        _delta_after(fmu, 10)
        with pytest.raises(FMICallException):
            fmu._fmu.doStep(fmu.time, 1e-3)
        assert "ends past the experiment's stopTime = 0.01 s" in fmu.messages[-1], fmu.messages[-1]
        assert fmu._fmu.getRealStatus(2) == pytest.approx(0.01, abs=1e-15)     # fmi2LastSuccessfulTime
    # fmpy's simulate_fmu defines the stop time and steps up to it
    from fmpy import simulate_fmu
    result = simulate_fmu(str(any_fmu), stop_time=0.05, output_interval=1e-3)
    assert result["time"][-1] == pytest.approx(0.05, abs=1e-12)


@pytest.mark.slow
def test_a_defined_tolerance_is_the_integrators_rtol(any_fmu):
    """The tolerance sets the parameter rtol: a run with tolerance 1e-6 equals, bit for bit, a run with
    rtol = 1e-6 set as a parameter (the independent path), and differs from the default run (rtol 1e-9);
    without a tolerance the run is the default one, bit for bit; fmpy's relative_tolerance reaches it."""
    params = {"delta_dot_0": 2.0}
    runs = {}
    for label, tolerance, extra in (("tolerance", 1e-6, {}), ("parameter", None, {"rtol": 1e-6}),
                                    ("undefined", None, {}), ("default", None, {"rtol": 1e-9})):
        with CastorFMU(any_fmu) as fmu:
            _experiment(fmu, tolerance, 0.0, None, dict(params, **extra))
            assert fmu.get(["rtol"])["rtol"] == (1e-6 if label in ("tolerance", "parameter") else 1e-9)
            runs[label] = _delta_after(fmu, 100)
    assert runs["tolerance"] == runs["parameter"]
    assert runs["undefined"] == runs["default"]
    assert runs["tolerance"] != runs["default"]
    # tolerance then a parameter rtol: the later one is the integrator's
    with CastorFMU(any_fmu) as fmu:
        _experiment(fmu, 1e-6, 0.0, None, {"rtol": 1e-8})
        assert fmu.get(["rtol"])["rtol"] == 1e-8
    from fmpy import simulate_fmu
    a = simulate_fmu(str(any_fmu), stop_time=0.05, output_interval=1e-3, relative_tolerance=1e-6,
                     start_values=params, output=["delta"])
    b = simulate_fmu(str(any_fmu), stop_time=0.05, output_interval=1e-3, start_values=dict(params, rtol=1e-6),
                     output=["delta"])
    assert np.array_equal(a["delta"], b["delta"])


@pytest.mark.parametrize("tolerance, start, stop, message", [
    (float("nan"), 0.0, None, "tolerance = nan is invalid: allowed 1e-14 <= tolerance <= 0.001"),
    (-1e-6, 0.0, None, "tolerance = -1e-06 is invalid: allowed 1e-14 <= tolerance <= 0.001"),
    (0.0, 0.0, None, "tolerance = 0.0 is invalid"),
    (0.01, 0.0, None, "tolerance = 0.01 is invalid: allowed 1e-14 <= tolerance <= 0.001 (it sets the integrator's"),
    (None, 1.0, 0.5, "stop time = 0.5 s is invalid: allowed a time at or after the start time 1.0 s"),
    (None, 0.0, float("nan"), "stop time = nan s is invalid"),
    (None, float("nan"), 1.0, "start time = nan s is invalid: allowed a finite time"),
])
def test_an_inconsistent_experiment_is_refused(any_fmu, tolerance, start, stop, message):
    """NaN, a stop time before the start, a tolerance outside rtol's range: fmi2Error with the reason, and
    the instance keeps its set-up (rtol unchanged, initialization still possible)."""
    with CastorFMU(any_fmu) as fmu:
        with pytest.raises(FMICallException):
            fmu._fmu.setupExperiment(tolerance, start, stop)
        last = fmu.messages[-1]
        assert last.startswith("[error] fmi2SetupExperiment: ") and message in last, fmu.messages
        assert fmu.get(["rtol"])["rtol"] == 1e-9
        _experiment(fmu, None, 0.0, None)
        assert len(_delta_after(fmu, 2)) == 2
