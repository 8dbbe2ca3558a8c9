"""docs/reproduction.md is current: regenerating its text gives the committed file."""

import warnings

import pytest

from castor.analysis.report import build_report
from helpers import REPO


@pytest.mark.slow
def test_the_committed_reproduction_report_is_current():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        text = build_report(None)
    committed = (REPO / "docs" / "reproduction.md").read_text()
    assert committed == text, "docs/reproduction.md is stale: castor report --out docs/reproduction.md"
    for n in range(6, 14):
        assert (REPO / "docs" / "reproduction" / f"fig{n}.png").is_file()
    # every quoted finding carries a verdict with numbers
    findings = text.count("\n- > ")
    verdicts = text.count("**holds**: ") + text.count("**does not hold**: ")
    assert findings >= 10 and verdicts == findings
