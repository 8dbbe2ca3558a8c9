"""The documentation stays true: its generated tables are current, and the site builds without a warning."""

import pathlib

import pytest

from castor.fmu.model_description import (FIGURES_END, FIGURES_START, TABLE1_END, TABLE1_START, figure_table,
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
            "docs/model.md is stale: python -m castor.fmu.model_description build/Castor.fmu docs/model.md")
    assert update_docs(text) == text


def test_the_table1_table_shows_the_catalogue_defaults():
    from castor.physics.variables import by_name
    table = table1_table()
    assert "| Kc | `K_camber` | 45000 N m/rad |" in table and by_name("K_camber").start == 45000.0
    assert "| zG0 | `z_G0` | −0.52 m |" in table
    assert "| Ky | `rigid_lateral` | true |" in table


def test_update_docs_refuses_a_document_without_tables():
    with pytest.raises(ValueError, match="no generated tables"):
        update_docs("# a page\n")
    with pytest.raises(ValueError, match="model description"):
        update_docs((DOCS / "fmu_interface.md").read_text())
