#!/usr/bin/env python3
"""Integration at the speed of the compiled kernel: before/after, in one run.

    python benchmarks/bench_integration.py [--fmu build/Castor.fmu]

"Before" is scipy's DOP853 Python loop around the C right-hand side
(CASTOR_INTEGRATOR=scipy), "after" the compiled loop (the default). Figures:
the Fig. 4 case (v = 40 m/s, sigma = 30, rtol 1e-9, 1 s, outputs every 1 ms)
in process with its physical limit (RHS count x RHS time), and Castor.fmu
under fmpy's simulate_fmu (1000 steps) against an empty pythonfmu FMU with
the same variables (causalities and types: fmpy reads each type with its own
call), built here so that the floor is measured on this machine in this run.
Best of N wall times; compare ratios, not absolute numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import textwrap
import time

REPO = pathlib.Path(__file__).resolve().parents[1]

EMPTY_SLAVE = textwrap.dedent('''
    from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
    from pythonfmu.default_experiment import DefaultExperiment

    # (causality, type) of each of Castor.fmu's variables, in its order
    VARIABLES = {variables!r}
    KINDS = {{"Real": (Real, 0.0), "Integer": (Integer, 0), "Boolean": (Boolean, False)}}
    PREFIX = {{"parameter": "p", "calculatedParameter": "c", "input": "u", "output": "y"}}


    class Empty(Fmi2Slave):
        """Castor.fmu's variables (causality and type), no model: the toolchain's floor."""

        default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            counts = {{}}
            for causality, kind in VARIABLES:
                i = counts[causality] = counts.get(causality, -1) + 1
                name = f"{{PREFIX[causality]}}{{i}}"
                cls, start = KINDS[kind]
                setattr(self, name, start)
                if causality == "parameter":
                    var = cls(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
                elif causality == "calculatedParameter":
                    var = cls(name, causality=Fmi2Causality.calculatedParameter,
                              variability=Fmi2Variability.fixed)
                elif causality == "input":
                    var = cls(name, causality=Fmi2Causality.input,
                              variability=Fmi2Variability.continuous if kind == "Real" else Fmi2Variability.discrete)
                else:
                    var = cls(name, causality=Fmi2Causality.output,
                              variability=Fmi2Variability.continuous if kind == "Real" else Fmi2Variability.discrete)
                self.register_variable(var)

        def do_step(self, current_time, step_size):
            return True
''')

TIMER = textwrap.dedent('''
    import json, sys, time
    from fmpy import simulate_fmu
    path, output = sys.argv[1], sys.argv[2]
    names = None if output == "all" else [output]
    simulate_fmu(path, output=names)                     # warm-up (extraction, imports)
    best = min((lambda t0: (simulate_fmu(path, output=names), time.perf_counter() - t0)[1])(time.perf_counter())
               for _ in range(11))
    print(json.dumps(best))
''')


def best_of(fn, repeat: int = 7) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def in_process(mode: str) -> dict:
    code = textwrap.dedent('''
        import json, time, castor
        from castor.spec.inputs import PiecewiseInputs
        p = castor.Parameters()
        castor.simulate(p, t_end=1.0)
        best = min((lambda t0: (castor.simulate(p, t_end=1.0), time.perf_counter() - t0)[1])(time.perf_counter())
                   for _ in range(9))
        r = castor.simulate(p, t_end=1.0)
        sim = castor.Simulator(p, PiecewiseInputs(0.0, 40.0, 0, 0, 0, 0))
        s = sim.s.copy()
        n = 20000
        t0 = time.perf_counter()
        for _ in range(n):
            sim.kernel.rhs(s, sim.inputs.at(0.0))
        rhs = (time.perf_counter() - t0) / n
        print(json.dumps({"simulate_s": best, "n_rhs": r.n_rhs, "rhs_s": rhs}))
    ''')
    env = dict(os.environ, CASTOR_INTEGRATOR=mode)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout)


STRAIGHTFORWARD = textwrap.dedent('''
    # The straightforward implementation: the full coordinates [q, qd] (12 states), M, Q, A, b
    # from the generated numpy expressions at every call, Udwadia-Kalaba with the pseudo-inverse
    # (paper eq. 22), scipy's solve_ivp with DOP853 at the same tolerances.
    import json, time
    import numpy as np
    from scipy.integrate import solve_ivp
    import castor
    from castor.oracle.dynamics import CastorDynamics, udwadia_kalaba
    from castor.spec.inputs import InputValues
    from castor.oracle.manifold import Manifold
    p = castor.Parameters()
    dyn, u = CastorDynamics(p), InputValues(v=40.0)
    q0, qd0 = Manifold(dyn).consistent_initial_state(0.0, 0.0, p.delta_dot_0, 0.0, u)
    def rhs(t, x):
        q, qd = x[:6], x[6:]
        M, Q, A, b = dyn.system(q, qd, u)
        return np.concatenate([qd, udwadia_kalaba(M, Q, A, b)])
    t_eval = np.linspace(0.0, 1.0, 1001)
    def run():
        return solve_ivp(rhs, (0.0, 1.0), np.concatenate([q0, qd0]), method="DOP853", rtol=p.rtol, atol=p.atol,
                         t_eval=t_eval)
    run()
    best = min((lambda t0: (run(), time.perf_counter() - t0)[1])(time.perf_counter()) for _ in range(3))
    print(json.dumps(best))
''')


def straightforward_time() -> float:
    out = subprocess.run([sys.executable, "-c", STRAIGHTFORWARD], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def fmu_time(path: pathlib.Path, output: str, mode: str) -> float:
    env = dict(os.environ, CASTOR_INTEGRATOR=mode)
    out = subprocess.run([sys.executable, "-c", TIMER, str(path), output], capture_output=True, text=True,
                         env=env, check=True)
    return json.loads(out.stdout)


def build_empty(dest: pathlib.Path, castor_fmu: pathlib.Path) -> pathlib.Path:
    """An FMU with Castor.fmu's variables (the same causalities and types, Boolean and Integer
    ones included, since fmpy reads each type with its own call) and a do_step that does nothing."""
    from fmpy import read_model_description
    md = read_model_description(str(castor_fmu))
    variables = [(v.causality, v.type) for v in md.modelVariables]
    script = dest / "empty_slave.py"
    script.write_text(EMPTY_SLAVE.format(variables=variables))
    code = (f"from pythonfmu.builder import FmuBuilder; "
            f"FmuBuilder.build_FMU({str(script)!r}, dest={str(dest / 'Empty.fmu')!r})")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, cwd=dest)
    return dest / "Empty.fmu"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", type=pathlib.Path, default=pathlib.Path("build/Castor.fmu"))
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args(argv)
    figures: dict = {}
    for mode in ("scipy", "compiled"):
        figures[f"in_process_{mode}"] = in_process(mode)
    after = figures["in_process_compiled"]
    limit = after["n_rhs"] * after["rhs_s"]
    figures["straightforward_s"] = straightforward_time()
    with tempfile.TemporaryDirectory() as tmp:
        empty = build_empty(pathlib.Path(tmp), args.fmu)
        for output in ("delta", "all"):
            figures[f"empty_{output}_s"] = fmu_time(empty, "y0" if output == "delta" else "all", "compiled")
            for mode in ("scipy", "compiled"):
                figures[f"castor_{output}_{mode}_s"] = fmu_time(args.fmu, output, mode)
    rows = [
        ("straightforward (pinv, full coordinates) vs castor.simulate", figures["straightforward_s"],
         after["simulate_s"], "goal >= 30x"),
        ("castor.simulate, Fig. 4, 1 s", figures["in_process_scipy"]["simulate_s"], after["simulate_s"],
         f"limit {limit * 1e3:.2f} ms ({after['n_rhs']} RHS x {after['rhs_s'] * 1e6:.2f} us): "
         f"{after['simulate_s'] / limit:.2f}x the limit (goal <= 2x)"),
        ("Castor.fmu, simulate_fmu, one output", figures["castor_delta_scipy_s"], figures["castor_delta_compiled_s"],
         f"empty FMU {figures['empty_delta_s'] * 1e3:.1f} ms: "
         f"{figures['castor_delta_compiled_s'] / figures['empty_delta_s']:.2f}x (goal <= 2x)"),
        ("Castor.fmu, simulate_fmu, all outputs", figures["castor_all_scipy_s"], figures["castor_all_compiled_s"],
         f"empty FMU {figures['empty_all_s'] * 1e3:.1f} ms: "
         f"{figures['castor_all_compiled_s'] / figures['empty_all_s']:.2f}x (goal <= 1.5x)"),
    ]
    print("| what | before (scipy loop) | after (compiled loop) | speed-up | against the floor |")
    print("|---|---|---|---|---|")
    for name, before, now, note in rows:
        print(f"| {name} | {before * 1e3:.1f} ms | {now * 1e3:.1f} ms | {before / now:.1f}x | {note} |")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
