"""Writes rigid_wheel_reference.npz: the rigid wheel's results before the elastic tyre was added.

Run once at commit 2154c9d (the last commit before the tyre), with that commit's sources on the
path and its own compiled kernel:

    git worktree add /tmp/before 2154c9d
    CASTOR_CACHE_DIR=/tmp/before-cache PYTHONPATH=/tmp/before/src \\
        python tests/data/make_rigid_wheel_reference.py tests/data/rigid_wheel_reference.npz

tests/test_tyre.py::test_the_rigid_wheel_is_unchanged_bit_for_bit compares today's results with it.
"""

import sys

import numpy as np

import castor
from castor import Parameters

CASES = {
    "table1": Parameters(),
    "elastic": Parameters(rigid_lateral=False, K_lateral=2e5, psi_0=0.002),
    "tilted": Parameters.tilted_axis(sigma=5.0),
}
SPEEDS = (5.0, 20.0, 40.0)


def results() -> dict[str, np.ndarray]:
    out = {}
    for name, p in CASES.items():
        r = castor.simulate(p, t_end=0.3, backend="c", M_steer=castor.Steps(0.0, {0.1: 5.0}), F_load=1000.0)
        for key in r.names:
            out[f"{name}/{key}"] = np.asarray(r[key], dtype=float)
        out[f"{name}/eigenvalues"] = np.array([castor.eigenvalues(p, v) for v in SPEEDS])
    return out


if __name__ == "__main__":
    np.savez_compressed(sys.argv[1], **results())
