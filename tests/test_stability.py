"""Stability analysis: FMU fit vs linearization, the paper's trends, sweeps, roots."""

import numpy as np
import pytest

import castor
from castor import Parameters
from castor.analysis.figures import figure_spec
from castor.analysis.stability import critical_speeds, minimal_damping
from castor.analysis.sweep import sweep


@pytest.mark.slow
def test_fig6_fmu_fit_agrees_with_linearization(castor_fmu):
    spec = figure_spec(6)
    speeds = [5.0, 10.0, 20.0, 40.0]
    curves = spec.curves[1:]                    # sigma 30 and 60 (sigma 0 diverges: refused)
    fit = sweep(parameter="sigma", values=spec.values[1:], speeds=speeds, method="fit", curves=curves,
                fmu_path=castor_fmu)
    eig = sweep(parameter="sigma", values=spec.values[1:], speeds=speeds, method="eig", curves=curves)
    for f, e in zip(fit.rows, eig.rows):
        assert (f.v, f.value) == (e.v, e.value)
        assert f.ok and e.ok, (f.reason, e.reason)
        assert f.omega_s == pytest.approx(e.omega_s, rel=0.01)
        assert f.zeta == pytest.approx(e.zeta, abs=0.005)


def zetas(number, speeds):
    spec = figure_spec(number)
    return np.array([[castor.dominant_mode(p, v).zeta for v in speeds] for p in spec.curves])


def omegas(number, speeds):
    spec = figure_spec(number)
    return np.array([[castor.dominant_mode(p, v).omega_s for v in speeds] for p in spec.curves])


V_ALL = np.arange(5.0, 41.0, 5.0)
V_HIGH = np.array([20.0, 30.0, 40.0])


def test_trend_fig6_undamped_always_unstable_damped_dips_then_recovers():
    z = zetas(6, np.arange(1.0, 41.0))
    assert np.all(z[0] < 0)
    for curve in z[1:]:
        k = int(np.argmin(curve))
        assert 0 < k < len(curve) - 1 and curve[0] > curve[k] < curve[-1]


def test_trend_fig7_stiffer_camber_raises_frequency_and_lowers_stability():
    assert np.all(np.diff(omegas(7, V_ALL), axis=0) > 0)
    assert np.all(np.diff(zetas(7, V_HIGH), axis=0) < 0)


def test_trend_fig8_larger_wheel_spin_inertia_stabilizes():
    z = zetas(8, V_HIGH)
    assert np.all(np.diff(z[:3], axis=0) > 0)          # the paper's three curves, as published
    assert np.all(z[3] > z[1])                         # the physical variant of 0.70 also beats 0.31


def test_trend_fig9_larger_arm_yaw_inertia_destabilizes():
    assert np.all(np.diff(zetas(9, V_ALL), axis=0) < 0)


def test_trend_fig10_lower_arm_centre_of_mass_stabilizes():
    # values -0.25, -0.52, -0.75: lower (more negative) z_G0 along the rows
    assert np.all(np.diff(zetas(10, V_HIGH), axis=0) > 0)


def test_trend_fig11_rake_at_fixed_trail_mostly_destabilizes():
    tilted = zetas(11, V_ALL)[:2]               # sigma 30, 60 at rake 0.47
    upright = zetas(6, V_ALL)[1:]               # sigma 30, 60 at rake 0
    assert np.all(tilted < upright)


def test_trend_fig12_constant_offset_rake_destabilizes_at_speed_stabilizes_slowly():
    assert np.all(np.diff(zetas(12, np.array([35.0, 40.0])), axis=0) < 0)
    assert np.all(np.diff(zetas(12, np.array([1.0, 3.0, 5.0])), axis=0) > 0)


def test_trend_fig13_constant_trail_rake_destabilizes():
    assert np.all(np.diff(zetas(13, V_ALL), axis=0) < 0)


@pytest.mark.slow
def test_sweep_identical_serial_pool_and_dask(castor_fmu):
    distributed = pytest.importorskip("distributed")
    kwargs = dict(parameter="sigma", values=[30.0, 60.0], speeds=[10.0, 25.0, 40.0], method="fit",
                  fmu_path=castor_fmu)
    serial = sweep(workers=1, **kwargs)
    pool = sweep(workers=2, **kwargs)
    in_process = dict(kwargs, fmu_path=None)            # the fit's runs in process (castor.analysis.fit_runs)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = sweep(scheduler=cluster.scheduler_address, **kwargs)
        dask_in_process = sweep(scheduler=cluster.scheduler_address, **in_process)
    assert serial.rows == pool.rows == dask.rows       # the same FMU runs: bit-identical results
    assert sweep(workers=1, **in_process).rows == dask_in_process.rows == serial.rows   # and the FMU's, in process
    assert all(r.ok for r in serial.rows)
    assert "process pool" in pool.metadata["execution"] and "dask" in dask.metadata["execution"]


def test_critical_speeds_lie_inside_the_grid_sign_change():
    p = Parameters()                             # sigma 30: unstable between ~6 and ~30 m/s
    grid = np.linspace(0.5, 40.0, 41)
    roots = critical_speeds(p, 0.5, 40.0, 41)
    assert [r.becomes_unstable for r in roots] == [True, False]
    z = np.array([castor.dominant_mode(p, v).zeta for v in grid])
    for root in roots:
        k = np.searchsorted(grid, root.v)
        assert z[k - 1] * z[k] < 0                # the bracketing grid interval
        assert abs(root.zeta) < 1e-6


def test_results_print_plain_numbers_and_no_negative_zero():
    """The result records hold Python numbers: their reprs read back (no np.True_, no np.float64(...)),
    and a root on the imaginary axis has zeta 0.0, not -0.0 (-Re(s)/|s| of Re(s) = 0.0)."""
    from castor.analysis.fit import FitResult, fit_damped_sine
    from castor.analysis.stability import CriticalSpeed, StabilityPoint, linear_point
    from castor.physics.linearization import Mode
    p = Parameters()
    roots = critical_speeds(p, 0.5, 40.0, 41)
    r = castor.simulate(p, v=40.0, t_end=0.5)
    records = [roots, castor.dominant_mode(p, 40.0), linear_point(p, 20.0),
               fit_damped_sine(r.t, r["delta"], window=(0.1, 0.5))]
    names = {"CriticalSpeed": CriticalSpeed, "Mode": Mode, "StabilityPoint": StabilityPoint, "FitResult": FitResult}
    for record in records:
        assert "np." not in repr(record), repr(record)
        assert eval(repr(record), names) == record          # our own repr, read back
    on_axis = Mode.from_eigenvalue(np.complex128(0.0 + 3.0j))
    assert repr(on_axis.zeta) == "0.0" and repr(CriticalSpeed(5.0, np.True_, -0.0).zeta) == "0.0"


def test_minimal_damping_is_the_stability_boundary():
    p = Parameters()
    s = minimal_damping(p, 20.0)
    assert 30.0 < s < 60.0                       # sigma 30 is unstable at 20 m/s, 60 stable
    def max_re(sigma):
        return castor.eigenvalues(p.replace(sigma=sigma), 20.0).real.max()
    assert abs(max_re(s)) < 1e-6 and max_re(0.99 * s) > 0 > max_re(1.01 * s)
