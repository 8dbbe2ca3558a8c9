"""Model descriptions: the castor FMUs' written from the variable catalogue, Chassis.fmu's post-processed.

`castor_model_description` writes the modelDescription.xml of Castor.fmu and of
CastorNative.fmu from one function, so that both declare the same variables, value
references, units, ranges, start values and ModelStructure (measured on the model,
`castor.build.dependencies`): a script or an SSP swaps one for the other. They
differ only in their GUID, modelIdentifier, needsExecutionTool and the source files.

`postprocess_model_description` adds units, ranges and dependencies to the XML
that pythonfmu writes for Chassis.fmu.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

from castor.spec.continuous import CONTINUOUS_STATES, EVENT_INDICATORS, derivative_name, state_name
from castor.spec.defaults import DEFAULT_EXPERIMENT

__all__ = ["UNITS", "castor_table", "castor_model_description", "postprocess_model_description",
           "variable_table", "state_table", "continuous_table", "table1_table", "figure_table", "update_docs",
           "LOG_CATEGORIES"]

LOG_CATEGORIES = (("logStatusWarning", "Log messages with fmi2Warning status."),
                  ("logStatusDiscard", "Log messages with fmi2Discard status."),
                  ("logStatusError", "Log messages with fmi2Error status."),
                  ("logStatusFatal", "Log messages with fmi2Fatal status."),
                  ("logAll", "Log all messages."))
MODEL_DESCRIPTION = ("3D castor of de Falco, Di Massa & Pagano (2010): trailing arm and wheel rolling without "
                     "slip, camber and lateral compliance, gyroscopic effects, steer damper; Udwadia-Kalaba "
                     "equations")

# unit name -> SI base-unit exponents (FMI 2.0 BaseUnit attributes)
UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1}, "kg": {"kg": 1}, "s": {"s": 1}, "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "kg.m2": {"kg": 1, "m": 2}, "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "N/m": {"kg": 1, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "J": {"kg": 1, "m": 2, "s": -2},
    "N.s/m": {"kg": 1, "s": -1}, "N.s": {"kg": 1, "m": 1, "s": -1},
    "N/rad": {"kg": 1, "m": 1, "s": -2, "rad": -1}, "N/s": {"kg": 1, "m": 1, "s": -3},
    "N.m/s": {"kg": 1, "m": 2, "s": -3},
    "1/rad": {"rad": -1}, "m/rad": {"m": 1, "rad": -1}, "N.m2/rad": {"kg": 1, "m": 3, "s": -2, "rad": -1},
}

def _real_text(x: float) -> str:
    return repr(float(x))


def castor_model_description(model_identifier: str, guid: str, needs_execution_tool: bool, structure: dict,
                             version: str, source_files: Sequence[str] = (), generation_tool: str = "castor-shimmy",
                             generation_date: str | None = None, derivatives: bool = False,
                             model_exchange: bool = False) -> str:
    """The modelDescription.xml of a castor FMU, from the catalogue (castor.spec.variables).

    ``structure``: {"outputs": {output: [inputs it depends on directly]}, "initial": {initial
    unknown: [parameters and inputs]}} (`castor.build.dependencies`). ``source_files``: the C
    files a host compiles (``<SourceFiles>``, self-contained FMU). ``derivatives``: the FMU's glue
    serves the component's derivatives (castor_derivatives.c: directional derivatives, the outputs'
    first time derivatives and the inputs' first derivatives; CastorNative.fmu's FMI 2.0 glue does,
    pythonfmu's export layer does not). ``model_exchange``: the FMU offers Model Exchange too
    (`_add_model_exchange_element`: the element, the continuous states of castor.spec.continuous after
    the catalogue's variables, their derivatives and event indicators).
    """
    from castor.spec.variables import CATALOGUE
    attributes = {"fmiVersion": "2.0", "modelName": "Castor", "guid": guid, "description": MODEL_DESCRIPTION,
                  "author": "castor-shimmy developers", "version": version, "license": "MIT",
                  "generationTool": generation_tool, "variableNamingConvention": "structured"}
    if generation_date:
        attributes["generationDateAndTime"] = generation_date
    root = ET.Element("fmiModelDescription", attributes)
    if model_exchange:
        _add_model_exchange_element(root, model_identifier, source_files, derivatives)
    cosim = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier, "needsExecutionTool": "true" if needs_execution_tool else "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "canNotUseMemoryManagementFunctions": "true"})
    if derivatives:
        cosim.set("canInterpolateInputs", "true")
        cosim.set("providesDirectionalDerivative", "true")
        cosim.set("maxOutputDerivativeOrder", "1")
    if source_files:
        files = ET.SubElement(cosim, "SourceFiles")
        for name in source_files:
            ET.SubElement(files, "File", {"name": name})
    used = sorted({v.unit for v in CATALOGUE if v.kind == "Real" and v.unit in UNITS})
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
        ET.SubElement(categories, "Category", {"name": name, "description": description})
    ET.SubElement(root, "DefaultExperiment", {"startTime": repr(DEFAULT_EXPERIMENT.start_time),
                                              "stopTime": repr(DEFAULT_EXPERIMENT.stop_time),
                                              "stepSize": repr(DEFAULT_EXPERIMENT.step_size)})
    variables = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(CATALOGUE):
        sv = ET.SubElement(variables, "ScalarVariable", {
            "name": v.name, "valueReference": str(vr), "description": v.description, "causality": v.causality,
            "variability": v.variability})
        if v.initial is not None:
            sv.set("initial", v.initial)
        typed = ET.SubElement(sv, v.kind)
        if v.start is not None and v.causality in ("parameter", "input"):
            typed.set("start", ("true" if v.start else "false") if v.is_boolean else
                      str(int(v.start)) if v.is_integer else _real_text(v.start))
        if v.kind == "Real" and v.unit in UNITS:
            typed.set("unit", v.unit)
        if not v.is_boolean:
            for key, bound in (("min", v.low), ("max", v.high)):
                if bound is not None:
                    typed.set(key, str(int(bound)) if v.is_integer else _real_text(bound))
    if model_exchange:
        _add_state_variables(variables, len(CATALOGUE))
    index_of = {v.name: i for i, v in enumerate(CATALOGUE, start=1)}
    continuous = structure.get("continuous") if model_exchange else None
    # Model Exchange's knowns: a slot's name is its state's (castor.spec.continuous), an input's its own
    known_index = {**index_of, **{s.name: len(CATALOGUE) + k + 1 for k, s in enumerate(CONTINUOUS_STATES)}}
    model_structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(model_structure, "Outputs")
    for v in CATALOGUE:
        if v.causality == "output":
            u = ET.SubElement(outputs, "Unknown", {"index": str(index_of[v.name])})
            known = [index_of[d] for d in structure["outputs"][v.name]]
            if continuous is not None:
                known += [known_index[d] for d in continuous["outputs"].get(v.name, ())]
            _set_dependencies(u, known)
    if model_exchange:
        _add_derivatives(model_structure, len(CATALOGUE), continuous, known_index)
    initial = ET.SubElement(model_structure, "InitialUnknowns")
    for v in CATALOGUE:
        if v.causality in ("output", "calculatedParameter"):
            u = ET.SubElement(initial, "Unknown", {"index": str(index_of[v.name])})
            _set_dependencies(u, [index_of[d] for d in structure["initial"][v.name]])
    if model_exchange:      # the states and derivatives are calculated from every parameter and input
        for index in range(len(CATALOGUE) + 1, len(CATALOGUE) + 2 * len(CONTINUOUS_STATES) + 1):
            ET.SubElement(initial, "Unknown", {"index": str(index)})
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True)


def _add_model_exchange_element(root: ET.Element, model_identifier: str, source_files: Sequence[str],
                                derivatives: bool) -> None:
    """``<ModelExchange>`` (before ``<CoSimulation>``, as the schema orders them; ``derivatives``: with the
    directional derivatives of castor_derivatives.c) and the number of event indicators
    (castor.spec.continuous.EVENT_INDICATORS)."""
    root.set("numberOfEventIndicators", str(len(EVENT_INDICATORS)))
    me = ET.SubElement(root, "ModelExchange", {
        "modelIdentifier": model_identifier, "needsExecutionTool": "false", "completedIntegratorStepNotNeeded":
        "false", "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true"})
    if derivatives:
        me.set("providesDirectionalDerivative", "true")
    if source_files:
        files = ET.SubElement(me, "SourceFiles")
        for name in source_files:
            ET.SubElement(files, "File", {"name": name})


def _add_state_variables(variables: ET.Element, n_catalogue: int) -> None:
    """The continuous states state.<slot> (value references after the catalogue's, in slot order), then
    their derivatives der(state.<slot>), each with its unit and the state's nominal value."""
    n = len(CONTINUOUS_STATES)
    for k, slot in enumerate(CONTINUOUS_STATES):
        sv = ET.SubElement(variables, "ScalarVariable", {
            "name": state_name(slot), "valueReference": str(n_catalogue + k),
            "description": f"continuous state: {slot.description}", "causality": "local",
            "variability": "continuous", "initial": "calculated"})
        ET.SubElement(sv, "Real", {"unit": slot.unit, "nominal": _real_text(slot.nominal)})
    for k, slot in enumerate(CONTINUOUS_STATES):
        sv = ET.SubElement(variables, "ScalarVariable", {
            "name": derivative_name(slot), "valueReference": str(n_catalogue + n + k),
            "description": f"time derivative of {state_name(slot)} (0 while the slot is inactive)",
            "causality": "local", "variability": "continuous", "initial": "calculated"})
        ET.SubElement(sv, "Real", {"unit": slot.derivative_unit, "derivative": str(n_catalogue + k + 1)})


def _add_derivatives(model_structure: ET.Element, n_catalogue: int, continuous: dict | None,
                     index_of: dict[str, int]) -> None:
    """``<Derivatives>``: every derivative, in slot order, with the states and inputs it depends on
    (``continuous["derivatives"]``, measured; without it no list: each depends on every known)."""
    derivatives = ET.SubElement(model_structure, "Derivatives")
    n = len(CONTINUOUS_STATES)
    for k, slot in enumerate(CONTINUOUS_STATES):
        u = ET.SubElement(derivatives, "Unknown", {"index": str(n_catalogue + n + k + 1)})
        if continuous is not None:
            _set_dependencies(u, [index_of[d] for d in continuous["derivatives"][slot.name]])


def castor_table() -> dict[str, tuple[str, float | None, float | None]]:
    """Castor.fmu's variables: name -> (unit, min, max), from the catalogue."""
    from castor.spec.variables import CATALOGUE
    return {v.name: (v.unit, v.low, v.high) for v in CATALOGUE}


def postprocess_model_description(xml_text: str, structure: dict | None = None,
                                  table: dict[str, tuple[str, float | None, float | None]] | None = None) -> str:
    """The model description with units, ranges and the ModelStructure added.

    ``structure``: {"outputs": {output: [inputs it depends on directly]},
    "initial": {initial unknown: [parameters and inputs]}} (see
    `castor.build.dependencies`). Without it the InitialUnknowns hold the
    calculated parameters only, and outputs keep FMI's default (every input).
    ``table``: name -> (unit, min, max) of every variable (default: Castor.fmu's
    catalogue, `castor.spec.variables`); a variable missing from it is an error.
    """
    table = castor_table() if table is None else table
    root = ET.fromstring(xml_text)
    used: set[str] = set()
    variables = _child(root, "ModelVariables")
    calculated: list[int] = []
    for index, sv in enumerate(variables, start=1):
        var_name = sv.get("name")
        if var_name is None or var_name not in table:
            raise ValueError(f"variable '{var_name}' is not in the variable table")
        unit, lo, hi = table[var_name]
        real = sv.find("Real")
        if sv.get("causality") == "calculatedParameter":
            calculated.append(index)
        integer = sv.find("Integer")
        if integer is not None:
            if lo is not None:
                integer.set("min", str(int(lo)))
            if hi is not None:
                integer.set("max", str(int(hi)))
        if real is None:
            continue
        start = real.get("start")
        if start is not None:   # pythonfmu writes e.g. 8.699999999999999 for 8.7
            real.set("start", repr(float(f"{float(start):.15g}")))
        if unit in UNITS:
            real.set("unit", unit)
            used.add(unit)
        elif unit not in ("-", "1"):
            raise ValueError(f"variable '{sv.get('name')}' has unit {unit!r} without a definition")
        if lo is not None:
            real.set("min", repr(lo))
        if hi is not None:
            real.set("max", repr(hi))

    unit_defs = ET.Element("UnitDefinitions")
    for name in sorted(used):
        unit_el = ET.SubElement(unit_defs, "Unit", {"name": name})
        ET.SubElement(unit_el, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
    children = list(root)
    position = [i for i, el in enumerate(children) if el.tag == "CoSimulation"][0] + 1
    root.insert(position, unit_defs)

    model_structure = _child(root, "ModelStructure")
    index_of = {sv.get("name"): i for i, sv in enumerate(variables, start=1)}
    if structure is not None:
        for unknown in _child(model_structure, "Outputs"):
            output_name = variables[int(_attribute(unknown, "index")) - 1].get("name")
            _set_dependencies(unknown, [index_of[d] for d in structure["outputs"][output_name]])
    initial_unknowns = sorted(set(calculated) | {
        i for i, sv in enumerate(variables, start=1)
        if sv.get("causality") == "output" and sv.get("initial") in ("calculated", "approx")})
    if initial_unknowns and model_structure.find("InitialUnknowns") is None:
        initial = ET.SubElement(model_structure, "InitialUnknowns")
        for index in initial_unknowns:
            unknown = ET.SubElement(initial, "Unknown", {"index": str(index)})
            unknown_name = variables[index - 1].get("name")
            if structure is not None and unknown_name in structure["initial"]:
                _set_dependencies(unknown, [index_of[d] for d in structure["initial"][unknown_name]])
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True)


def _child(parent: ET.Element, tag: str) -> ET.Element:
    """The element ``tag`` under ``parent``; ValueError when the XML has none (no model description)."""
    child = parent.find(tag)
    if child is None:
        raise ValueError(f"the model description has no <{tag}> in <{parent.tag}>")
    return child


def _attribute(element: ET.Element, name: str) -> str:
    """The attribute ``name`` of ``element``; ValueError when it is missing."""
    value = element.get(name)
    if value is None:
        raise ValueError(f"<{element.tag}> of the model description has no attribute '{name}'")
    return value


def _set_dependencies(unknown: ET.Element, indices: list[int]) -> None:
    """FMI 2.0 dependencies: an explicit (possibly empty) list, each of kind 'dependent'."""
    indices = sorted(set(indices))
    unknown.set("dependencies", " ".join(str(i) for i in indices))
    if indices:
        unknown.set("dependenciesKind", " ".join("dependent" for _ in indices))


TABLE_START = "<!-- variables:start (generated from Castor.fmu's modelDescription.xml; a test keeps it current) -->"
TABLE_END = "<!-- variables:end -->"


def variable_table(xml_text: str) -> str:
    """Markdown table of the FMU's variables: name, causality, unit, start, range, description.

    Units, ranges and descriptions from the XML; outputs have no start (they are
    calculated), so the table does not depend on rounding of computed values.
    """
    root = ET.fromstring(xml_text)
    lines = ["| name | causality | unit | start | range | description |", "|---|---|---|---|---|---|"]
    for sv in _child(root, "ModelVariables"):
        typed = next(iter(sv))
        start = typed.get("start", "")
        unit = typed.get("unit", "")
        lo, hi = typed.get("min"), typed.get("max")
        span = f"[{lo or '-inf'}, {hi or 'inf'}]" if (lo or hi) else ""
        lines.append(f"| `{sv.get('name')}` | {sv.get('causality')} | {unit} | {start} | {span} | "
                     f"{sv.get('description', '')} |")
    return "\n".join(lines)


STATE_TABLE_START = ("<!-- state-fields:start (generated from castor.spec.schema.STATE_FIELDS; a test keeps it "
                     "current) -->")
STATE_TABLE_END = "<!-- state-fields:end -->"


def state_table() -> str:
    """Markdown table of the saved state's fields (castor.spec.schema.STATE_FIELDS), in order."""
    from castor.spec.schema import STATE_FIELDS
    lines = ["| # | field | type | values | meaning |", "|---|---|---|---|---|"]
    for i, f in enumerate(STATE_FIELDS):
        count = f"n x {f.per_state}" if f.count == "n" and f.per_state != 1 else (
            "n" if f.count == "n" else f"number of {f.count}" if isinstance(f.count, str) else str(f.count))
        lines.append(f"| {i} | `{f.name}` | {f.dtype} | {count} | {f.meaning} |")
    return "\n".join(lines)


CONTINUOUS_START = "<!-- continuous:start (generated from castor.spec.continuous; a test keeps it current) -->"
CONTINUOUS_END = "<!-- continuous:end -->"


def continuous_table() -> str:
    """Markdown tables of Model Exchange's continuous states (slot, value references of the state and its
    derivative, units, nominal, what it holds) and event indicators (castor.spec.continuous)."""
    from castor.spec.variables import CATALOGUE
    n, k = len(CATALOGUE), len(CONTINUOUS_STATES)
    lines = ["| slot | state | valueReference | derivative | valueReference | unit | nominal | holds |",
             "|---|---|---|---|---|---|---|---|"]
    for i, s in enumerate(CONTINUOUS_STATES):
        lines.append(f"| {i} | `{state_name(s)}` | {n + i} | `{derivative_name(s)}` | {n + k + i} | {s.unit} | "
                     f"{s.nominal:g} | {s.description} |")
    lines += ["", "| indicator | unit | changes sign where |", "|---|---|---|"]
    for i, z in enumerate(EVENT_INDICATORS):
        lines.append(f"| {i} `{z.name}` | {z.unit} | {z.description} |")
    return "\n".join(lines)


TABLE1_START = ("<!-- table1:start (generated from the defaults of castor.spec.variables; a test keeps it "
                "current) -->")
TABLE1_END = "<!-- table1:end -->"
FIGURES_START = ("<!-- figures:start (generated from castor.spec.presets.figure_presets; a test keeps it "
                 "current) -->")
FIGURES_END = "<!-- figures:end -->"

# The paper's Table 1, row by row: (its symbol in docs/model.md, the catalogue's parameter, a note).
# The values are the catalogue's defaults, which are Table 1's.
TABLE1_ROWS = (
    ("ma", "m_arm", ""), ("mw", "m_wheel", ""), ("Kc", "K_camber", ""),
    ("Ky", "rigid_lateral", ""), ("R", "R_wheel", ""), ("t", "trail", ""), ("h", "h_arm", ""),
    ("xG0", "x_G0", ""), ("yG0", "y_G0", ""), ("zG0", "z_G0", ""),
    ("Iax", "I_arm_x", ""), ("Iay", "I_arm_y", "not in the paper: taken equal to Iax, it enters only at "
                                                "second order"),
    ("Iaz", "I_arm_z", ""), ("Iwx", "I_wheel_x", ""), ("Iwy", "I_wheel_y", ""), ("Iwz", "I_wheel_z", ""),
)


def _unit_text(unit: str) -> str:
    """An FMI unit name as prose writes it: ``N.m.s/rad`` is ``N m s/rad``, ``kg.m2`` is ``kg m²``;
    "" for the dimensionless ``1`` and the Boolean ``-``."""
    if unit in ("1", "-"):
        return ""
    return unit.replace(".", " ").replace("m2", "m²")


def _number_text(x: float) -> str:
    return f"{x:g}".replace("-", "−")


def _value_text(variable) -> str:
    """A catalogue default with its unit: ``18 kg``, ``45000 N m/rad``, ``true``."""
    if variable.is_boolean:
        return "true" if variable.start else "false"
    unit = _unit_text(variable.unit)
    return f"{_number_text(variable.start)} {unit}".strip()


def table1_table() -> str:
    """Markdown table of the paper's Table 1 as the model's defaults: symbol, parameter, value, meaning.

    One row per parameter of `TABLE1_ROWS`, its value the catalogue's default
    (`castor.spec.variables`) and its meaning the catalogue's description.
    """
    from castor.spec.variables import by_name
    lines = ["| symbol | parameter | value | meaning |", "|---|---|---|---|"]
    for symbol, name, note in TABLE1_ROWS:
        v = by_name(name)
        meaning = f"{v.description} ({note})" if note else v.description
        lines.append(f"| {symbol} | `{name}` | {_value_text(v)} | {meaning} |")
    return "\n".join(lines)


def figure_table() -> str:
    """Markdown table of the paper's figures 6-13 as `castor.spec.presets.figure_presets`
    gives them: figure, the parameter varied, its values, the other settings.

    A curve that is not one of the paper's (Fig. 8's physical wheel) is listed after the values by
    the name it carries in a sweep's CSV.
    """
    import warnings
    from castor.spec.parameters import InertiaWarning
    from castor.spec.presets import FIGURE_NUMBERS, figure_presets
    from castor.spec.variables import by_name
    lines = ["| figure | varied | values | other settings |", "|---|---|---|---|"]
    for number in FIGURE_NUMBERS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InertiaWarning)     # Fig. 8's published wheel, by design
            name, values, _, note, names = figure_presets(number)
        unit = _unit_text(by_name(name).unit)
        paper = ", ".join(_number_text(x) for x, n in zip(values, names) if n == name)
        text = f"{paper} {unit}".strip()
        extra = [f"the curve `{n}` at {_number_text(x)} {unit}".strip() for x, n in zip(values, names) if n != name]
        if extra:
            text += "; and " + ", ".join(extra)
        lines.append(f"| {number} | `{name}` | {text} | {note} |")
    return "\n".join(lines)


def _replace_between(text: str, start: str, end: str, table: str) -> str:
    head, sep, rest = text.partition(start)
    _, sep2, tail = rest.partition(end)
    if not sep or not sep2:
        raise ValueError(f"no markers {start!r} ... {end!r}")
    return f"{head}{start}\n{table}\n{end}{tail}"


def update_docs(text: str, xml_text: str | None = None) -> str:
    """A document with each generated table it has regenerated: the variable table (from the model
    description ``xml_text``), the saved-state fields, Model Exchange's states and indicators, Table 1 and
    the figure presets.

    ValueError when the document has none of their markers, or has a variable table and no
    ``xml_text`` is given.
    """
    tables = ((TABLE_START, TABLE_END, None), (STATE_TABLE_START, STATE_TABLE_END, state_table),
              (CONTINUOUS_START, CONTINUOUS_END, continuous_table),
              (TABLE1_START, TABLE1_END, table1_table), (FIGURES_START, FIGURES_END, figure_table))
    found = False
    for start, end, make in tables:
        if start not in text:
            continue
        if make is None:
            if xml_text is None:
                raise ValueError("the document has a variable table: pass the FMU's model description")
            table = variable_table(xml_text)
        else:
            table = make()
        text = _replace_between(text, start, end, table)
        found = True
    if not found:
        raise ValueError("the document has no generated tables (no '<!-- ...:start' markers)")
    return text


def update_readme(readme: str, xml_text: str) -> str:
    """The README text with its variable table replaced by the one of ``xml_text``."""
    head, sep, rest = readme.partition(TABLE_START)
    _, sep2, tail = rest.partition(TABLE_END)
    if not sep or not sep2:
        raise ValueError("README has no variable-table markers")
    return f"{head}{TABLE_START}\n{variable_table(xml_text)}\n{TABLE_END}{tail}"


def main(argv: list[str] | None = None) -> int:
    """``python -m castor.build.model_description FMU DOC.md [DOC.md ...]``: refresh the documents'
    generated tables (the variable table from the FMU's model description)."""
    import sys
    import zipfile
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2:
        print("usage: python -m castor.build.model_description build/Castor.fmu docs/fmu_interface.md "
              "[docs/model.md ...]", file=sys.stderr)
        return 2
    with zipfile.ZipFile(args[0]) as z:
        xml_text = z.read("modelDescription.xml").decode("utf-8")
    for doc in args[1:]:
        with open(doc) as f:
            text = f.read()
        updated = update_docs(text, xml_text)
        if updated != text:
            with open(doc, "w") as f:
                f.write(updated)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
