"""documentation/index.html in every FMU (castor.build.documentation): present, complete, escaped, well-formed.

The page is read back with the standard library's html.parser (as a browser reads a table, by its
cells) and compared with the model description read independently here with ElementTree: every
variable, with the same value reference, causality, variability, unit, start and range.
"""

from __future__ import annotations

import html.parser
import xml.etree.ElementTree as ET
import zipfile

import pytest

from castor.build.documentation import (CASTOR_BRIEF, DOCUMENTATION_PATH, VARIABLE_COLUMNS, ModelBrief,
                                        fmu_documentation)
from castor.version import __version__


class _Tables(html.parser.HTMLParser):
    """Every table of a page as lists of rows of cell texts (entities decoded), and every tag and
    attribute met (to find scripts and external resources)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tables: list[list[list[str]]] = []
        self.tags: list[tuple[str, list[tuple[str, str | None]]]] = []
        self.text: list[str] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, attrs))
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


def _read(page: bytes) -> _Tables:
    parser = _Tables()
    parser.feed(page.decode("utf-8"))
    parser.close()
    return parser


def _variable_table(parser: _Tables) -> list[dict[str, str]]:
    """The page's variables table as dicts by its header (the one table whose header is VARIABLE_COLUMNS)."""
    found = [t for t in parser.tables if t and tuple(t[0]) == VARIABLE_COLUMNS]
    assert len(found) == 1, f"{len(found)} variables tables"
    return [dict(zip(VARIABLE_COLUMNS, row)) for row in found[0][1:]]


def _expected_fmi2(xml_text: bytes) -> list[dict[str, str]]:
    """The variables of an FMI 2.0 model description, read here: ScalarVariable and its typed child (FMI
    3.0: the typed elements of ModelVariables, each its own)."""
    rows = []
    root = ET.fromstring(xml_text)
    fmi3 = root.get("fmiVersion", "").startswith("3")
    for sv in (list(root.find("ModelVariables")) if fmi3 else root.iter("ScalarVariable")):
        typed = sv if fmi3 else list(sv)[0]
        rows.append({"VR": sv.get("valueReference"), "name": sv.get("name"), "causality": sv.get("causality"),
                     "variability": sv.get("variability"), "type": typed.tag, "unit": typed.get("unit", ""),
                     "start": typed.get("start", ""), "min": typed.get("min", ""), "max": typed.get("max", ""),
                     "description": sv.get("description", "")})
    return rows


def _assert_self_contained(parser: _Tables, page: bytes) -> None:
    """No script, no external resource: no src, no link, no href leaving the page, no url() in the style."""
    tags = [tag for tag, _ in parser.tags]
    assert "script" not in tags and "link" not in tags and "img" not in tags and "iframe" not in tags
    for tag, attrs in parser.tags:
        for key, value in attrs:
            assert key != "src" and not key.startswith("on"), (tag, key)
            assert key != "href" or (value or "").startswith("#"), (tag, key, value)
    assert b"url(" not in page and b"@import" not in page


@pytest.mark.parametrize("fixture", ["castor_fmu", "native_fmu", "native3_fmu", "chassis_fmu", "vehicle_fmu",
                                     "vehicle_native_fmu"])
def test_every_fmu_documents_every_variable_of_its_model_description(fixture, request):
    """Each FMU the project builds carries documentation/index.html, well-formed (it parses as XML),
    self-contained, with one row per variable of its own modelDescription.xml and the same value
    reference, causality, variability, type, unit, start, min, max and description; the version is
    the package's."""
    with zipfile.ZipFile(request.getfixturevalue(fixture)) as z:
        page = z.read(DOCUMENTATION_PATH)
        description = z.read("modelDescription.xml")
    ET.fromstring(page)                        # well-formed: raises ParseError otherwise
    parser = _read(page)
    _assert_self_contained(parser, page)
    expected = _expected_fmi2(description)
    assert len(expected) > 10
    assert _variable_table(parser) == expected
    definitions = "".join(parser.text)
    assert f"version{__version__}" in definitions.replace("\n", "")
    identifier = ET.fromstring(description).find("CoSimulation").get("modelIdentifier")
    assert f"{identifier}.fmu" in definitions


def test_the_castor_pages_name_the_paper_the_switches_and_the_interface(native_fmu, castor_fmu):
    """The model in brief: the reference paper, the configuration switches with their start values
    from the catalogue, and each FMU's own interface (source files and two platforms for
    CastorNative.fmu; the execution tool for Castor.fmu)."""
    from castor.spec.variables import PARAMETERS
    switches = [v for v in PARAMETERS if v.kind in ("Boolean", "Integer")]
    assert {v.name for v in switches} >= {"tyre", "rigid_lateral", "rigid_camber"}
    for fmu in (native_fmu, castor_fmu):
        parser = _read(zipfile.ZipFile(fmu).read(DOCUMENTATION_PATH))
        text = "".join(parser.text)
        assert "Franklin Institute 347 (2010) 116-129" in text
        table = [t for t in parser.tables if t and t[0][:3] == ["name", "type", "start"]]
        assert len(table) == 1
        assert {row[0]: row[2] for row in table[0][1:]} == {
            v.name: ("true" if v.start else "false") if v.is_boolean else str(int(v.start)) for v in switches}
    native = "".join(_read(zipfile.ZipFile(native_fmu).read(DOCUMENTATION_PATH)).text)
    assert "castor_fmi2.c" in native and "needsExecutionTool is true" not in native
    castor = "".join(_read(zipfile.ZipFile(castor_fmu).read(DOCUMENTATION_PATH)).text)
    assert "needsExecutionTool is true" in castor and "PythonFMU" in castor


HOSTILE = "<script>alert('x')</script> & \"quoted\" </td></tr></table><!-- ]]> &amp;"


def _hostile_fmi3() -> str:
    """An FMI 3.0 model description with hostile text in every field the page shows, a declared type
    that gives one variable its unit and range, and a variable without any."""
    root = ET.Element("fmiModelDescription", {"fmiVersion": "3.0", "modelName": HOSTILE,
                                              "instantiationToken": "{00000000-0000-0000-0000-000000000000}",
                                              "description": HOSTILE, "version": HOSTILE,
                                              "generationTool": HOSTILE})
    ET.SubElement(root, "CoSimulation", {"modelIdentifier": "Hostile", "providesDirectionalDerivatives": "true"})
    types = ET.SubElement(root, "TypeDefinitions")
    ET.SubElement(types, "Float64Type", {"name": "Angle", "unit": "rad", "min": "-3.5", "max": "3.5"})
    variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(variables, "Float64", {"name": HOSTILE, "valueReference": "7", "causality": "parameter",
                                         "variability": "tunable", "unit": HOSTILE, "start": "1.5",
                                         "description": HOSTILE})
    ET.SubElement(variables, "Float64", {"name": "delta", "valueReference": "8", "causality": "output",
                                         "variability": "continuous", "declaredType": "Angle"})
    ET.SubElement(variables, "Boolean", {"name": "flag", "valueReference": "9", "causality": "parameter",
                                         "variability": "fixed", "start": "false"})
    ET.SubElement(variables, "Int32", {"name": "count", "valueReference": "10", "causality": "local",
                                       "variability": "discrete"})
    return ET.tostring(root, encoding="unicode")


def test_hostile_text_is_escaped_and_fmi3_is_read():
    """Markup in a description, a name, a unit, the version and the tool stays text: the page is
    still well-formed, holds no script element, and reads back (entities decoded) as the original
    strings. FMI 3.0's typed variables are read, a declared type's unit and range filled in, and the
    placeholder instantiation token left out."""
    brief = ModelBrief(HOSTILE, (HOSTILE,), HOSTILE)
    page = fmu_documentation(_hostile_fmi3(), brief, [HOSTILE])
    ET.fromstring(page)
    parser = _read(page)
    _assert_self_contained(parser, page)
    assert b"<script" not in page and b"</td></tr></table><!--" not in page
    rows = _variable_table(parser)
    assert rows[0] == {"VR": "7", "name": HOSTILE, "causality": "parameter", "variability": "tunable",
                       "type": "Float64", "unit": HOSTILE, "start": "1.5", "min": "", "max": "",
                       "description": HOSTILE}
    assert rows[1] == {"VR": "8", "name": "delta", "causality": "output", "variability": "continuous",
                       "type": "Float64", "unit": "rad", "start": "", "min": "-3.5", "max": "3.5", "description": ""}
    assert [r["type"] for r in rows[2:]] == ["Boolean", "Int32"] and rows[3]["causality"] == "local"
    text = "".join(parser.text)
    assert text.count(HOSTILE) >= 6          # title, heading, description, brief, reference, platforms, ...
    assert "00000000" not in text and "providesDirectionalDerivatives" in text


def test_the_page_is_a_function_of_its_arguments():
    """The same bytes for the same arguments (reproducible builds); another platform list changes them."""
    xml = _hostile_fmi3()
    assert fmu_documentation(xml, CASTOR_BRIEF, ["linux64"]) == fmu_documentation(xml.encode(), CASTOR_BRIEF,
                                                                                  ["linux64"])
    assert fmu_documentation(xml, CASTOR_BRIEF, ["linux64"]) != fmu_documentation(xml, CASTOR_BRIEF, ["win64"])
    with pytest.raises(ValueError, match="fmiModelDescription"):
        fmu_documentation("<html/>", CASTOR_BRIEF)
