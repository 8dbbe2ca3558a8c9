"""The documentation stays true: its generated tables are current, and the site builds without a warning."""

import importlib.util
import pathlib
import subprocess
import sys

import pytest

from castor.build.model_description import (FIGURES_END, FIGURES_START, TABLE1_END, TABLE1_START, figure_table,
                                          table1_table, update_docs)

REPO = pathlib.Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"


def test_the_model_pages_tables_are_current():
    """docs/model.md's Table 1 (the catalogue's defaults) and its figure table (the presets) are what
    the generators write today."""
    text = (DOCS / "model.md").read_text()
    for start, end, make in ((TABLE1_START, TABLE1_END, table1_table), (FIGURES_START, FIGURES_END, figure_table)):
        assert start in text and end in text, f"docs/model.md lacks the markers {start} ... {end}"
        assert text.split(start)[1].split(end)[0].strip() == make(), (
            "docs/model.md is stale: python -m castor.build.model_description build/Castor.fmu docs/model.md")
    assert update_docs(text) == text


def test_the_table1_table_shows_the_catalogue_defaults():
    from castor.spec.variables import by_name
    table = table1_table()
    assert "| Kc | `K_camber` | 45000 N m/rad |" in table and by_name("K_camber").start == 45000.0
    assert "| zG0 | `z_G0` | −0.52 m |" in table
    assert "| Ky | `rigid_lateral` | true |" in table


def test_update_docs_refuses_a_document_without_tables():
    with pytest.raises(ValueError, match="no generated tables"):
        update_docs("# a page\n")
    with pytest.raises(ValueError, match="model description"):
        update_docs((DOCS / "fmu_interface.md").read_text())


def test_every_page_is_in_the_nav():
    """mkdocs.yml lists every page under docs/ (a page left out builds, but no reader finds it)."""
    nav = (REPO / "mkdocs.yml").read_text()
    pages = sorted(p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md"))
    missing = [p for p in pages if f" {p}" not in nav]
    assert not missing, f"pages missing from mkdocs.yml's nav: {missing}"


_NO_MKDOCS = importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings") is None


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> pathlib.Path:
    """The site as python -m mkdocs build --strict writes it (built once for the tests that read it)."""
    if _NO_MKDOCS:
        pytest.skip("mkdocs and mkdocstrings are not installed (pip install -e '.[dev]')")
    out = tmp_path_factory.mktemp("site-docs") / "site"
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(REPO / "mkdocs.yml"),
                           "-d", str(out)], capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out


@pytest.mark.slow
def test_the_site_builds_with_warnings_as_errors(site):
    """python -m mkdocs build --strict: the user guide, the API reference from the docstrings, every link."""
    assert (site / "index.html").is_file()
    assert (site / "api" / "castor" / "index.html").is_file()


def _text(html: str) -> str:
    """The words of an HTML page or of a docstring line: no tags, no Markdown code marks, one space
    (a tag becomes nothing: ``<code>csrc/</code>,`` reads as the docstring's ``csrc/``,)."""
    import html as html_module
    import re
    words = html_module.unescape(re.sub(r"<[^>]+>", "", html)).replace("`", "")
    return " ".join(words.split())


def _listed_members(page: pathlib.Path) -> list[tuple[str, list[str]]]:
    """Each ``::: module`` entry of an API page, with the members its options list (none: the module)."""
    import re
    entries = []
    for block in re.split(r"^(?=::: )", page.read_text(), flags=re.M)[1:]:
        name = block.split()[1]
        listed = re.search(r"members: \[([^\]]*)\]", block)
        entries.append((name, [m.strip() for m in listed.group(1).split(",")] if listed else []))
    return entries


@pytest.mark.slow
def test_the_api_reference_renders_every_listed_name(site):
    """Every name an API page lists (docs/api/*.md: the modules and the members of castor's entry) has
    its docstring's first line in the built page. castor imports its names lazily (PEP 562): without the
    TYPE_CHECKING imports that spell them out, the castor page showed the package docstring only, and
    the strict build passed all the same."""
    import importlib
    import inspect
    checked = []
    for page in sorted((DOCS / "api").glob("*.md")):
        html = _text((site / "api" / page.stem / "index.html").read_text())
        for module_name, members in _listed_members(page):
            module = importlib.import_module(module_name)
            for obj, label in [(module, module_name)] + [(getattr(module, m), f"{module_name}.{m}") for m in members]:
                doc = inspect.getdoc(obj)
                assert doc, f"{label} has no docstring"
                first = _text(doc.splitlines()[0])
                assert first in html, f"api/{page.stem}: {label}'s docstring ({first!r}) is not on the built page"
                checked.append(label)
    assert {"castor.Parameters", "castor.simulate", "castor.eigenvalues", "castor.analysis.fit"} <= set(checked)


def test_the_lazy_names_are_spelt_out_for_the_reference():
    """castor/__init__.py's TYPE_CHECKING imports (what mkdocstrings and mypy read) name the same
    modules and names as _LAZY (what the package imports on first use), and __all__ lists them all."""
    import ast
    import castor
    tree = ast.parse(pathlib.Path(castor.__file__).read_text())
    block = next(node for node in tree.body
                 if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING")
    spelt = {alias.name: "." + node.module for node in block.body if isinstance(node, ast.ImportFrom)
             for alias in node.names}
    assert spelt == castor._LAZY
    assert set(castor.__all__) == set(spelt) | {"__version__"}


def test_the_validation_pages_fuzz_counts_are_the_fuzz_tests():
    """docs/validation.md's hostile-master row states the case counts of tests/test_fuzz.py: the value
    and sequence cases per FMU, and the crafted saved states (re-signed structure-aware mutations
    and raw corruptions). It said 934 re-signed after the mutations had grown to 950."""
    import collections
    import test_fuzz
    values = len(test_fuzz._cases(pathlib.Path("/nonexistent")))
    kinds = collections.Counter(case["kind"] for case in test_fuzz.state_cases())
    lines = (DOCS / "validation.md").read_text().splitlines()
    row = next(line for line in lines if line.startswith("| hostile masters"))
    assert f"{values} seeded adversarial cases on each FMU" in row, row
    assert (f"{kinds['struct'] + kinds['raw']} crafted saved states on both FMUs ({kinds['struct']} re-signed "
            f"structure-aware mutations, {kinds['raw']} corrupted blobs)") in row, row


_SPHINX_ROLE = r":(?:class|func|mod|meth|attr|data|exc|obj):`"


def test_no_docstring_uses_a_sphinx_role():
    """mkdocstrings renders docstrings as Markdown, not reST: a role such as :class:`Steps` reached the
    API reference as literal text (92 places). Plain backticks are what the pages render."""
    import re
    found = [f"{path.relative_to(REPO)}:{number}" for root in ("src", "fmu_src")
             for path in sorted((REPO / root).rglob("*.py"))
             for number, line in enumerate(path.read_text().splitlines(), 1) if re.search(_SPHINX_ROLE, line)]
    assert not found, f"Sphinx roles in docstrings: {found[:10]}"


@pytest.mark.slow
def test_the_api_reference_shows_no_sphinx_role(site):
    import re
    found = [f"{page.relative_to(site)}: {match.group(0)}" for page in sorted((site / "api").rglob("*.html"))
             for match in re.finditer(r":(?:class|func|mod|meth|attr|data|exc|obj):\S+", _text(page.read_text()))]
    assert not found, f"the API reference shows reST roles as text: {found[:10]}"
