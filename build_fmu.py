#!/usr/bin/env python3
"""Build Castor.fmu: ``python build_fmu.py [--out build/Castor.fmu]``."""

import argparse
import sys

from castor.fmu.builder import DEFAULT_FMU_PATH, build_fmu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(DEFAULT_FMU_PATH), help="FMU path (default: %(default)s)")
    args = parser.parse_args(argv)
    print(build_fmu(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
