#!/usr/bin/env python3
"""The batched linearization against castor.eigenvalues: the cost per point, side by side, on one core.

    python benchmarks/bench_batched.py [--gears 100] [--speeds 100] [--scalar-points 200]

Per configuration (the rigid wheel of Table 1, the elastic support, the tyre, both, a yawing turn, a
held steering command): castor.eigenvalues point by point over ``--scalar-points`` points, and
castor.eigenvalues_batch of ``--gears`` random gears (sigma, trail) x ``--speeds`` speeds with the
dominant-mode selection, best of 3 each, and the ratio. The process is pinned to one core and
BLAS to one thread before numpy loads, so that the two are measured alike.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"          # before numpy: LAPACK on one thread, as the scalar path

import argparse  # noqa: E402 (after the threads' variables)
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import castor  # noqa: E402
from castor.physics.batched import eigenvalues_batch  # noqa: E402

# (name, the gear, speeds' range [m/s], radius [m], delta_command [rad])
CASES = [
    ("rigid wheel, rigid support (Table 1)", {}, (0.0, 80.0), math.inf, 0.0),
    ("rigid wheel, elastic support", {"rigid_lateral": False}, (0.0, 80.0), math.inf, 0.0),
    ("elastic tyre, rigid support", {"tyre": 1}, (1.0, 80.0), math.inf, 0.0),
    ("elastic tyre, elastic support", {"tyre": 1, "rigid_lateral": False}, (1.0, 80.0), math.inf, 0.0),
    ("elastic tyre, yawing turn R = 100 m", {"tyre": 1}, (1.0, 30.0), 100.0, 0.0),
    ("elastic tyre, steering command 0.02 rad", {"tyre": 1, "K_steer": 2000.0}, (1.0, 80.0), math.inf, 0.02),
]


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


def best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--gears", type=int, default=100)
    parser.add_argument("--speeds", type=int, default=100)
    parser.add_argument("--scalar-points", type=int, default=200)
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    print(f"machine: {machine()}; pinned to one core")
    rng = np.random.default_rng(1)
    vary = {"sigma": rng.uniform(5.0, 100.0, args.gears), "trail": rng.uniform(0.05, 0.2, args.gears)}
    n_batch = args.gears * args.speeds
    print(f"{'configuration':42s} {'castor.eigenvalues':>20s} {'batched':>12s} {'ratio':>7s}")
    ratios = []
    for name, gear, (v0, v1), radius, command in CASES:
        p = castor.Parameters(**gear)
        speeds = np.linspace(v0, v1, args.speeds)
        eigenvalues_batch(p, speeds[:2], radius=radius, delta_command=command)       # compiled, warm
        scalar_speeds = np.linspace(v0, v1, args.scalar_points)
        gears = [p.replace(sigma=float(s), trail=float(t)) for s, t in zip(vary["sigma"], vary["trail"])]

        def scalar() -> None:
            for i, v in enumerate(scalar_speeds):
                castor.eigenvalues(gears[i % len(gears)], float(v), radius=radius, delta_command=command)

        def batched() -> None:
            eigenvalues_batch(p, speeds, radius=radius, delta_command=command, vary=vary).dominant()

        t_scalar = best(scalar) / args.scalar_points
        t_batch = best(batched) / n_batch
        ratios.append(t_scalar / t_batch)
        print(f"{name:42s} {t_scalar * 1e6:17.0f} us {t_batch * 1e6:9.1f} us {t_scalar / t_batch:6.0f}x")
    print(f"batched: {args.gears} gears x {args.speeds} speeds = {n_batch} points per call, with the dominant modes")
    print(f"ratio: least {min(ratios):.0f}x, median {float(np.median(ratios)):.0f}x (goal >= 50x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
