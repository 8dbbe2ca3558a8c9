"""The co-simulation error table as the pages show it: README's extract is generated from the table of
docs/cosimulation.md (which `castor.cosim.masters.ErrorTable.markdown` writes, section 5), so that
the two never disagree.

``python -m castor.cosim.pages docs/cosimulation.md README.md`` rewrites README's extract (between its
markers) from the page; tests/test_one_source.py fails when it is stale.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass

__all__ = ["PrintedRow", "printed_rows", "readme_table", "update_readme", "README_START", "README_END",
           "README_STEP"]

README_START = "<!-- the error table at H = 1 ms: python -m castor.cosim.pages docs/cosimulation.md README.md -->"
README_END = "<!-- end of the error table -->"
README_STEP = 1.0           # ms: the step README shows
_HEADER = "| master | H [ms] | max abs delta error / max abs delta |"


@dataclass(frozen=True)
class PrintedRow:
    """One row of the page's error table, its numbers as printed."""

    master: str
    step_ms: float
    delta_error: str            # max |delta - delta_ref| / max |delta_ref|, as printed
    heading_error: str
    order: str                  # observed order, '' for the longest step
    do_steps: int
    passes: str

    @property
    def error(self) -> float:
        return float(self.delta_error)


def printed_rows(page: str) -> list[PrintedRow]:
    """The rows of the first error table of ``page`` (the Markdown of ErrorTable.markdown)."""
    start = page.find(_HEADER)
    if start < 0:
        raise ValueError(f"the page has no error table (a line starting {_HEADER!r})")
    rows = []
    for line in page[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 7:
            raise ValueError(f"an error-table row of {len(cells)} cells, not 7: {line!r}")
        rows.append(PrintedRow(cells[0], float(cells[1]), cells[2], cells[3], cells[4], int(cells[5]), cells[6]))
    if not rows:
        raise ValueError("the page's error table has no rows")
    return rows


def readme_table(page: str, step_ms: float = README_STEP) -> str:
    """README's extract: each master at one step, its error, order and doStep calls as the page prints them."""
    lines = ["| master | max δ error / max δ | observed order | doStep calls |", "|---|---|---|---|"]
    lines += [f"| {r.master} | {r.delta_error} | {r.order} | {r.do_steps} |"
              for r in printed_rows(page) if r.step_ms == step_ms]
    if len(lines) == 2:
        raise ValueError(f"the page's error table has no row at H = {step_ms:g} ms")
    return "\n".join(lines)


def update_readme(readme: str, page: str) -> str:
    """``readme`` with its extract (between README_START and README_END) written from ``page``."""
    pattern = re.compile(re.escape(README_START) + r"\n.*?\n" + re.escape(README_END), re.S)
    if not pattern.search(readme):
        raise ValueError("the README has no error table between its markers")
    return pattern.sub(lambda _: f"{README_START}\n{readme_table(page)}\n{README_END}", readme, count=1)


def main(argv: list[str] | None = None) -> int:
    """``python -m castor.cosim.pages PAGE README``: refresh README's extract from the page's table."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m castor.cosim.pages docs/cosimulation.md README.md", file=sys.stderr)
        return 2
    from castor.io.csv_files import replaced_atomically
    page, readme = (open(path, encoding="utf-8").read() for path in args)
    with replaced_atomically(args[1], newline=None) as f:
        f.write(update_readme(readme, page))
    print(args[1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
