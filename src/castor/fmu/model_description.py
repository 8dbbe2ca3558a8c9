"""Model descriptions: the castor FMUs' written from the variable catalogue, Chassis.fmu's post-processed.

:func:`castor_model_description` writes the modelDescription.xml of Castor.fmu and of
CastorNative.fmu from one function, so that both declare the same variables, value
references, units, ranges, start values and ModelStructure (measured on the model,
:mod:`castor.fmu.dependencies`): a script or an SSP swaps one for the other. They
differ only in their GUID, modelIdentifier, needsExecutionTool and the source files.

:func:`postprocess_model_description` adds units, ranges and dependencies to the XML
that pythonfmu writes for Chassis.fmu.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Sequence

__all__ = ["UNITS", "castor_table", "castor_model_description", "postprocess_model_description",
           "variable_table", "state_table", "update_docs", "LOG_CATEGORIES"]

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
                             generation_date: str | None = None) -> str:
    """The modelDescription.xml of a castor FMU, from the catalogue (castor.physics.variables).

    ``structure``: {"outputs": {output: [inputs it depends on directly]}, "initial": {initial
    unknown: [parameters and inputs]}} (:mod:`castor.fmu.dependencies`). ``source_files``: the C
    files a host compiles (``<SourceFiles>``, self-contained FMU).
    """
    from castor.physics.variables import CATALOGUE
    attributes = {"fmiVersion": "2.0", "modelName": "Castor", "guid": guid, "description": MODEL_DESCRIPTION,
                  "author": "castor-shimmy developers", "version": version, "license": "MIT",
                  "generationTool": generation_tool, "variableNamingConvention": "structured"}
    if generation_date:
        attributes["generationDateAndTime"] = generation_date
    root = ET.Element("fmiModelDescription", attributes)
    cosim = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier, "needsExecutionTool": "true" if needs_execution_tool else "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "canNotUseMemoryManagementFunctions": "true"})
    if source_files:
        files = ET.SubElement(cosim, "SourceFiles")
        for name in source_files:
            ET.SubElement(files, "File", {"name": name})
    used = sorted({v.unit for v in CATALOGUE if v.kind == "Real" and v.unit in UNITS})
    unknown = sorted({v.unit for v in CATALOGUE if v.kind == "Real" and v.unit not in UNITS and v.unit not in ("-", "1")})
    if unknown:
        raise ValueError(f"units without a definition: {unknown}")
    unit_defs = ET.SubElement(root, "UnitDefinitions")
    for name in used:
        unit_el = ET.SubElement(unit_defs, "Unit", {"name": name})
        ET.SubElement(unit_el, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
    categories = ET.SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", {"name": name, "description": description})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": "1.0", "stepSize": "0.001"})
    variables = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(CATALOGUE):
        fixed = v.causality in ("parameter", "calculatedParameter")
        sv = ET.SubElement(variables, "ScalarVariable", {
            "name": v.name, "valueReference": str(vr), "description": v.description, "causality": v.causality,
            "variability": "fixed" if fixed else "discrete" if v.is_boolean else "continuous"})
        if v.causality in ("output", "calculatedParameter"):
            sv.set("initial", "calculated")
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
    index_of = {v.name: i for i, v in enumerate(CATALOGUE, start=1)}
    model_structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(model_structure, "Outputs")
    for v in CATALOGUE:
        if v.causality == "output":
            u = ET.SubElement(outputs, "Unknown", {"index": str(index_of[v.name])})
            _set_dependencies(u, [index_of[d] for d in structure["outputs"][v.name]])
    initial = ET.SubElement(model_structure, "InitialUnknowns")
    for v in CATALOGUE:
        if v.causality in ("output", "calculatedParameter"):
            u = ET.SubElement(initial, "Unknown", {"index": str(index_of[v.name])})
            _set_dependencies(u, [index_of[d] for d in structure["initial"][v.name]])
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True)


def castor_table() -> dict[str, tuple[str, float | None, float | None]]:
    """Castor.fmu's variables: name -> (unit, min, max), from the catalogue."""
    from castor.physics.variables import CATALOGUE
    return {v.name: (v.unit, v.low, v.high) for v in CATALOGUE}


def postprocess_model_description(xml_text: str, structure: dict | None = None,
                                  table: dict[str, tuple[str, float | None, float | None]] | None = None) -> str:
    """The model description with units, ranges and the ModelStructure added.

    ``structure``: {"outputs": {output: [inputs it depends on directly]},
    "initial": {initial unknown: [parameters and inputs]}} (see
    :mod:`castor.fmu.dependencies`). Without it the InitialUnknowns hold the
    calculated parameters only, and outputs keep FMI's default (every input).
    ``table``: name -> (unit, min, max) of every variable (default: Castor.fmu's
    catalogue, :mod:`castor.physics.variables`); a variable missing from it is an error.
    """
    table = castor_table() if table is None else table
    root = ET.fromstring(xml_text)
    used: set[str] = set()
    variables = root.find("ModelVariables")
    calculated: list[int] = []
    for index, sv in enumerate(variables, start=1):
        if sv.get("name") not in table:
            raise ValueError(f"variable '{sv.get('name')}' is not in the variable table")
        unit, lo, hi = table[sv.get("name")]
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
        if real.get("start") is not None:   # pythonfmu writes e.g. 8.699999999999999 for 8.7
            real.set("start", repr(float(f"{float(real.get('start')):.15g}")))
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

    model_structure = root.find("ModelStructure")
    index_of = {sv.get("name"): i for i, sv in enumerate(variables, start=1)}
    if structure is not None:
        for unknown in model_structure.find("Outputs"):
            name = variables[int(unknown.get("index")) - 1].get("name")
            _set_dependencies(unknown, [index_of[d] for d in structure["outputs"][name]])
    initial_unknowns = sorted(set(calculated) | {
        i for i, sv in enumerate(variables, start=1)
        if sv.get("causality") == "output" and sv.get("initial") in ("calculated", "approx")})
    if initial_unknowns and model_structure.find("InitialUnknowns") is None:
        initial = ET.SubElement(model_structure, "InitialUnknowns")
        for index in initial_unknowns:
            unknown = ET.SubElement(initial, "Unknown", {"index": str(index)})
            name = variables[index - 1].get("name")
            if structure is not None and name in structure["initial"]:
                _set_dependencies(unknown, [index_of[d] for d in structure["initial"][name]])
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True)


def _set_dependencies(unknown: ET.Element, indices: list[int]) -> None:
    """FMI 2.0 dependencies: an explicit (possibly empty) list, each of kind 'dependent'."""
    unknown.set("dependencies", " ".join(str(i) for i in sorted(indices)))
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
    for sv in root.find("ModelVariables"):
        typed = next(iter(sv))
        start = typed.get("start", "")
        unit = typed.get("unit", "")
        lo, hi = typed.get("min"), typed.get("max")
        span = f"[{lo or '-inf'}, {hi or 'inf'}]" if (lo or hi) else ""
        lines.append(f"| `{sv.get('name')}` | {sv.get('causality')} | {unit} | {start} | {span} | "
                     f"{sv.get('description', '')} |")
    return "\n".join(lines)


STATE_TABLE_START = "<!-- state-fields:start (generated from castor.native.schema.STATE_FIELDS; a test keeps it current) -->"
STATE_TABLE_END = "<!-- state-fields:end -->"


def state_table() -> str:
    """Markdown table of the saved state's fields (castor.native.schema.STATE_FIELDS), in order."""
    from castor.native.schema import STATE_FIELDS
    lines = ["| # | field | type | values | meaning |", "|---|---|---|---|---|"]
    for i, f in enumerate(STATE_FIELDS):
        count = f"n x {f.per_state}" if f.count == "n" and f.per_state != 1 else (
            "n" if f.count == "n" else f"number of {f.count}" if isinstance(f.count, str) else str(f.count))
        lines.append(f"| {i} | `{f.name}` | {f.dtype} | {count} | {f.meaning} |")
    return "\n".join(lines)


def _replace_between(text: str, start: str, end: str, table: str) -> str:
    head, sep, rest = text.partition(start)
    _, sep2, tail = rest.partition(end)
    if not sep or not sep2:
        raise ValueError(f"no markers {start!r} ... {end!r}")
    return f"{head}{start}\n{table}\n{end}{tail}"


def update_docs(text: str, xml_text: str) -> str:
    """A document with its variable table (and its state-field table, if it has one) regenerated."""
    text = _replace_between(text, TABLE_START, TABLE_END, variable_table(xml_text))
    if STATE_TABLE_START in text:
        text = _replace_between(text, STATE_TABLE_START, STATE_TABLE_END, state_table())
    return text


def update_readme(readme: str, xml_text: str) -> str:
    """The README text with its variable table replaced by the one of ``xml_text``."""
    head, sep, rest = readme.partition(TABLE_START)
    _, sep2, tail = rest.partition(TABLE_END)
    if not sep or not sep2:
        raise ValueError("README has no variable-table markers")
    return f"{head}{TABLE_START}\n{variable_table(xml_text)}\n{TABLE_END}{tail}"


def main(argv: list[str] | None = None) -> int:
    """``python -m castor.fmu.model_description FMU DOC.md``: refresh a document's generated tables."""
    import sys
    import zipfile
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m castor.fmu.model_description Castor.fmu docs/fmu_interface.md", file=sys.stderr)
        return 2
    with zipfile.ZipFile(args[0]) as z:
        xml_text = z.read("modelDescription.xml").decode("utf-8")
    with open(args[1]) as f:
        text = f.read()
    with open(args[1], "w") as f:
        f.write(update_docs(text, xml_text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
