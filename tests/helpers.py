"""Helpers shared by the test modules (imported as `helpers`: pyproject's pytest `pythonpath`)."""

from __future__ import annotations

import contextlib
import pathlib
import signal
from collections.abc import Iterator

import numpy as np
from scipy.integrate import simpson

import castor

REPO = pathlib.Path(__file__).resolve().parents[1]
"""The source tree's root (README, examples, build_fmu.py, fmu_src)."""


def default_sigint() -> None:
    """``preexec_fn`` of a child that a test interrupts: SIGINT to its default action before exec.

    A process started with SIGINT ignored (``nohup ... &``, some CI runners) passes the ignore on to
    its children, and Python then installs no KeyboardInterrupt handler; ``restore_signals`` does not
    undo an ignore. Python, started with the default action, installs its handler as usual.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def sigint_raises() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt in this process for the block, even if the test run inherited
    an ignored SIGINT (see :func:`default_sigint`); the previous handler afterwards."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def work_energy_terms(result: castor.SimulationResult, vy_support, M_steer) -> tuple[float, float, float]:
    """(change of energy, external work, scale) of a run sampled finely enough for Simpson, in J.

    Power into the castor: the support's force (-F_A) times the velocity of
    its point of application (v along x, the support velocity along y,
    zd along z), the steer moment times deltad, minus sigma deltad^2.
    """
    t = result.t
    sigma = result.params.sigma
    vy = np.array([vy_support(ti) for ti in t]) if callable(vy_support) else np.full_like(t, vy_support)
    Ms = np.array([M_steer(ti) for ti in t]) if callable(M_steer) else np.full_like(t, M_steer)
    x_dot, z_dot, dd = result.qd[:, 0], result.qd[:, 2], result["delta_dot"]
    powers = [-result["F_A_x"] * x_dot, -result["F_A_y"] * vy, -result["F_A_z"] * z_dot,
              Ms * dd, -sigma * dd**2]
    works = [simpson(pw, x=t) for pw in powers]
    dE = result["energy"][-1] - result["energy"][0]
    return dE, float(sum(works)), float(sum(abs(w) for w in works))
