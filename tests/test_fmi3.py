"""CastorNative3.fmu (FMI 3.0) against CastorNative.fmu (FMI 2.0): one component behind two glues.

The FMI 3.0 FMU must validate against the FMI 3.0 schema (fmpy ships its XSDs), declare the FMI
2.0 FMU's variables with the same value references, units, ranges and start values, and compute
the same numbers bit for bit in co-simulation (the same component, the same calls); its FMU state
is the component's record, so it is the FMI 2.0 FMU's byte for byte. A call in the wrong phase
or of a type the model has not is fmi3Error with a message that names the FMI 3.0 call.
"""

from __future__ import annotations

import ctypes
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.model_description import read_model_description
from fmpy.validation import validate_fmu

from castor.build.model_description_fmi3 import FMI3_TYPES, TIME_VALUE_REFERENCE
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
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == "CastorNative3"
    assert md.modelExchange is None
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.providesDirectionalDerivative
    members = zipfile.ZipFile(native3_fmu).namelist()
    listed = [f for c in md.buildConfigurations for s in c.sourceFileSets for f in s.sourceFiles]
    assert sorted(f"sources/{f}" for f in listed) == sorted(n for n in members if n.endswith(".c"))
    assert "binaries/x86_64-linux/CastorNative3.so" in members
    assert not [n for n in members if n.startswith(("binaries/linux64", "binaries/win64"))]


def test_the_variables_are_the_fmi2_fmus(native_fmu, native3_fmu):
    """Every variable of CastorNative.fmu, with its value reference, causality, unit, range, start value
    and description, as FMI 3.0's type of its FMI 2.0 one; plus FMI 3.0's independent 'time' at a
    reference of its own. The outputs' and initial unknowns' dependencies are the same variables."""
    two, three = read_model_description(str(native_fmu)), read_model_description(str(native3_fmu))
    by_name = {v.name: v for v in three.modelVariables}
    assert set(by_name) == {v.name for v in two.modelVariables} | {"time"}
    time = by_name.pop("time")
    assert (time.causality, time.valueReference, time.type, time.unit) == \
        ("independent", TIME_VALUE_REFERENCE, "Float64", "s")
    for v2 in two.modelVariables:
        v3 = by_name[v2.name]
        assert v3.type == FMI3_TYPES[v2.type], v2.name
        for attribute in ("valueReference", "causality", "initial", "unit", "min", "max", "description"):
            assert getattr(v3, attribute) == getattr(v2, attribute), (v2.name, attribute)
        assert (v3.start is None) == (v2.start is None), v2.name
        if v2.start is not None:
            assert float(v3.start == "true" if v2.type == "Boolean" else v3.start) == \
                float(v2.start == "true" if v2.type == "Boolean" else v2.start), v2.name
        # FMI 3.0 allows 'continuous' for floats only
        assert v3.variability == (v2.variability if v2.type == "Real" or v2.variability != "continuous"
                                  else "discrete"), v2.name

    def dependencies(unknowns):
        return {u.variable.name: sorted(d.name for d in (u.dependencies or [])) for u in unknowns}

    assert dependencies(three.outputs) == dependencies(two.outputs)
    assert dependencies(three.initialUnknowns) == dependencies(two.initialUnknowns)
    assert three.defaultExperiment.stopTime == two.defaultExperiment.stopTime
    assert [u.name for u in three.unitDefinitions] == sorted({u.name for u in two.unitDefinitions} | {"s"})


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
        assert slave.refused(f.enterEventMode).startswith("fmi3EnterEventMode: a co-simulation instance")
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
    """Event mode in co-simulation, Model Exchange and scheduled execution: no instance, and the host's
    logger hears why."""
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
