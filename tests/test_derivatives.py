"""CastorNative.fmu's derivatives (castor_derivatives.c) through the FMI API, against finite differences
that a master takes itself: fmi2GetDirectionalDerivative against central differences of fmi2SetReal /
fmi2GetReal (with the FMU state restored between them), fmi2GetRealOutputDerivatives against central
differences of the outputs over small steps, and the refusals of bad arguments.

Tolerances (docs/fmu_interface.md, "Directional derivatives"): the FMU's central difference steps by
EPS3 = DBL_EPSILON^(1/3) of the input's size and errs by its truncation (h^2 / 6) |f'''| plus a rounding of
order EPS3^2 = 3.7e-11 of the output's scale per unit input. The references here are Richardson's
extrapolations of central differences (error O(h^4)), from which the FMU's truncation is also measured;
an output's scale is the largest magnitude among the outputs of its unit (a force that cancels to near
zero, F_A_z, is the difference of forces of hundreds of newtons). ABS_TOL = 1e-8 of that scale leaves a
margin of 100 over the rounding for the conditioning of the constrained forces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import castor
from castor.host.runner import INPUT_NAMES, CastorFMU
from castor.native.component import Component, Interface, Status
from castor.native.library import component_library
from castor.spec.continuous import CONTINUOUS_STATES
from castor.spec.variables import CATALOGUE, OUTPUT_NAMES, by_name

VR = {v.name: i for i, v in enumerate(CATALOGUE)}

REF_STEP = 1e-5
EPS3 = float(np.finfo(float).eps) ** (1 / 3)      # the FMU's relative step
ABS_TOL, REL_TOL = 1e-8, 1e-6
# the constraint residuals are rounding (1e-16 m): their derivatives are noise, not the model's
NOISE_OUTPUTS = {"residual_contact", "residual_slip"}
SETTLE = 20                         # steps of 1 ms before the derivatives are taken

# parameters, and the inputs set at the point where the derivatives are taken
CASES = {
    "rigid": ({}, {}),
    "elastic support": (dict(rigid_lateral=False, K_lateral=3e5, y_0=0.001, sigma=500.0),
                        dict(y_support=0.002, vy_support=0.1)),
    "tyre": (dict(tyre=1, K_steer=2e3, y_tyre_0=0.001, alpha_sat=0.05, kappa_tyre=40.0, C_M_alpha=2.5),
             dict(M_steer=5.0)),
    "yawing support": ({}, dict(psi_support=0.3, r_support=0.5, rd_support=0.2, ay_support=20.0, ax_support=1.0,
                                vy_support=0.05, F_load=500.0, delta_command=0.01)),
}


@pytest.fixture(scope="module")
def at_points(native_fmu):
    """Per case: the FMU after SETTLE steps, its state with the case's inputs set anew and applied, and
    those inputs' values (the point where the derivatives are taken)."""
    fmus: dict[str, tuple] = {}
    for case, (parameters, inputs) in CASES.items():
        fmu = CastorFMU(native_fmu)
        fmu.initialize(parameters, inputs)
        for _ in range(SETTLE):
            fmu.step(1e-3)
        names = [n for n, v in fmu.variables.items() if v.causality == "input"]
        current = fmu.get(names)
        base = {n: float(inputs.get(n, current[n])) for n in names}
        fmu.set(base)
        fmu.get(["delta"])                  # the inputs applied (their jump), as a master's first read does
        state = fmu.get_state()
        fmus[case] = (fmu, state, base)
    yield fmus
    for fmu, _, _ in fmus.values():
        fmu.close()


def _outputs(fmu: CastorFMU) -> list[str]:
    return [n for n, v in fmu.variables.items() if v.causality == "output" and v.type == "Real"
            and not n.startswith("J_") and n not in NOISE_OUTPUTS]


def _scales(fmu: CastorFMU, names: list[str], values: np.ndarray) -> np.ndarray:
    """Each output's scale: the largest magnitude among the outputs of its unit (at least 1e-12)."""
    units = [fmu.variables[n].unit for n in names]
    largest = {u: max(abs(v) for w, v in zip(units, values) if w == u) for u in set(units)}
    return np.array([max(largest[u], 1e-12) for u in units])


def _outputs_with(fmu: CastorFMU, state, inputs: dict[str, float], names: list[str]) -> np.ndarray:
    fmu.set_state(state, fmu.time)
    fmu.set(inputs)
    return np.array(list(fmu.get(names).values()))


def _central(fmu: CastorFMU, state, base: dict[str, float], seed: dict[str, float], step: float,
             names: list[str]) -> np.ndarray:
    """(f(base + step seed) - f(base - step seed)) / (2 step) of the outputs through fmi2SetReal / GetReal."""
    ends = [_outputs_with(fmu, state, {n: base[n] + k * step * seed.get(n, 0.0) for n in base}, names)
            for k in (1.0, -1.0)]
    return (ends[0] - ends[1]) / (2 * step)


@pytest.mark.parametrize("case", CASES)
def test_directional_derivatives_equal_central_differences_through_set_and_get(at_points, case):
    """For each input alone and for one mixed seed: fmi2GetDirectionalDerivative of every output equals
    the derivative a master measures through fmi2SetReal of the inputs moved along the seed and fmi2GetReal
    (the input's jump, the velocities' least change, included in both), from the state where the inputs
    in effect are `base`: Richardson's extrapolation R of central differences D(h), D(h / 2) with
    h = REF_STEP of the input's size (error O(h^4)). The FMU's central difference with the step EPS3 of
    the input's size errs by c EPS3^2 (truncation, c measured here as (D(h) - D(h / 2)) / (3 h^2 / 4)) plus
    its rounding; the tolerance is twice that truncation plus ABS_TOL of the output's scale per unit
    input plus REL_TOL."""
    fmu, state, base = at_points[case]
    names = _outputs(fmu)
    unknown = [fmu.variables[n].valueReference for n in names]
    scale = _scales(fmu, names, _outputs_with(fmu, state, base, names))
    rng = np.random.default_rng(7)
    mixed = {n: float(rng.uniform(-1, 1)) for n in base}
    columns = {}
    for seed in [*({n: 1.0} for n in base), mixed]:
        unit = min(max(1.0, abs(base[n])) / abs(s) for n, s in seed.items())
        h = REF_STEP * unit
        coarse, fine = (_central(fmu, state, base, seed, step, names) for step in (h, h / 2))
        reference = (4 * fine - coarse) / 3
        curvature = np.abs(coarse - fine) / (0.75 * h * h)          # c of D(h) = f' + c h^2
        fmu.set_state(state, fmu.time)
        derivative = np.array(fmu._slave.getDirectionalDerivative(
            unknown, [fmu.variables[n].valueReference for n in seed], list(seed.values())))
        tolerance = 2 * curvature * (EPS3 * unit) ** 2 + ABS_TOL * scale / unit + REL_TOL * np.abs(reference)
        worst = int(np.argmax(np.abs(derivative - reference) - tolerance))
        assert np.all(np.abs(derivative - reference) <= tolerance), (
            f"{case}, seed {sorted(seed)[:3]}: d {names[worst]} = {derivative[worst]!r}, extrapolated central "
            f"difference {reference[worst]!r}, tolerance {tolerance[worst]:.3g}")
        if len(seed) == 1:
            columns[next(iter(seed))] = derivative
    # linear in the seed: the mixed direction is the sum of the columns (up to their truncation)
    combined = sum(mixed[n] * columns[n] for n in base)
    np.testing.assert_allclose(derivative, combined, rtol=1e-4, atol=1e-7 * float(np.max(scale)),
                               err_msg="the directional derivative is not linear in the seed")


@pytest.mark.parametrize("case", ["rigid", "yawing support"])
def test_output_derivatives_equal_central_differences_over_small_steps(at_points, case):
    """fmi2GetRealOutputDerivatives (order 1) after a step equals Richardson's extrapolation of the central
    differences (y(t + d) - y(t - d)) / (2 d) and the same over 2 d of the outputs along the run with the
    inputs held (d = 1e-5 s; the forces vary on a millisecond scale, so an unextrapolated difference errs by
    1e-3 at d = 1e-4 s): the extrapolation's error (d / 1 ms)^4 is below 1e-7, the integration's error is
    smooth along the run and cancels to rtol (1e-9) in the difference; 1e-5 of the derivative plus 1e-7 of
    the unit's scale per second holds both and the FMU's own (EPS3 of the state's rate scale)."""
    fmu, state, base = at_points[case]
    names = _outputs(fmu)
    refs = [fmu.variables[n].valueReference for n in names]
    d = 1e-5
    fmu.set_state(state, fmu.time)
    t0 = fmu.time
    ys = [np.array(list(fmu.get(names).values()))]
    for k in range(4):
        fmu.step(d)
        ys.append(np.array(list(fmu.get(names).values())))
        if k == 1:
            derivative = np.array(fmu._slave.getRealOutputDerivatives(refs, [1] * len(refs)))
    reference = (4 * (ys[3] - ys[1]) / (2 * d) - (ys[4] - ys[0]) / (4 * d)) / 3
    tolerance = 1e-5 * np.abs(reference) + 1e-7 * _scales(fmu, names, ys[2])
    worst = int(np.argmax(np.abs(derivative - reference) - tolerance))
    assert np.all(np.abs(derivative - reference) <= tolerance), (
        f"{case}: d{names[worst]}/dt = {derivative[worst]!r}, extrapolated central difference {reference[worst]!r}")
    fmu.set_state(state, t0)


def _refused(fmu: CastorFMU, call, *args) -> str:
    fmu.messages.clear()
    with pytest.raises(FMICallException) as raised:
        call(*args)
    assert raised.value.status == 3
    return fmu.messages[-1]


def test_bad_arguments_are_refused_naming_them(at_points):
    """An unknown value reference, a parameter as known, an input as unknown, a NaN seed and an output
    derivative of order 2 each give fmi2Error with a message that names it."""
    fmu, state, base = at_points["rigid"]
    fmu.set_state(state, fmu.time)
    vr = {n: v.valueReference for n, v in fmu.variables.items()}
    dd = fmu._slave.getDirectionalDerivative
    assert "valueReference 999" in _refused(fmu, dd, [vr["delta"]], [999], [1.0])
    assert "'m_arm'" in _refused(fmu, dd, [vr["delta"]], [vr["m_arm"]], [1.0])
    assert "'v'" in _refused(fmu, dd, [vr["v"]], [vr["F_load"]], [1.0])
    assert "'F_load'" in _refused(fmu, dd, [vr["delta"]], [vr["F_load"]], [math.nan])
    message = _refused(fmu, fmu._slave.getRealOutputDerivatives, [vr["delta"]], [2])
    assert "order 2" in message and "'delta'" in message
    assert "'J_A_x'" in _refused(fmu, fmu._slave.getRealOutputDerivatives, [vr["J_A_x"]], [1])
    # a refusal changes nothing: the next call succeeds
    assert fmu._slave.getDirectionalDerivative([vr["F_A_z"]], [vr["F_load"]], [1.0])[0] == pytest.approx(1.0)


# ---------------------------------------------------------------- input derivatives

RATES = {"F_load": 2e4, "M_steer": 50.0, "delta_command": 0.2}     # [N/s], [N m/s], [rad/s]
RAMP_STEPS, RAMP_STEP = 10, 5e-3


def _ramped(fmu: CastorFMU) -> None:
    """Initialized, with the RATES set once at t = 0 (fmi2SetRealInputDerivatives, order 1)."""
    fmu.initialize({})
    vr = {n: v.valueReference for n, v in fmu.variables.items()}
    fmu._slave.setRealInputDerivatives([vr[n] for n in RATES], [1] * len(RATES), list(RATES.values()))


def _ramp(rate: float):
    """The input rate t [unit] from 0 at t = 0 (a signal of castor.simulate)."""
    return lambda t: rate * t


def test_an_input_derivative_ramps_the_input_over_the_steps(native_fmu):
    """F_load, M_steer and delta_command given first derivatives once at t = 0 ramp linearly over ten steps
    (the derivative holds until set again): the outputs equal castor.simulate's with the inputs as linear
    functions of time, a separate integration of the same model (rtol 1e-9 each: 1e-7 of the output's
    unit scale), F_A_z the ramped load itself (direct feedthrough), and its time derivative the load's rate."""
    with CastorFMU(native_fmu) as fmu:
        _ramped(fmu)
        for _ in range(RAMP_STEPS):
            fmu.step(RAMP_STEP)
        names = _outputs(fmu)
        got = np.array(list(fmu.get(names).values()))
        rate = fmu._slave.getRealOutputDerivatives([fmu.variables["F_A_z"].valueReference], [1])[0]
        scale = _scales(fmu, names, got)
    t_end = RAMP_STEPS * RAMP_STEP
    reference = castor.simulate(t_end=t_end, **{n: _ramp(r) for n, r in RATES.items()})
    expected = np.array([float(reference[n][-1]) for n in names])
    worst = int(np.argmax(np.abs(got - expected) / scale))
    assert np.all(np.abs(got - expected) <= 1e-7 * scale), (names[worst], got[worst], expected[worst])
    assert got[names.index("F_A_z")] == pytest.approx(RATES["F_load"] * t_end, rel=1e-12)
    assert rate == pytest.approx(RATES["F_load"], rel=1e-6)     # the output derivative's central difference


def test_input_derivatives_survive_a_saved_state(native_fmu):
    """A state saved mid-ramp and restored (also through serialization) continues bit for bit as the run
    that was not interrupted; a derivative set to 0 ends the ramp where it is."""
    with CastorFMU(native_fmu) as fmu:
        _ramped(fmu)
        for _ in range(3):
            fmu.step(RAMP_STEP)
        state, t = fmu.get_state(), fmu.time
        blob = fmu.serialize_state(state)
        names = _outputs(fmu)

        def run_on() -> list[float]:
            for _ in range(3):
                fmu.step(RAMP_STEP)
            return list(fmu.get(names).values())
        straight = run_on()
        fmu.set_state(state, t)
        assert run_on() == straight
        fmu.set_state(fmu.deserialize_state(blob), t)
        assert run_on() == straight
        vr = fmu.variables["F_load"].valueReference
        fmu._slave.setRealInputDerivatives([vr], [1], [0.0])
        held = fmu.get(["F_A_z"])["F_A_z"]
        fmu.step(RAMP_STEP)
        assert held == pytest.approx(RATES["F_load"] * fmu.time - RATES["F_load"] * RAMP_STEP, rel=1e-12)
        assert fmu.get(["F_A_z", "F_load"]) == pytest.approx({"F_A_z": held, "F_load": held}, rel=1e-12)


def test_input_derivatives_that_cannot_be_honoured_are_refused(native_fmu):
    """Order 2, an input of the support's motion (its rates are inputs of their own), a non-finite rate and
    an output each give fmi2Error with a message naming them; a refused call changes nothing."""
    with CastorFMU(native_fmu) as fmu:
        fmu.initialize({})
        vr = {n: v.valueReference for n, v in fmu.variables.items()}
        sid = fmu._slave.setRealInputDerivatives
        message = _refused(fmu, sid, [vr["F_load"]], [2], [1.0])
        assert "order 2" in message and "'F_load'" in message
        message = _refused(fmu, sid, [vr["psi_support"]], [1], [0.5])
        assert "'psi_support'" in message and "F_load, M_steer, delta_command" in message
        assert "'M_steer'" in _refused(fmu, sid, [vr["M_steer"]], [1], [math.inf])
        assert "'delta'" in _refused(fmu, sid, [vr["delta"]], [1], [1.0])
        assert "'F_load'" in _refused(fmu, sid, [vr["M_steer"], vr["F_load"]], [1, 1], [1.0, math.nan])
        fmu.step(RAMP_STEP)
        assert fmu.get(["F_A_z", "M_steer"]) == {"F_A_z": pytest.approx(0.0, abs=1e-9), "M_steer": 0.0}


# ---------------------------------------------------------------- Model Exchange (the component in process)

ME_CASES = {
    "rigid": ({}, {}),
    "elastic support": (dict(rigid_lateral=False, K_lateral=3e5, y_0=0.001, sigma=500.0), dict(vy_support=0.1)),
    "tyre on an elastic support": (dict(tyre=1, rigid_lateral=False, alpha_sat=0.2, y_tyre_0=0.001), {}),
    "yawing support": ({}, dict(r_support=0.5, ay_support=20.0, rd_support=0.2, F_load=500.0)),
}


def _continuous_time(parameters: dict, inputs: dict) -> Component:
    c = Component(component_library())
    assert c.set_interface(Interface.MODEL_EXCHANGE) == Status.OK
    assert c.setup_experiment(0.0) == Status.OK and c.enter_initialization_mode() == Status.OK
    for name, value in {**parameters, **inputs}.items():
        setter = {"Real": c.set_real, "Integer": c.set_integer, "Boolean": c.set_boolean}[by_name(name).kind]
        assert setter([VR[name]], [value]) == Status.OK
    assert c.exit_initialization_mode() == Status.OK and c.new_discrete_states()[0] == Status.OK
    assert c.enter_continuous_time_mode() == Status.OK
    return c


@pytest.mark.parametrize("case", ME_CASES)
def test_state_derivatives_equal_central_differences_of_the_hosts_calls(case):
    """Model Exchange's continuous-time mode: the directional derivatives of der(state.<slot>) and of the
    outputs with respect to each active state (castor_set_continuous_states) and each input
    (castor_set_real, continuous there: no jump) equal Richardson-extrapolated central differences of
    castor_get_derivatives and castor_get_real, within the first test's tolerance (the scale: the largest
    magnitude among the unknowns of a unit); an inactive slot's column is 0."""
    c = _continuous_time(*ME_CASES[case])
    n_x, first_state = len(CONTINUOUS_STATES), len(CATALOGUE)
    outputs = [n for n in OUTPUT_NAMES if n not in NOISE_OUTPUTS and n != "contact_ok"]
    unknown = [*(first_state + n_x + k for k in range(n_x)), *(VR[n] for n in outputs)]
    units = [*(s.derivative_unit for s in CONTINUOUS_STATES), *(by_name(n).unit for n in outputs)]
    x0 = c.get_continuous_states()[1]
    active = set(c.continuous_slots())
    base = dict(zip(INPUT_NAMES, c.get_real([VR[n] for n in INPUT_NAMES])[1]))

    def f(slot: int | None, name: str | None, step: float) -> np.ndarray:
        x = [v + (step if k == slot else 0.0) for k, v in enumerate(x0)]
        assert c.set_continuous_states(x) == Status.OK
        assert c.set_real([VR[n] for n in base], [base[n] + (step if n == name else 0.0) for n in base]) == Status.OK
        values = [*c.get_derivatives()[1], *c.get_real([VR[n] for n in outputs])[1]]
        assert c.set_continuous_states(x0) == Status.OK
        assert c.set_real([VR[n] for n in base], list(base.values())) == Status.OK
        return np.array(values)

    f0 = f(None, None, 0.0)
    largest = {u: max(abs(v) for w, v in zip(units, f0) if w == u) for u in set(units)}
    scale = np.array([max(largest[u], 1e-12) for u in units])
    for slot, name in [*((k, None) for k in range(n_x)), *((None, n) for n in INPUT_NAMES)]:
        size = max(1.0, abs(x0[slot] if slot is not None else base[str(name)]))
        h = REF_STEP * size
        coarse, fine = ((f(slot, name, s) - f(slot, name, -s)) / (2 * s) for s in (h, h / 2))
        reference = (4 * fine - coarse) / 3
        curvature = np.abs(coarse - fine) / (0.75 * h * h)
        known = first_state + slot if slot is not None else VR[str(name)]
        status, values = c.directional_derivative(unknown, [known], [1.0])
        assert status == Status.OK
        derivative = np.array(values)
        if slot is not None and slot not in active:
            assert not derivative.any(), f"{case}: the inactive slot {CONTINUOUS_STATES[slot].name} moves something"
            continue
        tolerance = 2 * curvature * (EPS3 * size) ** 2 + ABS_TOL * scale / size + REL_TOL * np.abs(reference)
        worst = int(np.argmax(np.abs(derivative - reference) - tolerance))
        assert np.all(np.abs(derivative - reference) <= tolerance), (
            f"{case}, d/d {name or CONTINUOUS_STATES[int(slot)].name}: unknown {worst} = {derivative[worst]!r}, "
            f"reference {reference[worst]!r}, tolerance {tolerance[worst]:.3g}")
    c.close()


def test_model_exchange_directional_derivatives_through_fmpy(native_fmu):
    """CastorNative.fmu as Model Exchange in fmpy (FMU2Model): fmi2GetDirectionalDerivative of every
    der(state.<slot>) along state.delta and along F_load equals the central difference of the host's own
    fmi2SetContinuousStates / fmi2SetReal and fmi2GetDerivatives (step 1e-6 of the value's size: its
    truncation and rounding below 1e-7 of the derivatives' scale), the same numbers as in process."""
    import ctypes

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model
    from castor.spec.continuous import derivative_name, state_name

    md = read_model_description(str(native_fmu))
    assert md.modelExchange is not None and md.modelExchange.providesDirectionalDerivative
    vr = {v.name: v.valueReference for v in md.modelVariables}
    where = extract(str(native_fmu))
    fmu = FMU2Model(guid=md.guid, unzipDirectory=where, modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName="me_derivatives")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    n = len(CONTINUOUS_STATES)
    unknown = [vr[derivative_name(s)] for s in CONTINUOUS_STATES]
    buffer = (ctypes.c_double * n)()
    fmu.getContinuousStates(buffer, n)
    x0 = list(buffer)
    k = [s.name for s in CONTINUOUS_STATES].index("delta")

    def derivatives(x: list[float], F_load: float) -> np.ndarray:
        fmu.setContinuousStates((ctypes.c_double * n)(*x), n)
        fmu.setReal([vr["F_load"]], [F_load])
        out = (ctypes.c_double * n)()
        fmu.getDerivatives(out, n)
        return np.array(list(out))

    f0 = derivatives(x0, 0.0)
    scale = float(np.max(np.abs(f0)))
    for known, step in ((vr[state_name(CONTINUOUS_STATES[k])], 1e-6 * max(1.0, abs(x0[k]))), (vr["F_load"], 1e-6)):
        along_state = known != vr["F_load"]
        moved = [[v + (s if j == k and along_state else 0.0) for j, v in enumerate(x0)] for s in (step, -step)]
        loads = [0.0 if along_state else s for s in (step, -step)]
        reference = (derivatives(moved[0], loads[0]) - derivatives(moved[1], loads[1])) / (2 * step)
        derivatives(x0, 0.0)
        derivative = np.array(fmu.getDirectionalDerivative(unknown, [known], [1.0]))
        np.testing.assert_allclose(derivative, reference, rtol=1e-6, atol=1e-7 * scale / max(1.0, abs(x0[k])),
                                   err_msg=f"d der(x) / d {known}")
    fmu.terminate()
    fmu.freeInstance()
