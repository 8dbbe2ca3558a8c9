"""CastorNative3.fmu (FMI 3.0) against CastorNative.fmu (FMI 2.0): one component behind two glues.

The FMI 3.0 FMU must validate against the FMI 3.0 schema (fmpy ships its XSDs), declare the FMI
2.0 FMU's variables with the same value references, units, ranges and start values, and compute
the same numbers bit for bit in co-simulation (the same component, the same calls); its FMU state
is the component's record, so it is the FMI 2.0 FMU's byte for byte. Its Model Exchange interface,
integrated by fmpy's CVode, agrees with co-simulation to the integrators' tolerances. A call in the
wrong phase or of a type the model has not is fmi3Error with a message that names the FMI 3.0 call.
"""

from __future__ import annotations

import ctypes
import pathlib
import xml.etree.ElementTree as ET
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.model_description import read_model_description
from fmpy.validation import validate_fmu

from castor.build.model_description_fmi3 import (EVENT_INDICATOR_REFERENCES, FMI3_TYPES, INDICATOR_PREFIX,
                                                 TIME_VALUE_REFERENCE)
from castor.spec.continuous import CONTINUOUS_STATES, EVENT_INDICATORS, derivative_name, state_name
from castor.spec.variables import CATALOGUE

VR = {v.name: vr for vr, v in enumerate(CATALOGUE)}
# each test builds or runs the FMU through fmpy (about a second each, the build once)
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def unzipped3(native3_fmu, tmp_path_factory):
    where = tmp_path_factory.mktemp("native3_unzipped")
    zipfile.ZipFile(native3_fmu).extractall(where)
    return where


class Slave:
    """An FMI 3.0 co-simulation instance of the FMU (fmpy's FMU3Slave) that keeps its log messages."""

    def __init__(self, unzipped, **instantiate):
        md = read_model_description(str(unzipped))
        self.messages: list[str] = []

        def log(env, status, category, message):
            self.messages.append(f"[{status}] {message.decode()}")

        self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(unzipped),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName="castor3")
        self.fmu.instantiate(loggingOn=False, logMessage=log, **instantiate)

    def refused(self, call, *args) -> str:
        """The message of a call the FMU refuses with fmi3Error."""
        self.messages.clear()
        with pytest.raises(FMICallException, match=r"status 3 \(error\)"):
            call(*args)
        assert self.messages and self.messages[-1].startswith("[3] "), self.messages
        return self.messages[-1][4:]

    def close(self) -> None:
        self.fmu.freeInstance()


def test_it_validates_against_the_fmi3_schema(native3_fmu):
    """fmpy's validator (the FMI 3.0 XSDs, the ModelStructure, start values, units, one independent
    variable) finds no problem; the build description names exactly the C files of sources/, and the
    binaries sit in FMI 3.0's platform folders."""
    assert validate_fmu(str(native3_fmu)) == []
    md = read_model_description(str(native3_fmu), validate=True)
    assert md.fmiVersion == "3.0"
    for interface in (md.coSimulation, md.modelExchange):
        assert interface.modelIdentifier == "CastorNative3"
        assert interface.canGetAndSetFMUstate and interface.canSerializeFMUstate
    root = ET.fromstring(zipfile.ZipFile(native3_fmu).read("modelDescription.xml"))   # what fmpy does not read
    for tag in ("ModelExchange", "CoSimulation"):
        element = root.find(tag)
        assert element is not None, tag
        assert element.get("providesDirectionalDerivatives") == element.get("providesAdjointDerivatives") == "true"
    assert root.find("CoSimulation").get("maxOutputDerivativeOrder") == "1"
    assert md.numberOfContinuousStates == len(CONTINUOUS_STATES)
    assert md.numberOfEventIndicators == len(EVENT_INDICATORS)
    members = zipfile.ZipFile(native3_fmu).namelist()
    listed = [f for c in md.buildConfigurations for s in c.sourceFileSets for f in s.sourceFiles]
    assert sorted(f"sources/{f}" for f in listed) == sorted(n for n in members if n.endswith(".c"))
    assert "binaries/x86_64-linux/CastorNative3.so" in members
    assert not [n for n in members if n.startswith(("binaries/linux64", "binaries/win64"))]


def test_the_variables_are_the_fmi2_fmus(native_fmu, native3_fmu):
    """Every variable of CastorNative.fmu, with its value reference, causality, unit, range, start value,
    nominal and description, as FMI 3.0's type of its FMI 2.0 one; the continuous states and their
    derivatives at the references after the catalogue's (castor.spec.continuous); plus what FMI 3.0 has
    and FMI 2.0 has not: the independent 'time' and the event indicators as variables, at references of
    their own. The outputs' and initial unknowns' dependencies are the same variables."""
    two, three = read_model_description(str(native_fmu)), read_model_description(str(native3_fmu))
    by_name = {v.name: v for v in three.modelVariables}
    states = [state_name(slot) for slot in CONTINUOUS_STATES] + [derivative_name(slot) for slot in CONTINUOUS_STATES]
    indicators = [INDICATOR_PREFIX + i.name for i in EVENT_INDICATORS]
    assert set(by_name) == {v.name for v in two.modelVariables} | {"time", *states, *indicators}
    time = by_name.pop("time")
    assert (time.causality, time.valueReference, time.type, time.unit) == \
        ("independent", TIME_VALUE_REFERENCE, "Float64", "s")
    assert [by_name.pop(name).valueReference for name in indicators] == list(EVENT_INDICATOR_REFERENCES)
    assert [by_name[name].valueReference for name in states] == \
        list(range(len(CATALOGUE), len(CATALOGUE) + 2 * len(CONTINUOUS_STATES)))
    for v2 in two.modelVariables:
        v3 = by_name[v2.name]
        assert v3.type == FMI3_TYPES[v2.type], v2.name
        for attribute in ("valueReference", "causality", "initial", "unit", "min", "max", "nominal", "description"):
            assert getattr(v3, attribute) == getattr(v2, attribute), (v2.name, attribute)
        assert (v3.start is None) == (v2.start is None), v2.name
        if v2.start is not None:
            assert float(v3.start == "true" if v2.type == "Boolean" else v3.start) == \
                float(v2.start == "true" if v2.type == "Boolean" else v2.start), v2.name
        # FMI 3.0 allows 'continuous' for floats only
        assert v3.variability == (v2.variability if v2.type == "Real" or v2.variability != "continuous"
                                  else "discrete"), v2.name
    for slot in CONTINUOUS_STATES:
        derivative = by_name[derivative_name(slot)]
        assert derivative.derivative is by_name[state_name(slot)], slot.name

    def dependencies(unknowns):
        return {u.variable.name: sorted(d.name for d in (u.dependencies or [])) for u in unknowns}

    assert dependencies(three.outputs) == dependencies(two.outputs)
    initial3 = dependencies(three.initialUnknowns)
    assert {k: v for k, v in initial3.items() if k in by_name and by_name[k].name not in states} == \
        {k: v for k, v in dependencies(two.initialUnknowns).items() if k not in states}
    assert set(states) <= set(initial3)
    assert [u.variable.name for u in three.derivatives] == [derivative_name(slot) for slot in CONTINUOUS_STATES]
    assert three.defaultExperiment.stopTime == two.defaultExperiment.stopTime
    assert {u.name for u in three.unitDefinitions} >= {u.name for u in two.unitDefinitions} | {"s"}


CASES = {
    "Fig. 4": {},
    "elastic tyre": dict(tyre=1, sigma=30.0, F_load=2000.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_co_simulation_equals_fmi2_bit_for_bit(native_fmu, native3_fmu, case):
    """fmpy's simulate_fmu on each FMU with the same settings: every output at every communication
    point equal bit for bit (the same component; the glues only map the calls)."""
    def run(fmu):
        return fmpy.simulate_fmu(str(fmu), stop_time=0.3, step_size=1e-3, output_interval=1e-3,
                                 start_values=CASES[case], output=[v.name for v in CATALOGUE
                                                                  if v.causality == "output"])

    two, three = run(native_fmu), run(native3_fmu)
    assert len(two) == len(three) == 301
    assert two.dtype.names == three.dtype.names
    for name in two.dtype.names:
        np.testing.assert_array_equal(three[name], two[name], err_msg=name)
    assert np.ptp(two["delta"]) > 1e-3          # a run that moves (Fig. 4 starts with a steer rate)


def _run_steps(fmu: FMU3Slave, start: float, n: int, names=("delta", "delta_dot", "F_A_y")) -> list[list[float]]:
    rows = []
    for k in range(n):
        fmu.doStep(start + k * 1e-3, 1e-3)
        rows.append(fmu.getFloat64([VR[n] for n in names]))
    return rows


def test_the_fmu_state_round_trips_and_is_the_fmi2_record(native_fmu, unzipped3, tmp_path):
    """Saved at 0.1 s, serialized, deserialized into a new handle and restored after 0.1 s more: the
    next 0.1 s repeat bit for bit; and the serialized bytes are the FMI 2.0 FMU's record at the same
    point, byte for byte (one component, one version-free record)."""
    slave = Slave(unzipped3)
    f = slave.fmu
    try:
        f.enterInitializationMode(startTime=0.0)
        f.setInt32([VR["tyre"]], [1])
        f.exitInitializationMode()
        _run_steps(f, 0.0, 100)
        state = f.getFMUState()
        blob = f.serializeFMUState(state)
        first = _run_steps(f, 0.1, 100)
        restored = f.deserializeFMUState(blob)
        f.setFMUState(restored)
        assert f.getFloat64([TIME_VALUE_REFERENCE]) == [pytest.approx(0.1, abs=1e-12)]
        again = _run_steps(f, 0.1, 100)
        f.freeFMUState(state)
        f.freeFMUState(restored)
    finally:
        slave.close()
    assert again == first
    from fmpy.fmi2 import FMU2Slave
    where = tmp_path / "two"
    zipfile.ZipFile(native_fmu).extractall(where)
    md = read_model_description(str(where))
    two = FMU2Slave(guid=md.guid, unzipDirectory=str(where), modelIdentifier="CastorNative")
    two.instantiate()
    try:
        two.setupExperiment(startTime=0.0)
        two.enterInitializationMode()
        two.setInteger([VR["tyre"]], [1])
        two.exitInitializationMode()
        for k in range(100):
            two.doStep(k * 1e-3, 1e-3)
        assert two.serializeFMUstate(two.getFMUstate()) == bytes(blob)
    finally:
        two.freeInstance()


def test_values_of_each_type_and_the_time(unzipped3):
    """Float64, Int32 (the model selector tyre) and Boolean read and set as in FMI 2.0; 'time' reads the
    model's time and cannot be set; a type the model has not names the variable's own type."""
    slave = Slave(unzipped3)
    f = slave.fmu
    try:
        assert f.getInt32([VR["tyre"]]) == [0]
        f.setInt32([VR["tyre"]], [1])
        assert f.getInt32([VR["tyre"]]) == [1]
        assert f.getBoolean([VR["rigid_lateral"]]) == [True]
        f.setBoolean([VR["rigid_lateral"]], [False])
        assert f.getBoolean([VR["rigid_lateral"]]) == [False]
        assert slave.refused(f.setInt32, [VR["tyre"]], [2]) == \
            "fmi3SetInt32: parameter 'tyre' = 2 is invalid: allowed a tyre model: 0 (rigid) or 1 (elastic)"
        assert slave.refused(f.setFloat64, [TIME_VALUE_REFERENCE], [1.0]) == (
            f"fmi3SetFloat64: variable 'time' (valueReference {TIME_VALUE_REFERENCE}) is the independent variable: "
            "it cannot be set")
        assert slave.refused(f.getInt8, [VR["sigma"]]) == (
            f"fmi3GetInt8: variable 'sigma' (valueReference {VR['sigma']}) is a Float64, not a Int8 "
            "(CastorNative3 has no Int8 variable)")
        assert slave.refused(f.getFloat64, [VR["sigma"]], 2).startswith(
            "fmi3GetFloat64: nValues = 2 for 1 value references: allowed nValues = nValueReferences")
        f.enterInitializationMode(startTime=0.5)
        f.exitInitializationMode()
        assert f.getFloat64([TIME_VALUE_REFERENCE, VR["sigma"], TIME_VALUE_REFERENCE]) == [0.5, 30.0, 0.5]
        assert f.doStep(0.5, 1e-3) == (False, False, False, pytest.approx(0.501, abs=1e-15))
        assert f.getFloat64([TIME_VALUE_REFERENCE]) == [pytest.approx(0.501, abs=1e-15)]
        assert f.getBoolean([VR["contact_ok"]]) == [True]
    finally:
        slave.close()


def test_wrong_phase_calls_are_errors_with_a_message(unzipped3):
    """The component's life cycle through FMI 3.0's calls: each refusal is fmi3Error, its message starts
    with the FMI 3.0 call; the experiment of fmi3EnterInitializationMode is checked like FMI 2.0's."""
    slave = Slave(unzipped3)
    f = slave.fmu
    try:
        assert slave.refused(f.doStep, 0.0, 1e-3) == \
            "fmi3DoStep: a step is illegal in state 'instantiated' (allowed in: stepping)"
        assert slave.refused(f.exitInitializationMode).startswith(
            "fmi3ExitInitializationMode: ending initialization is illegal in state 'instantiated'")
        assert slave.refused(f.enterInitializationMode, None, float("nan")) == \
            "fmi3EnterInitializationMode: start time = nan s is invalid: allowed a finite time"
        assert slave.refused(f.enterInitializationMode, None, 1.0, 0.5).startswith(
            "fmi3EnterInitializationMode: stop time = 0.5 s is invalid: allowed a time at or after the start time")
        assert "tolerance = -1.0 is invalid" in slave.refused(f.enterInitializationMode, -1.0, 0.0)
        f.enterInitializationMode(startTime=0.0, stopTime=0.002)
        assert slave.refused(f.enterInitializationMode).startswith(
            "fmi3EnterInitializationMode: entering initialization is illegal in state 'initialization mode'")
        f.exitInitializationMode()
        assert slave.refused(f.setFloat64, [VR["sigma"]], [40.0]).startswith(
            "fmi3SetFloat64: parameter 'sigma' is fixed")
        assert slave.refused(f.enterEventMode) == (
            "fmi3EnterEventMode: entering event mode is illegal in an instance of co-simulation (Model Exchange's, "
            "allowed in: event mode, continuous-time mode)")
        f.doStep(0.0, 1e-3)
        assert slave.refused(f.doStep, 1e-3, 2e-3).startswith(
            "fmi3DoStep: the step from t = 0.001 s over 0.002 s ends past the experiment's stopTime = 0.002 s")
        f.terminate()
        assert slave.refused(f.doStep, 1e-3, 1e-3).startswith("fmi3DoStep: a step is illegal in state 'terminated'")
        f.reset()
        assert f.getFloat64([TIME_VALUE_REFERENCE]) == [0.0]
    finally:
        slave.close()


def test_what_the_fmu_does_not_provide_is_refused_at_instantiation(unzipped3):
    """Event mode in co-simulation, another FMU's token and scheduled execution: no instance, and the
    host's logger hears why."""
    messages = []

    def log(env, status, category, message):
        messages.append(message.decode())

    md = read_model_description(str(unzipped3))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(unzipped3), modelIdentifier="CastorNative3")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(eventModeUsed=True, logMessage=log)
    wrong = FMU3Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(unzipped3),
                      modelIdentifier="CastorNative3")
    with pytest.raises(Exception, match="Failed to instantiate"):
        wrong.instantiate(logMessage=log)
    lib = ctypes.CDLL(str(unzipped3 / "binaries" / "x86_64-linux" / "CastorNative3.so"))
    callback = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)(
        lambda env, status, category, message: messages.append(message.decode()))
    lib.fmi3InstantiateScheduledExecution.restype = ctypes.c_void_p
    assert lib.fmi3InstantiateScheduledExecution(b"x", md.guid.encode(), None, False, False, None, callback,
                                                 None, None, None) is None
    assert messages == [
        "fmi3InstantiateCoSimulation: eventModeUsed = true, but CastorNative3 has no event mode in co-simulation "
        '(hasEventMode="false")',
        f"fmi3InstantiateCoSimulation: the instantiationToken is not this FMU's {md.guid}: the model description "
        "and the binary come from different builds",
        "fmi3InstantiateScheduledExecution: CastorNative3 provides no scheduled execution (it has no clocks)"]


ME_OUTPUTS = ["delta", "delta_dot", "psi", "F_A_y"]


@pytest.mark.parametrize("case", list(CASES))
def test_model_exchange_agrees_with_co_simulation(native3_fmu, case):
    """fmpy's CVode on the Model Exchange interface against the co-simulation interface (DOP853 inside the
    FMU): at CVode's relative tolerance 1e-10 every output agrees to 1e-6 of its largest magnitude
    (measured 1.1e-7 on Fig. 4, 8.5e-9 on the elastic tyre), and the difference shrinks by more than
    10x from 1e-8 to 1e-10 (measured 40-90x): it is CVode's error, converging, not a model difference."""
    def run(**options):
        return fmpy.simulate_fmu(str(native3_fmu), stop_time=0.3, output_interval=1e-3, start_values=CASES[case],
                                 output=ME_OUTPUTS, **options)

    cs = run(step_size=1e-3)
    errors = {}
    for tolerance in (1e-8, 1e-10):
        me = run(fmi_type="ModelExchange", relative_tolerance=tolerance)
        np.testing.assert_allclose(me["time"], cs["time"], rtol=0, atol=1e-12)
        errors[tolerance] = {name: float(np.max(np.abs(me[name] - cs[name])) / np.max(np.abs(cs[name])))
                             for name in ME_OUTPUTS}
    assert max(errors[1e-10].values()) < 1e-6, errors
    assert all(errors[1e-10][name] < errors[1e-8][name] / 10 for name in ME_OUTPUTS), errors


def test_model_exchange_calls_and_their_phases(unzipped3):
    """The continuous-time API through FMI 3.0's Model Exchange calls: the numbers of states and indicators,
    the states read after initialization, a derivative that is the rate of its state, a state derivative's
    directional derivative against a central difference (step 1e-6 rad: truncation ~1e-12 relative) and
    its adjoint equal to it, the calls of the other mode refused with the phases allowed, and the event
    indicators read as the variables indicator.<name> too."""
    from fmpy.fmi3 import FMU3Model
    md = read_model_description(str(unzipped3))
    messages: list[str] = []
    fmu = FMU3Model(guid=md.guid, unzipDirectory=str(unzipped3), modelIdentifier="CastorNative3")
    fmu.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    n, nz = len(CONTINUOUS_STATES), len(EVENT_INDICATORS)
    slot = {s.name: k for k, s in enumerate(CONTINUOUS_STATES)}
    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()                        # Model Exchange: in event mode now
        assert fmu.getNumberOfContinuousStates() == n and fmu.getNumberOfEventIndicators() == nz
        def read(call, size: int) -> list[float]:
            values = (ctypes.c_double * size)()
            call(values, size)
            return list(values)

        x = read(fmu.getContinuousStates, n)
        dx = read(fmu.getContinuousStateDerivatives, n)
        assert x[slot["delta_dot"]] == fmu.getFloat64([VR["delta_dot"]])[0]
        assert dx[slot["delta"]] == x[slot["delta_dot"]]    # d(delta)/dt is the steer rate
        assert read(fmu.getNominalsOfContinuousStates, n) == [s.nominal for s in CONTINUOUS_STATES]
        z = read(fmu.getEventIndicators, nz)
        assert fmu.getFloat64(list(EVENT_INDICATOR_REFERENCES)) == z
        assert z[[i.name for i in EVENT_INDICATORS].index("normal_force")] > 0     # the wheel is on the ground
        states = (ctypes.c_double * n)(*x)
        with pytest.raises(FMICallException):
            fmu.setContinuousStates(states, n)
        assert messages[-1] == ("fmi3SetContinuousStates: setting the continuous states is illegal in state "
                                "'event mode' (allowed in: continuous-time mode)")
        assert fmu.updateDiscreteStates() == (False, False, False, False, False, 0.0)
        fmu.enterContinuousTimeMode()
        states[slot["delta"]] += 0.01
        fmu.setTime(1e-3)
        fmu.setContinuousStates(states, n)
        assert fmu.getFloat64([VR["delta"], TIME_VALUE_REFERENCE]) == [states[slot["delta"]], 1e-3]
        assert fmu.completedIntegratorStep() == (False, False)
        # d der(state.delta_dot) / d state.delta against a central difference of the host's own calls
        unknown, known = len(CATALOGUE) + n + slot["delta_dot"], len(CATALOGUE) + slot["delta"]
        derivative = fmu.getDirectionalDerivative([unknown], [known], [1.0])[0]
        sides = []
        for sign in (1, -1):
            shifted = (ctypes.c_double * n)(*states)
            shifted[slot["delta"]] += sign * 1e-6
            fmu.setContinuousStates(shifted, n)
            sides.append(read(fmu.getContinuousStateDerivatives, n)[slot["delta_dot"]])
        fmu.setContinuousStates(states, n)
        assert derivative == pytest.approx((sides[0] - sides[1]) / 2e-6, rel=1e-6)
        assert fmu.getAdjointDerivative([unknown], [known], [1.0], 1)[0] == derivative
        flags = [ctypes.c_bool() for _ in range(3)]
        last = ctypes.c_double()
        with pytest.raises(FMICallException):
            fmu.fmi3DoStep(fmu.component, 1e-3, 1e-3, True, *[ctypes.byref(f) for f in flags], ctypes.byref(last))
        assert messages[-1].startswith("fmi3DoStep: a step is illegal in an instance of Model Exchange"), messages[-1]
        with pytest.raises(FMICallException):
            fmu.setFloat64([EVENT_INDICATOR_REFERENCES[0]], [1.0])
        assert messages[-1] == (f"fmi3SetFloat64: variable 'indicator.{EVENT_INDICATORS[0].name}' (valueReference "
                                f"{EVENT_INDICATOR_REFERENCES[0]}) is an event indicator, calculated: it cannot be set")
        fmu.enterEventMode()
        fmu.terminate()
    finally:
        fmu.freeInstance()


DERIVATIVE_UNKNOWNS = ["delta", "delta_dot", "F_A_y", "M_A_z", "F_lat"]
DERIVATIVE_KNOWNS = ["v", "F_load", "M_steer", "y_support"]


def test_directional_and_adjoint_derivatives(native_fmu, unzipped3, tmp_path):
    """fmi3GetDirectionalDerivative is the FMI 2.0 FMU's fmi2GetDirectionalDerivative at the same point, bit
    for bit (one component); against central differences of fmi3SetFloat64 / fmi3GetFloat64 about the
    point (the FMU state restored between them, step 1e-5 of the input's size: truncation ~1e-10) it agrees
    to 1e-6 relative, 1e-8 of the outputs' scale absolute (docs/fmu_interface.md, "Directional
    derivatives"); fmi3GetAdjointDerivative satisfies w . (J v) = (J^T w) . v to 1e-7 of the terms' size,
    and the output derivatives are the FMI 2.0 FMU's too."""
    from fmpy.fmi2 import FMU2Slave
    unknowns, knowns = [VR[n] for n in DERIVATIVE_UNKNOWNS], [VR[n] for n in DERIVATIVE_KNOWNS]
    rng = np.random.default_rng(3)
    v, w = rng.normal(size=len(knowns)), rng.normal(size=len(unknowns))
    slave = Slave(unzipped3)
    f = slave.fmu
    try:
        f.enterInitializationMode(startTime=0.0)
        f.exitInitializationMode()
        _run_steps(f, 0.0, 20)
        jv = f.getDirectionalDerivative(unknowns, knowns, list(v), len(unknowns))
        jtw = f.getAdjointDerivative(unknowns, knowns, list(w), len(knowns))
        rates = f.getOutputDerivatives(unknowns, [1] * len(unknowns))
        state, u0 = f.getFMUState(), np.array(f.getFloat64(knowns))
        columns = []
        for j in range(len(knowns)):
            h = 1e-5 * max(abs(u0[j]), 1.0)
            sides = []
            for sign in (1, -1):
                f.setFMUState(state)
                f.setFloat64([knowns[j]], [u0[j] + sign * h])
                sides.append(np.array(f.getFloat64(unknowns)))
            columns.append((sides[0] - sides[1]) / (2 * h))
        f.setFMUState(state)
        f.freeFMUState(state)
    finally:
        slave.close()
    reference = np.array(columns).T @ v
    scale = np.max(np.abs(reference))
    np.testing.assert_allclose(jv, reference, rtol=1e-6, atol=1e-8 * scale)
    np.testing.assert_allclose(np.dot(w, jv), np.dot(jtw, v), rtol=1e-7, atol=1e-7 * np.abs(w) @ np.abs(jv))
    where = tmp_path / "two"
    zipfile.ZipFile(native_fmu).extractall(where)
    md = read_model_description(str(where))
    two = FMU2Slave(guid=md.guid, unzipDirectory=str(where), modelIdentifier="CastorNative")
    two.instantiate()
    try:
        two.setupExperiment(startTime=0.0)
        two.enterInitializationMode()
        two.exitInitializationMode()
        for k in range(20):
            two.doStep(k * 1e-3, 1e-3)
        assert two.getDirectionalDerivative(unknowns, knowns, list(v)) == jv
        assert two.getRealOutputDerivatives(unknowns, [1] * len(unknowns)) == rates
    finally:
        two.freeInstance()


def test_derivative_arguments_are_refused_naming_them(unzipped3):
    """Counts that are not one per scalar, the glue's variables and an input as an unknown: fmi3Error."""
    slave = Slave(unzipped3)
    f = slave.fmu
    try:
        f.enterInitializationMode(startTime=0.0)
        f.exitInitializationMode()
        assert slave.refused(f.getDirectionalDerivative, [VR["delta"]], [VR["v"]], [1.0, 2.0], 1) == \
            "fmi3GetDirectionalDerivative: nSeed = 2, nSensitivity = 1: allowed nSeed = 1 and nSensitivity = 1 " \
            "(every variable is a scalar)"
        assert slave.refused(f.getAdjointDerivative, [TIME_VALUE_REFERENCE], [VR["v"]], [1.0], 1).startswith(
            "fmi3GetAdjointDerivative: 'time' and the event indicators are no unknowns or knowns of a derivative")
        assert slave.refused(f.getDirectionalDerivative, [VR["v"]], [VR["v"]], [1.0], 1).startswith(
            "fmi3GetDirectionalDerivative: ")
        assert slave.refused(f.getAdjointDerivative, [VR["delta"]], [VR["v"]], [float("nan")], 1) == \
            "fmi3GetAdjointDerivative: seed[0] is not finite: allowed a finite seed"
    finally:
        slave.close()


def test_castors_fmi2_host_refuses_it_in_one_line(native3_fmu, tmp_path):
    """castor simulate (whose host, castor.host.runner, drives FMI 2.0 FMUs) names the FMI version and the
    FMI 2.0 twin in one line, exit 2 (it was fmpy's traceback: no binaries/linux64)."""
    import subprocess
    import sys
    castor = pathlib.Path(sys.executable).with_name("castor")
    proc = subprocess.run([str(castor), "simulate", "--fmu", str(native3_fmu), "--out", str(tmp_path / "r.csv")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "is an FMI 3.0 FMU: castor runs FMI 2.0 co-simulation FMUs" in proc.stderr, proc.stderr
    assert not (tmp_path / "r.csv").exists()


def test_the_build_is_reproducible(native3_fmu, tmp_path):
    """A second build in another folder gives the same bytes (the GUID is the content's, the members'
    dates fixed, the binaries compiled reproducibly as CastorNative.fmu's), and the token is the GUID that
    the binaries compare at instantiation."""
    from castor.build.builder import build_native_fmu3
    again = build_native_fmu3(tmp_path / "elsewhere" / "CastorNative3.fmu")
    assert again.read_bytes() == native3_fmu.read_bytes()
    archive = zipfile.ZipFile(again)
    token = ET.fromstring(archive.read("modelDescription.xml")).get("instantiationToken")
    assert f'#define CASTOR_GUID "{token}"'.encode() in archive.read("sources/castor_guid.h")
    assert token.encode() in archive.read("binaries/x86_64-linux/CastorNative3.so")
