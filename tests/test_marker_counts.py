"""docs/development.md's marker counts are the suite's: the test collects the suite (in a subprocess,
so that this session's collection is left alone) and compares each count with the page.

`python tests/test_marker_counts.py --write` rewrites the page's counts from a fresh collection (after a
merge whose only conflict in that page is its counts: keep either side, then run it)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap

import pytest

from helpers import REPO

PAGE = REPO / "docs" / "development.md"
MARKERS = ("slow", "c_host", "network")

# pytest's collection with a plugin that counts the items by marker
_COUNT = textwrap.dedent("""
    import collections, json, sys
    import pytest

    class Count:
        def pytest_collection_finish(self, session):
            counts = collections.Counter(all=len(session.items))
            for item in session.items:
                names = {mark.name for mark in item.iter_markers()}
                counts.update(name for name in MARKERS if name in names)
                counts["not slow"] += "slow" not in names
            print("COUNTS " + json.dumps(counts))

    MARKERS = sys.argv[1:]
    sys.exit(pytest.main(["--collect-only", "-q", "-p", "no:cacheprovider", "tests"], plugins=[Count()]))
""")


def page_counts(text: str) -> dict[str, int]:
    """The counts the page states: each marker's row of the table, the fast loop's and the suite's."""
    counts = {}
    for name in MARKERS:
        row = re.search(rf"^\| `{name}` \|.*\| (\d+) \|$", text, re.M)
        assert row, f"docs/development.md has no row for the marker {name}"
        counts[name] = int(row.group(1))
    fast = re.search(r'`pytest -m "not slow"` \((\d+) tests\)', text)
    whole = re.search(r"the whole suite \((\d+)\)", text)
    assert fast and whole, "docs/development.md no longer states the fast loop's and the suite's test counts"
    counts["not slow"], counts["all"] = int(fast.group(1)), int(whole.group(1))
    return counts


def test_page_counts_reads_the_table():
    text = ("| `slow` | runs | 3 |\n| `c_host` | C | 2 |\n| `network` | pip | 1 |\n"
            '`pytest -m "not slow"` (7 tests) takes about 50 s, the whole suite (10) 7 to 12 minutes')
    assert page_counts(text) == {"slow": 3, "c_host": 2, "network": 1, "not slow": 7, "all": 10}


def collected_counts() -> dict[str, int]:
    """The suite's counts by marker, from pytest's collection in a subprocess."""
    proc = subprocess.run([sys.executable, "-c", _COUNT, *MARKERS], cwd=REPO, capture_output=True, text=True,
                          timeout=600)
    line = next((x for x in proc.stdout.splitlines() if x.startswith("COUNTS ")), None)
    assert proc.returncode == 0 and line, proc.stdout[-2000:] + proc.stderr[-2000:]
    return {name: 0 for name in (*MARKERS, "not slow", "all")} | json.loads(line[len("COUNTS "):])


def with_counts(text: str, counts: dict[str, int]) -> str:
    """The page with its counts replaced by these (the places page_counts reads)."""
    for name in MARKERS:
        text = re.sub(rf"^(\| `{name}` \|.*\| )\d+( \|)$", rf"\g<1>{counts[name]}\g<2>", text, flags=re.M)
    text = re.sub(r'(`pytest -m "not slow"` \()\d+( tests\))', rf"\g<1>{counts['not slow']}\g<2>", text)
    return re.sub(r"(the whole suite \()\d+(\))", rf"\g<1>{counts['all']}\g<2>", text)


def test_with_counts_writes_what_page_counts_reads():
    text = ("| `slow` | runs | 3 |\n| `c_host` | C | 2 |\n| `network` | pip | 1 |\n"
            '`pytest -m "not slow"` (7 tests) takes about 50 s, the whole suite (10) 7 to 12 minutes')
    counts = {"slow": 30, "c_host": 20, "network": 0, "not slow": 70, "all": 100}
    assert page_counts(with_counts(text, counts)) == counts


@pytest.mark.slow
def test_the_marker_counts_are_the_suites():
    collected = collected_counts()
    assert collected["not slow"] + collected["slow"] == collected["all"]
    assert page_counts(PAGE.read_text()) == collected, (
        f"docs/development.md's marker counts are stale; the suite has {collected}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_marker_counts.py --write")
    PAGE.write_text(with_counts(PAGE.read_text(), collected_counts()))
    print(f"{PAGE.relative_to(REPO)}: {page_counts(PAGE.read_text())}")
