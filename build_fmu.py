#!/usr/bin/env python3
"""Build Castor.fmu: ``python build_fmu.py [--out build/Castor.fmu] [--native]``."""

import argparse
import sys

from castor.build.builder import build_fmu, build_native_fmu
from castor.spec.defaults import DEFAULT_FMU_PATH, DEFAULT_NATIVE_PATH


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", help=f"FMU path (default: {DEFAULT_FMU_PATH}, or {DEFAULT_NATIVE_PATH} with --native)")
    parser.add_argument("--native", action="store_true",
                        help="build the self-contained CastorNative.fmu (C, no Python) instead")
    args = parser.parse_args(argv)
    if args.native:
        print(build_native_fmu(args.out or DEFAULT_NATIVE_PATH))
    else:
        print(build_fmu(args.out or DEFAULT_FMU_PATH))
    return 0


if __name__ == "__main__":
    sys.exit(main())
