"""Rolling without slip, checked independently of the generated kinematics.

The wheel's pose is rebuilt here from the sampled coordinates q = [x, y, z, delta, psi, theta]
with the frame definitions of docs (R_a = R_y(-rake) R_z(delta) R_x(psi), C = A + R_a (d, 0, -h),
wheel frame R_w = R_a R_y(theta), contact point P = C - R u with u the in-plane direction
closest to the vertical). The material point of the wheel at P is held fixed in the wheel
frame and its velocity taken by a central difference of the pose at t +- 1 us. It must be
(numerically) zero: along the heading, across it and normal to the ground.

Tried once with a deliberately wrong constraint (0.05 m times the steer rate added to the
lateral no-slip row of the numpy backend): this check measured a slip of 7.0e-2 m/s, while
the model's own residual_slip output, which evaluates the same rows, still said 1.4e-14.
With the right rows it measures about 1.4e-7 m/s, below the 1e-6 m/s tolerance.
"""

import numpy as np
import pytest

import castor

H = 1e-6      # s: central difference of the pose (truncation ~ H^2, rounding ~ 1e-16 / H)


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def wheel_pose(p: castor.Parameters, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(wheel centre C [m], wheel frame R_w) from the coordinates, by the frame definitions."""
    x, y, z, delta, psi, theta = q
    R_a = _ry(-p.rake) @ _rz(delta) @ _rx(psi)
    C = np.array([x, y, z]) + R_a @ np.array([p.offset, 0.0, -p.h_arm])
    return C, R_a @ _ry(theta)


def contact_point(p: castor.Parameters, C: np.ndarray, R_w: np.ndarray) -> np.ndarray:
    a = R_w[:, 1]                                  # axle: the wheel's y axis (spin does not move it)
    u = np.array([0.0, 0.0, 1.0]) - a[2] * a
    return C - p.R_wheel * u / np.linalg.norm(u)


def slip_velocities(p: castor.Parameters, result_q: np.ndarray) -> np.ndarray:
    """Velocity [m/s] of the wheel's material point at P, from poses at t - H, t, t + H."""
    out = []
    for q_minus, q_mid, q_plus in zip(result_q[0::3], result_q[1::3], result_q[2::3]):
        C, R_w = wheel_pose(p, q_mid)
        r_body = R_w.T @ (contact_point(p, C, R_w) - C)          # P held in the wheel frame
        (C1, R1), (C0, R0) = wheel_pose(p, q_plus), wheel_pose(p, q_minus)
        out.append(((C1 + R1 @ r_body) - (C0 + R0 @ r_body)) / (2 * H))
    return np.array(out)


@pytest.mark.parametrize("params,v0", [(castor.Parameters(), 40.0),
                                       (castor.Parameters.tilted_axis(sigma=60.0, y_G0=0.01), 40.0),
                                       # elastic support: its lateral-camber mode is unstable above ~20 m/s
                                       (castor.Parameters(rigid_lateral=False, delta_dot_0=3.0), 15.0)],
                         ids=["table1", "tilted", "elastic"])
def test_the_wheel_point_at_the_contact_is_at_rest(params, v0):
    centres = np.linspace(0.05, 0.95, 31)
    t_eval = np.sort(np.concatenate([centres - H, centres, centres + H]))
    r = castor.simulate(params, v=lambda t: v0 - 5.0 * t, M_steer=lambda t: 10.0 * np.sin(20 * t),
                        t_end=1.0, t_eval=t_eval)
    v_P = slip_velocities(params, r.q)
    speed = np.abs(r.qd[1::3, 0]).max()
    assert np.abs(r["delta"]).max() > 1e-3           # the castor does move: the check is not trivial
    # the no-slip conditions hold to the integrator's tolerance (rtol 1e-9 of 40 m/s, differenced)
    assert np.abs(v_P).max() < 1e-6, (np.abs(v_P).max(), speed)
