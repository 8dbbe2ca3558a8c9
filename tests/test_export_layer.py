"""The export layer as pristine upstream plus castor's patch series (pythonfmu_export/)."""

from __future__ import annotations

import pathlib
import re
import shutil

import pytest

from castor.build import export_layer
from castor.build.patches import PatchError, apply_series, git_blob_id, parse_patch, series

LAYER = export_layer.LAYER_DIR
MARKER = re.compile(r"castor patch (\d+)\b")


@pytest.fixture(scope="module")
def patched(tmp_path_factory) -> pathlib.Path:
    return export_layer.patched_tree(tmp_path_factory.mktemp("layer") / "src")


def test_upstream_is_pythonfmu_as_released():
    """upstream/ is PythonFMU 6e6f489 (pythonfmu 0.7.0) byte for byte: every file has the git blob id
    that `git ls-tree -r 6e6f489 LICENSE src` lists, and there is no other file."""
    listed = {}
    for line in (LAYER / "UPSTREAM.sha1").read_text().splitlines():
        if line and not line.startswith("#"):
            blob, path = line.split()
            listed[path] = blob
    files = {rel.as_posix(): git_blob_id((export_layer.UPSTREAM_DIR / rel).read_bytes())
             for rel in export_layer.upstream_files()}
    assert files == listed
    assert not any(MARKER.search((export_layer.UPSTREAM_DIR / rel).read_bytes().decode("latin-1"))
                   for rel in export_layer.upstream_files())


def test_the_series_applies_cleanly_to_upstream(patched):
    """Each patch applies exactly (context, line numbers, the blob ids before and after); the files it
    touches are the ones the build compiles and their headers."""
    changed = [rel for rel in export_layer.upstream_files()
               if (patched / rel).read_bytes() != (export_layer.UPSTREAM_DIR / rel).read_bytes()]
    assert [rel.as_posix() for rel in changed] == [
        "pythonfmu/Logger.hpp", "pythonfmu/PySlaveInstance.cpp", "pythonfmu/PyState.hpp",
        "pythonfmu/SlaveInstance.hpp", "pythonfmu/fmi2.cpp", "pythonfmu/fmu_except.hpp"]
    patches = series(export_layer.PATCH_DIR)
    assert len(patches) == 23
    with pytest.raises(PatchError, match="0001-borrowed-globals.patch"):    # applied twice: refused
        apply_series(patched, patches[:1])


def test_every_marker_has_its_patch_and_every_hunk_its_marker(patched):
    """`castor patch N` in the patched code names the patch 000N-*.patch, each patch marks its spots,
    and every hunk of patch N adds a line that says `castor patch N`."""
    in_code: set[int] = set()
    for rel in export_layer.upstream_files():
        in_code |= {int(n) for n in MARKER.findall((patched / rel).read_bytes().decode("latin-1"))}
    patches = {int(p.name[:4]): p for p in series(export_layer.PATCH_DIR)}
    assert in_code == set(patches), (sorted(in_code), sorted(patches))
    for number, path in patches.items():
        text = path.read_text()
        assert re.search(r"^Subject: .+$", text, re.M), path.name
        for fp in parse_patch(path.read_bytes(), path.name):
            for hunk in fp.hunks:
                added = [line.decode() for kind, line in hunk.lines if kind == "+"]
                assert any(number in {int(n) for n in MARKER.findall(line)} for line in added), \
                    f"{path.name}: {fp.path} {hunk.header} adds no 'castor patch {number}' marker"


def test_patches_md_indexes_the_series():
    index = (LAYER / "PATCHES.md").read_text()
    for path in series(export_layer.PATCH_DIR):
        assert f"patches/{path.name}" in index, path.name


def test_a_patch_that_does_not_apply_stops_the_build(tmp_path, monkeypatch):
    broken = tmp_path / "patches"
    shutil.copytree(export_layer.PATCH_DIR, broken)
    target = broken / "0005-log-errors-always.patch"
    target.write_text(target.read_text().replace(" void log(fmi2Status s, const std::string& category",
                                                 " void log(fmi2Status status, const std::string& category"))
    monkeypatch.setattr(export_layer, "PATCH_DIR", broken)
    with pytest.raises(export_layer.CompileError, match="0005-log-errors-always.patch") as err:
        export_layer.export_layer_bytes()
    assert "does not apply" in str(err.value)
