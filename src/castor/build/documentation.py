"""The documentation every FMU carries: ``documentation/index.html``, as FMI 2.0 and 3.0 allow.

`fmu_documentation` writes it from the FMU's own model description (generated from the variable
catalogue, `castor.spec.variables`, for the castor FMUs) and a `ModelBrief`, the few paragraphs a
model description cannot say: what the model is, its reference and its assumptions. Every builder
calls it with its final model description (its GUID or instantiation token still the placeholder,
so that the page is part of the content the GUID hashes):

- the model in brief: the brief's paragraphs, its reference, and the configuration switches (the
  Boolean, Integer and Enumeration parameters of the model description, with their start values);
- the interfaces: FMI version, each of CoSimulation / ModelExchange / ScheduledExecution with its
  model identifier and declared capabilities, the platforms of ``binaries/``, the source files;
- the variables: value reference, name, causality, variability, type, unit, start, min, max and
  description, one row per variable, in the model description's order (FMI 2.0's ScalarVariable
  or FMI 3.0's typed elements), a declared type's unit and range where the variable has none;
- the version and the build: the model's version, FMI version, generation tool and date, author,
  license, the default experiment and the unit definitions.

The page is self-contained (one inline style sheet, no script, no external resource), well-formed
(it parses as XML), every text HTML-escaped, and a function of its arguments alone: the same
bytes on every build.
"""

from __future__ import annotations

import html
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["DOCUMENTATION_PATH", "ModelBrief", "fmu_documentation", "CASTOR_BRIEF", "CHASSIS_BRIEF",
           "VEHICLE_BRIEF", "variable_rows", "VARIABLE_COLUMNS"]

DOCUMENTATION_PATH = "documentation/index.html"     # the entry point FMI 2.0 (2.1) and 3.0 (2.5) name

# The variables table's columns, in order (a test reads the page back by these headers).
VARIABLE_COLUMNS = ("VR", "name", "causality", "variability", "type", "unit", "start", "min", "max",
                    "description")

FMI2_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
FMI3_TYPES = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
              "Boolean", "String", "Binary", "Clock", "Enumeration")
SWITCH_TYPES = {"Integer", "Boolean", "Enumeration", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                "Int64", "UInt64"}
INTERFACES = ("CoSimulation", "ModelExchange", "ScheduledExecution")
# A GUID or instantiation token of zeros is the builders' placeholder (the real one hashes the content,
# this page included): it is not shown.
PLACEHOLDER = re.compile(r"^[{]?[0-]*[}]?$")

STYLE = """body { font-family: sans-serif; max-width: 80em; margin: 1em auto; padding: 0 1em; line-height: 1.4; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
th { background: #eee; }
code, td.code { font-family: monospace; }
dt { font-weight: bold; }"""


@dataclass(frozen=True)
class ModelBrief:
    """What a model description cannot say about a model: the documentation's prose.

    Plain text, never markup (`fmu_documentation` escapes it).
    """

    title: str                           # what the model is, in a few words: the heading's "CastorNative.fmu: ..."
    paragraphs: tuple[str, ...]          # the model in brief: what it is, what it assumes
    reference: str = ""                  # the paper the model implements, "" for none


CASTOR_MODEL = (
    "The 3D castor of D. de Falco, G. Di Massa and S. Pagano: a trailing arm that turns about a steer axis "
    "carried by a support point A, and a wheel rolling without slip, with camber (flexural) compliance of "
    "the arm, an optional lateral compliance of the support, the gyroscopic effects of the wheel and a steer "
    "damper. The equations of motion are Lagrange's, with the rolling and contact constraints imposed by the "
    "Udwadia-Kalaba fundamental equation and integrated by an embedded Runge-Kutta method (DOP853) inside "
    "each communication step.",
    "Beyond the paper the model has an elastic tyre (a stretched string in the straight-tangent "
    "approximation, with saturation), a steer spring towards a commanded angle with a freeplay band, "
    "Coulomb friction about the steer axis (regularized), and a support that moves in the plane: it can "
    "translate, yaw and accelerate, so that castors ride under a vehicle that turns.",
    "The inputs are the support's motion and loads, the outputs the castor's state, the ground's forces on "
    "the wheel and the wrench of the castor on the support (in the ground frame and in the support frame), "
    "and the impulse at an input jump. Invalid parameters or inputs are refused with fmi2Error (or its FMI "
    "3.0 equivalent) and a logged message that names the variable and its allowed range.",
)
CASTOR_REFERENCE = ("D. de Falco, G. Di Massa, S. Pagano, \"On the castor dynamic behavior\", Journal of the "
                    "Franklin Institute 347 (2010) 116-129.")
CASTOR_BRIEF = ModelBrief("the 3D castor", CASTOR_MODEL, CASTOR_REFERENCE)

CHASSIS_BRIEF = ModelBrief("a lateral chassis", (
    "A lateral chassis, or a nose-gear strut: one mass on a spring and a damper, m y'' = -k y - c y' + F, "
    "driven by a lateral force F (a castor's F_A_y in a co-simulation) and integrated exactly over each "
    "communication step with the force held constant.",))

VEHICLE_BRIEF = ModelBrief("a planar vehicle", (
    "A planar vehicle that carries one or two castors for co-simulation: a rigid body in the plane with a "
    "main gear of linear side-force tyres, a speed governor, a yaw moment (differential braking, an input "
    "plus an S-turn program) and the castors' wrenches at their mounts.",
    "Over a communication step the state is integrated by the classical Runge-Kutta method in short "
    "substeps, with the castors' wrenches changing linearly at the rates given as inputs. The outputs are "
    "the vehicle's state and each mount's motion, the inputs its castor needs; the accelerations feed the "
    "wrenches through (the algebraic loop with the castors). The FMU state can be saved, restored and "
    "serialized, so that a master can retake a step.",))


def _e(text: object) -> str:
    """Text as HTML: every markup character escaped, quotes included (safe in text and attributes)."""
    return html.escape(str(text), quote=True)


def _local(tag: str) -> str:
    """An element's tag without its XML namespace."""
    return tag.rsplit("}", 1)[-1]


def _typed(element: ET.Element) -> tuple[ET.Element, str]:
    """A variable's typed element and its type name: FMI 2.0's child of ScalarVariable, FMI 3.0's element."""
    if _local(element.tag) == "ScalarVariable":
        for child in element:
            if _local(child.tag) in FMI2_TYPES:
                return child, _local(child.tag)
        raise ValueError(f"variable {element.get('name')!r} of the model description has no type element")
    return element, _local(element.tag)


def _declared_types(root: ET.Element) -> dict[str, ET.Element]:
    """The TypeDefinitions' types by name (FMI 2.0's SimpleType's child, FMI 3.0's typed element)."""
    types: dict[str, ET.Element] = {}
    definitions = root.find("TypeDefinitions")
    for item in (definitions if definitions is not None else ()):
        if _local(item.tag) == "SimpleType":
            children = list(item)
            if children:
                types[item.get("name", "")] = children[0]
        else:
            types[item.get("name", "")] = item
    return types


def variable_rows(model_description_xml: str | bytes) -> list[dict[str, str]]:
    """The model description's variables as the page's table shows them: one dict per variable, in
    order, keyed by `VARIABLE_COLUMNS` ("" where the model description declares nothing). A unit, min
    or max the variable does not declare is its declared type's."""
    root = ET.fromstring(model_description_xml)
    variables = root.find("ModelVariables")
    if variables is None:
        raise ValueError("the model description has no <ModelVariables>")
    declared = _declared_types(root)
    rows = []
    for element in variables:
        typed, type_name = _typed(element)
        base = declared.get(typed.get("declaredType", ""))

        def attribute(name: str, typed: ET.Element = typed, base: ET.Element | None = base) -> str:
            value = typed.get(name)
            if value is None and base is not None and name in ("unit", "min", "max"):
                value = base.get(name)
            return value if value is not None else ""

        rows.append({"VR": element.get("valueReference", ""), "name": element.get("name", ""),
                     "causality": element.get("causality", "local"),
                     "variability": element.get("variability", ""), "type": type_name,
                     "unit": attribute("unit"), "start": attribute("start"), "min": attribute("min"),
                     "max": attribute("max"), "description": element.get("description", "")})
    return rows


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]], code: Sequence[str] = ()) -> list[str]:
    """An HTML table, every cell escaped; the columns named in ``code`` set in monospace."""
    marked = [' class="code"' if h in code else "" for h in headers]
    lines = ["<table>", "<thead><tr>" + "".join(f"<th>{_e(h)}</th>" for h in headers) + "</tr></thead>", "<tbody>"]
    for row in rows:
        lines.append("<tr>" + "".join(f"<td{m}>{_e(value)}</td>" for m, value in zip(marked, row)) + "</tr>")
    lines += ["</tbody>", "</table>"]
    return lines


def _definitions(items: Sequence[tuple[str, str]]) -> list[str]:
    return ["<dl>", *(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items if v), "</dl>"]


def _interfaces(root: ET.Element, platforms: Sequence[str]) -> list[str]:
    lines = []
    for name in INTERFACES:
        element = root.find(name)
        if element is None:
            continue
        identifier = element.get("modelIdentifier", "")
        capabilities = sorted(k for k, v in element.attrib.items() if v == "true")
        limits = sorted(f"{k} = {v}" for k, v in element.attrib.items()
                        if k not in ("modelIdentifier",) and v not in ("true", "false"))
        files = [f.get("name", "") for f in element.iter() if _local(f.tag) == "File"]
        lines.append(f"<h3>{_e(name)}</h3>")
        if element.get("needsExecutionTool") == "true":
            lines.append("<p>needsExecutionTool is true: this FMU runs only in a host that provides the tool it "
                         f"was generated for ({_e(root.get('generationTool', '?'))}).</p>")
        lines += _definitions([("model identifier", identifier),
                               ("declared capabilities", ", ".join(capabilities) or "none"),
                               ("other attributes", ", ".join(limits)),
                               ("source files", ", ".join(files))])
    if not lines:
        lines.append("<p>The model description declares no interface.</p>")
    shipped = ", ".join(platforms) if platforms else "none: compile sources/ for the host's platform"
    lines.append(f"<p>Binaries in this FMU: {_e(shipped)}.</p>")
    return lines


def _switches(rows: list[dict[str, str]]) -> list[str]:
    chosen = [r for r in rows if r["causality"] == "parameter" and r["type"] in SWITCH_TYPES]
    if not chosen:
        return ["<p>The model has no configuration switches (no Boolean, Integer or Enumeration parameters).</p>"]
    return ["<p>Configuration switches (the Boolean, Integer and Enumeration parameters):</p>",
            *_table(("name", "type", "start", "min", "max", "description"),
                    [[r[k] for k in ("name", "type", "start", "min", "max", "description")] for r in chosen],
                    ("name",))]


def fmu_documentation(model_description_xml: str | bytes, brief: ModelBrief, platforms: Sequence[str] = ()
                      ) -> bytes:
    """The FMU's ``documentation/index.html`` (UTF-8 bytes) from its model description and a brief.

    Args:
        model_description_xml: the FMU's modelDescription.xml (FMI 2.0 or 3.0), as built; a GUID
            or instantiation token of zeros (the builders' placeholder) is not shown.
        brief: the model's prose (`CASTOR_BRIEF`, `CHASSIS_BRIEF`, `VEHICLE_BRIEF`, or one of its own).
        platforms: the folders of ``binaries/`` the FMU carries (e.g. ``("linux64", "win64")``).

    Returns:
        A self-contained, well-formed HTML page: the same bytes for the same arguments.

    Raises:
        ValueError: the XML is not a model description (no root attributes or no ModelVariables).
    """
    root = ET.fromstring(model_description_xml)
    if _local(root.tag) != "fmiModelDescription":
        raise ValueError(f"the XML's root is <{_local(root.tag)}>, not <fmiModelDescription>")
    rows = variable_rows(model_description_xml)
    a = root.attrib
    token = a.get("guid") or a.get("instantiationToken") or ""
    identifiers = list(dict.fromkeys(e.get("modelIdentifier", "") for e in (root.find(n) for n in INTERFACES)
                                     if e is not None))
    title = (", ".join(f"{i}.fmu" for i in identifiers) or a.get("modelName", "FMU")) + f": {brief.title}"
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8" />', f"<title>{_e(title)}</title>",
           f"<style>\n{STYLE}\n</style>", "</head>", "<body>", f"<h1>{_e(title)}</h1>"]
    if a.get("description"):
        out.append(f"<p><em>{_e(a['description'])}</em></p>")
    out.append("<h2>The model in brief</h2>")
    out += [f"<p>{_e(p)}</p>" for p in brief.paragraphs]
    if brief.reference:
        out.append(f"<p>Reference: {_e(brief.reference)}</p>")
    out += _switches(rows)
    out.append("<h2>Interfaces</h2>")
    out.append(f"<p>FMI {_e(a.get('fmiVersion', '?'))}, model {_e(a.get('modelName', '?'))}.</p>")
    out += _interfaces(root, platforms)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["causality"]] = counts.get(r["causality"], 0) + 1
    out.append("<h2>Variables</h2>")
    out.append(f"<p>{len(rows)} variables (" + ", ".join(f"{n} {_e(c)}" for c, n in sorted(counts.items()))
               + "); VR is the value reference, min and max the allowed range (inclusive).</p>")
    out += _table(VARIABLE_COLUMNS, [[r[c] for c in VARIABLE_COLUMNS] for r in rows], ("name",))
    out.append("<h2>Version and build</h2>")
    experiment = root.find("DefaultExperiment")
    default = ", ".join(f"{k} = {v}" for k, v in experiment.attrib.items()) if experiment is not None else ""
    out += _definitions([("version", a.get("version", "")), ("FMI version", a.get("fmiVersion", "")),
                         ("generation tool", a.get("generationTool", "")),
                         ("generated", a.get("generationDateAndTime", "")),
                         ("GUID" if "guid" in a else "instantiation token",
                          "" if PLACEHOLDER.match(token) else token),
                         ("author", a.get("author", "")), ("copyright", a.get("copyright", "")),
                         ("license", a.get("license", "")), ("default experiment", default)])
    units = root.find("UnitDefinitions")
    if units is not None and len(units):
        out.append("<p>Units (SI base-unit exponents):</p>")
        out += _table(("unit", "base units"), [
            [u.get("name", ""), " ".join(f"{k}^{v}" for b in u if _local(b.tag) == "BaseUnit"
                                         for k, v in b.attrib.items())] for u in units])
    out += ["<p>This page is generated from the FMU's modelDescription.xml by castor.build.documentation.</p>",
            "</body>", "</html>", ""]
    return "\n".join(out).encode("utf-8")
