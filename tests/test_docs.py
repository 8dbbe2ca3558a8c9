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


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings") is None,
                    reason="mkdocs and mkdocstrings are not installed (pip install -e '.[docs]')")
def test_the_site_builds_with_warnings_as_errors(tmp_path):
    """python -m mkdocs build --strict: the user guide, the API reference from the docstrings, every link."""
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(REPO / "mkdocs.yml"),
                           "-d", str(tmp_path / "site")], capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (tmp_path / "site" / "index.html").is_file()
    assert (tmp_path / "site" / "api" / "castor" / "index.html").is_file()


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
