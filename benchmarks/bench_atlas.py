#!/usr/bin/env python3
"""Atlases and tolerance studies at scale: a 10^6-point atlas against the batched per-point cost, its
peak memory at two grid sizes, and castor robust with 10^4 samples x 100 speeds on 2 cores.

    python benchmarks/bench_atlas.py [--points 1000000] [--small 100000] [--samples 10000]

1. The batched per-point cost: castor.eigenvalues_batch of 100 gears (sigma, trail) x 100 speeds with
   the dominant-mode selection, best of 3, on one core.
2. ``castor atlas --vary sigma --vary trail --speeds 0:80:100`` of ``--points`` cells to netCDF, serially,
   on one core, in a child process: its wall time against (1) x the points (goal: within 2x, no
   overhead that grows with the grid), and its peak RSS against the same atlas of ``--small`` cells
   (goal: independent of the grid's size: the chunks stream).
3. ``castor robust`` of the Table 1 castor with examples/tolerances.toml's kind of tolerances,
   ``--samples`` gears x 100 speeds (QMC), on 2 workers, with and without the Sobol design (goal:
   under a minute for the samples).

Every figure comes from one run; BLAS runs on one thread (set before numpy loads).
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"          # before numpy: LAPACK on one thread

import argparse  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
TOLERANCES = """\
[sigma]
distribution = "normal"
sd = 6.0
[trail]
distribution = "uniform"
low = 0.09
high = 0.11
[K_camber]
distribution = "normal"
sd = 4500.0
[m_arm]
distribution = "normal"
sd = 1.0
"""
# the child that computes one atlas and reports its wall time and peak RSS
CHILD = """
import os, resource, sys, time
import numpy as np
from castor import Parameters
from castor.analysis.atlas import AtlasSpec, Axis, compute_atlas
n_sigma, n_trail, n_speeds, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
axes = (Axis("sigma", np.linspace(10, 120, n_sigma)), Axis("trail", np.linspace(0.05, 0.2, n_trail)))
spec = AtlasSpec(Parameters(), axes, np.linspace(0, 80, n_speeds))
t0 = time.perf_counter()
summary = compute_atlas(spec, out)
print(time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, summary["chunks"])
"""


def machine() -> str:
    """CPU model, cores and the load average (the figures depend on them)."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            model = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    return (f"{model}, {os.cpu_count()} cores, load average {load:.1f}; Python {platform.python_version()}, "
            f"numpy {np.__version__}")


def per_point_cost() -> float:
    """The batched linearization's cost per point [s]: 100 gears x 100 speeds per call, best of 3."""
    import castor
    from castor.physics.batched import eigenvalues_batch
    rng = np.random.default_rng(1)
    vary = {"sigma": rng.uniform(10.0, 120.0, 100), "trail": rng.uniform(0.05, 0.2, 100)}
    speeds = np.linspace(0.0, 80.0, 100)
    eigenvalues_batch(castor.Parameters(), speeds[:2])            # compiled, warm
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        eigenvalues_batch(castor.Parameters(), speeds, vary=vary).dominant()
        best = min(best, time.perf_counter() - t0)
    return best / 10_000


def atlas(points: int, folder: pathlib.Path) -> tuple[float, float, int]:
    """(wall time [s], peak RSS [MB], chunks) of a sigma x trail x 100 speeds atlas of about ``points`` cells."""
    side = max(1, round(math.sqrt(points / 100)))
    n_trail = max(1, round(points / 100 / side))
    proc = subprocess.run([sys.executable, "-c", CHILD, str(side), str(n_trail), "100",
                           str(folder / f"atlas_{points}.nc")], capture_output=True, text=True, check=True)
    wall, rss_kb, chunks = proc.stdout.split()
    return float(wall), float(rss_kb) / 1024, int(chunks)


def robust_run(samples: int, workers: int, sobol: int | None, folder: pathlib.Path) -> float:
    tol = folder / "tolerances.toml"
    tol.write_text(TOLERANCES)
    argv = [sys.executable, "-m", "castor", "robust", "--set", "sigma=52", "--tolerances", str(tol), "--speeds",
            "0:80:100", "--samples", str(samples), "--workers", str(workers), "--quiet",
            "--out", str(folder / "robust.json")]
    if sobol is not None:
        argv += ["--sobol-samples", str(sobol)]
    t0 = time.perf_counter()
    subprocess.run(argv, capture_output=True, text=True, check=True)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--small", type=int, default=100_000)
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--skip-atlas", action="store_true", help="only the per-point cost and castor robust")
    args = parser.parse_args(argv)
    all_cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set()
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = pathlib.Path(tmp)
        if all_cores:
            os.sched_setaffinity(0, {min(all_cores)})             # one core: the children inherit it
        cost = per_point_cost()
        print(f"batched per-point cost: {cost * 1e6:.1f} us (100 gears x 100 speeds a call, one core)")
        rows = []
        for points in () if args.skip_atlas else (args.small, args.points):
            wall, rss, chunks = atlas(points, folder)
            rows.append((points, wall, rss, chunks))
            print(f"atlas of {points} points: {wall:.1f} s in {chunks} chunks, {wall / (cost * points):.2f}x the "
                  f"per-point cost x {points}; peak RSS {rss:.0f} MB")
        if rows:
            print(f"peak RSS {rows[1][2]:.0f} MB at {rows[1][0]} points, {rows[0][2]:.0f} MB at {rows[0][0]} "
                  f"({rows[1][2] / rows[0][2]:.2f}x for {rows[1][0] / rows[0][0]:.0f}x the points)")
        if all_cores:
            os.sched_setaffinity(0, all_cores)
        t_risk = robust_run(args.samples, 2, 0, folder)
        ideal = args.samples * 100 * cost / 2
        print(f"castor robust, {args.samples} samples x 100 speeds, 2 workers, no Sobol design: {t_risk:.1f} s "
              f"(goal < 60 s); {t_risk / ideal:.2f}x the per-point cost x the points / 2 workers ({ideal:.1f} s)")
        t_all = robust_run(args.samples, 2, None, folder)
        print(f"the same with the default Sobol design (4 tolerances: 1024 x 6 gears more): {t_all:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
