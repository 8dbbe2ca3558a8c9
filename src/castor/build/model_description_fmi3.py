"""CastorNative3.fmu's FMI 3.0 model description and build description, from the same tables as FMI 2.0's.

`castor_model_description_fmi3` is the sibling of
`castor.build.model_description.castor_model_description`: it walks the same variable table
(`castor.spec.variables.CATALOGUE`, in the same order, so with the same value references), the
same units, log categories, default experiment and ModelStructure (`castor.build.dependencies`),
and writes them as FMI 3.0 declares them:

- the types map fmi2 ``Real`` to ``Float64``, ``Integer`` to ``Int32`` (the model selector
  ``tyre``: its values 0 and 1 fit any FMI integer, and Int32 is fmi2Integer's width) and
  ``Boolean`` to ``Boolean``;
- a variable of a type other than Float64 is never ``continuous`` (FMI 3.0 allows that for floats
  only): an Integer or Boolean input or output is ``discrete``;
- FMI 3.0 requires one independent variable: ``time`` (unit s) at `TIME_VALUE_REFERENCE`, outside
  the catalogue's references (the binary answers it in its glue, castor_fmi3.c);
- Model Exchange's continuous states ``state.<slot>`` and their derivatives ``der(state.<slot>)`` are
  castor.spec.continuous's slots at the FMI 2.0 FMU's value references (after the catalogue's), the
  event indicators its indicators; FMI 3.0 declares an event indicator as a variable
  (``indicator.<name>``, unit of its switching function), at `EVENT_INDICATOR_REFERENCES` after
  ``time`` (the glue computes them);
- the ModelStructure names value references, not indices (``<Output>``,
  ``<ContinuousStateDerivative>``, ``<InitialUnknown>``, ``<EventIndicator>``);
- the directional derivatives (and the adjoint ones, from them) and the outputs' first time
  derivatives are declared, as FMI 2.0's; the inputs' derivatives are not (FMI 3.0 would declare
  them as variables of their own);
- the C sources are listed in ``sources/buildDescription.xml`` (`castor_build_description`), not in
  the model description.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

from castor.spec.continuous import CONTINUOUS_STATES, EVENT_INDICATORS, derivative_name, state_name
from castor.spec.defaults import DEFAULT_EXPERIMENT

from .model_description import LOG_CATEGORIES, MODEL_DESCRIPTION, UNITS, _real_text

__all__ = ["FMI3_TYPES", "TIME_VALUE_REFERENCE", "EVENT_INDICATOR_REFERENCES", "INDICATOR_PREFIX",
           "castor_model_description_fmi3", "castor_build_description"]

# the catalogue's kinds as FMI 3.0 types
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
# the independent variable's value reference: far outside the catalogue's (0, 1, ...) and whatever is added to it
TIME_VALUE_REFERENCE = 1_000_000
# the event indicators' variables, in castor.spec.continuous's order, right after 'time' (the glue's references)
EVENT_INDICATOR_REFERENCES = tuple(TIME_VALUE_REFERENCE + 1 + k for k in range(len(EVENT_INDICATORS)))
INDICATOR_PREFIX = "indicator."


def _variability(variable) -> str:
    """FMI 3.0 variability: the catalogue's, with a non-float that FMI 2.0 calls continuous made discrete."""
    if variable.variability == "continuous" and variable.kind != "Real":
        return "discrete"
    return variable.variability


def _dependencies(element: ET.Element, references: Sequence[int]) -> None:
    """FMI 3.0 dependencies: an explicit (possibly empty) list of value references, each 'dependent'."""
    element.set("dependencies", " ".join(str(r) for r in sorted(references)))
    if references:
        element.set("dependenciesKind", " ".join("dependent" for _ in references))


def castor_model_description_fmi3(model_identifier: str, token: str, structure: dict, version: str,
                                  generation_tool: str = "castor-shimmy", generation_date: str | None = None) -> str:
    """The FMI 3.0 modelDescription.xml of CastorNative3.fmu (Model Exchange and co-simulation), from the
    catalogue and castor.spec.continuous.

    ``token``: the instantiationToken (the build's GUID). ``structure``: {"outputs": {output:
    [inputs it depends on directly]}, "initial": {initial unknown: [parameters and inputs]}}, as
    for FMI 2.0 (`castor.build.dependencies`).
    """
    from castor.spec.variables import CATALOGUE
    attributes = {"fmiVersion": "3.0", "modelName": "Castor", "instantiationToken": token,
                  "description": MODEL_DESCRIPTION, "author": "castor-shimmy developers", "version": version,
                  "license": "MIT", "generationTool": generation_tool, "variableNamingConvention": "structured"}
    if generation_date:
        attributes["generationDateAndTime"] = generation_date
    root = ET.Element("fmiModelDescription", attributes)
    common = {"modelIdentifier": model_identifier, "needsExecutionTool": "false",
              "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
              "canSerializeFMUState": "true", "providesDirectionalDerivatives": "true",
              "providesAdjointDerivatives": "true"}
    ET.SubElement(root, "ModelExchange", {**common, "needsCompletedIntegratorStep": "true",
                                          "providesEvaluateDiscreteStates": "false"})
    ET.SubElement(root, "CoSimulation", {
        **common, "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "1",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false", "hasEventMode": "false"})
    used = sorted({"s"} | {v.unit for v in CATALOGUE if v.kind == "Real" and v.unit in UNITS}
                  | {u for slot in CONTINUOUS_STATES for u in (slot.unit, slot.derivative_unit)}
                  | {i.unit for i in EVENT_INDICATORS if i.unit in UNITS})
    unknown = sorted({v.unit for v in CATALOGUE
                      if v.kind == "Real" and v.unit not in UNITS and v.unit not in ("-", "1")})
    if unknown:
        raise ValueError(f"units without a definition: {unknown}")
    unit_defs = ET.SubElement(root, "UnitDefinitions")
    for name in used:
        unit_el = ET.SubElement(unit_defs, "Unit", {"name": name})
        ET.SubElement(unit_el, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
    categories = ET.SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", {"name": name, "description": description.replace("fmi2", "fmi3")})
    ET.SubElement(root, "DefaultExperiment", {"startTime": repr(DEFAULT_EXPERIMENT.start_time),
                                              "stopTime": repr(DEFAULT_EXPERIMENT.stop_time),
                                              "stepSize": repr(DEFAULT_EXPERIMENT.step_size)})
    variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(variables, "Float64", {"name": "time", "valueReference": str(TIME_VALUE_REFERENCE),
                                         "description": "simulation time", "causality": "independent",
                                         "variability": "continuous", "unit": "s"})
    for vr, v in enumerate(CATALOGUE):
        typed = ET.SubElement(variables, FMI3_TYPES[v.kind], {
            "name": v.name, "valueReference": str(vr), "description": v.description, "causality": v.causality,
            "variability": _variability(v)})
        if v.initial is not None:
            typed.set("initial", v.initial)
        if v.start is not None and v.causality in ("parameter", "input"):
            typed.set("start", ("true" if v.start else "false") if v.is_boolean else
                      str(int(v.start)) if v.is_integer else _real_text(v.start))
        if v.kind == "Real" and v.unit in UNITS:
            typed.set("unit", v.unit)
        if not v.is_boolean:
            for key, bound in (("min", v.low), ("max", v.high)):
                if bound is not None:
                    typed.set(key, str(int(bound)) if v.is_integer else _real_text(bound))
    n_catalogue, n_states = len(CATALOGUE), len(CONTINUOUS_STATES)
    states = [n_catalogue + k for k in range(n_states)]                  # the FMI 2.0 FMU's references
    derivatives = [n_catalogue + n_states + k for k in range(n_states)]
    for k, slot in enumerate(CONTINUOUS_STATES):
        ET.SubElement(variables, "Float64", {
            "name": state_name(slot), "valueReference": str(states[k]),
            "description": f"continuous state: {slot.description}", "causality": "local",
            "variability": "continuous", "initial": "calculated", "unit": slot.unit,
            "nominal": _real_text(slot.nominal)})
    for k, slot in enumerate(CONTINUOUS_STATES):
        ET.SubElement(variables, "Float64", {
            "name": derivative_name(slot), "valueReference": str(derivatives[k]),
            "description": f"time derivative of {state_name(slot)} (0 while the slot is inactive)",
            "causality": "local", "variability": "continuous", "initial": "calculated",
            "unit": slot.derivative_unit, "derivative": str(states[k])})
    for vr, indicator in zip(EVENT_INDICATOR_REFERENCES, EVENT_INDICATORS):
        typed = ET.SubElement(variables, "Float64", {
            "name": INDICATOR_PREFIX + indicator.name, "valueReference": str(vr),
            "description": f"event indicator: {indicator.description}", "causality": "local",
            "variability": "continuous", "initial": "calculated"})
        if indicator.unit in UNITS:
            typed.set("unit", indicator.unit)
    reference = {v.name: vr for vr, v in enumerate(CATALOGUE)}
    # Model Exchange's knowns, when measured (structure["continuous"], castor.build.dependencies): a slot's
    # name is its state's, an input's its own
    continuous = structure.get("continuous")
    known = {**reference, **{slot.name: states[k] for k, slot in enumerate(CONTINUOUS_STATES)}}
    model_structure = ET.SubElement(root, "ModelStructure")
    for v in CATALOGUE:
        if v.causality == "output":
            depends = {reference[d] for d in structure["outputs"][v.name]}
            if continuous is not None:
                depends |= {known[d] for d in continuous["outputs"].get(v.name, ())}
            _dependencies(ET.SubElement(model_structure, "Output", {"valueReference": str(reference[v.name])}),
                          sorted(depends))
    # without a measured list: each depends on every state and input (which states are active depends on the
    # parameters), as FMI 2.0's <Derivatives> say
    for vr, slot in zip(derivatives, CONTINUOUS_STATES):
        element = ET.SubElement(model_structure, "ContinuousStateDerivative", {"valueReference": str(vr)})
        if continuous is not None:
            _dependencies(element, sorted({known[d] for d in continuous["derivatives"][slot.name]}))
    for v in CATALOGUE:
        if v.causality in ("output", "calculatedParameter"):
            _dependencies(ET.SubElement(model_structure, "InitialUnknown",
                                        {"valueReference": str(reference[v.name])}),
                          [reference[d] for d in structure["initial"][v.name]])
    for vr in (*states, *derivatives):      # calculated from every parameter and input
        ET.SubElement(model_structure, "InitialUnknown", {"valueReference": str(vr)})
    for vr in EVENT_INDICATOR_REFERENCES:
        ET.SubElement(model_structure, "EventIndicator", {"valueReference": str(vr)})
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True)


def castor_build_description(model_identifier: str, source_files: Sequence[str]) -> str:
    """``sources/buildDescription.xml``: the C99 files a host compiles into the FMU's binary (with the
    math library), every header beside them in ``sources/``."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    configuration = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier})
    files = ET.SubElement(configuration, "SourceFileSet", {"language": "C99"})
    for name in source_files:
        ET.SubElement(files, "SourceFile", {"name": name})
    ET.SubElement(files, "IncludeDirectory", {"name": "."})
    ET.SubElement(configuration, "Library", {"name": "m", "external": "true",
                                             "description": "the C math library (-lm)"})
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True)
