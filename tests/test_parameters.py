"""Parameters: defaults (paper Table 1), presets, and validation messages."""

import math

import pytest

import castor
import castor.spec.inputs
import castor.spec.parameters
from castor import ParameterError, Parameters
from castor.spec.presets import figure_presets


def paper_figure(number):
    """The paper's three curves of figure ``number``."""
    return figure_presets(number)[2][:3]


def test_defaults_are_table1_with_sigma_30_and_eq1_offset():
    p = Parameters()
    assert (p.m_arm, p.m_wheel, p.R_wheel, p.trail, p.h_arm) == (18.0, 8.7, 0.278, 0.0874, 0.67)
    assert (p.sigma, p.rake, p.K_camber, p.rigid_lateral) == (30.0, 0.0, 45000.0, True)
    # eq. 1 with rake 0: t = -d
    assert p.offset == pytest.approx(-0.0874, abs=1e-15)
    tilted = Parameters.tilted_axis()
    assert castor.trail_from_offset(tilted.R_wheel, tilted.rake, tilted.offset) == pytest.approx(0.0874, abs=1e-14)


def test_with_offset_holds_the_offset_of_the_tilted_case():
    d47 = Parameters.tilted_axis().offset
    for rake in (0.3, 0.6):
        assert Parameters.with_offset(rake, d47).offset == pytest.approx(d47, abs=1e-14)


def test_replace_refuses_unknown_names():
    with pytest.raises(ParameterError, match="'stiffness'"):
        Parameters().replace(stiffness=1.0)


BAD_VALUES = [
    ("m_arm", 0.0, "1e-06 <= m_arm <= 100000 kg"), ("m_wheel", -1.0, "1e-06 <= m_wheel"),
    ("R_wheel", 0.0, "0.001 <= R_wheel <= 10 m"), ("R_wheel", 1e-300, "0.001 <= R_wheel"),
    ("I_arm_x", -0.1, "1e-09 <= I_arm_x"), ("I_wheel_y", 1e-300, "1e-09 <= I_wheel_y"),
    ("K_camber", -1.0, "0 <= K_camber <= 1e+10 N m/rad"), ("K_lateral", -5.0, "0 <= K_lateral"),
    ("sigma", -1.0, "0 <= sigma <= 100000 N m s/rad"),
    ("m_arm", math.nan, "finite"), ("trail", math.inf, "finite"),
    ("rake", 1.6, "-1.5708 <= rake <= 1.5708 rad"), ("h_arm", -2.0, "0 <= h_arm"), ("rtol", 0.5, "rtol <= 0.001"),
    ("delta_0", 2.0, "-1.2 <= delta_0 <= 1.2 rad"),
    # far outside any castor: refused before they can make a step hang or overflow
    ("K_camber", 1e200, "K_camber <= 1e+10"), ("sigma", 1e9, "sigma <= 100000"),
    ("K_lateral", 1e300, "K_lateral <= 1e+10"), ("m_arm", 1e300, "m_arm <= 100000"),
    ("trail", 1e300, "trail <= 10"), ("h_arm", 1e300, "h_arm <= 10"), ("z_G0", 1e300, "z_G0 <= 10"),
    ("atol", 1e300, "atol <= 0.001"), ("atol", 1e-300, "1e-16 <= atol"), ("rtol", 1e-300, "1e-14 <= rtol"),
    ("delta_dot_0", 1e300, "delta_dot_0 <= 100"),
]


@pytest.mark.parametrize("changes,named", [({"I_wheel_y": 0.5}, "I_wheel_y"), ({"I_arm_z": 3.0}, "I_arm_z"),
                                           ({"I_wheel_x": 0.05}, "I_wheel_x = 0.05")])
def test_inertias_that_break_the_triangle_inequality_are_accepted_with_a_warning(changes, named):
    """The paper's Fig. 8 wheel (I_wheel_y = 0.70, diametral 0.19) is no rigid body, but the mass
    matrix stays positive definite: a warning that names the changed inertia, not an error."""
    with pytest.warns(castor.spec.parameters.InertiaWarning, match="triangle inequality") as record:
        p = Parameters().replace(**changes)
    assert named in str(record[0].message)
    from castor.oracle.dynamics import CastorDynamics
    import numpy as np
    M = CastorDynamics(p).system(np.array([0, 0, -0.9, 0.1, 0.05, 0]), np.zeros(6),
                                 castor.spec.inputs.InputValues(v=40))[0]
    assert np.linalg.eigvalsh(M).min() > 0


def test_non_positive_inertias_are_still_refused():
    with pytest.raises(ParameterError, match="I_wheel_y"):
        Parameters().replace(I_wheel_y=0.0)


@pytest.mark.parametrize("name,value,allowed", BAD_VALUES)
def test_each_rule_names_the_parameter_and_range(name, value, allowed):
    with pytest.raises(ParameterError) as info:
        Parameters().replace(**{name: value})
    message = str(info.value)
    assert f"'{name}'" in message and allowed in message, message
    assert info.value.name == name


def test_wheel_that_cannot_touch_the_ground_is_refused():
    # trail so negative that the hinge would sit below the ground at rake 1.2 rad
    with pytest.raises(ParameterError, match="hinge above the ground"):
        Parameters(rake=1.2, trail=-3.0, h_arm=0.1)


def test_paper_figure_presets():
    sigma_curves = paper_figure(6)
    assert [p.sigma for p in sigma_curves] == [0.0, 30.0, 60.0]
    fig12 = paper_figure(12)
    d47 = Parameters.tilted_axis().offset
    assert [p.offset for p in fig12] == pytest.approx([d47] * 3, abs=1e-14)     # offset held
    assert [p.trail for p in paper_figure(13)] == pytest.approx([0.0874] * 3)   # trail held
    with pytest.raises(ValueError, match="figure 5"):
        paper_figure(5)


def test_a_preset_of_no_rigid_body_is_announced_once_at_the_callers_line():
    """Fig. 8 printed its InertiaWarning at every point of a sweep (41 times, 82 lines), pointing at
    dataclasses.py: copies of an announced set (replace without an inertia, a sweep's points) are
    quiet now, and the one warning points at the caller's line."""
    import warnings
    from castor.analysis.figures import figure_spec
    from castor.analysis.sweep import sweep
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")            # every warn call is recorded, none deduplicated
        spec = figure_spec(8)
        sweep(parameter=spec.parameter, values=spec.values, speeds=[10.0, 20.0, 30.0], curves=spec.curves,
              curve_names=spec.curve_names)
        spec.curves[2].replace(sigma=60.0)         # no inertia changed: nothing new to say
    inertia = [w for w in caught if issubclass(w.category, castor.spec.parameters.InertiaWarning)]
    assert len(inertia) == 1 and "I_wheel_y = 0.7" in str(inertia[0].message)
    assert inertia[0].filename == __file__


def test_an_unknown_name_suggests_the_closest():
    with pytest.raises(ParameterError, match=r"allowed a parameter name \(did you mean sigma\?\)"):
        Parameters().replace(sgima=3.0)
