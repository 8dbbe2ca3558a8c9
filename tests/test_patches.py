"""The strict unified-diff applier (castor.build.patches)."""

from __future__ import annotations

import pathlib
import random
import shutil
import subprocess

import pytest

from castor.build.patches import PatchError, apply_patch, git_blob_id, parse_patch, series

OLD = b"".join(b"line %d\n" % k for k in range(1, 11))


def _tree(tmp_path: pathlib.Path, files: dict[str, bytes]) -> pathlib.Path:
    root = tmp_path / "tree"
    for name, data in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(data)
    return root


def _patch(tmp_path: pathlib.Path, text: str | bytes, name: str = "0001-test.patch") -> pathlib.Path:
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


NEW = OLD.replace(b"line 5\n", b"line five\nline 5b\n")
HUNK = """@@ -2,7 +2,8 @@ a function
 line 2
 line 3
 line 4
-line 5
+line five
+line 5b
 line 6
 line 7
 line 8
"""
FORMAT_PATCH = f"""From 0000000000000000000000000000000000000000 Mon Sep 17 00:00:00 2001
From: Someone <someone@example.org>
Date: Tue, 15 Dec 2026 02:05:56 +0000
Subject: [PATCH] Change line 5

A message that quotes a diff:
--- a/elsewhere
no, only two dashes and a space start a file, after a diff --git line.
---
 a.txt | 3 ++-
 1 file changed, 2 insertions(+), 1 deletion(-)

diff --git a/a.txt b/a.txt
index {git_blob_id(OLD)}..{git_blob_id(NEW)} 100644
--- a/a.txt
+++ b/a.txt
{HUNK}-- 
2.39.5

"""  # noqa: W291 (git's "-- " signature line ends in a space)


def test_a_format_patch_applies_exactly(tmp_path):
    root = _tree(tmp_path, {"a.txt": OLD})
    assert apply_patch(root, _patch(tmp_path, FORMAT_PATCH)) == ["a.txt"]
    assert (root / "a.txt").read_bytes() == NEW
    (fp,) = parse_patch(FORMAT_PATCH.encode())
    assert (fp.old_path, fp.new_path, len(fp.hunks)) == ("a.txt", "a.txt", 1)
    assert fp.old_blob == git_blob_id(OLD) and fp.new_blob == git_blob_id(NEW)


def test_a_changed_context_line_is_an_error_naming_the_patch_the_file_and_the_line(tmp_path):
    changed = OLD.replace(b"line 7\n", b"line 7 (edited)\n")
    root = _tree(tmp_path, {"a.txt": changed})
    plain = f"--- a/a.txt\n+++ b/a.txt\n{HUNK}"            # no blob ids: the context decides alone
    with pytest.raises(PatchError) as err:
        apply_patch(root, _patch(tmp_path, plain, "0003-five.patch"))
    message = str(err.value)
    assert "0003-five.patch" in message and "a.txt" in message and "hunk #1" in message
    assert "line 7" in message and "'line 7 (edited)'" in message
    assert (root / "a.txt").read_bytes() == changed                 # untouched


def test_no_fuzz_and_no_offset(tmp_path):
    """A hunk applies at the line its header names, or not at all (patch(1) would shift it)."""
    root = _tree(tmp_path, {"a.txt": b"an extra first line\n" + OLD})
    with pytest.raises(PatchError, match="does not apply at line 2"):
        apply_patch(root, _patch(tmp_path, f"--- a/a.txt\n+++ b/a.txt\n{HUNK}"))
    root = _tree(tmp_path / "2", {"a.txt": OLD.replace(b"line 3\n", b"line 3 \n")})   # one trailing blank
    with pytest.raises(PatchError, match="does not apply"):
        apply_patch(root, _patch(tmp_path, f"--- a/a.txt\n+++ b/a.txt\n{HUNK}"))


def test_the_blob_ids_are_checked_before_and_after(tmp_path):
    other = OLD + b"line 11\n"                                        # the hunk itself would apply
    root = _tree(tmp_path, {"a.txt": other})
    with pytest.raises(PatchError, match="not the one the patch was made against"):
        apply_patch(root, _patch(tmp_path, FORMAT_PATCH))
    root = _tree(tmp_path / "2", {"a.txt": OLD})
    lying = FORMAT_PATCH.replace(git_blob_id(NEW), "0123456789abcdef0123456789abcdef01234567")
    with pytest.raises(PatchError, match="not the file the patch was made to give"):
        apply_patch(root, _patch(tmp_path, lying))
    assert (root / "a.txt").read_bytes() == OLD


def test_a_patch_applies_to_all_its_files_or_to_none(tmp_path):
    root = _tree(tmp_path, {"a.txt": OLD, "b.txt": b"something else\n"})
    two = f"--- a/a.txt\n+++ b/a.txt\n{HUNK}--- a/b.txt\n+++ b/b.txt\n{HUNK}"
    with pytest.raises(PatchError, match="b.txt"):
        apply_patch(root, _patch(tmp_path, two))
    assert (root / "a.txt").read_bytes() == OLD


def test_new_and_deleted_files_and_a_missing_final_newline(tmp_path):
    root = _tree(tmp_path, {"gone.txt": b"x\ny\n", "tail.txt": b"a\nb"})
    blob = git_blob_id(b"one\ntwo\n")
    text = ("diff --git a/new/file.txt b/new/file.txt\nnew file mode 100644\n"
            f"index 0000000000000000000000000000000000000000..{blob}\n"
            "--- /dev/null\n+++ b/new/file.txt\n@@ -0,0 +1,2 @@\n+one\n+two\n"
            "diff --git a/gone.txt b/gone.txt\ndeleted file mode 100644\n"
            "--- a/gone.txt\n+++ /dev/null\n@@ -1,2 +0,0 @@\n-x\n-y\n"
            "--- a/tail.txt\n+++ b/tail.txt\n@@ -1,2 +1,3 @@\n a\n-b\n\\ No newline at end of file\n+b\n+c\n"
            "\\ No newline at end of file\n")
    apply_patch(root, _patch(tmp_path, text))
    assert (root / "new/file.txt").read_bytes() == b"one\ntwo\n"
    assert not (root / "gone.txt").exists()
    assert (root / "tail.txt").read_bytes() == b"a\nb\nc"


@pytest.mark.parametrize("text, match", [
    ("--- a/a.txt\n+++ b/a.txt\n" + HUNK.replace(" line 6\n", "\n"), "unexpected line"),    # editor-stripped blank
    ("--- a/a.txt\n+++ b/a.txt\n" + HUNK.replace("-2,7", "-2,9"), "ends early"),
    ("--- a/a.txt\n+++ b/a.txt\n" + HUNK.replace("+2,8", "+3,8"), "new line number"),
    ("--- a/a.txt\n+++ b/a.txt\n@@ -2 +2 @ x\n", "malformed hunk header"),
    ("--- a/../a.txt\n+++ b/../a.txt\n" + HUNK, "not a relative path"),
    ("diff --git a/a.txt b/c.txt\nsimilarity index 90%\nrename from a.txt\n", "not supported"),
    ("diff --git a/a.txt b/a.txt\nold mode 100644\nnew mode 100755\n", "not supported"),
    ("just a message\n", "no file sections"),
])
def test_malformed_or_unsupported_patches_are_refused(tmp_path, text, match):
    root = _tree(tmp_path, {"a.txt": OLD})
    with pytest.raises(PatchError, match=match):
        apply_patch(root, _patch(tmp_path, text))
    assert (root / "a.txt").read_bytes() == OLD


def test_series_names_and_numbers(tmp_path):
    folder = tmp_path / "p"
    folder.mkdir()
    for name in ("0002-b.patch", "0001-a.patch", "0003-c.patch"):
        (folder / name).write_text("")
    assert [p.name for p in series(folder)] == ["0001-a.patch", "0002-b.patch", "0003-c.patch"]
    (folder / "0005-e.patch").write_text("")
    with pytest.raises(PatchError, match="no patch 0004"):
        series(folder)
    (folder / "0005-e.patch").unlink()
    (folder / "fix.patch").write_text("")
    with pytest.raises(PatchError, match="NNNN-short-name.patch"):
        series(folder)


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_the_applier_agrees_with_git_on_random_edits(tmp_path):
    """Seeded random edits (inserts, deletions, changes, the last newline added or dropped): the
    applier turns git's own diff of each back into git's result."""
    rng = random.Random(1234)
    repo = tmp_path / "repo"
    repo.mkdir()

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True).stdout.decode()

    git("init", "-q")
    for case in range(20):
        lines = [f"{rng.choice(['int', 'x', '}', '', '  y;'])} {k % 7}\n" for k in range(rng.randint(0, 40))]
        old = "".join(lines)
        if old and rng.random() < 0.3:
            old = old[:-1]
        new_lines = old.splitlines(True)
        for _ in range(rng.randint(1, 6)):
            k = rng.randint(0, len(new_lines))
            op = rng.choice(["insert", "delete", "change"])
            if op == "insert" or not new_lines:
                new_lines.insert(k, f"new {rng.random():.3f}\n")
            elif op == "delete":
                del new_lines[min(k, len(new_lines) - 1)]
            else:
                new_lines[min(k, len(new_lines) - 1)] = "changed\n"
        new = "".join(new_lines)
        if new and rng.random() < 0.3:
            new = new.rstrip("\n")
        if new == old:
            continue
        (repo / "f.c").write_text(old)
        git("add", "f.c")
        (repo / "f.c").write_text(new)
        diff = subprocess.run(["git", "-C", str(repo), "diff", "--full-index", f"-U{rng.randint(0, 4)}"],
                              check=True, capture_output=True).stdout
        root = _tree(tmp_path / str(case), {"f.c": old.encode()})
        apply_patch(root, _patch(tmp_path, diff, f"{case:04d}-random.patch"))
        assert (root / "f.c").read_bytes() == new.encode(), case
