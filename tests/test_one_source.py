"""Facts that live in one place and are stated elsewhere: the statements agree with the source.

- the model's angle range (castor.spec.schema.MAX_ANGLE): the C sources name it only through the
  generated CASTOR_MAX_ANGLE, the pages state its value;
- the default experiment (castor.spec.defaults.DEFAULT_EXPERIMENT): the FMUs declare it and every
  run takes it by default;
- variability and initial: both FMUs declare what FMI 2.0 allows for each causality;
- the co-simulation error table: README's extract is generated from docs/cosimulation.md's, and the
  ratios the prose states are the table's.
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
                 # castor_libm.c: musl's maths, whose tables are its own (hex floats such as 0x1.3b2abd24650ccp-7)
                 if path.name not in ("castor_layout.h", "castor_libm.c")
                 and literal.search(path.read_bytes().decode("latin-1"))]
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
    "local": ({"constant", "fixed", "tunable", "discrete", "continuous"}, ("calculated", "exact", "approx")),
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


# ---------------------------------------------------------------- the co-simulation error table
def _ratio_close(stated: float, computed: float, digits: float) -> bool:
    """A ratio stated in the prose agrees with one of the printed numbers: the printed values carry three
    significant digits (5e-3 relative each), the statement ``digits`` (its last place)."""
    return abs(stated - computed) <= 0.011 * computed + digits


def test_the_readmes_error_table_is_the_pages():
    """README's extract is what python -m castor.cosim.pages writes from docs/cosimulation.md's table."""
    from castor.cosim.pages import update_readme
    readme, page = (REPO / "README.md").read_text(), (REPO / "docs" / "cosimulation.md").read_text()
    assert update_readme(readme, page) == readme, (
        "README's error table is stale: python -m castor.cosim.pages docs/cosimulation.md README.md")


def test_the_prose_states_the_tables_ratios():
    """The ratios the README and the page state are those of the table's printed numbers."""
    from castor.cosim.pages import printed_rows
    readme, page = (REPO / "README.md").read_text(), (REPO / "docs" / "cosimulation.md").read_text()
    at = {r.master: r for r in printed_rows(page) if r.step_ms == 1.0}
    flat_readme, flat = " ".join(readme.split()), " ".join(page.split())      # the prose across its line breaks
    closer = at["jacobi"].error / at["loop"].error
    for text in (flat_readme, flat):
        stated = re.search(r"the loop master is (\d+) times closer", text)
        assert stated and _ratio_close(float(stated.group(1)), closer, 0.5), (stated, closer)
    m = re.search(r"\(([\d.e-]+) / ([\d.e-]+)\) for ([\d.]+) times the doStep calls, and its order is ([\d.]+)", flat)
    assert m, "docs/cosimulation.md no longer states the 1 ms comparison"
    assert (float(m.group(1)), float(m.group(2))) == (at["jacobi"].error, at["loop"].error)
    assert _ratio_close(float(m.group(3)), at["loop"].do_steps / at["jacobi"].do_steps, 0.05)
    assert m.group(4) == at["loop"].order
    gains = re.search(r"Gauss–Seidel gains a factor ([\d.]+)", flat)
    assert gains and _ratio_close(float(gains.group(1)), at["jacobi"].error / at["gauss-seidel"].error, 0.05)
    # the other systems: 'NoseGearShimmy` 110 times (1.15e-4 against 1.27e-2' from their table's 1 ms column
    columns = {}
    for line in page.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 7 and cells[1] in ("jacobi", "loop") and cells[0] in ("NoseGearShimmy", "Trolley"):
            columns[cells[0], cells[1]] = float(cells[4])
    for system in ("NoseGearShimmy", "Trolley"):
        stated = re.search(rf"`{system}` (\d+) times \(([\d.e-]+) against ([\d.e-]+)", flat)
        assert stated, system
        loop, jacobi = columns[system, "loop"], columns[system, "jacobi"]
        assert (float(stated.group(2)), float(stated.group(3))) == pytest.approx((loop, jacobi), rel=6e-3), system
        assert _ratio_close(float(stated.group(1)), jacobi / loop, 0.5), system
