"""Facts that live in one place and are stated elsewhere: the statements agree with the source.

- the model's angle range (castor.spec.schema.MAX_ANGLE): the C sources name it only through the
  generated CASTOR_MAX_ANGLE, the pages state its value;
- the default experiment (castor.spec.defaults.DEFAULT_EXPERIMENT): the FMUs declare it and every
  run takes it by default;
- variability and initial: both FMUs declare what FMI 2.0 allows for each causality.
"""

from __future__ import annotations

import inspect
import re
import xml.etree.ElementTree as ET
import zipfile

import pytest

import castor
from castor.native.layout import CSRC          # the C sources under test (also installed)
from castor.spec.defaults import DEFAULT_EXPERIMENT
from castor.spec.schema import MAX_ANGLE
from helpers import REPO

# a page's statement of the range: |δ| or |ψ| compared with a number, or "the angles must stay within"
RANGE_STATEMENT = re.compile(r"(?:\|(?:δ|delta|ψ|psi)\\?\|[^\n]{0,12}?(?:<=|≤|>|passes)|angles must stay within)"
                             r"\s*(\d+(?:\.\d+)?) rad")


def test_the_pages_state_the_angle_range_of_the_schema():
    found = {}
    for page in sorted((REPO / "docs").glob("*.md")) + [REPO / "README.md"]:
        for match in RANGE_STATEMENT.finditer(page.read_text()):
            found.setdefault(page.name, []).append(float(match.group(1)))
    assert len(found) >= 4, f"the statements of the angle range were not found (wording changed?): {found}"
    assert {page: values for page, values in found.items() if set(values) != {MAX_ANGLE}} == {}


def test_the_c_sources_name_the_angle_range_by_its_macro():
    literal = re.compile(rf"(?<![\d.]){re.escape(repr(MAX_ANGLE))}(?![\d])")
    assert "CASTOR_MAX_ANGLE" in (CSRC / "castor_state.c").read_text()
    offending = [path.name for path in sorted(CSRC.glob("*.[ch]"))
                 if path.name != "castor_layout.h" and literal.search(path.read_bytes().decode("latin-1"))]
    assert offending == [], f"{MAX_ANGLE} written out instead of CASTOR_MAX_ANGLE in {offending}"


def _defaults(function) -> dict[str, object]:
    return {name: p.default for name, p in inspect.signature(function).parameters.items()}


def test_every_run_defaults_to_the_default_experiment(castor_fmu):
    """What the FMU declares (its model description, read from the built file) is what CastorFMU.run,
    castor.simulate and castor simulate take when not told otherwise."""
    from castor.cli import build_parser
    from castor.host.runner import CastorFMU
    root = ET.fromstring(zipfile.ZipFile(castor_fmu).read("modelDescription.xml"))
    declared = root.find("DefaultExperiment")
    start, stop, step = (float(declared.get(k)) for k in ("startTime", "stopTime", "stepSize"))
    assert (start, stop, step) == DEFAULT_EXPERIMENT == (0.0, 1.0, 1e-3)
    run = _defaults(CastorFMU.run)
    assert (run["start_time"], run["stop_time"], run["step_size"]) == (start, stop, step)
    simulate = _defaults(castor.simulate)
    assert (simulate["t_end"], simulate["dt_out"]) == (stop, step)
    args = build_parser().parse_args(["simulate", "--out", "x.csv"])
    assert (args.stop_time, args.step) == (stop, step)


# FMI 2.0 (section 2.2.7): the variabilities each causality allows, and its initial values (the first the
# default when none is declared)
ALLOWED = {
    "parameter": ({"fixed", "tunable"}, ("exact",)),
    "calculatedParameter": ({"fixed", "tunable"}, ("calculated", "approx")),
    "input": ({"discrete", "continuous"}, (None,)),
    "output": ({"discrete", "continuous"}, ("calculated", "exact", "approx")),
}


def test_both_fmus_declare_what_fmi_allows(any_fmu):
    root = ET.fromstring(zipfile.ZipFile(any_fmu).read("modelDescription.xml"))
    for sv in root.iter("ScalarVariable"):
        name, causality, variability = sv.get("name"), sv.get("causality"), sv.get("variability")
        variabilities, initials = ALLOWED[causality]
        assert variability in variabilities, (name, causality, variability)
        assert sv.get("initial", initials[0]) in initials, (name, causality, sv.get("initial"))
        if sv.find("Real") is None:
            assert variability != "continuous", f"{name}: only a Real is continuous"


@pytest.mark.parametrize("name, variability, initial", [("sigma", "fixed", None), ("v", "continuous", None),
                                                          ("contact_ok", "discrete", "calculated"),
                                                          ("offset", "fixed", "calculated"),
                                                          ("delta", "continuous", "calculated")])
def test_the_catalogue_gives_each_kind_its_fmi_attributes(name, variability, initial):
    from castor.spec.variables import by_name
    assert (by_name(name).variability, by_name(name).initial) == (variability, initial)
