"""The operating point of the linearization and the sweeps: catalogue ranges, contact, the tyre's
minimum speed (castor.physics.operating_point), and the saturated tyre's exact linearization."""

import math
import pathlib
import subprocess
import sys
import warnings

import numpy as np
import pytest

import castor
from castor.analysis.stability import linear_point
from castor.analysis.sweep import sweep
from castor.spec.errors import InputError, OperatingPointError
from castor.physics.operating_point import TYRE_MIN_SPEED, LowSpeedWarning, normal_force

TYRE = castor.Parameters(tyre=1)
CASTOR = pathlib.Path(sys.executable).with_name("castor")


@pytest.mark.parametrize("params,v,F_load,name,allowed", [
    (castor.Parameters(), -1.0, 0.0, "v", "0 <= v <= 150 m/s"),
    (TYRE, -1.0, 2000.0, "v", "0 <= v <= 150 m/s"),          # not the forward model with |v|
    (castor.Parameters(), 200.0, 0.0, "v", "0 <= v <= 150 m/s"),
    (castor.Parameters(), math.nan, 0.0, "v", "a finite number"),
    (TYRE, 20.0, 1e300, "F_load", "-1e+07 <= F_load <= 1e+07 N"),
    (TYRE, 20.0, -2000.0, "F_load", "F_load >= -261.927 N"),   # (18 + 8.7) kg x 9.81 m/s2
    (castor.Parameters(), 20.0, -300.0, "F_load", "would pull (lift-off)"),
    (TYRE, 0.0, 2000.0, "v", "v >= 1 m/s with the elastic tyre"),
    (TYRE, 0.999, 2000.0, "v", "v >= 1 m/s with the elastic tyre"),
])
def test_eigenvalues_refuse_operating_points_outside_the_model(params, v, F_load, name, allowed):
    with pytest.raises(OperatingPointError) as info:
        castor.eigenvalues(params, v, F_load=F_load)
    assert info.value.name == name and allowed in str(info.value), str(info.value)
    assert isinstance(info.value, InputError) and isinstance(info.value, ValueError)
    assert len(str(info.value).splitlines()) == 1


def test_the_edges_of_the_ranges_are_accepted():
    assert castor.eigenvalues(castor.Parameters(), 150.0).shape == (3,)
    assert castor.eigenvalues(castor.Parameters(), 0.0).shape == (3,)
    assert castor.eigenvalues(TYRE, TYRE_MIN_SPEED, F_load=2000.0).shape == (5,)
    weight = TYRE.mass * TYRE.g
    assert np.all(np.isfinite(castor.eigenvalues(TYRE, 20.0, F_load=-weight)))     # F_N = 0: touching


@pytest.mark.parametrize("F_load", [0.0, 2000.0, -200.0])
def test_the_contact_condition_uses_the_models_own_normal_force(F_load):
    """normal_force (weight plus load) against the model's F_normal output in straight rolling."""
    p = castor.Parameters(rake=0.3, tyre=1)
    r = castor.simulate(p, v=20.0, delta_dot_0=0.0, F_load=F_load, t_end=0.01)
    assert normal_force(p, F_load) == pytest.approx(r["F_normal"][0], rel=1e-12, abs=1e-9)


def test_sweeps_refuse_the_range_up_front_and_slow_tyre_points_per_row():
    with pytest.raises(OperatingPointError, match="'F_load' = 1e\\+300"):
        sweep(TYRE, "sigma", [30.0], [10.0], F_load=1e300)
    with pytest.raises(OperatingPointError, match="would pull"):
        sweep(TYRE, "sigma", [30.0], [10.0], F_load=-3000.0)
    with pytest.raises(OperatingPointError, match="'v' = 200"):
        sweep(castor.Parameters(), "sigma", [30.0], [10.0, 200.0])
    result = sweep(TYRE, "sigma", [30.0], [0.0, 0.5, 1.0, 20.0], F_load=2000.0)
    slow, fast = result.rows[:2], result.rows[2:]
    assert all(not r.ok and r.reason.startswith("below the elastic tyre's minimum speed: v = ") for r in slow)
    assert result.refusals() == {"below the elastic tyre's minimum speed": 2}
    for r in fast:       # the points above the minimum are the linearization's, unchanged
        m = castor.dominant_mode(TYRE, r.v, 2000.0)
        assert r.ok and r.omega_s == m.omega_s and r.zeta == m.zeta
    point = linear_point(TYRE, 0.5, 2000.0)
    assert not point.ok and "minimum speed" in point.reason
    with pytest.raises(OperatingPointError):
        linear_point(TYRE, 151.0, 2000.0)


def test_cli_sweep_with_an_absurd_load_is_a_one_line_error(tmp_path):
    """castor sweep --set F_load=1e300 --set tyre=1 wrote ok=True with omega_s = 7.4e148."""
    proc = subprocess.run([str(CASTOR), "sweep", "--param", "sigma", "--values", "30", "--speeds", "10,20",
                           "--set", "F_load=1e300", "--set", "tyre=1", "--out", str(tmp_path / "s.csv"), "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == ("castor: error: operating point 'F_load' = 1e+300 is invalid: allowed "
                                   "-1e+07 <= F_load <= 1e+07 N")


def test_saturated_tyre_linearizes_exactly_as_the_linear_one():
    """Both characteristics have slope 1 at alpha = 0, so the Hopf speed of Somieski's gear
    (k = 20 N m s/rad) with a saturating tyre is the linear tyre's. A central difference on the
    saturated kernel erred by 8e-8 at alpha_sat = 0.01 and 9e-5 at 3e-4 (the cubic term of g), and
    found no Hopf point at all at 1e-6 (the step saturates); the Hopf root itself is found to 1e-12."""
    from castor.analysis.limit_cycles import hopf_point
    from castor.analysis.nose_gear import somieski_load, somieski_parameters
    p = somieski_parameters(sigma=20.0)
    F = somieski_load(p)
    linear = hopf_point(p, "v", 5.0, 80.0, F_load=F)
    assert 27.0 < linear.value < 28.0
    for alpha_sat in (0.05, 0.01, 3e-4, 1e-6):
        saturated = hopf_point(p.replace(alpha_sat=alpha_sat), "v", 5.0, 80.0, F_load=F)
        assert saturated.value == pytest.approx(linear.value, rel=1e-10, abs=0), alpha_sat
        assert saturated.omega == pytest.approx(linear.omega, rel=1e-10, abs=0), alpha_sat


def test_simulation_with_the_tyre_below_its_minimum_speed_warns_at_the_callers_line():
    from castor.spec.inputs import Steps
    for v in (0.5, Steps(20.0, {0.005: 0.2}), lambda t: 20.0 - 2000.0 * t):
        with pytest.warns(LowSpeedWarning, match="below its model's minimum speed 1 m/s") as record:
            castor.simulate(TYRE, v=v, t_end=0.01, F_load=2000.0)
        assert record[0].filename == __file__
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        castor.simulate(TYRE, v=20.0, t_end=0.01, F_load=2000.0)      # rolling: no warning
        castor.simulate(castor.Parameters(), v=0.0, t_end=0.01)       # the rigid wheel has no such limit


def test_a_pulling_normal_force_is_refused_with_the_tyre_and_announced_on_the_rigid_wheel():
    """castor.simulate applies the contact condition as the linearization does: with the elastic tyre a
    pulling F_N (weight + F_load < 0) would reverse the side force C_F_alpha F_N f(alpha), so a load that
    reaches it, at the start or by a later step, is refused by name before any work; the rigid wheel's
    bilateral contact runs on and warns once, at the caller's line, from the first output time at which
    the model's own contact_ok is false (the FMUs log the same event)."""
    from castor.spec.inputs import Steps
    from castor.physics.operating_point import LiftOffWarning
    weight = normal_force(TYRE, 0.0)
    for load in (-2.0 * weight, Steps(0.0, {0.005: -2.0 * weight})):
        with pytest.raises(OperatingPointError, match="'F_load'.*would pull"):
            castor.simulate(TYRE, v=20.0, t_end=0.01, F_load=load)
    rigid = castor.Parameters()
    with pytest.warns(LiftOffWarning, match=r"at 5 of 11 output times, first at t = 0.006 s") as record:
        r = castor.simulate(rigid, t_end=0.01, dt_out=1e-3, F_load=Steps(0.0, {0.0055: -2.0 * weight}))
    assert len(record) == 1 and record[0].filename == __file__
    assert r["F_normal"][-1] < 0 and not r["contact_ok"][-1] and r["contact_ok"][:6].all()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        castor.simulate(TYRE, v=20.0, t_end=0.01, F_load=-0.5 * normal_force(TYRE, 0.0))   # still pushing
