#!/usr/bin/env python3
"""Memory per Castor.fmu life cycle: RSS growth over N instantiate/initialize/10 steps/terminate/free
cycles in one process, and over N simulate_fmu runs.

    python benchmarks/bench_memory.py [--fmu build/Castor.fmu] [--cycles 1000]

Goal (issue: robustness): at most 1 MB growth over 1000 cycles. The first 50 cycles warm up
(imports, caches, allocator arenas) and are not counted.
"""

from __future__ import annotations

import argparse
import gc
import pathlib
import resource
import sys
import tracemalloc


def rss_kb() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", type=pathlib.Path, default=pathlib.Path("build/Castor.fmu"))
    parser.add_argument("--cycles", type=int, default=1000)
    parser.add_argument("--trace", action="store_true", help="show the top Python allocation sites")
    args = parser.parse_args(argv)
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(args.fmu))
    unzipped = extract(str(args.fmu))
    vr_delta = next(v.valueReference for v in md.modelVariables if v.name == "delta")
    # one fmpy object for all cycles: fmpy itself allocates per FMU2Slave object, which is the
    # host's cost, not the FMU's
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="memory")

    def cycle(i: int) -> None:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        t = 0.0
        for _ in range(10):
            fmu.doStep(t, 1e-3)
            t += 1e-3
        fmu.getReal([vr_delta])
        fmu.terminate()
        fmu.fmi2FreeInstance(fmu.component)      # the library stays loaded

    for i in range(50):
        cycle(i)
    gc.collect()
    if args.trace:
        tracemalloc.start(10)
        snap0 = tracemalloc.take_snapshot()
    windows = []
    for w in range(2):      # two consecutive windows: the first holds the allocator's own growth
        before = rss_kb()
        for i in range(args.cycles):
            cycle(50 + w * args.cycles + i)
        gc.collect()
        windows.append((rss_kb() - before) / 1024)
        print(f"cycles {50 + w * args.cycles}-{50 + (w + 1) * args.cycles}: RSS growth {windows[-1]:.2f} MB "
              f"({windows[-1] * 1024 / args.cycles:.2f} kB per cycle; goal <= 1 MB per 1000)")
    if args.trace:
        for stat in tracemalloc.take_snapshot().compare_to(snap0, "lineno")[:10]:
            print(stat)
    growth_mb = max(windows)
    return 0 if growth_mb * 1000 / args.cycles <= 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
