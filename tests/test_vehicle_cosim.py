"""Vehicle.fmu, the vehicle SSPs and the masters that co-simulate them (docs/cosimulation.md)."""

from __future__ import annotations

import math
import pathlib
import re
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from castor.cosim.masters import CouplingError, cosimulate_vehicle, simulate_ssp_consistent
from castor.host.runner import CastorFMU, FmuError
from castor.spec.errors import IntegrationError
from castor.cosim.systems import (SYSTEMS, TROLLEY, VehicleSystem, monolithic, read_vehicle_ssp,
                                       write_vehicle_ssp)
from castor.vehicle import VehicleParameters

# co-simulations of the vehicle SSPs: slow
pytestmark = [pytest.mark.slow]

CASTOR = pathlib.Path(sys.executable).with_name("castor")


@pytest.fixture(scope="module")
def ssps(castor_fmu, vehicle_fmu, tmp_path_factory):
    folder = tmp_path_factory.mktemp("ssp")
    return {name: write_vehicle_ssp(folder / f"{name}.ssp", system, castor_fmu, vehicle_fmu)
            for name, system in SYSTEMS.items()}


# ---------------------------------------------------------------- Vehicle.fmu
def _steady_turn(p: VehicleParameters, M: float) -> tuple[float, float, float]:
    """(u, w, r) of the vehicle turning steadily under the yaw moment M, no castor forces: closed form.
    Yaw balance M + x_main F = 0 gives the main gear's force F; the lateral balance m r u = F the yaw
    rate; the tyre F = -C (w + r x_main) / u the lateral velocity; the governor k (v_0 - u) + m r w = 0
    the speed (a fixed point, contracting by m r w / (k u) ~ 1e-3)."""
    F = -M / p.x_main
    u = p.v_0
    for _ in range(50):
        r = F / (p.m_vehicle * u)
        w = -F / p.C_main * u - r * p.x_main
        u = p.v_0 + p.m_vehicle * r * w / p.k_speed
    return u, w, r


def test_vehicle_fmu_reaches_the_closed_form_steady_turn(vehicle_fmu):
    """Under a constant yaw moment and no castor, the FMU's state after 10 s (its slowest mode decays
    at ~3 1/s with this yaw inertia) is the closed-form steady turn to 1e-9 relative, and a saved FMU
    state replays bit for bit."""
    assert validate_fmu(str(vehicle_fmu)) == []
    p = VehicleParameters(v_0=4.0, k_speed=2e4, I_vehicle=2000.0)
    u, w, r = _steady_turn(p, 3000.0)
    with CastorFMU(vehicle_fmu, "vehicle") as fmu:
        fmu.initialize({"v_0": 4.0, "k_speed": 2e4, "I_vehicle": 2000.0}, {"M_brake": 3000.0})
        for _ in range(200):
            fmu.step(0.05)
        state, t = fmu.get_state(), fmu.time
        out = fmu.get(("u", "w", "r", "rd", "ay_1", "v_1", "F_load_1"))
        assert out["u"] == pytest.approx(u, rel=1e-9) and out["w"] == pytest.approx(w, rel=1e-9)
        assert out["r"] == pytest.approx(r, rel=1e-9) and abs(out["rd"]) < 1e-9
        # the nose (4 m ahead, on the axis) in the steady turn: lateral acceleration r u (centripetal of
        # the centre of mass, the body's own rotation adds -r^2 y_mount = 0), forward speed u
        assert out["ay_1"] == pytest.approx(r * u, rel=1e-8) and out["v_1"] == pytest.approx(u, rel=1e-12)
        assert out["F_load_1"] == pytest.approx(5000 * 9.81 * 0.5 / 4.5, rel=1e-12)
        fmu.step(0.05, {"Fy_1": 500.0, "dFy_1": 1e3})
        first = fmu.get(("X", "Y", "psi", "rd", "ay_1"))
        fmu.set_state(state, t)
        fmu.step(0.05, {"Fy_1": 500.0, "dFy_1": 1e3})
        assert fmu.get(("X", "Y", "psi", "rd", "ay_1")) == first
        fmu.free_state(state)


def test_vehicle_fmu_refuses_bad_parameters_naming_them(vehicle_fmu):
    with CastorFMU(vehicle_fmu, "vehicle") as fmu:
        with pytest.raises(FmuError, match=r"m_vehicle.*-5.0 is invalid: allowed >= 0.001"):
            fmu.initialize({"m_vehicle": -5.0}, {})
        with pytest.raises(FmuError, match=r"n_castors.*allowed 1 or 2"):
            fmu.initialize({"n_castors": 3}, {})
    with pytest.raises(ValueError, match=r"x_main.*behind the castors' mounts"):
        VehicleParameters(x_main=5.0)
    with pytest.raises(ValueError, match=r"castor 1: unknown parameter 'sigmaa'"):
        VehicleSystem("bad", castors=({"sigmaa": 3.0},))


# ---------------------------------------------------------------- the SSPs
def test_the_ssps_carry_the_fixed_step_annotation_and_run_in_fmpy(ssps):
    """Each SSP: OMSimulator's FixedStepMaster with the system's step, a DefaultExperiment, the bindings;
    fmpy.ssp's own simulate_ssp runs it as it is (from zero connectors); fmpy.ssp's machinery started
    from consistent connections (simulate_ssp_consistent) is the Jacobi master of castor.cosim.masters, two
    implementations of one algorithm: equal to 1e-12 rad."""
    from fmpy.ssp.simulation import simulate_ssp
    for name, ssp in ssps.items():
        system = SYSTEMS[name]
        text = zipfile.ZipFile(ssp).read("SystemStructure.ssd").decode()
        assert re.search(rf'<oms:FixedStepMaster [^>]*stepSize="{system.step_size:.6f}"', text), name
        assert f'stopTime="{system.stop_time!r}"' in text
        assert '<ssv:Parameter name="delta_dot_0">' in text
        rows = simulate_ssp(str(ssp), stop_time=0.02, step_size=1e-3)
        assert len(rows) == 20 and np.all(np.isfinite(rows["vehicle.psi"]))
        read = read_vehicle_ssp(ssp)
        assert read.system.castors == system.castors and read.step_size == system.step_size
        read.close()
    s = simulate_ssp_consistent(ssps["NoseGearStable"], stop_time=0.3, step_size=1e-3)
    r = cosimulate_vehicle(ssps["NoseGearStable"], 1e-3, 0.3, "jacobi")
    np.testing.assert_allclose(s["castor.delta"], r.castors[0]["delta"][1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s["vehicle.psi"], r.vehicle["psi"][1:], rtol=0, atol=1e-12)


# ---------------------------------------------------------------- the masters
def test_the_loop_master_solves_the_loop_and_converges_at_second_order(ssps):
    """The trolley (two castors, the tighter loop) over 0.6 s at H = 4, 2, 1 ms against the monolithic
    reference: the loop master's error falls 4-fold per halving (order 2 within 0.15), Jacobi's and
    Gauss-Seidel's 2-fold (order 1 within 0.15), the loop master is more than 50 times closer than
    Jacobi at 1 ms (79 times over this start of the S-turn, measured; the whole S-turn's table in
    docs/cosimulation.md is the goal's), and it converges in every step within a few passes."""
    steps, stop = (4e-3, 2e-3, 1e-3), 0.6
    ref = monolithic(TROLLEY, np.linspace(0.0, stop, int(round(stop / 1e-3)) + 1))
    errors = {}
    for master in ("jacobi", "gauss-seidel", "one-pass", "loop"):
        errors[master] = []
        for h in steps:
            r = cosimulate_vehicle(ssps["Trolley"], h, stop, master)
            k = int(round(h / 1e-3))
            errors[master].append(max(np.abs(c["delta"] - rc["delta"][::k]).max()
                                      for c, rc in zip(r.castors, ref.castors)))
            # the trolley's loop gain (added mass of 2 x 0.9 kg of castor on 150 kg, and its yaw): 0.0147
            assert 0.005 < r.loop_gain_at_start < 0.02, r.loop_gain_at_start
            if master == "loop":
                # Newton: the first step measures the Jacobian (5 passes), Broyden keeps it after
                assert r.unconverged == 0 and r.iterations.max() <= 8
                assert r.do_steps["vehicle"] == r.do_steps["castor_1"] == int(r.iterations.sum())
            else:
                assert r.total_do_steps == 3 * int(round(stop / h))
    orders = {m: [math.log2(a / b) for a, b in zip(e, e[1:])] for m, e in errors.items()}
    print(errors, orders)
    assert all(abs(o - 2.0) < 0.15 for o in orders["loop"] + orders["one-pass"]), orders
    # the iteration adds little at a loop gain of 0.015: one pass leaves a residual of that order times the
    # extrapolation's O(H^3) guess error, so its error is the loop master's within 10 %
    np.testing.assert_allclose(errors["one-pass"], errors["loop"], rtol=0.1)
    assert all(abs(o - 1.0) < 0.15 for o in orders["jacobi"] + orders["gauss-seidel"]), orders
    assert errors["jacobi"][-1] > 50 * errors["loop"][-1]


# a 1.5 kg trolley on the trolley's castors (2 x 0.9 kg): the castors' added mass outweighs the vehicle
LIGHT_TROLLEY = VehicleSystem("LightTrolley", dict(TROLLEY.vehicle, m_vehicle=1.5, I_vehicle=0.4), TROLLEY.castors,
                              stop_time=0.7, step_size=1e-3)


def test_newton_solves_a_loop_that_fixed_point_iteration_cannot(castor_fmu, vehicle_fmu, tmp_path):
    """The 1.5 kg trolley: its loop gain (the spectral radius of the coupling map's Jacobian, measured by
    finite differences) is above 1 (1.33 at t = 0). Fixed-point iteration diverges in the first step with
    motion (the S-turn from 0.3 s), and Jacobi fails: both name the measured loop gain. Newton converges in
    every step, at second order against the monolithic reference (which solves the loop exactly): the
    trapezoidal coupling's error is O(H^2), its next term O(H^3), so over H = 4 to 1 ms the observed order
    shifts by less than 0.1 (measured 2.00, 2.00); the castors' integrators (rtol 1e-9) lie 300 times
    below the smallest error."""
    ssp = write_vehicle_ssp(tmp_path / "light.ssp", LIGHT_TROLLEY, castor_fmu, vehicle_fmu)
    with pytest.raises(CouplingError, match=r"the loop \(fixed-point\) master failed at t = 0\.3\d* s: the "
                       r"fixed-point iteration diverges .* loop gain .* is 1\.\d+ >= 1") as fixed:
        cosimulate_vehicle(ssp, 1e-3, None, "loop", iteration="fixed-point")
    assert 1.2 < fixed.value.loop_gain < 2.0
    with pytest.raises(CouplingError, match=r"the jacobi master failed at t = .* loop gain .* measured at t = 0\) "
                       r"is 1\.33 >= 1"):
        cosimulate_vehicle(ssp, 1e-3, None, "jacobi")
    stop = LIGHT_TROLLEY.stop_time
    ref = monolithic(LIGHT_TROLLEY, np.linspace(0.0, stop, int(round(stop / 1e-3)) + 1))
    errors = []
    for h in (4e-3, 2e-3, 1e-3):
        r = cosimulate_vehicle(ssp, h, None, "loop", iteration="newton")
        assert r.unconverged == 0 and 1.2 < r.loop_gain < 2.0, (r.unconverged, r.loop_gain)
        k = int(round(h / 1e-3))
        errors.append(max(np.abs(c["delta"] - rc["delta"][::k]).max() for c, rc in zip(r.castors, ref.castors)))
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(abs(o - 2.0) < 0.1 for o in orders), (errors, orders)


def test_the_monolithic_reference_refuses_to_leave_the_models_range(castor_fmu, vehicle_fmu, tmp_path):
    """The elastic-tyre nose gear at 6 m/s through a 3 s S-turn diverges (|delta| reached 35.7 rad in the
    reference before it checked the range): the reference stops where the castor FMU refuses (its
    integrator's range event, castor.spec.schema.MAX_ANGLE), within a communication step."""
    system = VehicleSystem("T", dict(SYSTEMS["NoseGearStable"].vehicle, v_0=6.0, T_turn=3.0),
                           ({"delta_dot_0": 0.2, "tyre": 1},), stop_time=2.0)
    with pytest.raises(IntegrationError, match=r"the monolithic reference of T: castor 1's delta = -?1\.3 rad at "
                       r"t = 1\.2\d* s left the model's range \(\|delta\| <= 1\.3 rad\): the castor diverged; "
                       r"it returns no values past it") as ref:
        monolithic(system, np.linspace(0.0, 2.0, 2001))
    t_ref = float(re.search(r"at t = ([0-9.]+) s", str(ref.value)).group(1))
    ssp = write_vehicle_ssp(tmp_path / "t.ssp", system, castor_fmu, vehicle_fmu)
    with pytest.raises(CouplingError, match=r"delta = .* left the model's range") as run:
        cosimulate_vehicle(ssp, 1e-3, None, "loop")
    assert abs(run.value.t - t_ref) <= 1e-3, (run.value.t, t_ref)


def test_bad_master_arguments_are_refused(ssps):
    with pytest.raises(ValueError, match="master 'newton' is invalid: allowed jacobi, gauss-seidel, one-pass, loop"):
        cosimulate_vehicle(ssps["NoseGearStable"], 1e-3, 0.01, "newton")
    with pytest.raises(ValueError, match="iteration 'secant' is invalid: allowed newton, fixed-point"):
        cosimulate_vehicle(ssps["NoseGearStable"], 1e-3, 0.01, "loop", iteration="secant")
    with pytest.raises(ValueError, match=r"step = 0.003 s is invalid for stop_time = 0.01 s"):
        cosimulate_vehicle(ssps["NoseGearStable"], 3e-3, 0.01, "loop")
    with pytest.raises(ValueError, match="max_iterations = 0 is invalid"):
        cosimulate_vehicle(ssps["NoseGearStable"], 1e-3, 0.01, "loop", max_iterations=0)


# ---------------------------------------------------------------- the castor FMU in a turn
def test_the_castor_fmus_trail_in_a_steady_turn(any_fmu):
    """Castor.fmu and CastorNative.fmu driven as a vehicle would (the heading advanced every step, the
    yaw rate and the centripetal acceleration held): after 8 s at 2 m/s on a 4 m circle the steer angle
    is the trailing geometry's, -asin(trail / R), to 1e-9 rad (tests/test_yawing_support.py)."""
    R, V, h = 4.0, 2.0, 5e-3
    with CastorFMU(any_fmu, "castor") as fmu:
        fmu.initialize({"delta_dot_0": 0.0}, {"v": V, "r_support": V / R, "ay_support": V * V / R})
        for i in range(int(round(8.0 / h))):
            fmu.step(h, {"psi_support": (V / R) * i * h})
        assert fmu.get(["delta"])["delta"] == pytest.approx(-math.asin(0.0874 / R), abs=1e-9)


# ---------------------------------------------------------------- the command line
def test_castor_cosim_writes_the_ssp_the_csv_and_the_plot(castor_fmu, vehicle_fmu, tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "castor.cli", *map(str, args)], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)

    ssp = tmp_path / "nose.ssp"
    done = cli("cosim", ssp, "--write-system", "NoseGearStable", "--fmu", castor_fmu, "--vehicle-fmu", vehicle_fmu)
    assert done.returncode == 0, done.stderr
    done = cli("cosim", ssp, "--master", "gauss-seidel", "--step", "2e-3", "--stop-time", "0.1", "--out",
               tmp_path / "run.csv", "--plot", tmp_path / "run.png")
    assert done.returncode == 0, done.stderr
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "vehicle.psi" in header and "castor.delta" in header
    assert len((tmp_path / "run.csv").read_text().splitlines()) == 52
    assert (tmp_path / "run.png").stat().st_size > 10_000
    bad = cli("cosim", ssp, "--master", "bogus", "--out", tmp_path / "x.csv")
    assert bad.returncode == 2
    assert "--master 'bogus' is invalid: allowed jacobi, gauss-seidel, one-pass, loop" in bad.stderr
    bad = cli("cosim", ssp, "--write-system", "Bicycle")
    assert bad.returncode == 2 and "allowed NoseGearStable, NoseGearShimmy, Trolley" in bad.stderr


def test_castor_cosim_checks_its_paths_before_the_run_and_shows_its_progress(ssps, tmp_path):
    """Through the installed script: a bad --plot is refused before the run (before: after the 8 s run,
    a traceback, the CSV already written); the run shows a bar of communication steps on stderr, and
    --quiet prints nothing there."""
    def cosim(*args):
        return subprocess.run([str(CASTOR), "cosim", str(ssps["NoseGearStable"]), *args], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)

    bad = cosim("--out", "run.csv", "--plot", "run.xyz")
    assert bad.returncode == 2 and len(bad.stderr.splitlines()) == 1, bad.stderr
    assert bad.stderr.startswith("castor: error: --plot run.xyz is invalid: allowed a .png"), bad.stderr
    assert list(tmp_path.iterdir()) == []
    done = cosim("--master", "jacobi", "--stop-time", "0.05", "--out", "run.csv")
    assert done.returncode == 0, done.stderr
    assert re.search(r"cosim: 100%.*\| 50/50 ", done.stderr), done.stderr
    quiet = cosim("--master", "jacobi", "--stop-time", "0.05", "--out", "quiet.csv", "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr
    assert (tmp_path / "quiet.csv").read_text() == (tmp_path / "run.csv").read_text()
