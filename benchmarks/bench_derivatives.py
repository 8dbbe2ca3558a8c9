#!/usr/bin/env python3
"""The cost of the component's derivatives (castor_derivatives.c) per direction, against one right-hand side.

    python benchmarks/bench_derivatives.py [--calls 2000] [--json out.json]

benchmarks/derivatives_timing.c, compiled here with the component library's sources (-O2), times in C
(no Python between the calls): castor_rhs and castor_outputs at a state 20 ms into a co-simulation;
castor_directional_derivative of all outputs along one input, and along all eleven at once (one
direction either way); castor_get_output_derivatives of all outputs; and, in Model Exchange's
continuous-time mode, the directional derivative of all state derivatives along one state, then of
those and the outputs. By construction each direction evaluates the model at two points
(castor_derivatives.c): the right-hand side there for state derivatives, the outputs (a right-hand side
with the forces' bookkeeping, ~2 right-hand sides) and, in co-simulation, the velocities' least change
onto the moved inputs' constraints (castor_jump) for outputs. The table gives each time in
right-hand sides (the issue's goal: at most 2 per direction). Cases: the rigid wheel (Fig. 4's
parameters), the elastic tyre on an elastic support, a yawing support. Medians of 7 rounds of
``--calls`` calls; compare ratios, not absolute numbers (the machine's load moves both).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
CASES = ("rigid", "tyre", "yawing")
COLUMNS = (("outputs_ns", "castor_outputs"), ("me_states_ns", "ME: der(x) along one state"),
           ("me_states_and_outputs_ns", "ME: der(x) and outputs along one state"),
           ("cs_one_input_ns", "CS: outputs along one input"), ("cs_all_inputs_ns", "CS: outputs along all inputs"),
           ("output_derivatives_ns", "CS: outputs' time derivatives"))


def build(where: pathlib.Path) -> pathlib.Path:
    from castor.native.library import CSRC, SOURCES
    from castor.native.toolchain import find_compiler
    exe = where / "derivatives_timing"
    subprocess.run([find_compiler("c"), "-std=c99", "-O2", "-I", str(CSRC), str(HERE / "derivatives_timing.c"),
                    *(str(CSRC / name) for name in SOURCES), "-lm", "-o", str(exe)], check=True)
    return exe


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000, help="calls per round (7 rounds)")
    parser.add_argument("--json", type=pathlib.Path, help="write the figures there")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        exe = build(pathlib.Path(tmp))
        rows = [json.loads(subprocess.run([str(exe), case, str(args.calls)], check=True, capture_output=True,
                                          text=True).stdout) for case in CASES]
    print(f"{'case':8s} {'n':>2s} {'rhs [us]':>9s} " + " ".join(f"{label[:30]:>30s}" for _, label in COLUMNS))
    for row in rows:
        ratios = " ".join(f"{row[key] / row['rhs_ns']:>26.2f} rhs" for key, _ in COLUMNS)
        print(f"{row['case']:8s} {row['n_state']:>2d} {row['rhs_ns'] / 1e3:>9.2f} {ratios}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
