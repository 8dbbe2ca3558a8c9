"""The steering command delta_command: the steer spring's target (docs/model.md 8.4).

The spring's moment is -K_steer (delta - delta_command), its freeplay band centred on the
command. Each path that runs the model is held to an expectation of its own: the closed-form
static equilibrium of the spring against the ground's side force (castor.simulate, both FMUs),
the planar limit's lateral offset of an elastic support (castor.simulate, the linearization's
operating point), and the freeplay band shifted with the command (the linearization, castor.simulate).
The numpy oracle meets the C model at random commands in tests/test_kernel.py; the default 0
leaves every result as it was (tests/test_tyre.py's rigid-wheel reference, to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import castor
from castor import Parameters, Steps
from castor.host.runner import CastorFMU
from castor.spec.errors import OperatingPointError
from castor.physics.linearization import eigenvalues, steady_turn

COMMAND = 0.02          # rad
K_STEER = 2000.0        # N m/rad
V = 20.0                # m/s: the rigid support's gear is stable here with the spring (least damped: -17 /s)
# the elastic support's case: sigma = 100 N m s/rad keeps it stable at 5 m/s (least damped: -4 /s)
ELASTIC = dict(K_steer=K_STEER, delta_dot_0=0.0, rigid_lateral=False, K_lateral=1e5, sigma=100.0)
V_ELASTIC = 5.0


def _side_force(p: Parameters) -> float:
    """The ground's side force [N] that holds the spring's moment K_steer delta_command with the wheel
    straight (delta = 0), rake 0: about the vertical steer axis only the side force at the contact
    point, the trail t behind it, has a moment (the normal force, gravity and the load are vertical)."""
    return p.K_steer * COMMAND / p.trail


def test_rigid_support_static_equilibrium_in_simulate():
    """A step of the command at 0.05 s on a rigid support: the rigid wheel cannot turn away from its
    path, so it rolls straight again and the support takes the side force K_steer delta_command / t
    (457.67 N). After 1 s the transient (decay -17 /s) is below 1e-7 of it; the camber's
    give (psi = 0.0097 rad) changes the moment balance only at second order (1e-5)."""
    p = Parameters(K_steer=K_STEER, delta_dot_0=0.0)
    r = castor.simulate(p, v=V, t_end=1.0, dt_out=1e-3, delta_command=Steps(0.0, {0.05: COMMAND}))
    assert r["F_support_y"][-1] == pytest.approx(_side_force(p), rel=1e-5)
    assert r["F_lat"][-1] == pytest.approx(_side_force(p), rel=1e-5)
    assert abs(r["delta"][-1]) < 1e-6
    assert np.abs(r["F_support_y"][r.t < 0.05]).max() < 1e-9       # nothing moves before the command


def test_elastic_support_planar_offset_in_simulate_and_the_linearization():
    """On an elastic support the side force K_steer delta_command / t pushes the hinge aside until the
    lateral spring holds it: y = K_steer delta_command / (K_lateral t) (the planar limit, 4.58 mm),
    reached by castor.simulate after a step of the command (4 s: the slowest decay, -4 /s, leaves
    1e-7) and found directly as the linearization's operating point about the held command."""
    p = Parameters(**ELASTIC)
    expected = p.K_steer * COMMAND / (p.K_lateral * p.trail)
    r = castor.simulate(p, v=V_ELASTIC, t_end=4.0, dt_out=1e-2, delta_command=Steps(0.0, {0.05: COMMAND}))
    assert r["y"][-1] == pytest.approx(expected, rel=1e-5)
    turn = steady_turn(p, V_ELASTIC, math.inf, delta_command=COMMAND)
    assert turn.q[1] == pytest.approx(expected, rel=1e-6)
    assert abs(turn.delta) < 1e-9
    assert turn.q[1] == pytest.approx(r["y"][-1], rel=1e-5)


def test_the_linearization_sees_the_freeplay_band_centred_on_the_command():
    """About straight rolling with a held command: inside the band (|delta_command| < freeplay / 2 at
    delta = 0) the spring is slack, so the eigenvalues are those without the spring, bit for bit; outside
    it the band's far edge acts as the target, so freeplay f with command c has the eigenvalues of no
    freeplay with command c - f/2 (the same moment near the operating point; Newton's tolerance)."""
    base = Parameters(K_steer=K_STEER)
    loose = base.replace(freeplay=0.02)
    slack = eigenvalues(loose, V, delta_command=0.005)
    np.testing.assert_array_equal(slack, eigenvalues(base.replace(K_steer=0.0), V))
    shifted = eigenvalues(loose, V, delta_command=0.05)
    np.testing.assert_allclose(shifted, eigenvalues(base, V, delta_command=0.04), rtol=1e-9)
    # and the spring pulling at the operating point changes it: the command is no dead input
    assert np.abs(shifted - eigenvalues(base, V)).max() > 1e-6


def test_a_command_outside_its_range_is_refused_by_the_linearization():
    with pytest.raises(OperatingPointError, match="delta_command"):
        eigenvalues(Parameters(K_steer=K_STEER), V, delta_command=1.5)


def test_freeplay_moves_with_the_command_in_simulate():
    """The shifted-coordinate equivalence over time: with the command far outside the band (the gear
    stays below 0.04 rad, the band's far edge, throughout), freeplay 0.02 with command 0.05 gives the
    motion of no freeplay with command 0.04, to the integrator's rounding."""
    p = Parameters(K_steer=K_STEER, delta_dot_0=0.5)
    a = castor.simulate(p.replace(freeplay=0.02), v=V, t_end=0.5, delta_command=0.05)
    b = castor.simulate(p, v=V, t_end=0.5, delta_command=0.04)
    assert a["delta"].max() < 0.05 - 0.02 / 2     # the band's far edge stays the target throughout
    np.testing.assert_allclose(a["delta"], b["delta"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(a["F_support_y"], b["F_support_y"], rtol=0, atol=1e-6)


def test_both_fmus_steer_through_the_command(any_fmu):
    """A master that sets delta_command at 0.05 s (and nothing else): the support takes the side force
    K_steer delta_command / t (the static equilibrium above) in Castor.fmu and CastorNative.fmu, which
    equal castor.simulate with the same step of the command (same integrator: 1e-6 N of 458 N)."""
    p = Parameters(K_steer=K_STEER, delta_dot_0=0.0)
    with CastorFMU(any_fmu) as fmu:
        run = fmu.run(parameters={"K_steer": K_STEER, "delta_dot_0": 0.0}, inputs={"v": V}, stop_time=0.05,
                      outputs=["F_support_y"]).raise_for_error()
        assert abs(run["F_support_y"][-1]) < 1e-9
        for _ in range(950):
            fmu.step(1e-3, {"delta_command": COMMAND})
        got = fmu.get(["F_support_y", "delta", "delta_command"])
    assert got["F_support_y"] == pytest.approx(_side_force(p), rel=1e-5)
    assert got["delta_command"] == COMMAND
    reference = castor.simulate(p, v=V, t_end=1.0, dt_out=1e-3, delta_command=Steps(0.0, {0.05: COMMAND}))
    assert got["F_support_y"] == pytest.approx(reference["F_support_y"][-1], abs=1e-6)
