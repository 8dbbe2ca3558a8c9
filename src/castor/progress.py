"""Progress bars for the long commands (tqdm, on stderr).

`progress_bar` closes its bar when the block ends, an exception (an
interrupt) included, so that whatever is printed next starts on its own line.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

__all__ = ["progress_bar"]


class _Silent:
    """The bar's interface when progress is off."""

    def update(self, n: float = 1) -> None:
        pass

    def set_postfix_str(self, text: str) -> None:
        pass


@contextlib.contextmanager
def progress_bar(total: float | None, enabled: bool = True, desc: str = "", unit: str = "it") -> Iterator:
    """A tqdm bar of ``total`` units (None: unknown), or a silent stand-in when not ``enabled``."""
    if not enabled:
        yield _Silent()
        return
    try:
        from tqdm import tqdm
    except ImportError:       # a dependency, but the numbers do not need it
        yield _Silent()
        return
    try:
        bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True)
    except KeyboardInterrupt:   # inside the constructor, which may have drawn the bar: end its line
        sys.stderr.write("\n")
        raise
    try:
        yield bar
    finally:
        bar.close()
