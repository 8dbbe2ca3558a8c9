"""Writes tyre_reference.npz: the elastic tyre's results before the yawing support (issue 20).

Run once at commit 089a42d (the last commit before the support could yaw), with that commit's
sources and its own compiled kernel:

    git worktree add /tmp/before 089a42d
    CASTOR_CACHE_DIR=/tmp/before-cache PYTHONPATH=/tmp/before/src \\
        python tests/data/make_tyre_reference.py tests/data/tyre_reference.npz

tests/test_tyre.py::test_the_tyre_is_unchanged compares today's results (zero heading, yaw rate
and yaw acceleration) with it.
"""

import sys

import numpy as np

import castor
from castor import Parameters

CASES = {
    "tyre_rigid": Parameters(tyre=1, delta_dot_0=0.5),
    "tyre_elastic": Parameters(tyre=1, rigid_lateral=False, K_lateral=2e5, psi_0=0.002, kappa_tyre=50.0),
    "tyre_saturated": Parameters(tyre=1, alpha_sat=0.05, sigma=5.0, rake=0.2),
    "tyre_locked_camber": Parameters(tyre=1, rigid_camber=True, K_steer=200.0, M_friction=2.0),
}
SPEEDS = (5.0, 20.0, 40.0)


def results() -> dict[str, np.ndarray]:
    out = {}
    for name, p in CASES.items():
        r = castor.simulate(p, t_end=0.3, backend="c", M_steer=castor.Steps(0.0, {0.1: 5.0}), F_load=1000.0,
                            vy_support=castor.Steps(0.0, {0.2: 0.05}))
        for key in r.names:
            out[f"{name}/{key}"] = np.asarray(r[key], dtype=float)
        out[f"{name}/eigenvalues"] = np.array([castor.eigenvalues(p, v, F_load=1000.0) for v in SPEEDS])
    return out


if __name__ == "__main__":
    np.savez_compressed(sys.argv[1], **results())
