"""The README stays true: its variable table, its quick start, and the CI script."""

import pathlib
import zipfile

from castor.fmu.model_description import TABLE_END, TABLE_START, variable_table

REPO = pathlib.Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
TEST_COMMAND = ".venv/bin/python -m pytest -q"


def test_the_interface_documents_tables_are_current(castor_fmu):
    """docs/fmu_interface.md's variable table (from the built model description) and its saved-state
    table (from the schema) are what the generator writes today."""
    from castor.fmu.model_description import update_docs
    xml_text = zipfile.ZipFile(castor_fmu).read("modelDescription.xml").decode("utf-8")
    text = (REPO / "docs" / "fmu_interface.md").read_text()
    assert text == update_docs(text, xml_text), (
        "docs/fmu_interface.md is stale: python -m castor.fmu.model_description build/Castor.fmu docs/fmu_interface.md")


def test_variable_table_matches_the_built_model_description(castor_fmu):
    xml_text = zipfile.ZipFile(castor_fmu).read("modelDescription.xml").decode("utf-8")
    table = README.split(TABLE_START)[1].split(TABLE_END)[0].strip()
    assert table == variable_table(xml_text), (
        "README variable table is stale: python -m castor.fmu.model_description build/Castor.fmu README.md")


def test_quick_start_has_two_commands_and_ci_runs_the_test_command():
    block = README.split("## Quick start")[1].split("```bash")[1].split("```")[0].strip().splitlines()
    assert len(block) == 2 and "castor build" in block[0] and "castor figure 6" in block[0]
    assert block[1] == TEST_COMMAND
    assert TEST_COMMAND in (REPO / ".ci" / "run").read_text()
