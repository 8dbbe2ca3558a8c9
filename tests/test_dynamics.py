"""Dynamics: Udwadia-Kalaba against an independent Lagrange-multiplier solve, constraint rows."""

import numpy as np
import pytest

from castor import Parameters
from castor.oracle import _generated as gen
from castor.oracle.dynamics import CastorDynamics, lagrange_multiplier_solve, udwadia_kalaba
from castor.spec.inputs import InputValues

RNG = np.random.default_rng(20100116)


def random_state(rng):
    q = np.array([rng.normal(), rng.normal(0, 0.1), 0.9, rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3),
                  rng.uniform(0, 6)])
    qd = rng.normal(0, 3, 6)
    u = InputValues(v=rng.uniform(1, 40), v_dot=rng.normal(), y_support=rng.normal(0, 0.01),
                    vy_support=rng.normal(0, 0.1), vy_support_dot=rng.normal(), F_load=rng.uniform(0, 5e3),
                    M_steer=rng.normal(0, 50))
    return q, qd, u


@pytest.mark.parametrize("rigid", [True, False])
def test_udwadia_kalaba_equals_lagrange_multiplier_system(rigid):
    dyn = CastorDynamics(Parameters(rigid_lateral=rigid, rake=0.3, y_G0=0.02))
    for _ in range(20):
        q, qd, u = random_state(RNG)
        M, Q, A, b = dyn.system(q, qd, u)
        qdd_kkt, lam_kkt = lagrange_multiplier_solve(M, Q, A, b)
        qdd_uk = udwadia_kalaba(M, Q, A, b)
        fast = dyn.accelerations(q, qd, u)
        scale = np.linalg.norm(qdd_kkt)
        # both are direct solves of well-conditioned 6x6 / 11x11 systems: 1e-9 leaves margin for cond(M)
        np.testing.assert_allclose(qdd_uk, qdd_kkt, rtol=0, atol=1e-9 * scale, err_msg="UK (pinv) vs KKT")
        np.testing.assert_allclose(fast.qdd, qdd_kkt, rtol=0, atol=1e-9 * scale, err_msg="fast UK vs KKT")
        np.testing.assert_allclose(fast.lam, lam_kkt, rtol=0, atol=1e-9 * np.linalg.norm(lam_kkt),
                                   err_msg="multipliers vs KKT")
        # the constraint forces are A^T lam: M qdd - Q
        np.testing.assert_allclose(M @ fast.qdd - Q, A.T @ fast.lam, atol=1e-8 * np.linalg.norm(Q))


def test_mass_matrix_symmetric_positive_definite():
    dyn = CastorDynamics(Parameters(rake=0.47))
    for _ in range(10):
        q, qd, u = random_state(RNG)
        M = dyn.system(q, qd, u)[0]
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0


def test_normal_row_is_the_gradient_of_the_contact_height():
    """e_z . v_P (material point) must equal d z_P / dt: the rows describe one contact."""
    p = Parameters(rake=0.47)
    dyn = CastorDynamics(p)
    h = 1e-7
    for _ in range(5):
        q, _, _ = random_state(RNG)
        grad = np.array([(dyn.contact_height(q + h * e) - dyn.contact_height(q - h * e)) / (2 * h)
                         for e in np.eye(6)])
        # central difference O(h^2)
        np.testing.assert_allclose(dyn.velocity_rows(q, InputValues())[2], grad, atol=1e-8)


def test_wheel_spin_alone_moves_the_contact_point_backwards():
    """Rolling sign: thetad = v / R with the axle along +y gives zero slip at xd = v."""
    p = Parameters()
    A = np.reshape(gen.contact_rows(np.array([0, 0, 0.948, 0, 0, 0.0]), (0.0, 0.0, 0.0), CastorDynamics(p).p)[:18],
                   (3, 6))
    qd = np.array([40.0, 0, 0, 0, 0, 40.0 / p.R_wheel])
    np.testing.assert_allclose(A @ qd, 0.0, atol=1e-12)
