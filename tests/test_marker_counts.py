"""docs/development.md's marker counts are the suite's: the test collects the suite (in a subprocess,
so that this session's collection is left alone) and compares each count with the page."""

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


@pytest.mark.slow
def test_the_marker_counts_are_the_suites():
    proc = subprocess.run([sys.executable, "-c", _COUNT, *MARKERS], cwd=REPO, capture_output=True, text=True,
                          timeout=600)
    line = next((x for x in proc.stdout.splitlines() if x.startswith("COUNTS ")), None)
    assert proc.returncode == 0 and line, proc.stdout[-2000:] + proc.stderr[-2000:]
    collected = {name: 0 for name in (*MARKERS, "not slow", "all")} | json.loads(line[len("COUNTS "):])
    assert collected["not slow"] + collected["slow"] == collected["all"]
    assert page_counts(PAGE.read_text()) == collected, (
        f"docs/development.md's marker counts are stale; the suite has {collected}")
