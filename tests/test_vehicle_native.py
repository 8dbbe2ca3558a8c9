"""VehicleNative.fmu: Vehicle.fmu's vehicle in C (castor/native/csrc/vehicle_*.c), and the shipped systems
with self-contained FMUs only (docs/cosimulation.md, section 1).

castor.vehicle's equations, which Vehicle.fmu (pythonfmu) runs, are the declared oracle of the C: the two
FMUs are compared on the same inputs. The C keeps the Python's order of operations term for term and
differs only in sin and cos (castor's own libm, the same bits on every platform, against the platform's
libm that Python calls, each within an ulp of the exact value): so the two agree to round-off, not bit
for bit (built against glibc's libm instead, they agree bit for bit; checked when the C was written).
"""

from __future__ import annotations

import ctypes
import math
import pathlib
import re
import shutil
import struct
import subprocess
import xml.etree.ElementTree as ET
import zipfile
import zlib

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from castor import vehicle
from castor.host.runner import CastorFMU, FmuError
from castor.native import vehicle_layout
from castor.native.library import CSRC
from helpers import REPO

# the run of 1.5 s below: differences of sin and cos by an ulp, carried by a stable vehicle (no growth
# beyond the few ulps of each output's scale that they start at); measured 7e-16
ROUND_OFF = 1e-13
HOSTILE_F64 = (math.nan, math.inf, -math.inf)


def _variables(fmu: pathlib.Path) -> list[tuple]:
    """(name, valueReference, causality, variability, initial, type, unit, min, max, start) of each variable."""
    root = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    rows = []
    for sv in root.find("ModelVariables"):
        typed = sv[0]
        rows.append((sv.get("name"), int(sv.get("valueReference")), sv.get("causality"), sv.get("variability"),
                     sv.get("initial"), typed.tag, typed.get("unit"), typed.get("min"), typed.get("max"),
                     typed.get("start")))
    return rows


def test_the_native_vehicle_declares_the_catalogue_and_validates(vehicle_native_fmu):
    """Every variable of castor.vehicle's catalogue at its position's value reference, with its unit, range
    and start (VehicleParameters' defaults); no execution tool, both platforms' binaries and the sources."""
    assert validate_fmu(str(vehicle_native_fmu)) == []
    rows = _variables(vehicle_native_fmu)
    assert [(r[0], r[1]) for r in rows] == [(n, i) for i, n in enumerate(vehicle.variable_names())]
    starts = vehicle_layout.start_values()
    for name, _vr, causality, _var, _initial, kind, unit, low, high, start in rows:
        expected_unit, lo, hi = vehicle.variable_table()[name]
        assert (unit or "1") == expected_unit or (unit is None and expected_unit == "1"), name
        assert (None if low is None else float(low)) == lo and (None if high is None else float(high)) == hi, name
        if causality in ("parameter", "input"):
            assert float(start) == starts[name], name
        assert kind == ("Integer" if name == "n_castors" else "Real"), name
    root = ET.fromstring(zipfile.ZipFile(vehicle_native_fmu).read("modelDescription.xml"))
    cosim = root.find("CoSimulation")
    assert cosim.get("modelIdentifier") == "VehicleNative" and cosim.get("needsExecutionTool") == "false"
    assert cosim.get("canGetAndSetFMUstate") == cosim.get("canSerializeFMUstate") == "true"
    me = root.find("ModelExchange")
    assert me.get("modelIdentifier") == "VehicleNative" and root.get("numberOfEventIndicators") == "0"
    # Model Exchange's states are the outputs X ... r, each with its der(...) (1-based indices)
    for name, _vr, *_ in rows:
        if name.startswith("der("):
            sv = [s for s in root.find("ModelVariables") if s.get("name") == name][0]
            assert rows[int(sv[0].get("derivative")) - 1][0] == name[4:-1], name
    names = set(zipfile.ZipFile(vehicle_native_fmu).namelist())
    assert {"binaries/linux64/VehicleNative.so", "sources/vehicle_model.c"} <= names
    assert {f"sources/{f.get('name')}" for f in cosim.find("SourceFiles")} <= names


@pytest.mark.slow
def test_the_native_vehicle_rebuilds_byte_for_byte(vehicle_native_fmu, tmp_path):
    """Another build in another folder gives the same bytes (the win64 DLL too when mingw-w64 is there):
    sorted members, fixed dates, a content-derived GUID, the model description from the same catalogue."""
    import hashlib
    import sys
    again = tmp_path / "elsewhere" / "VehicleNative.fmu"
    code = f"from castor.build.builder import build_vehicle_native_fmu; build_vehicle_native_fmu({str(again)!r})"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert hashlib.sha256(again.read_bytes()).digest() == hashlib.sha256(vehicle_native_fmu.read_bytes()).digest()
    if shutil.which("x86_64-w64-mingw32-gcc"):
        assert "binaries/win64/VehicleNative.dll" in zipfile.ZipFile(again).namelist()


def _drive(path: pathlib.Path, steps: int = 1500, h: float = 1e-3) -> np.ndarray:
    """The outputs of a run with the S-turn and random wrenches (with rates) and braking set every third
    step, and a save-and-replay of 100 steps in the middle that must repeat them bit for bit."""
    rng = np.random.default_rng(1)
    with CastorFMU(path, "vehicle") as fmu:
        outputs = [n for n, v in fmu.variables.items() if v.causality == "output"]
        before = fmu.get(outputs)           # before initialization: the initial state of the parameters
        fmu.initialize({"M_turn": 1.2e4, "t_turn": 0.1, "T_turn": 1.0, "v_0": 4.0}, {})
        rows = [list(before.values())]
        names = ["Fx_1", "Fy_1", "Mz_1", "dFx_1", "dFy_1", "dMz_1", "M_brake", "Fy_2", "dMz_2"]
        for k in range(steps):
            if k % 3 == 0:
                fmu.set(dict(zip(names, rng.normal(0.0, 200.0, len(names)))))
            if k == steps // 2:
                state, t0 = fmu.get_state(), fmu.time
                first = [list(fmu.get(outputs).values())]
                for _ in range(100):
                    fmu.step(h)
                    first.append(list(fmu.get(outputs).values()))
                fmu.set_state(state, t0)
                again = [list(fmu.get(outputs).values())]
                for _ in range(100):
                    fmu.step(h)
                    again.append(list(fmu.get(outputs).values()))
                assert first == again, "a restored state does not replay its steps bit for bit"
                fmu.set_state(state, t0)
                fmu.free_state(state)
            rows.append(list(fmu.get(outputs).values()))
            fmu.step(h)
        rows.append(list(fmu.get(outputs).values()))
    return np.array(rows)


@pytest.mark.slow
def test_the_native_vehicle_matches_vehicle_fmu_on_the_same_inputs(vehicle_fmu, vehicle_native_fmu):
    """1.5 s of an S-turn with random wrenches, rates and braking: every output of VehicleNative.fmu equals
    Vehicle.fmu's to ROUND_OFF of its scale (the module's docstring says why not bit for bit); each FMU
    replays a saved state bit for bit. The variables are the same (the model descriptions share one
    catalogue): the pythonfmu FMU's list, value references and ranges are the native one's, which adds the
    derivatives of Model Exchange after them."""
    oracle_variables = [r[:3] + r[5:] for r in _variables(vehicle_fmu)]
    assert oracle_variables == [r[:3] + r[5:] for r in _variables(vehicle_native_fmu)][:len(oracle_variables)]
    oracle, native = _drive(vehicle_fmu), _drive(vehicle_native_fmu)
    scale = np.abs(oracle).max(axis=0) + 1e-300
    worst = (np.abs(native - oracle) / scale).max()
    assert worst <= ROUND_OFF, f"VehicleNative.fmu differs from Vehicle.fmu by {worst:.3g} of an output's scale"
    assert np.array_equal(native[0], oracle[0]), "the outputs before initialization differ"


# ---------------------------------------------------------------- refusals
def test_bad_values_and_wrong_phases_are_refused_naming_the_cause(vehicle_native_fmu):
    """fmi2Error with one message naming the variable and its allowed range (the catalogue's text; the
    x_main rule's text is castor.vehicle's, as VehicleParameters raises it); calls in the wrong phase are
    refused with the phases they are allowed in; a step that leaves the model's range is a Discard, after
    which only a restored state or a reset goes on."""
    with CastorFMU(vehicle_native_fmu, "vehicle") as fmu:
        slave = fmu._slave
        with pytest.raises(FmuError, match=r"parameter 'm_vehicle' = -5.0 is invalid: allowed >= 0.001"):
            fmu.initialize({"m_vehicle": -5.0}, {})
        with pytest.raises(FmuError, match=r"parameter 'n_castors' = 3 is invalid: allowed 1 or 2"):
            fmu.initialize({"n_castors": 3}, {})
        with pytest.raises(ValueError) as python:
            vehicle.VehicleParameters(x_main=5.0)
        with pytest.raises(FmuError) as native:
            fmu.initialize({"x_main": 5.0}, {})
        assert str(python.value) in str(native.value), (python.value, native.value)
        for value in HOSTILE_F64:
            with pytest.raises(FmuError, match=r"input 'Fx_1' = (nan|inf|-inf) is invalid: allowed a finite number"):
                fmu.initialize({}, {"Fx_1": value})
        fmu.initialize({}, {})
        with pytest.raises(FmuError, match=r"parameter 'g' is fixed: it can be set only before initialization"):
            fmu.set({"g": 1.0})
        with pytest.raises(FmuError, match=r"variable 'X' is an output: it cannot be set"):
            fmu.set({"X": 1.0})
        with pytest.raises(FmuError, match=r"variable 'der\(u\)' is a derivative: it cannot be set"):
            fmu.set({"der(u)": 1.0})
        with pytest.raises(FmuError, match=r"valueReference 56 is not a variable of VehicleNative \(allowed 0 to 55\)"):
            fmu._call("fmi2GetReal", slave.getReal, [56])
        with pytest.raises(FmuError, match=r"step's start time = 0.5 s, but the model is at t = 0 s"):
            fmu._call("fmi2DoStep", slave.doStep, 0.5, 1e-3)
        with pytest.raises(FmuError, match=r"ending initialization is illegal in state 'stepping'"):
            fmu._call("fmi2ExitInitializationMode", slave.exitInitializationMode)
        state = fmu.get_state()
        with pytest.raises(FmuError, match=r"state left its range in the step from t = 0 s \(forward speed "
                                           r"-?[0-9.e+]+ m/s; allowed > 0\)") as discard:
            fmu.step(1e-3, {"F_thrust": -1e12})
        assert discard.value.status == 2                       # fmi2Discard
        with pytest.raises(FmuError, match=r"a step is illegal in state 'step failed' \(allowed in: stepping\)"):
            fmu.step(1e-3)
        fmu.set_state(state, 0.0)
        fmu.step(1e-3, {"F_thrust": 0.0})
        fmu.free_state(state)
        assert fmu.get(["u"])["u"] > 0


def _resign(blob: bytes) -> bytes:
    payload = blob[28:]
    return blob[:24] + struct.pack("<I", zlib.crc32(payload)) + payload


def test_mutated_state_records_are_refused_without_a_crash(vehicle_native_fmu):
    """A serialized state with one field made invalid and re-signed (so that the checks, not the checksum,
    refuse it), truncated, extended, of another magic or unsigned: fmi2DeSerializeFMUstate is fmi2Error
    naming why, and the instance goes on unchanged. Every other f64 value of a valid record, replaced by a
    hostile one and re-signed, is refused too (no field may be NaN or infinite)."""
    f64 = struct.Struct("<d")
    offsets = {"phase": 28, "start_time": 32}
    n_p, n_i = len(vehicle.PARAMETERS), len(vehicle.INPUTS)
    offsets["parameters"] = 40
    offsets["inputs"] = 40 + 8 * n_p
    offsets["time"] = offsets["inputs"] + 8 * n_i
    offsets["state"] = offsets["time"] + 8
    offsets["since"] = offsets["state"] + 8 * len(vehicle.STATE_NAMES)
    offsets["failed"] = offsets["since"] + 8
    assert offsets["failed"] + 1 == 28 + vehicle_layout.state_payload_size()
    u = offsets["state"] + 8 * vehicle.STATE_NAMES.index("u")

    def put(blob: bytes, at: int, data: bytes) -> bytes:
        return blob[:at] + data + blob[at + len(data):]

    p = {name: offsets["parameters"] + 8 * i for i, name in enumerate(vehicle.PARAMETERS)}
    with CastorFMU(vehicle_native_fmu, "vehicle") as fmu:
        fmu.initialize({}, {})
        fmu.step(1e-3, {"Fy_1": 100.0})
        fmu.step(1e-3)
        state = fmu.get_state()
        blob = fmu.serialize_state(state)
        assert len(blob) == vehicle_layout.state_payload_size() + 28
        cases = {"truncated": blob[:-1], "extended": blob + b"\0", "empty": b"", "magic": b"X" + blob[1:],
                 "checksum": put(blob, 24, b"\0\0\0\0"), "version": _resign(put(blob, 16, b"\1\0\0\0"))}
        crafted = {"phase 9": put(blob, 28, struct.pack("<i", 9)), "failed 2": put(blob, offsets["failed"], b"\2"),
                   "failed while stepping": put(blob, offsets["failed"], b"\1"),
                   "u = 0": put(blob, u, f64.pack(0.0)), "u < 0": put(blob, u, f64.pack(-1.0)),
                   "m_vehicle = 0": put(blob, p["m_vehicle"], f64.pack(0.0)),
                   "n_castors = 1.5": put(blob, p["n_castors"], f64.pack(1.5)),
                   "x_main ahead": put(blob, p["x_main"], f64.pack(10.0)),
                   "time before start": put(blob, offsets["time"], f64.pack(-1.0)),
                   "since < 0": put(blob, offsets["since"], f64.pack(-1e-3)),
                   "since > time": put(blob, offsets["since"], f64.pack(1.0)),
                   "outputs overflow": put(blob, u, f64.pack(1e308))}     # the governor's force: -inf
        for at in range(32, offsets["failed"], 8):
            for value in HOSTILE_F64:
                crafted[f"{value} at {at}"] = put(blob, at, f64.pack(value))
        cases.update({name: _resign(data) for name, data in crafted.items()})
        for name, data in cases.items():
            with pytest.raises(FmuError, match=r"the FMU state is refused: .* \(the instance is unchanged\)"):
                fmu._call("fmi2DeSerializeFMUstate", fmu.deserialize_state, data)
            assert fmu.serialize_state(fmu.get_state()) == blob, f"{name}: the instance changed"
        # the record as saved is taken back, and replays the step
        again = fmu.deserialize_state(blob)
        fmu.set_state(again, fmu.time)
        fmu.free_state(state)
        assert np.isfinite(fmu.get(["X", "rd"])["rd"])


# ---------------------------------------------------------------- the systems with native FMUs only
@pytest.fixture(scope="module")
def native_ssps(native_fmu, vehicle_native_fmu, tmp_path_factory) -> dict[str, pathlib.Path]:
    from castor.cosim.systems import SYSTEMS, write_vehicle_ssp
    folder = tmp_path_factory.mktemp("native_ssp")
    return {name: write_vehicle_ssp(folder / f"{name}.ssp", system, native_fmu, vehicle_native_fmu)
            for name, system in SYSTEMS.items()}


@pytest.mark.slow
def test_the_shipped_systems_with_native_fmus_match_the_pythonfmu_runs(native_ssps, castor_fmu, vehicle_fmu,
                                                                       tmp_path):
    """Each shipped system as an SSP of CastorNative.fmu and VehicleNative.fmu only: it holds those two FMUs,
    fmpy.ssp's simulate_ssp runs it, and castor.cosim.masters' masters (the shimmying nose gear's by the
    one-pass master, the loop master's interpolation; the others' by Jacobi; 0.5 s at twice the system's
    step: the S-turn begun) give the steer angles and the heading of the pythonfmu FMUs' SSP to 1e-12 of
    their scale (the castors are bit-identical, the vehicles agree to round-off: measured 4e-16)."""
    from fmpy.ssp.simulation import simulate_ssp

    from castor.cosim.masters import cosimulate_vehicle
    from castor.cosim.systems import SYSTEMS, write_vehicle_ssp
    for name, ssp in native_ssps.items():
        system = SYSTEMS[name]
        members = zipfile.ZipFile(ssp).namelist()
        assert sorted(m for m in members if m.endswith(".fmu")) == ["resources/CastorNative.fmu",
                                                                    "resources/VehicleNative.fmu"], members
        oracle_ssp = write_vehicle_ssp(tmp_path / f"{name}.ssp", system, castor_fmu, vehicle_fmu)
        master = "one-pass" if name == "NoseGearShimmy" else "jacobi"
        native = cosimulate_vehicle(ssp, 2 * system.step_size, 0.5, master)
        oracle = cosimulate_vehicle(oracle_ssp, 2 * system.step_size, 0.5, master)
        for c, o in zip(native.castors, oracle.castors):
            np.testing.assert_allclose(c["delta"], o["delta"], rtol=0, atol=1e-12 * np.abs(o["delta"]).max(),
                                       err_msg=name)
        np.testing.assert_allclose(native.vehicle["psi"], oracle.vehicle["psi"], rtol=0,
                                   atol=1e-12 * np.abs(oracle.vehicle["psi"]).max(), err_msg=name)
    rows = simulate_ssp(str(native_ssps["NoseGearStable"]), stop_time=0.02, step_size=1e-3)
    assert len(rows) == 20 and np.all(np.isfinite(rows["vehicle.psi"])) and np.all(np.isfinite(rows["castor.delta"]))


def _plan(ssp: pathlib.Path, where: pathlib.Path, step: float, steps: int) -> tuple[pathlib.Path, list[str]]:
    """The C host's plan of an SSP (tests/c/system_host.c): every FMU unzipped, every name a value reference;
    and the names of the recorded columns."""
    from castor.cosim.systems import read_vehicle_ssp
    system = read_vehicle_ssp(ssp)
    try:
        order = ["vehicle", *sorted(n for n in system.fmus if n != "vehicle")]
        lines, variables = [], {}
        for name in order:
            folder = where / name
            zipfile.ZipFile(system.fmus[name]).extractall(folder)
            root = ET.fromstring((folder / "modelDescription.xml").read_text())
            identifier = root.find("CoSimulation").get("modelIdentifier")
            variables[name] = {sv.get("name"): (int(sv.get("valueReference")), sv[0].tag)
                               for sv in root.find("ModelVariables")}
            lines.append(f"fmu {name} {folder / 'binaries' / 'linux64' / identifier}.so {root.get('guid')} "
                         f"{(folder / 'resources').as_uri()}")
        for name in order:
            for key, value in system.parameters[name].items():
                vr, kind = variables[name][key]
                lines.append(f"param {name} {'i' if kind == 'Integer' else 'r'} {vr} {float(value)!r}")
        # the vehicle's outputs to the castors first, then the castors' wrenches (the masters' order)
        links = sorted(system.links, key=lambda link: link[0] != "vehicle")
        lines += [f"link {a} {variables[a][b][0]} {c} {variables[c][d][0]}" for a, b, c, d in links]
        recorded = [("vehicle", "psi"), *((n, "delta") for n in order[1:])]
        lines += [f"record {n} {variables[n][v][0]}" for n, v in recorded]
        lines.append(f"run {step!r} {steps}")
    finally:
        system.close()
    plan = where / "plan.txt"
    plan.write_text("\n".join(lines) + "\n")
    return plan, [f"{n}.{v}" for n, v in recorded]


@pytest.fixture(scope="module")
def system_host(tmp_path_factory) -> pathlib.Path:
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    exe = tmp_path_factory.mktemp("system_host") / "system_host"
    proc = subprocess.run(["cc", "-std=c99", "-O1", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-I", str(CSRC),
                           "-o", str(exe), str(REPO / "tests" / "c" / "system_host.c"), "-ldl", "-lm"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


ENV = shutil.which("env") or "/usr/bin/env"


def _run_plan(host: pathlib.Path, plan: pathlib.Path, *wrapper: str) -> tuple[subprocess.CompletedProcess, np.ndarray]:
    proc = subprocess.run([ENV, "-i", *wrapper, str(host), str(plan)], capture_output=True, text=True, timeout=300)
    lines = proc.stdout.splitlines()
    assert proc.returncode == 0 and lines and lines[-1].startswith("end ok"), (proc.stdout[-500:], proc.stderr[-2000:])
    return proc, np.array([[float(x) for x in line.split()] for line in lines[:-1]])


@pytest.mark.slow
@pytest.mark.c_host
def test_the_trolley_runs_in_a_c_host_without_python_and_under_valgrind(system_host, native_ssps, tmp_path):
    """The Trolley's SSP (a vehicle and two castors, native FMUs only) in a plain C Jacobi master under env -i
    (no Python, no PATH): the steer angles and the heading equal castor.cosim.masters' Jacobi master's to
    1e-12 of their scale (the same FMU calls in the same order; the start's consistency test is the host's
    own); under valgrind memcheck, no error and nothing definitely lost over 50 steps."""
    from castor.cosim.masters import cosimulate_vehicle
    from castor.cosim.systems import TROLLEY
    h, steps = TROLLEY.step_size, 400
    plan, columns = _plan(native_ssps["Trolley"], tmp_path, h, steps)
    _, rows = _run_plan(system_host, plan)
    reference = cosimulate_vehicle(native_ssps["Trolley"], h, steps * h, "jacobi")
    expected = np.column_stack([reference.t, reference.vehicle["psi"], *(c["delta"] for c in reference.castors)])
    assert rows.shape == expected.shape and columns == ["vehicle.psi", "castor_1.delta", "castor_2.delta"]
    np.testing.assert_allclose(rows, expected, rtol=0, atol=1e-12 * np.abs(expected).max(axis=0).max())
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed (CI installs it with apt)")
    short, _ = _plan(native_ssps["Trolley"], tmp_path / "short", h, 50)
    proc, _ = _run_plan(system_host, short, valgrind, "--error-exitcode=97", "--leak-check=full",
                        "--show-leak-kinds=definite", "--errors-for-leak-kinds=definite")
    assert re.search(r"ERROR SUMMARY: 0 errors", proc.stderr), proc.stderr[-3000:]


# ---------------------------------------------------------------- Model Exchange
ME_START = {"M_turn": 1.2e4, "t_turn": 0.1, "T_turn": 1.0, "v_0": 4.0, "M_brake": 300.0, "Fy_1": 150.0,
            "dFy_1": 50.0, "Mz_2": -80.0}


def test_model_exchange_under_cvode_agrees_with_co_simulation(vehicle_native_fmu):
    """fmpy's CVode (rtol 1e-10) over VehicleNative.fmu's Model Exchange interface and its co-simulation
    interface (Runge-Kutta in substeps of 0.25 ms, within 1e-12 of the exact solution over 2 s: its error
    is h^4-small) on an S-turn with braking and wrenches, one ramping: the state and the yaw acceleration
    agree to 1e-6 of each one's scale (CVode's tolerance carried over 2 s; measured 4e-8)."""
    from fmpy import simulate_fmu
    names = ["X", "Y", "psi", "u", "w", "r", "rd", "ay_1"]
    common = dict(start_values=ME_START, stop_time=2.0, output=names, output_interval=0.01)
    me = simulate_fmu(str(vehicle_native_fmu), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                      **common)
    cs = simulate_fmu(str(vehicle_native_fmu), fmi_type="CoSimulation", step_size=1e-3, **common)
    assert len(me) == len(cs) == 201
    for name in names:
        np.testing.assert_allclose(me[name], cs[name], rtol=0, atol=1e-6 * np.abs(cs[name]).max(), err_msg=name)
    assert np.abs(cs["r"]).max() > 0.05           # the vehicle turned


def test_model_exchange_calls_are_refused_where_fmi_forbids_them(vehicle_native_fmu):
    """Model Exchange in fmpy's FMU2Model: the other interface's calls, states set in event mode, a NaN or a
    wrong number of states, a forward speed at 0 and a co-simulation state record are refused with
    fmi2Error and a message that names the cause; then the instance goes on, and its FMU state restores."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Model, FMU2Slave

    from castor.host.runner import _LOG_ROUTER
    md = read_model_description(str(vehicle_native_fmu))
    where = extract(str(vehicle_native_fmu))
    messages: list[str] = []
    instances = []

    def make(cls, name):
        f = cls(guid=md.guid, unzipDirectory=where, modelIdentifier="VehicleNative", instanceName=name)
        f.instantiate(callbacks=_LOG_ROUTER.register(name, messages), loggingOn=True)
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        instances.append((name, f))
        return f

    def refused(pattern: str, call, *args) -> None:
        messages.clear()
        with pytest.raises(FMICallException):
            call(*args)
        assert any(re.search(pattern, m) for m in messages), (pattern, messages)

    def array(values) -> ctypes.Array:
        return (ctypes.c_double * len(values))(*values)

    try:
        me, cs = make(FMU2Model, "vehicle_me"), make(FMU2Slave, "vehicle_cs")
        x = array([0.0, 0.0, 0.0, 4.0, 0.0, 0.0])
        out = array([0.0] * 6)
        for f, name, args, pattern in (
                (me, "fmi2DoStep", (ctypes.c_double(0.0), ctypes.c_double(1e-3), ctypes.c_int(1)),
                 r"fmi2DoStep: a call of co-simulation: this instance was instantiated for Model Exchange"),
                (cs, "fmi2SetTime", (ctypes.c_double(0.1),),
                 r"fmi2SetTime: a call of Model Exchange: this instance was instantiated for co-simulation")):
            messages.clear()
            function = getattr(f.dll, name)          # fmpy binds only the instance's own interface
            function.restype = ctypes.c_int
            status = function(ctypes.c_void_p(f.component), *args)
            assert status == 3 and any(re.search(pattern, m) for m in messages), messages
        refused(r"setting the continuous states is illegal in state 'event mode' \(allowed in: continuous-time",
                me.setContinuousStates, x, 6)
        me.newDiscreteStates()
        me.enterContinuousTimeMode()
        refused(r"state 'psi' = nan is invalid: allowed a finite number", me.setContinuousStates,
                array([0.0, 0.0, math.nan, 4.0, 0.0, 0.0]), 6)
        refused(r"5 continuous states is invalid: allowed 6", me.setContinuousStates, x, 5)
        me.setContinuousStates(array([0.0] * 6), 6)
        refused(r"the forward speed u = 0.0 m/s at t = 0 s is outside the model's range \(allowed > 0\)",
                me.getDerivatives, out, 6)
        refused(r"the vehicle's state left its range", me.completedIntegratorStep)
        me.setContinuousStates(x, 6)
        me.setTime(0.5)
        me.getDerivatives(out, 6)
        assert list(out)[:3] == [4.0, 0.0, 0.0]                 # dX/dt = u, heading along x
        refused(r"its phase 2 belongs to the other interface \(this instance is Model Exchange\)",
                me.deSerializeFMUstate, bytes(cs.serializeFMUstate(cs.getFMUstate())))
        state = me.getFMUstate()
        me.setContinuousStates(array([2.0 * a for a in x]), 6)
        me.setFMUstate(state)
        me.getContinuousStates(out, 6)
        assert list(out) == list(x)
    finally:
        for name, f in instances:
            f.terminate()
            f.freeInstance()
            _LOG_ROUTER.unregister(name)
        shutil.rmtree(where, ignore_errors=True)


@pytest.mark.slow
@pytest.mark.c_host
def test_model_exchange_in_a_c_host_without_python_and_under_valgrind(vehicle_native_fmu, tmp_path):
    """tests/c/me_host.c integrates VehicleNative.fmu's Model Exchange interface by its own Runge-Kutta at
    0.25 ms under env -i: its states equal the co-simulation interface's (the FMU's Runge-Kutta in
    substeps of 0.25 ms: the same scheme on the same grid) to 1e-12 of each state's scale; under valgrind
    memcheck, no error over 400 steps."""
    from fmpy import simulate_fmu
    exe = tmp_path / "me_host"
    proc = subprocess.run(["cc", "-std=c99", "-O1", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-I", str(CSRC),
                           "-o", str(exe), str(REPO / "tests" / "c" / "me_host.c"), "-ldl"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    folder = tmp_path / "fmu"
    zipfile.ZipFile(vehicle_native_fmu).extractall(folder)
    root = ET.fromstring((folder / "modelDescription.xml").read_text())
    vr = {sv.get("name"): sv.get("valueReference") for sv in root.find("ModelVariables")}
    settings = [f"{vr[name]}={value!r}" for name, value in ME_START.items()]
    library = str(folder / "binaries" / "linux64" / "VehicleNative.so")

    def run(steps: int, *wrapper: str) -> tuple[subprocess.CompletedProcess, np.ndarray]:
        proc = subprocess.run([ENV, "-i", *wrapper, str(exe), library, root.get("guid"), "6", "2.5e-4", str(steps),
                               "40", *settings], capture_output=True, text=True, timeout=300)
        lines = proc.stdout.splitlines()
        assert proc.returncode == 0 and lines and lines[-1].startswith("end ok"), (proc.stdout[-300:],
                                                                                   proc.stderr[-2000:])
        return proc, np.array([[float(x) for x in line.split()] for line in lines[:-1]])

    _, rows = run(8000)
    cs = simulate_fmu(str(vehicle_native_fmu), fmi_type="CoSimulation", start_values=ME_START, stop_time=2.0,
                      step_size=1e-2, output_interval=1e-2, output=list(vehicle.STATE_NAMES))
    expected = np.column_stack([cs["time"], *(cs[n] for n in vehicle.STATE_NAMES)])
    assert rows.shape == expected.shape == (201, 7)
    np.testing.assert_allclose(rows, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed (CI installs it with apt)")
    proc, _ = run(400, valgrind, "--error-exitcode=97", "--leak-check=full", "--show-leak-kinds=definite",
                  "--errors-for-leak-kinds=definite")
    assert re.search(r"ERROR SUMMARY: 0 errors", proc.stderr), proc.stderr[-3000:]
