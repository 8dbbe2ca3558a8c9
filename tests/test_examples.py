"""Every example runs, writes its files and shows what it claims."""

import re
import sys

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from helpers import REPO

sys.path.insert(0, str(REPO / "examples"))

import fig4_response  # noqa: E402
import paper_figures  # noqa: E402
import stability_map  # noqa: E402
import nose_gear_tyre  # noqa: E402
import nonlinear_shimmy  # noqa: E402
import twin_castor  # noqa: E402
import vehicle_cosim  # noqa: E402
import taxi_turn  # noqa: E402

# each example runs whole (co-simulations, continuation): slow
pytestmark = [pytest.mark.slow]


def test_fig4_response(castor_fmu, tmp_path):
    f = fig4_response.main(tmp_path, fmu=castor_fmu)
    assert f["omega_s_fit"] == pytest.approx(f["omega_s_eig"], rel=1e-3)
    assert f["zeta_fit"] == pytest.approx(f["zeta_eig"], abs=1e-3)
    assert 0.005 < f["amplitude_max"] < 0.02                       # the paper's ~0.01 rad
    assert f["residual_contact_max"] < 1e-9 and f["residual_slip_max"] < 1e-9
    assert (tmp_path / "fig4.png").exists() and (tmp_path / "fig5.png").exists()


def test_paper_figures(tmp_path):
    results = paper_figures.main(tmp_path, figures=(6, 13), speeds=np.linspace(0, 40, 9))
    assert set(results) == {6, 13}
    assert all((tmp_path / f"fig{n}.{ext}").exists() for n in (6, 13) for ext in ("csv", "json", "png"))
    assert len(results[6].rows) == 27


def test_stability_map_critical_damping_bracketed_by_the_map(tmp_path):
    r = stability_map.main(tmp_path, speeds=np.array([5.0, 15.0, 30.0]), sigmas=np.linspace(0, 100, 21))
    for i, s_crit in enumerate(r["critical"]):
        zeta = r["zeta"][i]
        below = r["sigmas"] < s_crit
        assert np.all(zeta[~below] > 0) and (not below.any() or zeta[below][-1] < 0)
    assert (tmp_path / "stability_map.png").exists()


def test_twin_castor_instances_independent_and_forces_add(castor_fmu, tmp_path):
    f = twin_castor.main(tmp_path, fmu=castor_fmu)["figures"]
    assert f["independence_max_ddelta"] < 1e-12
    assert f["sum_vs_twice_support_only"] < 0.02      # superposition, to the steer nonlinearity
    assert f["total_F_A_y_max"] < 0.2 * f["single_wheel_F_A_y_max"]


def test_vehicle_cosim_converges_at_first_order(castor_fmu, chassis_fmu, tmp_path):
    assert validate_fmu(str(chassis_fmu)) == []
    f = vehicle_cosim.main(tmp_path, fmu=castor_fmu, chassis=chassis_fmu, steps=(4e-3, 2e-3, 1e-3))
    for scheme in ("jacobi", "gauss-seidel"):
        errors = f["errors"][scheme]
        assert all(a > b for a, b in zip(errors, errors[1:])), errors
        # zero-order-hold coupling: first order
        assert all(0.75 < order < 1.35 for order in f["orders"][scheme]), f["orders"][scheme]
    assert all(g <= j for g, j in zip(f["errors"]["gauss-seidel"], f["errors"]["jacobi"]))
    assert f["ssp_error"] < 0.05
    assert (tmp_path / "nose_gear.ssp").exists()


def test_nose_gear_tyre_boundary_limit_cycle_and_map(tmp_path):
    """Somieski's boundary agrees between the models, the saturated run settles on a bounded cycle
    after the linear one diverged, and the tyre's map brackets its root-found critical damping."""
    r = nose_gear_tyre.main(tmp_path, boundary_speeds=np.array([20.0, 40.0, 80.0]),
                            map_speeds=np.array([10.0, 30.0]), map_sigmas=np.linspace(0.0, 100.0, 11))
    f = r["figures"]
    assert f["gear_worst_rel_diff"] < 1e-6
    assert 0.5 < f["linear_diverged_at_s"] < 3.0 and 0.01 < f["limit_cycle_amplitude"] < 0.3
    sigmas = np.linspace(0.0, 100.0, 11)
    for j, k in enumerate(r["critical_tyre"]):
        assert 0 < k < 100
        below, above = sigmas[sigmas < k].max(), sigmas[sigmas > k].min()
        assert r["zeta"][j][list(sigmas).index(below)] < 0 < r["zeta"][j][list(sigmas).index(above)]
    for name in ("nose_gear_boundary.png", "nose_gear_limit_cycle.png", "tyre_stability_map.png",
                 "tyre_stability_map.csv"):
        assert (tmp_path / name).exists(), name


def test_nonlinear_shimmy_fold_and_hysteresis(castor_fmu, tmp_path, capsys):
    """The diagram has one fold; the Castor.fmu sweeps disagree (hysteresis) above it and agree
    (both at rest) below it; the down sweep's amplitude lies on the stable branch within 3 %. Its
    progress goes to stderr (it printed nothing for a minute), its summary alone to stdout."""
    r = nonlinear_shimmy.main(tmp_path, speeds=np.array([20.0, 40.0, 60.0]), duration=2.0, fmu=castor_fmu,
                              n_points=40)
    out, err = capsys.readouterr()
    assert re.search(r"limit cycles: [^|]*\|[^|]*\| *\d+/43 ", err), err
    assert re.search(r"brute force: 100%[^|]*\|[^|]*\| 6/6 ", err), err
    assert "limit cycles" not in out and out.splitlines()[-5].startswith("fold_speed "), out
    f = r["figures"]
    assert 25.0 < f["fold_speed"] < 40.0
    assert f["hysteresis_from"] == 40.0 and f["hysteresis_to"] == 60.0
    d = r["diagram"]
    stable = sorted((q.value, q.amplitude) for q in d.points if q.stable)
    for q in d.brute_force:
        if q.kind == "brute-force-down" and q.value >= 40.0:
            assert q.amplitude == pytest.approx(np.interp(q.value, *zip(*stable)), rel=0.03)
    assert (tmp_path / "nonlinear_shimmy.png").exists() and (tmp_path / "nonlinear_shimmy.csv").exists()


def test_taxi_turn_ssps_runs_and_error_table(castor_fmu, vehicle_fmu, tmp_path):
    """The three SSPs run (loop master, 1 ms) over the first 1.5 s; the nose wheel's steer oscillation
    dies out at 4 m/s and grows at 6.5 m/s (late amplitude 3 times the stable one's at least); on the
    stable S-turn's start the loop master converges at second order (within 0.15), Jacobi and
    Gauss-Seidel at first, and at 1 ms the loop master is >= 100 times closer to the monolithic
    reference than Jacobi."""
    r = taxi_turn.main(tmp_path, fmu=castor_fmu, vehicle=vehicle_fmu, steps=(4e-3, 2e-3, 1e-3), stop_time=1.5)
    f = r["figures"]
    assert all(abs(o - 2.0) < 0.15 for o in f["loop_orders"]), f["loop_orders"]
    assert all(abs(o - 1.0) < 0.15 for o in f["jacobi_orders"] + f["gauss_seidel_orders"])
    assert f["loop_over_jacobi_at_1ms"] >= 100.0
    assert f["shimmy_late_oscillation"] > 3.0 * f["stable_late_oscillation"]
    assert 0.01 < f["trolley_delta_max"] < 0.5
    for name in ("nose_gear_stable.ssp", "nose_gear_shimmy.ssp", "trolley.ssp", "taxi_turn_runs.png",
                 "taxi_turn_errors.png", "taxi_turn_errors.md", "taxi_turn_errors.csv"):
        assert (tmp_path / name).exists(), name
