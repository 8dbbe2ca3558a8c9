"""Planar model: Routh-Hurwitz, the Schwab-Meijaard benchmark, the 3D model's planar limit."""

import numpy as np
import pytest

import castor
from castor import Parameters, PlanarCastor, planar_from_parameters


def schwab_meijaard(a_over_l: float) -> PlanarCastor:
    """Schwab & Meijaard (2003), Multibody Syst. Dyn. 10: m = 5 kg, k = 0.3 m, l = 1, I = 0.21 m l^2."""
    m, l = 5.0, 1.0
    a = a_over_l * l                          # contact point to centre of mass
    return PlanarCastor(m=m, J=0.21 * m * l**2, l1=a, l2=l - a, Ky=0.3 * m, sigma=0.0)


@pytest.mark.parametrize("a_over_l,stable", [(0.29, False), (0.31, True), (0.5, True), (0.69, True),
                                             (0.71, False)])
def test_schwab_meijaard_stable_iff_a_between_03_and_07(a_over_l, stable):
    c = schwab_meijaard(a_over_l)
    assert c.routh_hurwitz_stable(1.0) is stable
    assert c.paper_condition(1.0) is stable
    # independent: the roots of the cubic
    assert bool(c.roots(1.0).real.max() < 0) is stable


def test_minimal_damping_of_eq3_is_the_stability_boundary():
    c = PlanarCastor(m=26.7, J=26.7 * 0.05, l1=0.02, l2=0.07, Ky=1e5)
    for v in (5.0, 20.0, 40.0):
        s_min = c.minimal_damping(v)
        assert s_min > 0
        below = PlanarCastor(c.m, c.J, c.l1, c.l2, c.Ky, sigma=0.99 * s_min)
        above = PlanarCastor(c.m, c.J, c.l1, c.l2, c.Ky, sigma=1.01 * s_min)
        assert not below.routh_hurwitz_stable(v) and above.routh_hurwitz_stable(v)
        at = PlanarCastor(c.m, c.J, c.l1, c.l2, c.Ky, sigma=s_min).roots(v)
        assert abs(at.real.max()) < 1e-9 * abs(at).max()   # a pair on the imaginary axis


@pytest.mark.parametrize("sigma", [0.0, 30.0, 60.0])
@pytest.mark.parametrize("v", [5.0, 20.0, 40.0])
def test_3d_model_reduces_to_planar_cubic(v, sigma):
    """rake 0, K_camber 1e9, I_wheel_y 1e-6, elastic support: 3D steer-lateral roots = cubic's.

    Residual camber compliance and wheel spin inertia perturb the roots by
    ~1e-5 relative; 1e-3 is the issue's tolerance.
    """
    p = Parameters(K_camber=1e9, I_wheel_y=1e-6, rigid_lateral=False, K_lateral=1e5, sigma=sigma)
    planar = planar_from_parameters(p).roots(v)
    ev = castor.eigenvalues(p, v)
    steer_lateral = ev[np.argsort(np.abs(ev))][:3]          # the camber mode is ~1.5e4 rad/s
    for root in planar:
        nearest = steer_lateral[np.argmin(np.abs(steer_lateral - root))]
        assert abs(nearest - root) < 1e-3 * abs(root), (root, steer_lateral)
