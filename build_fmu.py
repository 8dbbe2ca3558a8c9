#!/usr/bin/env python3
"""Build Castor.fmu: ``python build_fmu.py [--out build/Castor.fmu]``."""

import argparse
import sys

from castor.fmu.builder import DEFAULT_FMU_PATH, build_fmu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(DEFAULT_FMU_PATH), help="FMU path (default: %(default)s)")
    parser.add_argument("--no-kernel", action="store_true",
                        help="do not compile the C kernel into the FMU (it then runs on numpy)")
    args = parser.parse_args(argv)
    print(build_fmu(args.out, compile_kernel=False if args.no_kernel else None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
