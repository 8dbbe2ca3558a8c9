"""Nonlinear simulation: constraints, energy, symmetry, straight rolling, fit vs linearization."""

import numpy as np
import pytest

import castor
from castor import IntegrationError, Parameters
from castor.analysis.fit import fit_damped_sine
from helpers import work_energy_terms


@pytest.fixture(scope="module")
def fig4():
    return castor.simulate(Parameters(), v=40.0, t_end=1.0)


def test_fig4_constraint_residuals_below_1e9(fig4):
    # z and the dependent velocities are projected at every evaluation: residuals are rounding
    assert fig4["residual_contact"].max() < 1e-9
    assert fig4["residual_slip"].max() < 1e-9
    # Fig. 4 example: a decaying shimmy of about 0.01 rad
    assert 0.005 < np.abs(fig4["delta"]).max() < 0.02
    assert np.abs(fig4["delta"][-200:]).max() < 0.1 * np.abs(fig4["delta"]).max()


def test_straight_rolling_stays_straight_for_10_s():
    p = Parameters(delta_dot_0=0.0)
    F_load = 1500.0
    r = castor.simulate(p, v=40.0, t_end=10.0, dt_out=0.01, F_load=F_load)
    assert np.abs(r["delta"]).max() < 1e-12 and np.abs(r["psi"]).max() < 1e-12
    # rolling without slip: thetad = v / R (positive about the left-pointing axle)
    np.testing.assert_allclose(r["theta_dot"], 40.0 / p.R_wheel, rtol=1e-12)
    # static equilibrium: the ground carries the castor's weight plus the load
    np.testing.assert_allclose(r["F_normal"], p.mass * p.g + F_load, rtol=1e-12)
    np.testing.assert_allclose(r["F_A_z"], F_load, rtol=1e-12)


@pytest.mark.parametrize("rigid,v0", [(True, 35.0), (False, 5.0)])
def test_work_energy_balance_with_time_varying_inputs(rigid, v0):
    """dE = work of support forces, load and steer moment minus damper dissipation.

    Sampled at 2e-4 s for Simpson's rule (error ~ (omega h)^4 ~ 1e-9 of the
    work) with the integrator at rtol 1e-10: 1e-6 of the sum of |work terms|
    leaves margin above both.
    """
    p = Parameters(rigid_lateral=rigid, K_lateral=1e5, delta_0=0.1, delta_dot_0=2.0, sigma=60.0,
                   rtol=1e-10)
    v = lambda t: v0 + 0.15 * v0 * np.sin(2 * t)   # noqa: E731
    Ms = lambda t: 40 * np.sin(30 * t)             # noqa: E731
    ys = lambda t: 0.01 * np.sin(3 * t)            # noqa: E731
    vys = lambda t: 0.03 * np.cos(3 * t)           # noqa: E731
    r = castor.simulate(p, v=v, t_end=1.0, dt_out=2e-4, M_steer=Ms, F_load=lambda t: 2000 + 500 * np.cos(5 * t),
                        y_support=ys, vy_support=vys)
    dE, W, scale = work_energy_terms(r, vys, Ms)
    assert abs(np.abs(r["delta"]).max()) > 0.05, "the run should be nonlinear (large steer)"
    assert abs(dE - W) < 1e-6 * scale, f"dE = {dE}, work = {W}, scale = {scale}"
    assert r["residual_contact"].max() < 1e-9 and r["residual_slip"].max() < 1e-9


def test_mirrored_initial_condition_gives_mirrored_response():
    p = Parameters(delta_0=0.05, psi_0=0.002, delta_dot_0=1.0)
    mirrored = p.replace(delta_0=-0.05, psi_0=-0.002, delta_dot_0=-1.0)
    a = castor.simulate(p, v=40.0, t_end=0.5)
    b = castor.simulate(mirrored, v=40.0, t_end=0.5)
    for name, sign in (("delta", -1), ("psi", -1), ("y_P", -1), ("F_lat", -1), ("F_A_y", -1),
                       ("M_A_x", -1), ("M_A_z", -1), ("z", 1), ("F_normal", 1), ("M_A_y", 1)):
        scale = np.abs(a[name]).max() + 1e-30
        # integrator error of two runs at rtol 1e-9
        np.testing.assert_allclose(b[name], sign * a[name], rtol=0, atol=1e-7 * scale, err_msg=name)


@pytest.mark.parametrize("v", [10.0, 20.0, 40.0])
def test_fit_of_nonlinear_response_matches_linearization(v):
    """Paper procedure on [0.1, 1] s vs eigenvalues: omega_s within 0.5 %, zeta within 0.002."""
    p = Parameters(delta_dot_0=0.1)   # small perturbation: the unstable speeds stay small-angle
    r = castor.simulate(p, v=v, t_end=1.0)
    fit = fit_damped_sine(r.t, r["delta"], window=(0.1, 1.0))
    mode = castor.dominant_mode(p, v)
    assert fit.ok, fit.reason
    assert fit.omega_s == pytest.approx(mode.omega_s, rel=5e-3)
    assert fit.zeta == pytest.approx(mode.zeta, abs=2e-3)


def test_diverging_castor_raises_a_clear_integration_error():
    p = Parameters(sigma=0.0, delta_dot_0=2.0)   # always unstable without damping
    with pytest.raises(IntegrationError, match="diverged"):
        castor.simulate(p, v=20.0, t_end=5.0)


def test_nan_input_is_refused_with_its_name():
    with pytest.raises(castor.InputError, match="'F_load'"):
        castor.simulate(Parameters(), F_load=float("nan"), t_end=0.1)
