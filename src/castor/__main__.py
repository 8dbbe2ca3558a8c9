"""``python -m castor``: the ``castor`` command line (castor.cli)."""

import sys

from castor.cli import main

if __name__ == "__main__":
    sys.exit(main())
