"""The elastic tyre, the steer spring and the locked camber (docs/model.md section 8)."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
from scipy.integrate import simpson

import castor
from castor import IntegrationError, Parameters
from castor.physics.linearization import JACOBIAN_STEP
from castor.analysis.nose_gear import (SOMIESKI, reduced_state_matrix, somieski_load, somieski_parameters,
                                       stability_boundary)
from castor.analysis.sweep import sweep
from castor.oracle.dynamics import CastorDynamics
from castor.spec.errors import ParameterError
from castor.spec.inputs import InputValues
from castor.oracle.tyre import V_MIN, TyreModel
from helpers import work_energy_terms

REFERENCE = pathlib.Path(__file__).with_name("data") / "rigid_wheel_reference.npz"


# ---------------------------------------------------------------- 1. the rigid-wheel limit
@pytest.mark.parametrize("rigid", [True, False])
@pytest.mark.parametrize("v", [10.0, 40.0])
def test_stiff_short_tyre_converges_to_the_rigid_wheel(rigid, v):
    """sigma_t -> 0, a -> 0, C_F_alpha -> infinity: each rigid-wheel eigenvalue is approached at
    first order, error ~ sigma_t (the slip needed to carry the side force is ~ F / (C_F F_N)).

    Three values a decade apart: the error must fall by a factor within 8 ... 12.5 per decade (first
    order) and end below 2e-3 relative. The stiff pair goes to -V/sigma_t and is not compared.
    """
    base = Parameters(rigid_lateral=rigid)
    reference = castor.eigenvalues(base, v)
    errors = []
    for sigma_t, C_F in ((3e-2, 1e3), (3e-3, 1e4), (3e-4, 1e5)):
        ev = castor.eigenvalues(base.replace(tyre=1, sigma_tyre=sigma_t, a_contact=sigma_t / 3, C_F_alpha=C_F), v)
        assert len(ev) == len(reference) + 2        # the tyre adds y_tyre and a free velocity
        errors.append(max(np.min(np.abs(ev - r)) / abs(r) for r in reference))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    print(f"rigid={rigid} v={v}: relative errors {errors}, ratios {ratios}")
    assert errors[-1] < 2e-3
    assert all(8.0 < r < 12.5 for r in ratios[1:]), ratios
    assert ratios[0] > 2.0                          # the largest sigma_t is outside the asymptotic range


# ---------------------------------------------------------------- 2. Somieski's gear
@pytest.mark.parametrize("V", [10.0, 20.0, 40.0, 60.0, 80.0])
@pytest.mark.parametrize("k", [0.0, 40.0])
def test_castor_built_as_somieskis_gear_has_his_eigenvalues(V, k):
    """The 3D castor (rake 0, camber locked, rigid support, yaw inertia 1 kg m2, caster 0.1 m, 9 kN)
    linearizes to Somieski's 3-state model: eigenvalues to 1e-6 relative (central differences
    of step 1e-6 are accurate to ~1e-11 here; the bodies' other inertias do not enter)."""
    p = somieski_parameters(sigma=k)
    ev = np.sort_complex(castor.eigenvalues(p, V, F_load=somieski_load(p)))
    ref = np.sort_complex(np.linalg.eigvals(reduced_state_matrix(V, k)))
    assert len(ev) == 3
    np.testing.assert_allclose(ev, ref, rtol=1e-6)


def test_somieski_stability_boundary_is_reproduced():
    """Critical steer damping against speed, root-found on both models, agrees to 1e-6 relative;
    it is 0 at low speed (the tyre's own damping suffices) and grows with speed."""
    points = stability_boundary([10.0, 20.0, 40.0, 80.0])
    for p in points:
        assert p.k_castor == pytest.approx(p.k_reduced, rel=1e-6, abs=1e-9)
    assert points[0].k_castor == 0.0
    ks = [p.k_castor for p in points[1:]]
    assert ks == sorted(ks) and ks[0] > 0
    # at the boundary the gear oscillates at about sqrt(K / I) = 316 rad/s
    assert all(300 < p.omega < 350 for p in points[1:])


# ---------------------------------------------------------------- 3. energy
def _tyre_powers(r: castor.SimulationResult) -> dict[str, np.ndarray]:
    """The tyre's powers along a run, from the outputs and the kinematics of docs/model.md 8.3."""
    p = r.params
    dyn = CastorDynamics(p)
    tyre = dyn.tyre
    V, v_sy, r_h, yaw = (np.empty(len(r.t)) for _ in range(4))
    still = InputValues()      # a support that does not yaw
    for i, (q, qd) in enumerate(zip(r.q, r.qd)):
        V[i], v_sy[i], r_h[i], yaw[i], _, _ = dyn.tyre_kinematics(q, qd, still)
    F, M, y = r["F_tyre"], r["M_tyre"], r["y_tyre"]
    M_damp = -p.kappa_tyre / np.maximum(np.abs(V), V_MIN) * yaw
    return {
        "on_castor": F * v_sy + (M + M_damp) * yaw,
        "dissipated": F * np.abs(V) * y / p.sigma_tyre + p.kappa_tyre / np.maximum(np.abs(V), V_MIN) * yaw**2,
        "circulatory": M * yaw - p.a_contact * F * r_h,
        "stored": np.array([tyre.stored_energy(yi, fn) for yi, fn in zip(y, r["F_normal"])]),
    }


def test_work_energy_balance_with_the_tyre_and_steer_spring():
    """dE = work of support, load, steer moment, damper and the tyre's forces on the castor, for a
    tilted, cambering castor on an elastic support with time-varying inputs. Simpson at 2e-4 s and
    rtol 1e-10 as the rigid-wheel balance: 1e-6 of the sum of |work terms|."""
    p = Parameters(tyre=1, rigid_lateral=False, K_lateral=1e5, rake=0.2, delta_0=0.05, delta_dot_0=2.0,
                   K_steer=800.0, kappa_tyre=30.0, alpha_sat=0.02, y_tyre_0=0.002, sigma=20.0, rtol=1e-10)
    v = lambda t: 25 + 4 * np.sin(2 * t)            # noqa: E731
    Ms = lambda t: 30 * np.sin(25 * t)              # noqa: E731
    ys = lambda t: 0.01 * np.sin(3 * t)             # noqa: E731
    vys = lambda t: 0.03 * np.cos(3 * t)            # noqa: E731
    r = castor.simulate(p, v=v, t_end=1.0, dt_out=2e-4, M_steer=Ms, F_load=lambda t: 1500 + 400 * np.cos(5 * t),
                        y_support=ys, vy_support=vys)
    dE, W, scale = work_energy_terms(r, vys, Ms)
    W_tyre = simpson(_tyre_powers(r)["on_castor"], x=r.t)
    assert np.abs(r["alpha"]).max() > p.alpha_sat, "the side force should saturate in this run"
    assert abs(W_tyre) > 0.01 * scale, "the tyre should do a fair share of the work"
    assert abs(dE - W - W_tyre) < 1e-6 * (scale + abs(W_tyre)), (dE, W, W_tyre, scale)
    assert r["residual_contact"].max() < 1e-9 and r["residual_slip"].max() < 1e-9


def test_tyre_energy_balance_on_somieskis_gear():
    """Castor plus tyre: d(E + E_tyre) = external work - damper - D_tyre + circulatory power
    (docs/model.md 8.3), the relaxation equation integrated with the motion. Constant normal
    force (rake 0, camber locked), varying speed and steer moment; 1e-6 of the |terms|."""
    p = somieski_parameters(sigma=20.0, delta_dot_0=1.0, y_tyre_0=0.002, alpha_sat=0.05, rtol=1e-10)
    v = lambda t: 40 + 5 * np.sin(3 * t)            # noqa: E731
    Ms = lambda t: 200 * np.sin(40 * t)             # noqa: E731
    r = castor.simulate(p, v=v, t_end=0.5, dt_out=1e-4, M_steer=Ms, F_load=somieski_load(p))
    np.testing.assert_allclose(r["F_normal"], SOMIESKI.F_z, rtol=1e-9)
    dE, W, scale = work_energy_terms(r, 0.0, Ms)
    pw = _tyre_powers(r)
    dE_tyre = pw["stored"][-1] - pw["stored"][0]
    D = simpson(pw["dissipated"], x=r.t)
    C = simpson(pw["circulatory"], x=r.t)
    assert D > 0 and (pw["dissipated"] >= -1e-9 * np.abs(pw["dissipated"]).max()).all()
    terms = scale + abs(dE_tyre) + abs(D) + abs(C)
    assert abs(dE + dE_tyre - (W - D + C)) < 1e-6 * terms, (dE, dE_tyre, W, D, C)


def test_stored_energy_is_the_integral_of_the_side_force():
    """E_tyre(y) = integral of F dy at constant normal force, linear and saturated (quadrature)."""
    from scipy.integrate import quad
    for sat in (0.0, 0.05):
        tyre = TyreModel(0.3, 0.1, 20.0, 2.0, 0.0, sat)
        for y in (-0.05, 0.003, 0.04):
            exact = quad(lambda z: 20.0 * 9000.0 * tyre.f(math.atan(z / 0.3)), 0.0, y, points=[0.3 * math.tan(0.05)]  # noqa: B023 (quad calls it at once)
                         if sat else None)[0]
            assert tyre.stored_energy(y, 9000.0) == pytest.approx(exact, rel=1e-10)


# ---------------------------------------------------------------- 4. fit through the FMU
def test_fmu_fit_agrees_with_eigenvalues_for_the_tyre(castor_fmu):
    """The paper's fit on Castor.fmu runs (tyre = 1, F_load through the FMU input) against the
    linearization, as the rigid wheel's test: omega_s within 1 %, zeta within 0.005."""
    p = somieski_parameters(sigma=40.0)
    speeds = [20.0, 40.0, 60.0, 80.0]             # stable and unstable points
    fit = sweep(p, speeds=speeds, method="fit", fmu_path=castor_fmu, F_load=somieski_load(p), workers=1)
    eig = sweep(p, speeds=speeds, method="eig", F_load=somieski_load(p))
    for f, e in zip(fit.rows, eig.rows):
        assert f.ok and e.ok, (f.reason, e.reason)
        assert f.omega_s == pytest.approx(e.omega_s, rel=0.01)
        assert f.zeta == pytest.approx(e.zeta, abs=0.005)
    assert min(r.zeta for r in eig.rows) < 0 < max(r.zeta for r in eig.rows)


def test_fmu_tyre_run_matches_the_in_process_model(any_fmu):
    """Castor.fmu with tyre = 1 (an Integer parameter) equals castor.simulate to the integrator's
    tolerance (rtol 1e-9: 1e-6 of each output's range)."""
    from castor.host.runner import run_fmu
    params = dict(tyre=1, K_steer=500.0, kappa_tyre=20.0, y_tyre_0=0.003, rake=0.1)
    run = run_fmu(any_fmu, parameters=params, inputs={"v": 30.0, "F_load": 800.0}, stop_time=0.3,
                  step_size=1e-3).raise_for_error()
    ref = castor.simulate(Parameters(**params), v=30.0, F_load=800.0, t_end=0.3)
    for name in ("delta", "psi", "alpha", "y_tyre", "F_tyre", "M_tyre", "F_lat", "F_A_y", "M_A_z"):
        scale = np.abs(ref[name]).max()
        assert scale > 0, name
        np.testing.assert_allclose(run[name], ref[name], rtol=0, atol=1e-6 * scale, err_msg=name)
    np.testing.assert_array_equal(run["F_tyre"], run["F_lat"])


# ---------------------------------------------------------------- 5. the default is unchanged
def test_the_rigid_wheel_is_unchanged():
    """The rigid wheel's results equal those of the last commit before the tyre (2154c9d;
    tests/data/make_rigid_wheel_reference.py made the file) to 1e-12 of each output's largest value.
    The initial state and the input jumps are now projected in C (Cholesky) instead of numpy
    (LAPACK's LU): rounding differences, 1.2e-13 of the largest value at most, measured. The floor
    of 1e-12 in SI units covers outputs that are rounding noise in both (residual_slip ~7e-15 m/s,
    the impulse of a steer-moment jump ~3e-14 N s, zero in exact arithmetic)."""
    from data.make_rigid_wheel_reference import CASES, SPEEDS
    reference = np.load(REFERENCE)
    for name, p in CASES.items():
        r = castor.simulate(p, t_end=0.3, backend="c", M_steer=castor.Steps(0.0, {0.1: 5.0}), F_load=1000.0)
        for key in reference.files:
            case, _, output = key.partition("/")
            if case != name:
                continue
            value = (np.array([castor.eigenvalues(p, v) for v in SPEEDS]) if output == "eigenvalues"
                     else np.asarray(r[output], dtype=float))
            expected = reference[key]
            tolerance = 1e-12 * np.abs(expected).max() + 1e-12
            np.testing.assert_allclose(value, expected, rtol=0, atol=tolerance, err_msg=key)
        for output in ("alpha", "y_tyre", "F_tyre", "M_tyre"):
            assert not np.any(r[output]), output


def test_tyre_parameters_do_not_touch_the_rigid_wheel():
    """With tyre = 0 the tyre's parameters change nothing (exact equality)."""
    a = castor.simulate(Parameters(rake=0.2), t_end=0.2)
    b = castor.simulate(Parameters(rake=0.2, sigma_tyre=0.05, a_contact=0.3, C_F_alpha=3.0, C_M_alpha=-1.0,
                                   kappa_tyre=500.0, alpha_sat=0.1, y_tyre_0=0.01), t_end=0.2)
    for name in a.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


# ---------------------------------------------------------------- 6. saturation: a limit cycle
def test_saturated_tyre_settles_on_a_limit_cycle_where_the_linear_one_diverges():
    """Somieski's gear at 40 m/s with k = 20 < k_crit = 32 N m s/rad: the linear tyre diverges
    (the range check stops it), the saturated one (alpha_sat = 0.05) settles on a periodic orbit:
    its amplitude over the last two 0.5 s windows agrees to 1e-3 and stays below 0.3 rad."""
    common = dict(sigma=20.0, delta_dot_0=0.5)
    F_load = somieski_load(somieski_parameters())
    with pytest.raises(IntegrationError, match="diverged"):
        castor.simulate(somieski_parameters(**common), v=40.0, F_load=F_load, t_end=3.0)
    r = castor.simulate(somieski_parameters(alpha_sat=0.05, **common), v=40.0, F_load=F_load, t_end=3.0)
    d = np.abs(r["delta"])
    early, late1, late2 = d[:200].max(), d[-1000:-500].max(), d[-500:].max()
    assert late2 == pytest.approx(late1, rel=1e-3)
    assert early < late2 < 0.3          # grew from the small start to the cycle, bounded


# ---------------------------------------------------------------- the kinematics and validation
def test_relaxation_equation_reduces_to_somieskis_kinematics():
    """dy/dt = -(V/sigma) y + V psi + (e - a) dpsi/dt for a yawing wheel, checked on the generated
    kinematics at a small yaw (rake 0, camber locked): agreement to second order in the angle."""
    from castor.spec.inputs import InputValues
    from castor.oracle.manifold import Manifold
    p = somieski_parameters()
    dyn = CastorDynamics(p)
    psi, psid, y, V = 1e-4, 0.3, 1e-3, 30.0
    man = Manifold(dyn)                    # rigid support, camber locked: s = [x, delta, theta, deltad, y]
    u = InputValues(v=V)
    q, qd = man.full_state(np.array([0.0, psi, 0.0, psid, y]), u)
    V3, v_sy, r_h, r, _, _ = dyn.tyre_kinematics(q, qd, u)
    ydot = dyn.tyre.y_dot(y, V3, v_sy, r_h)
    e, a, sig = SOMIESKI.e, SOMIESKI.a, SOMIESKI.sigma_t
    expected = -(V / sig) * y + V * psi + (e - a) * psid
    assert ydot == pytest.approx(expected, rel=1e-6)
    assert r == pytest.approx(psid, rel=1e-12) and r_h == pytest.approx(psid, rel=1e-6)


@pytest.mark.parametrize("changes,name", [
    (dict(tyre=1, sigma_tyre=0.0), "sigma_tyre"), (dict(tyre=1, sigma_tyre=-0.1), "sigma_tyre"),
    (dict(tyre=1, a_contact=-0.01), "a_contact"), (dict(C_F_alpha=-1.0), "C_F_alpha"),
    (dict(K_steer=-5.0), "K_steer"), (dict(kappa_tyre=-1.0), "kappa_tyre"), (dict(alpha_sat=-0.1), "alpha_sat"),
    (dict(tyre=2), "tyre"), (dict(tyre=1.0), "tyre"), (dict(tyre=True), "tyre"),
    (dict(rigid_camber=True), "rigid_camber"), (dict(tyre=1, rigid_camber=True, psi_0=0.01), "psi_0"),
    (dict(y_tyre_0=2.0), "y_tyre_0"), (dict(C_M_alpha=math.nan), "C_M_alpha"),
])
def test_bad_tyre_parameters_are_refused_by_name(changes, name):
    with pytest.raises(ParameterError, match=f"'{name}'.*allowed"):
        Parameters(**changes)


def test_fmu_refuses_a_bad_integer_by_name(any_fmu):
    from castor.host.runner import FmuError, run_fmu
    result = run_fmu(any_fmu, parameters={"tyre": 3}, stop_time=0.01, step_size=1e-3)
    assert isinstance(result.error, FmuError)
    said = str(result.error) + " ".join(result.messages)
    assert "'tyre' = 3 is invalid: allowed a tyre model: 0 (rigid) or 1 (elastic)" in said, said


TYRE_REFERENCE = pathlib.Path(__file__).with_name("data") / "tyre_reference.npz"
# The two rounding-sensitive cases (stiff lateral spring with tread damping; Coulomb friction's steep
# slope near deltad = 0 with a locked camber): at 089a42d its own numpy and C kernels, which differ by
# rounding only, already disagreed on them by 3.1e-9 of the largest value (measured); 1e-7 covers that.
TYRE_TOLERANCE = {"tyre_rigid": 1e-12, "tyre_saturated": 1e-12, "tyre_elastic": 1e-7, "tyre_locked_camber": 1e-7}


def test_the_tyre_is_unchanged():
    """The elastic tyre's results with zero heading, yaw rate and yaw acceleration equal those of the last
    commit before the support could yaw (089a42d; tests/data/make_tyre_reference.py) to 1e-12 of each
    output's largest value (1e-7 for the two cases that amplify rounding, TYRE_TOLERANCE), plus 1e-12 SI
    units for outputs that are rounding noise in both (residual_slip, impulses that are 0 exactly)."""
    from data.make_tyre_reference import CASES, SPEEDS
    reference = np.load(TYRE_REFERENCE)
    for name, p in CASES.items():
        r = castor.simulate(p, t_end=0.3, backend="c", M_steer=castor.Steps(0.0, {0.1: 5.0}), F_load=1000.0,
                            vy_support=castor.Steps(0.0, {0.2: 0.05}))
        for key in reference.files:
            case, _, output = key.partition("/")
            if case != name:
                continue
            value = (np.array([castor.eigenvalues(p, v, F_load=1000.0) for v in SPEEDS]) if output == "eigenvalues"
                     else np.asarray(r[output], dtype=float))
            expected = reference[key]
            relative = TYRE_TOLERANCE[name]
            if output == "eigenvalues" and p.alpha_sat > 0:
                # 089a42d took the differences on the saturated curve, today's linearization on its
                # slope at alpha = 0 (exact): the old values carry the cubic term's truncation error,
                # (pi step / (sigma_tyre alpha_sat))^2 / 6 relative (castor.physics.linearization)
                relative = max(relative, (math.pi * JACOBIAN_STEP / (p.sigma_tyre * p.alpha_sat)) ** 2 / 6)
            tolerance = relative * np.abs(expected).max() + 1e-12
            np.testing.assert_allclose(value, expected, rtol=0, atol=tolerance, err_msg=key)
