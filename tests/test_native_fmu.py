"""CastorNative.fmu against Castor.fmu: one component behind both, so one interface and the same numbers."""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from castor.host.runner import CastorFMU
from castor.spec.continuous import CONTINUOUS_STATES, EVENT_INDICATORS, derivative_name, state_name
from castor.spec.variables import CATALOGUE

# what the two model descriptions may differ in: who they are, what a host needs to run them, and the
# derivatives that only the C glue serves (castor_derivatives.c; pythonfmu's export layer has no such calls)
OWN_ATTRIBUTES = {"guid", "generationTool"}
OWN_COSIMULATION = {"modelIdentifier", "needsExecutionTool", "providesDirectionalDerivative",
                    "maxOutputDerivativeOrder", "canInterpolateInputs"}


def _root(fmu) -> ET.Element:
    return ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))


def test_the_two_fmus_declare_the_same_interface(castor_fmu, native_fmu):
    """Same modelName, variables, value references, units, ranges, start values, log categories,
    default experiment and ModelStructure (a script or an SSP swaps one for the other); their own GUID
    and modelIdentifier (both load in one process); only the native one needs no execution tool and
    lists its sources."""
    a, b = _root(castor_fmu), _root(native_fmu)
    assert {k: v for k, v in a.attrib.items() if k not in OWN_ATTRIBUTES} == \
        {k: v for k, v in b.attrib.items() if k not in OWN_ATTRIBUTES | {"numberOfEventIndicators"}}
    b = _without_model_exchange(b)
    assert a.get("guid") != b.get("guid")
    cs_a, cs_b = a.find("CoSimulation"), b.find("CoSimulation")
    assert (cs_a.get("modelIdentifier"), cs_b.get("modelIdentifier")) == ("Castor", "CastorNative")
    assert (cs_a.get("needsExecutionTool"), cs_b.get("needsExecutionTool")) == ("true", "false")
    assert {k: v for k, v in cs_a.attrib.items() if k not in OWN_COSIMULATION} == \
        {k: v for k, v in cs_b.attrib.items() if k not in OWN_COSIMULATION}
    listed = [f.get("name") for f in cs_b.find("SourceFiles")]
    members = zipfile.ZipFile(native_fmu).namelist()
    assert listed and all(f"sources/{name}" in members for name in listed)
    assert {n for n in members if n.startswith("sources/") and n.endswith(".c")} == {f"sources/{n}" for n in listed}
    for section in ("UnitDefinitions", "LogCategories", "DefaultExperiment", "ModelVariables", "ModelStructure"):
        assert [(e.tag, e.attrib) for e in a.find(section).iter()] == \
            [(e.tag, e.attrib) for e in b.find(section).iter()], section


def _without_model_exchange(root: ET.Element) -> ET.Element:
    """The native model description less what Model Exchange adds (castor.spec.continuous): the element,
    the state variables after the catalogue's, the outputs' dependencies on them, the Derivatives and their
    initial unknowns."""
    n = len(CATALOGUE)
    root.remove(root.find("ModelExchange"))
    variables = root.find("ModelVariables")
    for sv in list(variables)[n:]:
        variables.remove(sv)
    structure = root.find("ModelStructure")
    structure.remove(structure.find("Derivatives"))
    for unknown in structure.find("Outputs"):
        inputs = [i for i in unknown.get("dependencies").split() if int(i) <= n]
        unknown.set("dependencies", " ".join(inputs))
        if inputs:
            unknown.set("dependenciesKind", " ".join("dependent" for _ in inputs))
        elif "dependenciesKind" in unknown.attrib:
            del unknown.attrib["dependenciesKind"]
    initial = structure.find("InitialUnknowns")
    for unknown in list(initial):
        if int(unknown.get("index")) > n:
            initial.remove(unknown)
    return root


def test_the_native_fmu_offers_model_exchange_with_the_states_of_the_slot_table(native_fmu):
    """One ModelExchange element beside CoSimulation; a state variable per slot of castor.spec.continuous
    with its nominal, a derivative pointing to it; Derivatives in slot order; as many event indicators as
    castor.spec.continuous lists (fmpy reads the counts)."""
    from fmpy import read_model_description
    root = _root(native_fmu)
    assert [e.tag for e in root][:2] == ["ModelExchange", "CoSimulation"]
    variables = list(root.find("ModelVariables"))
    n, k = len(CATALOGUE), len(CONTINUOUS_STATES)
    states, derivatives = variables[n:n + k], variables[n + k:]
    assert [sv.get("name") for sv in states] == [state_name(s) for s in CONTINUOUS_STATES]
    assert [sv.get("name") for sv in derivatives] == [derivative_name(s) for s in CONTINUOUS_STATES]
    assert [int(sv.get("valueReference")) for sv in states + derivatives] == list(range(n, n + 2 * k))
    assert [float(sv.find("Real").get("nominal")) for sv in states] == [s.nominal for s in CONTINUOUS_STATES]
    assert [int(sv.find("Real").get("derivative")) for sv in derivatives] == list(range(n + 1, n + k + 1))
    listed = [int(u.get("index")) for u in root.find("ModelStructure").find("Derivatives")]
    assert listed == list(range(n + k + 1, n + 2 * k + 1))
    # the measured dependencies (castor.build.dependencies): der(state.delta) is state.delta_dot, delta the state
    index = {sv.get("name"): i for i, sv in enumerate(variables, start=1)}
    derivative_of_delta = root.find("ModelStructure").find("Derivatives")[[s.name for s in CONTINUOUS_STATES]
                                                                          .index("delta")]
    assert derivative_of_delta.get("dependencies") == str(index["state.delta_dot"])
    outputs = {variables[int(u.get("index")) - 1].get("name"): u.get("dependencies").split()
               for u in root.find("ModelStructure").find("Outputs")}
    assert outputs["delta"] == [str(index["state.delta"])]
    assert str(index["state.delta_dot"]) in outputs["F_normal"] and str(index["F_load"]) in outputs["F_normal"]
    md = read_model_description(str(native_fmu))
    assert (md.numberOfContinuousStates, md.numberOfEventIndicators) == (k, len(EVENT_INDICATORS))


def test_the_native_binary_holds_no_python(native_fmu, tmp_path):
    """No Python symbol is needed by the linux64 binary: it loads in a process without libpython."""
    zipfile.ZipFile(native_fmu).extract("binaries/linux64/CastorNative.so", tmp_path)
    nm = subprocess.run(["nm", "-D", "--undefined-only", str(tmp_path / "binaries/linux64/CastorNative.so")],
                        capture_output=True, text=True, check=True).stdout
    needed = {line.split()[-1] for line in nm.splitlines() if line.strip()}
    assert not [s for s in needed if s.startswith(("Py", "_Py"))], needed
    exported = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries/linux64/CastorNative.so")],
                              capture_output=True, text=True, check=True).stdout
    names = {line.split()[-1] for line in exported.splitlines() if line.strip()}
    # the FMI API and nothing else: the component's functions stay internal (no interposition)
    assert names and all(n.startswith("fmi2") for n in names), sorted(n for n in names if not n.startswith("fmi2"))


CASES = {
    "Fig. 4": ({}, {}),
    "tyre, friction, freeplay, elastic support": (
        dict(tyre=1, rigid_lateral=False, M_friction=2.0, K_steer=800.0, freeplay=0.004, alpha_sat=0.2, rake=0.1),
        {"F_load": 600.0, "vy_support": 0.05}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_both_fmus_compute_the_same_numbers_bit_for_bit(castor_fmu, native_fmu, case):
    """The same component and the same calls: equal outputs at every communication point, bit for bit,
    including an input jump (v 40 -> 32 m/s at 0.15 s) and its impulse."""
    parameters, inputs = CASES[case]

    def run(fmu):
        with CastorFMU(fmu) as f:
            return f.run(parameters=parameters, inputs={**inputs, "v": lambda t: 40.0 if t < 0.15 else 32.0},
                         stop_time=0.3, step_size=1e-3).raise_for_error()

    a, b = run(castor_fmu), run(native_fmu)
    assert a.data.keys() == b.data.keys()
    for name in a.data:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    # the speed jump's impulse is the largest; the moving support held by the master restarts each step
    # from the y_support it set (docs/fmu_interface.md), a consistent state: rounding-level impulses
    k = int(np.argmax(np.abs(a["J_A_x"])))
    assert a.t[k] == pytest.approx(0.151) and abs(a["J_A_x"][k]) > 1e-3
    assert np.abs(np.delete(a["J_A_x"], k)).max() < 1e-9


def test_a_state_saved_by_one_fmu_restores_into_the_other(castor_fmu, native_fmu):
    """The saved state is the component's record in both: serialized by Castor.fmu, deserialized by
    CastorNative.fmu, the run continues exactly as in the first."""
    with CastorFMU(castor_fmu, "py") as a, CastorFMU(native_fmu, "c") as b:
        a.initialize({"sigma": 45.0, "tyre": 1})
        for _ in range(200):
            a.step(1e-3)
        state, t_saved = a.get_state(), a.time
        blob = a.serialize_state(state)
        b.initialize({})
        b.set_state(b.deserialize_state(blob), t_saved)
        rows = []
        for inst in (a, b):
            values = []
            for _ in range(100):
                inst.step(1e-3)
                values.append(list(inst.get(["delta", "y_tyre", "F_A_y"]).values()))
            rows.append(values)
    assert rows[0] == rows[1]


def _refused(fmu: CastorFMU, call, *args) -> str:
    """The message of a call the FMU refuses with fmi2Error."""
    from fmpy.fmi1 import FMICallException
    fmu.messages.clear()
    with pytest.raises(FMICallException):
        call(*args)
    assert fmu.messages and fmu.messages[-1].startswith("[error] "), fmu.messages
    return fmu.messages[-1][len("[error] "):]


def test_each_fmu_prefixes_the_fmi_call_and_names_its_own_model(castor_fmu, native_fmu):
    """The component speaks its own words; each FMU's glue (castor_fmi2.c, the pythonfmu slave) puts
    the FMI call it serves in front, and a bad value reference names that FMU's model identifier.
    Apart from the identifier the two FMUs say the same, word for word."""
    from castor.spec.variables import CATALOGUE
    said = {}
    for path, model in ((castor_fmu, "Castor"), (native_fmu, "CastorNative")):
        with CastorFMU(path) as fmu:
            f = fmu._fmu
            step = _refused(fmu, f.doStep, 0.0, 1e-3)
            f.setupExperiment(None, 0.0)
            f.enterInitializationMode()
            sigma = _refused(fmu, f.setReal, [[v.name for v in CATALOGUE].index("sigma")], [-1.0])
            unknown = _refused(fmu, f.getReal, [9999])
            f.exitInitializationMode()
            fixed = _refused(fmu, f.setReal, [[v.name for v in CATALOGUE].index("sigma")], [40.0])
        assert step == "fmi2DoStep: a step is illegal in state 'instantiated' (allowed in: stepping)", step
        assert sigma == "fmi2SetReal: parameter 'sigma' = -1.0 is invalid: allowed 0 <= sigma <= 100000 N m s/rad"
        # the native FMU's variables go on with Model Exchange's states and their derivatives
        last = len(CATALOGUE) - 1 + (2 * len(CONTINUOUS_STATES) if model == "CastorNative" else 0)
        assert unknown == (f"fmi2GetReal: valueReference 9999 is not a variable of {model} (allowed 0 to "
                           f"{last})"), unknown
        assert fixed.startswith("fmi2SetReal: parameter 'sigma' is fixed"), fixed
        said[model] = [step, sigma, unknown.replace(model, "MODEL").replace(f"to {last})", "to LAST)"), fixed]
    assert said["Castor"] == said["CastorNative"]


@pytest.mark.parametrize("tyre,text", [(0.5, "0.5"), (2.0, "2"), (-1e300, "-1e+300")])
def test_a_crafted_state_with_a_wrong_tyre_quotes_the_value_set(castor_fmu, native_fmu, tyre, text):
    """A re-signed record whose parameter 'tyre' is 0.5 (or 2, or -1e300) is refused by both FMUs with
    that value in the message (it read 'tyre = 0' before), and the tyre models by name."""
    from state_mutations import PARAMETER_INDEX, parse
    for path in (castor_fmu, native_fmu):
        with CastorFMU(path) as fmu:
            fmu.initialize({})
            fmu.step(1e-3)
            record = parse(fmu.serialize_state(fmu.get_state()))
            record.get("parameters").values[PARAMETER_INDEX["tyre"]] = tyre
            message = _refused(fmu, fmu.deserialize_state, record.encode())
        assert "fmi2DeSerializeFMUstate: " in message, message
        assert f"parameter 'tyre' = {text} is invalid: allowed a tyre model: 0 (rigid) or 1 (elastic)" in message, \
            message


def test_the_component_names_no_fmi_version():
    """castor_component.c and castor_state.c are the model's terms only: every FMI 2.0 name lives in the glue
    (castor_fmi2.c, the pythonfmu slave)."""
    from castor.native.library import CSRC
    for name in ("castor_component.c", "castor_state.c"):
        assert "fmi2" not in (CSRC / name).read_text().lower(), name
