"""The support that moves in the plane and yaws (docs/model.md section 3): each result against a
reference that does not use the model's own equations (closed-form geometry, the symmetries of the
ground, the work-energy theorem, an independent Newton-Euler derivation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import simpson

import castor
from castor import InputError, Parameters
from castor.native.library import load_library
from castor.oracle.dynamics import CastorDynamics
from castor.spec.inputs import InputValues, PiecewiseInputs, support_travel
from castor.physics.kernel import CKernel, NumpyKernel
from castor.physics.linearization import steady_turn
from castor.oracle.manifold import Manifold

CONFIGURATIONS = [dict(), dict(rigid_lateral=False), dict(tyre=1), dict(tyre=1, rigid_lateral=False),
                  dict(rigid_camber=True, rigid_lateral=False)]


def _random_state(rng, man: Manifold, p: Parameters) -> np.ndarray:
    s = np.concatenate([[rng.normal()], rng.normal(0, 0.01, 1) if not p.rigid_lateral else [],
                        rng.uniform(-0.5, 0.5, 1), [] if p.rigid_camber else rng.uniform(-0.05, 0.05, 1),
                        rng.uniform(0, 6, 1), rng.normal(0, 3, man.n_state - man.n_pos)])
    if p.tyre:
        s[-1] = rng.normal(0, 0.01)
    return s


def _random_inputs(rng) -> InputValues:
    return InputValues(v=rng.uniform(1, 40), v_dot=rng.normal(), y_support=0.003, vy_support=rng.normal(0, 0.1),
                       vy_support_dot=rng.normal(), F_load=rng.uniform(0, 3e3), M_steer=rng.normal(0, 30),
                       x_support=rng.normal(), psi_support=rng.uniform(-3, 3), r_support=rng.normal(0, 1),
                       rd_support=rng.normal(0, 3))


# ---------------------------------------------------------------- the two implementations, two derivations
@pytest.mark.parametrize("config", CONFIGURATIONS, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()) or "rigid")
def test_c_and_numpy_agree_and_the_multipliers_are_newton_eulers_force(config):
    """At random states of a yawing, accelerating support: the C kernel equals its numpy oracle to
    rounding (1e-11), and the support force from the Udwadia-Kalaba multipliers (Lagrange's equations
    with the rheonomic terms) equals the one from Newton-Euler of arm and wheel (accelerations of the
    centres of mass derived separately, sum m a_G - ground force - weight) to 1e-11 relative. A wrong
    rheonomic term in either derivation breaks the second."""
    lib = load_library()
    assert lib is not None
    rng = np.random.default_rng(11)
    p = Parameters(rake=0.3, y_G0=0.01, I_wheel_x=0.2, **config)
    dyn = CastorDynamics(p)
    man = Manifold(dyn)
    c, py = CKernel(dyn, man, lib), NumpyKernel(dyn, man)
    for _ in range(15):
        u, s = _random_inputs(rng), _random_state(rng, man, p)
        a, b = c.rhs(s, u), py.rhs(s, u)
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
        oc, on = c.outputs(s, u), py.outputs(s, u)
        for name in castor.OUTPUT_NAMES:
            scale = 1e-10 * (1.0 + abs(on[name]) + (1e3 if name.startswith(("F_", "M_")) else 0.0))
            assert oc[name] == pytest.approx(on[name], abs=scale), name
        q, qd = man.full_state(s, u)
        acc = dyn.accelerations(q, qd, u, man.tyre_deflection(s))
        on_castor = dyn.support_force_on_castor(q, acc, u)
        F_A = np.array([on["F_A_x"], on["F_A_y"], on["F_A_z"]])
        np.testing.assert_allclose(F_A, -on_castor, rtol=0, atol=1e-11 * (1.0 + np.abs(F_A).max()))
        # the support-frame outputs are the ground-frame ones rotated by the heading
        cs, sn = math.cos(u.psi_support), math.sin(u.psi_support)
        assert on["F_support_x"] == pytest.approx(cs * F_A[0] + sn * F_A[1], abs=1e-9 * (1 + np.abs(F_A).max()))
        assert on["F_support_y"] == pytest.approx(-sn * F_A[0] + cs * F_A[1], abs=1e-9 * (1 + np.abs(F_A).max()))


@pytest.mark.parametrize("config", CONFIGURATIONS[:4], ids=("rigid", "elastic", "tyre", "tyre-elastic"))
def test_c_and_numpy_agree_on_initial_states_and_jumps_of_the_yaw(config):
    """The consistent initial state with a heading and a yaw rate, and an input jump of the heading, the
    yaw rate and the support's velocity (the momentum M qd + B r_s kept less the constraints' impulses):
    the C kernel equals its numpy oracle to 1e-10. After the jump the velocity constraints hold."""
    lib = load_library()
    rng = np.random.default_rng(5)
    p = Parameters(rake=0.25, y_G0=0.01, delta_0=0.1, delta_dot_0=0.7, **config)
    dyn = CastorDynamics(p)
    man = Manifold(dyn)
    c, py = CKernel(dyn, man, lib), NumpyKernel(dyn, man)
    for _ in range(6):
        u0, u1 = _random_inputs(rng), _random_inputs(rng)
        s0c, s0p = c.initial_state(u0), py.initial_state(u0)
        np.testing.assert_allclose(s0c, s0p, rtol=1e-10, atol=1e-10)
        (sc, jc), (sp, jp) = c.jump(s0c, u0, u1), py.jump(s0p, u0, u1)
        np.testing.assert_allclose(sc, sp, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(jc, jp, rtol=1e-9, atol=1e-9 * (1 + np.abs(jp).max()))
        q, qd = man.full_state(sp, u1)
        residual = dyn.velocity_rows(q, u1) @ qd - dyn.velocity_rhs(q, u1)
        assert np.abs(residual).max() < 1e-9 * (1 + np.abs(qd).max())


def test_the_support_point_travels_on_its_circle():
    """support_travel with a constant yaw rate and constant support-frame velocity is the arc of a circle
    (closed form R sin(r t), R (1 - cos(r t))), to 1e-13 m over a quarter to three turns; the C library's
    held inputs give the same travel (Castor.fmu steps a castor whose y follows it: rigid support)."""
    for R, V, T in ((10.0, 5.0, 3.0), (2.0, 1.0, 37.0), (-50.0, 20.0, 4.0)):
        r = V / R
        dx, dy = support_travel(T, 0.0, r, 0.0, V, 0.0, 0.0, 0.0)
        assert dx == pytest.approx(R * math.sin(r * T), abs=1e-13 * abs(R) * (1 + abs(r * T)))
        assert dy == pytest.approx(R * (1 - math.cos(r * T)), abs=1e-13 * abs(R) * (1 + abs(r * T)))
    sim = castor.Simulator(Parameters(delta_dot_0=0.0), PiecewiseInputs(0.0, 5.0, 0.0, 0.0, 0.0, 0.0,
                                                                        ay_support=2.5, r_support=0.5))
    sim.advance(3.0)
    out = sim.outputs()
    assert out["y"] == pytest.approx(10.0 * (1 - math.cos(1.5)), abs=1e-12)
    assert out["x"] == pytest.approx(10.0 * math.sin(1.5), abs=1e-8)      # integrated by DOP853, rtol 1e-9


# ---------------------------------------------------------------- steady turn
STEADY_SPEED = 2.0     # m/s: the shimmy mode decays at 3.7 1/s (rake 0, sigma 30): e^-30 in 8 s


@pytest.mark.parametrize("radius", [2.0, 5.0, -20.0])
def test_steady_turn_the_wheel_trails_on_the_circle(radius):
    """The support point on a circle of radius R at speed V (heading along its velocity), rake 0, the rigid
    wheel, from straight running: after 8 s the steer angle relative to the support is the trailing
    geometry's. The contact point P lies at the trail t behind A along the wheel heading e_l, and rolls
    without lateral slip, so its velocity (about the turn's centre O) is along e_l: (P - O) . e_l = 0.
    With A - O of length R perpendicular to the support's heading, that is sin(delta) = -t / R (a left
    turn, R > 0, turns the wheel to the right of the support's heading). The camber the turn's load
    causes moves P along e_t, which leaves this unchanged. Tolerance 1e-9 rad: the integrator's rtol and
    the transient, 0.04 e^-30 rad."""
    p = Parameters(delta_dot_0=0.0, rake=0.0)
    V = STEADY_SPEED
    r = castor.simulate(p, v=V, t_end=8.0, dt_out=0.5, r_support=V / radius, ay_support=V * V / radius)
    expected = -math.asin(p.trail / radius)
    assert r["delta"][-1] == pytest.approx(expected, abs=1e-9)
    assert abs(r["delta_dot"][-1]) < 1e-9 and abs(r["psi_dot"][-1]) < 1e-9
    # the hinge is on the circle (its y follows the support point, its x is integrated)
    assert math.hypot(r["x"][-1], r["y"][-1] - radius) == pytest.approx(abs(radius), abs=1e-7)
    # the equilibrium the linearization finds is the same one
    assert steady_turn(p, V, radius).delta == pytest.approx(expected, abs=1e-11)


# ---------------------------------------------------------------- frame invariance
def test_a_straight_run_at_30_degrees_is_todays_straight_run_rotated():
    """Heading 30 deg with the velocity along it: the ground is the same in every horizontal direction, so
    the run is today's run rotated by 30 deg. Steer, camber, normal force and energy equal; ground-frame
    forces, moments and positions rotated; the support-frame wrench equals today's ground-frame one.
    Tolerance 1e-7 of each output's largest value: the integrator's error control sees the rotated x
    (its state holds the ground x), so its steps differ at its tolerance (rtol 1e-9)."""
    p = Parameters(rake=0.2)
    psi = math.radians(30.0)
    kw = dict(t_end=0.4, F_load=800.0, M_steer=2.0)
    base = castor.simulate(p, **kw)
    turned = castor.simulate(p, psi_support=psi, **kw)
    c, s = math.cos(psi), math.sin(psi)

    def close(a, b, name):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-7 * np.abs(b).max() + 1e-12, err_msg=name)

    for name in ("delta", "psi", "delta_dot", "F_normal", "F_long", "F_lat", "energy", "z", "F_A_z", "M_A_z"):
        close(turned[name], base[name], name)
    for x, y in (("F_A_x", "F_A_y"), ("M_A_x", "M_A_y"), ("x", "y"), ("x_P", "y_P")):
        close(turned[x], c * base[x] - s * base[y], x)
        close(turned[y], s * base[x] + c * base[y], y)
    for axis in "xyz":
        close(turned[f"F_support_{axis}"], base[f"F_A_{axis}"], f"F_support_{axis}")
        close(turned[f"M_support_{axis}"], base[f"M_A_{axis}"], f"M_support_{axis}")
    # without a heading the support-frame outputs are the ground-frame ones exactly
    for axis in "xyz":
        np.testing.assert_array_equal(base[f"F_support_{axis}"], base[f"F_A_{axis}"])


# ---------------------------------------------------------------- energy
@pytest.mark.parametrize("rigid", [True, False])
def test_energy_with_a_time_varying_yaw_rate(rigid):
    """A support that yaws ever faster (r = 0.3 + 0.8 t rad/s) and accelerates: the change of kinetic plus
    potential energy (gravity, camber spring, and the elastic support's spring) equals the work of the
    support's wrench on the castor plus the damper's, -sigma deltad^2, over 1.2 s. The support acts at its
    point S (where the spring of an elastic support is fixed; S = A on a rigid one), moving at v_S and
    yawing at r: power -(F_A . v_S + M_S . r e_z), M_S = M_A + (A - S) x F_A. The wrench comes from
    Newton-Euler, the energy from T + V, S and v_S from the held inputs' kinematics: the balance is the
    work-energy theorem, not an equation of the model. Simpson on 1e-4 s samples; tolerance 1e-6 of the
    total |work|."""
    p = Parameters(rigid_lateral=rigid, K_lateral=2e5, rake=0.2, delta_dot_0=1.0)
    v0, psi0, r0, rd, ax, ay = 8.0, 0.4, 0.3, 0.8, 0.5, 1.0
    r = castor.simulate(p, v=v0, t_end=1.2, dt_out=1e-4, F_load=900.0, r_support=r0, rd_support=rd,
                        ax_support=ax, ay_support=ay, psi_support=psi0)
    t = r.t
    yaw_rate = r0 + rd * t
    heading = psi0 + r0 * t + 0.5 * rd * t * t
    u = v0 + (ax + r0 * 0.0) * t                 # the support frame's velocity components (vy = 0 at t = 0)
    w = 0.0 + (ay - r0 * v0) * t
    v_S = np.stack([np.cos(heading) * u - np.sin(heading) * w, np.sin(heading) * u + np.cos(heading) * w], axis=1)
    S = np.array([support_travel(ti, psi0, r0, rd, v0, ax, 0.0, ay - r0 * v0) for ti in t])
    arm = np.stack([r["x"] - S[:, 0], r["y"] - S[:, 1]], axis=1)          # A - S
    M_S = r["M_A_z"] + arm[:, 0] * r["F_A_y"] - arm[:, 1] * r["F_A_x"]
    powers = [-(r["F_A_x"] * v_S[:, 0] + r["F_A_y"] * v_S[:, 1] + r["F_A_z"] * r.qd[:, 2]),
              -M_S * yaw_rate, -p.sigma * r["delta_dot"] ** 2]
    works = [simpson(pw, x=t) for pw in powers]
    dE = r["energy"][-1] - r["energy"][0]
    scale = sum(abs(w) for w in works)
    assert abs(works[1]) > 1e-3 * scale           # the yaw's own work is part of the balance
    if rigid:
        assert np.abs(arm).max() < 1e-7           # A stays at S
    else:
        assert np.abs(arm).max() > 1e-5           # the spring deflects
    assert dE == pytest.approx(sum(works), abs=1e-6 * scale)


# ---------------------------------------------------------------- linear stability in a turn
def test_turn_eigenvalues_tend_to_the_straight_running_ones():
    """About a steady turn the eigenvalues tend to today's straight-running ones as R grows. By the
    mirror symmetry of the castor (y_G0 = 0) a left and a right turn have the same eigenvalues, so the
    difference is even in 1/R: it falls ~100-fold per decade of R. At R = 1e6 m it is below 1e-8 of
    |lambda|; at R = 3 m it is measurable (the turn matters)."""
    p = Parameters(rake=0.3)
    V = 8.0
    straight = castor.eigenvalues(p, V)

    def gap(radius: float) -> float:
        ev = castor.eigenvalues(p, V, radius=radius)
        assert len(ev) == len(straight)
        return max(np.min(np.abs(ev - s)) / abs(s) for s in straight)

    gaps = [gap(R) for R in (30.0, 300.0, 3000.0)]
    assert all(50.0 < a / b < 200.0 for a, b in zip(gaps, gaps[1:])), gaps
    assert gap(1e6) < 1e-8
    assert gap(3.0) > 1e-4
    np.testing.assert_allclose(np.sort_complex(castor.eigenvalues(p, V, radius=7.0)),
                               np.sort_complex(castor.eigenvalues(p, V, radius=-7.0)), rtol=1e-8)


def test_elastic_support_turn_eigenvalues_tend_to_the_straight_ones():
    """The same limit with an elastic lateral support and the tyre (the reduced state holds the
    deflection and the quasi-velocity e_s . v_A): the gap falls below 1e-6 at R = 1e4 m."""
    p = Parameters(rigid_lateral=False, K_lateral=2e5, tyre=1)
    straight = castor.eigenvalues(p, 10.0, F_load=1000.0)
    ev = castor.eigenvalues(p, 10.0, F_load=1000.0, radius=1e4)
    assert max(np.min(np.abs(ev - s)) / abs(s) for s in straight) < 1e-6


# ---------------------------------------------------------------- bad input
def test_bad_support_inputs_are_refused_naming_the_input_and_its_range():
    with pytest.raises(InputError, match=r"r_support.*-10 <= r_support <= 10 rad/s"):
        castor.simulate(Parameters(), t_end=0.01, r_support=20.0)
    with pytest.raises(ValueError, match=r"radius = 0.0 is invalid"):
        castor.eigenvalues(Parameters(), 5.0, radius=0.0)
    with pytest.raises(ValueError, match=r"\|v / radius\| <= 10"):
        castor.eigenvalues(Parameters(), 40.0, radius=1.0)
    with pytest.raises(TypeError, match="psi_support, r_support"):
        castor.simulate(Parameters(), t_end=0.01, v=lambda t: 5.0, r_support=0.1)
