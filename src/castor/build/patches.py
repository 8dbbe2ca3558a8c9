"""A strict applier of unified diffs, for the export layer's patch series (``pythonfmu_export/patches/``).

The series is a folder of ``NNNN-short-name.patch`` files, numbered from 0001 without gaps, each one
``git format-patch`` output (mail headers, a message, then ``diff --git`` sections) or a plain unified
diff. They apply in order to a copy of the pristine upstream tree. Unlike ``patch`` this applier
never guesses: each hunk must match the file exactly (every context and removed line, byte for byte)
at exactly the line its header names, and where a section carries ``index OLD..NEW`` (git blob
ids, full or abbreviated), the file must hash to OLD before and to NEW after. A patch that does not
apply raises `PatchError` naming the patch, the file and the hunk, and leaves the tree as it
was.

Supported: changed files, new files (``--- /dev/null``), deleted files (``+++ /dev/null``) and
``\\ No newline at end of file``, with git's ``a/`` and ``b/`` path prefixes, relative to the tree.
Renames, copies, mode changes and binary patches are refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import pathlib
import re
from collections.abc import Sequence

__all__ = ["PatchError", "Hunk", "FilePatch", "parse_patch", "apply_patch", "apply_series", "series",
           "git_blob_id"]

SERIES_NAME = re.compile(r"^(\d{4})-[A-Za-z0-9][A-Za-z0-9._-]*\.patch$")
_HUNK_HEADER = re.compile(rb"^@@ -(\d+)(?:,(\d+))? \+(\d+)(?:,(\d+))? @@")
_INDEX = re.compile(rb"^index ([0-9a-f]{7,64})\.\.([0-9a-f]{7,64})(?: [0-7]{6})?$")
_UNSUPPORTED = (b"old mode ", b"new mode ", b"rename from ", b"rename to ", b"copy from ", b"copy to ",
                b"similarity index ", b"dissimilarity index ", b"Binary files ", b"GIT binary patch")
_ALLOWED_HEADER = (b"new file mode ", b"deleted file mode ")


class PatchError(RuntimeError):
    """A patch is malformed or does not apply; the message names the patch and says where."""


@dataclasses.dataclass(frozen=True)
class Hunk:
    old_start: int
    old_count: int
    new_start: int
    new_count: int
    header: str
    lines: tuple[tuple[str, bytes], ...]      # (' ', '-' or '+', the line's bytes with its newline, if any)

    def old_lines(self) -> list[bytes]:
        return [text for kind, text in self.lines if kind != "+"]

    def new_lines(self) -> list[bytes]:
        return [text for kind, text in self.lines if kind != "-"]


@dataclasses.dataclass(frozen=True)
class FilePatch:
    old_path: str | None                      # None: a new file
    new_path: str | None                      # None: a deleted file
    old_blob: str | None
    new_blob: str | None
    hunks: tuple[Hunk, ...]

    @property
    def path(self) -> str:
        return self.new_path or self.old_path or ""


def git_blob_id(data: bytes) -> str:
    """The git object id of a blob with these bytes (``git hash-object``)."""
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def _split_lines(data: bytes) -> list[bytes]:
    """Lines with their b"\\n" (the last one without, if the data does not end in one)."""
    lines = data.split(b"\n")
    out = [line + b"\n" for line in lines[:-1]]
    if lines[-1]:
        out.append(lines[-1])
    return out


def _path(raw: bytes, prefix: bytes, name: str, lineno: int) -> str | None:
    text = raw.rstrip(b"\n").split(b"\t", 1)[0]
    if text == b"/dev/null":
        return None
    if not text.startswith(prefix):
        raise PatchError(f"{name}, line {lineno}: the path {text.decode(errors='replace')!r} does not "
                         f"start with {prefix.decode()!r}")
    path = text[len(prefix):].decode("utf-8", errors="strict")
    parts = pathlib.PurePosixPath(path).parts
    if not parts or path.startswith("/") or ".." in parts or "\\" in path:
        raise PatchError(f"{name}, line {lineno}: the path {path!r} is not a relative path inside the tree")
    return path


def parse_patch(data: bytes, name: str = "<patch>") -> list[FilePatch]:
    """The file sections of a patch (format-patch output or a plain unified diff). PatchError if it is
    malformed or holds a change this applier does not support."""
    lines = _split_lines(data)
    files: list[FilePatch] = []
    i = 0
    n = len(lines)

    def starts_section(k: int) -> bool:
        return lines[k].startswith(b"diff --git ") or (
            lines[k].startswith(b"--- ") and k + 1 < n and lines[k + 1].startswith(b"+++ "))

    while i < n and not starts_section(i):          # mail headers and the message
        i += 1
    while i < n:
        line = lines[i]
        if line.strip() == b"":
            i += 1
            continue
        if line == b"-- \n":                        # format-patch's signature: the end of the patch
            break
        if not starts_section(i):
            raise PatchError(f"{name}, line {i + 1}: unexpected line {line[:60].decode(errors='replace')!r} "
                             "between file sections")
        old_blob = new_blob = None
        if line.startswith(b"diff --git "):
            i += 1
            while i < n and not lines[i].startswith((b"--- ", b"diff --git ")):
                header = lines[i].rstrip(b"\n")
                match = _INDEX.match(header)
                if match:
                    old_blob, new_blob = (g.decode() for g in match.groups())
                elif header.startswith(_UNSUPPORTED):
                    raise PatchError(f"{name}, line {i + 1}: {header.decode(errors='replace')!r}: renames, "
                                     "copies, mode changes and binary patches are not supported")
                elif not header.startswith(_ALLOWED_HEADER):
                    raise PatchError(f"{name}, line {i + 1}: unknown header line "
                                     f"{header[:60].decode(errors='replace')!r}")
                i += 1
            if i >= n or not lines[i].startswith(b"--- "):
                raise PatchError(f"{name}, line {i}: a diff --git section without ---/+++ lines (an empty "
                                 "or mode-only change is not supported)")
        if i + 1 >= n or not lines[i + 1].startswith(b"+++ "):
            raise PatchError(f"{name}, line {i + 1}: '---' without a following '+++' line")
        old_path = _path(lines[i][4:], b"a/", name, i + 1)
        new_path = _path(lines[i + 1][4:], b"b/", name, i + 2)
        if old_path is None and new_path is None:
            raise PatchError(f"{name}, line {i + 1}: both sides are /dev/null")
        if old_path is not None and new_path is not None and old_path != new_path:
            raise PatchError(f"{name}, line {i + 1}: {old_path} -> {new_path}: renames are not supported")
        i += 2
        hunks: list[Hunk] = []
        while i < n and lines[i].startswith(b"@@"):
            hunk, i = _parse_hunk(lines, i, name)
            hunks.append(hunk)
        if not hunks:
            raise PatchError(f"{name}, line {i + 1}: the section for {old_path or new_path} has no hunks")
        files.append(FilePatch(old_path, new_path, old_blob, new_blob, tuple(hunks)))
    if not files:
        raise PatchError(f"{name}: no file sections (is it a unified diff?)")
    return files


def _parse_hunk(lines: list[bytes], i: int, name: str) -> tuple[Hunk, int]:
    match = _HUNK_HEADER.match(lines[i])
    if not match:
        raise PatchError(f"{name}, line {i + 1}: malformed hunk header "
                         f"{lines[i].rstrip().decode(errors='replace')!r}")
    header = lines[i].rstrip(b"\n").decode(errors="replace")
    old_start, new_start = int(match.group(1)), int(match.group(3))
    old_count = int(match.group(2)) if match.group(2) is not None else 1
    new_count = int(match.group(4)) if match.group(4) is not None else 1
    body: list[tuple[str, bytes]] = []
    old_left, new_left = old_count, new_count
    i += 1
    while old_left > 0 or new_left > 0:
        if i >= len(lines):
            raise PatchError(f"{name}: hunk {header!r} ends early (the patch is truncated, or its line counts "
                             "are wrong)")
        line = lines[i]
        kind = chr(line[0]) if line else ""
        if kind == " " and old_left > 0 and new_left > 0:
            old_left -= 1
            new_left -= 1
        elif kind == "-" and old_left > 0:
            old_left -= 1
        elif kind == "+" and new_left > 0:
            new_left -= 1
        elif kind == "\\" and body:
            body[-1] = (body[-1][0], body[-1][1].rstrip(b"\n"))
            i += 1
            continue
        else:
            raise PatchError(f"{name}, line {i + 1}: in hunk {header!r}: unexpected line "
                             f"{line[:60].decode(errors='replace')!r} (its line counts do not match its "
                             "lines, or an editor changed the patch's whitespace)")
        if not line.endswith(b"\n"):
            raise PatchError(f"{name}, line {i + 1}: the patch ends inside hunk {header!r}")
        body.append((kind, line[1:]))
        i += 1
    if i < len(lines) and lines[i].startswith(b"\\"):       # "\ No newline at end of file" of the last line
        body[-1] = (body[-1][0], body[-1][1].rstrip(b"\n"))
        i += 1
    return Hunk(old_start, old_count, new_start, new_count, header, tuple(body)), i


def _apply_file(fp: FilePatch, old: bytes | None, name: str) -> bytes | None:
    """The new content of one file (None: deleted)."""
    where = f"{name}: {fp.path}"
    if fp.old_path is None:
        if old is not None:
            raise PatchError(f"{where}: the patch creates this file, but it exists already")
        old = b""
    elif old is None:
        raise PatchError(f"{where}: the file does not exist")
    if fp.old_blob and fp.old_blob.strip("0") and not git_blob_id(old).startswith(fp.old_blob):
        raise PatchError(f"{where}: the file is not the one the patch was made against (its git blob id is "
                         f"{git_blob_id(old)}, the patch expects {fp.old_blob})")
    lines = _split_lines(old)
    out: list[bytes] = []
    position = 0                    # index into lines of the first line not yet copied
    offset = 0                      # new line numbers minus old line numbers so far
    for number, hunk in enumerate(fp.hunks, 1):
        # a hunk that removes nothing and has no context names the line after which it inserts
        start = hunk.old_start - 1 if hunk.old_count else hunk.old_start
        expected_new = (start + 1 if hunk.new_count else start) + offset
        if hunk.new_start != expected_new:
            raise PatchError(f"{where}: hunk #{number} {hunk.header!r}: its new line number should be "
                             f"{expected_new} (a malformed or hand-edited patch)")
        if start < position:
            raise PatchError(f"{where}: hunk #{number} {hunk.header!r} overlaps or precedes the hunk before it")
        want = hunk.old_lines()
        have = lines[start:start + len(want)]
        if have != want:
            bad = next((k for k in range(len(want)) if k >= len(have) or have[k] != want[k]), 0)
            found = have[bad].decode(errors="replace").rstrip("\n") if bad < len(have) else "(end of file)"
            raise PatchError(f"{where}: hunk #{number} {hunk.header!r} does not apply at line {start + bad + 1}: "
                             f"the patch expects {want[bad].decode(errors='replace').rstrip(chr(10))!r}, the file "
                             f"has {found!r}")
        out += lines[position:start]
        out += hunk.new_lines()
        position = start + len(want)
        offset += hunk.new_count - hunk.old_count
    out += lines[position:]
    # a line without its newline is only allowed last
    for k, line in enumerate(out[:-1]):
        if not line.endswith(b"\n"):
            raise PatchError(f"{where}: the result has a line without a newline before its end (line {k + 1})")
    new = b"".join(out)
    if fp.new_path is None:
        if new:
            raise PatchError(f"{where}: the patch deletes this file but leaves content in it")
        return None
    if fp.new_blob and fp.new_blob.strip("0") and not git_blob_id(new).startswith(fp.new_blob):
        raise PatchError(f"{where}: the result is not the file the patch was made to give (its git blob id is "
                         f"{git_blob_id(new)}, the patch says {fp.new_blob})")
    return new


def apply_patch(root: str | pathlib.Path, patch: str | pathlib.Path, data: bytes | None = None) -> list[str]:
    """Apply one patch file (or ``data``, named by ``patch``) to the tree at ``root``; all its files
    change or none. Returns the paths it changed. PatchError if it does not apply."""
    root = pathlib.Path(root)
    name = pathlib.Path(patch).name
    if data is None:
        try:
            data = pathlib.Path(patch).read_bytes()
        except OSError as exc:
            raise PatchError(f"{name}: cannot be read ({exc.strerror})") from None
    results: dict[str, bytes | None] = {}
    for fp in parse_patch(data, name):
        target = root / fp.path
        if fp.path in results:
            current = results[fp.path]
        else:
            current = target.read_bytes() if target.is_file() else None
        results[fp.path] = _apply_file(fp, current, name)
    for path, content in results.items():
        target = root / path
        if content is None:
            target.unlink()
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(content)
    return list(results)


def series(folder: str | pathlib.Path) -> list[pathlib.Path]:
    """The patches of a series folder in order: ``NNNN-name.patch`` numbered 0001, 0002, ... without
    gaps or repeats. PatchError otherwise (a stray file ending in .patch included)."""
    folder = pathlib.Path(folder)
    found: dict[int, pathlib.Path] = {}
    for path in sorted(folder.glob("*.patch")):
        match = SERIES_NAME.match(path.name)
        if not match:
            raise PatchError(f"{path.name}: a series patch is named NNNN-short-name.patch")
        number = int(match.group(1))
        if number in found:
            raise PatchError(f"{path.name} and {found[number].name} have the same number")
        found[number] = path
    if not found:
        raise PatchError(f"no patches in {folder}")
    missing = sorted(set(range(1, max(found) + 1)) - set(found))
    if missing:
        raise PatchError(f"the series in {folder} has no patch {', '.join(f'{k:04d}' for k in missing)}")
    return [found[k] for k in sorted(found)]


def apply_series(root: str | pathlib.Path, patches: Sequence[str | pathlib.Path]) -> None:
    """Apply the patches in order to the tree at ``root`` (changed in place). PatchError names the
    first patch that does not apply."""
    for patch in patches:
        apply_patch(root, patch)

