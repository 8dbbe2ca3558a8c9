"""Runs adversarial cases against Castor.fmu in this process; one JSON line of findings per case.

    python fuzz_worker.py Castor.fmu cases.json results.jsonl

Used by test_fuzz.py, which runs each batch in a subprocess with a timeout
(a crash or a hang of the FMU then shows as a missing line, not a dead test
session). Every case gets a fresh instance; calls go through fmpy's FMU2Slave,
whose exceptions carry the FMI status.
"""

from __future__ import annotations

import hashlib
import json
import math
import pathlib
import pickle
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))   # state_mutations

from fmpy.fmi1 import FMICallException

from castor.host.runner import CastorFMU
from castor.spec.schema import MAX_ANGLE
from castor.spec.variables import INPUT_NAMES

OK, WARNING, DISCARD, ERROR, FATAL = range(5)


class _Marker:
    """A pickle that creates a file when it is unpickled: the proof that code ran."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def _call(fn, *args) -> tuple[int, object]:
    try:
        return OK, fn(*args)
    except FMICallException as exc:
        return int(getattr(exc, "status", ERROR)), None


def run_case(fmu: CastorFMU, case: dict) -> dict:
    f = fmu._fmu
    vr = {n: v.valueReference for n, v in fmu.variables.items()}
    outputs = [vr[n] for n in fmu.output_names if fmu.variables[n].type == "Real"]
    statuses: list[tuple[str, int]] = []
    finite_when_ok = True

    def call(name, fn, *args):
        status, value = _call(fn, *args)
        statuses.append((name, status))
        return status, value

    def read_outputs(after: str) -> None:
        nonlocal finite_when_ok
        status, values = call("fmi2GetReal", f.getReal, outputs)
        if status == OK and not all(math.isfinite(x) for x in values):
            finite_when_ok = False

    kind = case["kind"]
    if kind in ("parameter", "input_init", "input_run"):
        call("fmi2SetupExperiment", f.setupExperiment, None, 0.0)
        call("fmi2EnterInitializationMode", f.enterInitializationMode)
        if kind != "input_run" and case.get("integer"):
            call("fmi2SetInteger", f.setInteger, [vr[case["name"]]], [int(case["value"])])
        elif kind != "input_run":
            call("fmi2SetReal", f.setReal, [vr[case["name"]]], [case["value"]])
        status, _ = call("fmi2ExitInitializationMode", f.exitInitializationMode)
        if status <= WARNING:
            read_outputs("init")
            t = 0.0
            for k in range(3):
                if kind == "input_run" and k == 1:
                    call("fmi2SetReal", f.setReal, [vr[case["name"]]], [case["value"]])
                status, _ = call("fmi2DoStep", f.doStep, t, 1e-3)
                if status > WARNING:
                    break
                t += 1e-3
                read_outputs("step")
    elif kind == "sequence":
        t = 0.0
        for step in case["calls"]:
            if step == "setup":
                call("fmi2SetupExperiment", f.setupExperiment, None, 0.0)
            elif step == "enter":
                call("fmi2EnterInitializationMode", f.enterInitializationMode)
            elif step == "exit":
                call("fmi2ExitInitializationMode", f.exitInitializationMode)
            elif step == "step":
                if call("fmi2DoStep", f.doStep, t, 1e-3)[0] <= WARNING:
                    t += 1e-3
            elif step.startswith("step_at:"):
                call("fmi2DoStep", f.doStep, float(step.split(":")[1]), 1e-3)
            elif step.startswith("step_size:"):
                call("fmi2DoStep", f.doStep, t, float(step.split(":")[1]))
            elif step == "terminate":
                call("fmi2Terminate", f.terminate)
            elif step.startswith("set:"):
                _, name, value = step.split(":")
                call("fmi2SetReal", f.setReal, [vr[name]], [float(value)])
            elif step.startswith("set_bool:"):
                _, name, value = step.split(":")
                call("fmi2SetBoolean", f.setBoolean, [vr[name]], [value == "true"])
            elif step.startswith("set_vr:"):
                call("fmi2SetReal", f.setReal, [int(step.split(":")[1])], [1.0])
            elif step.startswith("get_vr:"):
                call("fmi2GetReal", f.getReal, [int(step.split(":")[1])])
            elif step == "get":
                read_outputs("sequence")
            else:
                raise ValueError(step)
    elif kind == "state":
        call("fmi2SetupExperiment", f.setupExperiment, None, 0.0)
        call("fmi2EnterInitializationMode", f.enterInitializationMode)
        call("fmi2ExitInitializationMode", f.exitInitializationMode)
        call("fmi2DoStep", f.doStep, 0.0, 1e-3)
        _, state = call("fmi2GetFMUstate", f.getFMUstate)
        _, blob = call("fmi2SerializeFMUstate", f.serializeFMUstate, state)
        blob = bytes(blob)
        how = case["how"]
        if how == "truncated":
            data = blob[: len(blob) // 2]
        elif how == "bitflip":
            data = bytearray(blob)
            data[len(data) // 2] ^= 0x40
            data = bytes(data)
        elif how == "foreign":
            data = bytes(range(256)) * 8
        elif how == "pickle":
            data = pickle.dumps(_Marker(case["marker"]))
        elif how == "other_version":
            data = blob[:16] + (99).to_bytes(2, "big") + blob[18:]
        elif how == "empty":
            data = b""
        else:
            raise ValueError(how)
        status, restored = call("fmi2DeSerializeFMUstate", f.deSerializeFMUstate, data)
        if status == OK:
            call("fmi2SetFMUstate", f.setFMUstate, restored)
            read_outputs("restored")
    fatal = any(s == FATAL for _, s in statuses)
    return {"id": case["id"], "statuses": statuses, "finite_when_ok": finite_when_ok,
            "messages": list(fmu.messages), "fatal": fatal}


# ------------------------------------------------------------------ structure-aware state cases

SCENARIOS = {       # name: (parameters, inputs, steps before the state is taken; -1: in initialization mode)
    "rigid": ({}, {}, 5),
    "tyre": ({"tyre": 1}, {}, 5),
    "elastic": ({"rigid_lateral": False}, {}, 5),
    "moving": ({}, {"vy_support": 0.5, "ay_support": 2.0, "F_load": 500.0}, 5),
    "init": ({"sigma": 45.0}, {"v": 30.0}, -1),
}
STEP = 1e-3
AFTER = 3           # steps compared after a refusal, and run after an accepted state


class Scenario:
    """One instance at a scenario's point, its state as handle and bytes, and the outputs of the
    AFTER steps that follow it in an instance that never saw a saved state (the reference)."""

    def __init__(self, fmu_path: str, name: str) -> None:
        self.name = name
        self.fmu = CastorFMU(fmu_path, f"struct-{name}")
        self.vr = {n: v.valueReference for n, v in self.fmu.variables.items()}
        self.outputs = [self.vr[n] for n in self.fmu.output_names if self.fmu.variables[n].type == "Real"]
        real_names = [n for n in self.fmu.output_names if self.fmu.variables[n].type == "Real"]
        self.angles = [real_names.index(n) for n in ("delta", "psi")]     # in the outputs read
        self.reference = self._prepare() and self._continue()
        self.fmu._free()
        self.fmu._instantiate()
        self._prepare()
        f = self.fmu._fmu
        self.base = f.getFMUstate()
        self.blob = bytes(f.serializeFMUstate(self.base))

    def _prepare(self) -> bool:
        params, inputs, steps = SCENARIOS[self.name]
        f = self.fmu._fmu
        f.setupExperiment(None, 0.0)
        f.enterInitializationMode()
        self.fmu._set({**params, **inputs})
        if steps >= 0:
            f.exitInitializationMode()
            for k in range(steps):
                f.doStep(k * STEP, STEP)
        self.time = max(steps, 0) * STEP
        return True

    def _continue(self) -> list:
        """The outputs after each of AFTER steps from the scenario's point (exitInitializationMode
        first for a state taken in initialization mode)."""
        f = self.fmu._fmu
        if SCENARIOS[self.name][2] < 0:
            f.exitInitializationMode()
        rows = []
        for k in range(AFTER):
            f.doStep(self.time + k * STEP, STEP)
            rows.append(f.getReal(self.outputs))
        return rows

    def untouched(self) -> bool:
        """The instance is where the scenario left it: its saved state is the scenario's, byte for
        byte, and its next steps equal the reference's (then it is put back)."""
        f = self.fmu._fmu
        probe = f.getFMUstate()
        same = bytes(f.serializeFMUstate(probe)) == self.blob
        f.freeFMUstate(probe)
        try:
            same = same and self._continue() == self.reference
        except FMICallException:
            same = False
        f.setFMUstate(self.base)
        return same


def _steps_after(f, call, record_phase: int | None, t: float, read=None) -> list[int]:
    """AFTER steps from a restored state (out of initialization mode first): their statuses."""
    if record_phase == 0:
        call("fmi2SetupExperiment", f.setupExperiment, None, t)
        call("fmi2EnterInitializationMode", f.enterInitializationMode)
    if record_phase in (0, 1):
        call("fmi2ExitInitializationMode", f.exitInitializationMode)
    steps = []
    for _ in range(AFTER):
        step_status, _ = call("fmi2DoStep", f.doStep, t, STEP)
        steps.append(step_status)
        if step_status == OK:
            t += STEP
        if read is not None:
            read()
    return steps


def real_run(scenario: Scenario, inputs: list[float] | None, record_phase: int | None) -> list[int]:
    """The statuses of the AFTER steps a real run takes from the scenario's point when a master sets
    the record's inputs (the one thing a master changes there): what an accepted record whose steps
    end in Discard is compared with."""
    f = scenario.fmu._fmu
    f.setFMUstate(scenario.base)
    if inputs is not None:
        _call(f.setReal, [scenario.vr[n] for n in INPUT_NAMES], inputs)
    return _steps_after(f, lambda name, fn, *args: _call(fn, *args), record_phase, scenario.time)


def run_state_case(scenario: Scenario, case: dict, data: bytes, names: tuple, phrases: tuple,
                   record_time: float | None, record_phase: int | None,
                   record_inputs: list[float] | None = None) -> dict:
    """Deserialize a crafted record into the scenario's instance, set it if accepted, and run. An
    accepted record whose next steps end in fmi2Discard is run again as a real run (real_run): it is
    reachable only if that run discards too."""
    fmu, f = scenario.fmu, scenario.fmu._fmu
    statuses: list[tuple[str, int]] = []
    finite_when_ok = True
    angles_in_range = True
    values: list = []

    def call(name, fn, *args):
        status, value = _call(fn, *args)
        statuses.append((name, status))
        return status, value

    def read() -> None:
        nonlocal finite_when_ok, angles_in_range
        status, row = call("fmi2GetReal", f.getReal, scenario.outputs)
        if status == OK:
            values.append(row)
            finite_when_ok = finite_when_ok and all(math.isfinite(x) for x in row)
            angles_in_range = angles_in_range and all(abs(row[i]) <= MAX_ANGLE for i in scenario.angles)

    fmu.messages.clear()
    status, handle = call("fmi2DeSerializeFMUstate", f.deSerializeFMUstate, data)
    refused_at = "fmi2DeSerializeFMUstate" if status != OK else None
    if status == OK:
        status, _ = call("fmi2SetFMUstate", f.setFMUstate, handle)
        call("fmi2FreeFMUstate", f.freeFMUstate, handle)
        if status != OK:
            refused_at = "fmi2SetFMUstate"
    messages = list(fmu.messages)
    untouched = None
    steps: list[int] = []
    real_steps: list[int] | None = None
    if refused_at is not None and status < FATAL:
        untouched = scenario.untouched()
    elif status == OK:
        # an accepted crafted state: it runs, or ends in Discard or Error; never OK with a NaN
        read()
        t = record_time if record_time is not None else 0.0
        steps = _steps_after(f, call, record_phase, t, read)
        messages = list(fmu.messages)
        if DISCARD in steps:
            real_steps = real_run(scenario, record_inputs, record_phase)
    fatal = any(s == FATAL for _, s in statuses)
    if not fatal:
        restored, _ = _call(f.setFMUstate, scenario.base)      # back to the scenario's point
        fatal = restored == FATAL
        if restored != OK:
            statuses.append(("fmi2SetFMUstate(base)", restored))
    return {"id": case["id"], "statuses": statuses, "messages": messages, "fatal": fatal,
            "finite_when_ok": finite_when_ok, "angles_in_range": angles_in_range, "refused_at": refused_at,
            "untouched": untouched, "steps": steps, "real_steps": real_steps,
            "names": list(names), "phrases": list(phrases),
            "trace": [s for _, s in statuses], "values": repr(values)}


def run_state_cases(fmu_path: str, cases: list[dict], out) -> None:
    import state_mutations as sm
    scenarios: dict[str, Scenario] = {}
    for case in cases:
        name = case["scenario"]
        if name not in scenarios:
            scenarios[name] = Scenario(fmu_path, name)
        scenario = scenarios[name]
        record_time = record_phase = record_inputs = None
        if case["kind"] == "struct":
            mutation = sm.mutate(scenario.blob, case["mutation"], case["target"], case["seed"])
            data, names, phrases = mutation.blob, mutation.names, mutation.phrases
            try:
                rec = mutation.record
                record_phase = int(rec.get("phase").values[0])
                record_inputs = [float(x) for x in rec.get("inputs").values]
                record_time = float(rec.get("time").values[0] if record_phase in (2, 3, 4)
                                    else rec.get("start_time").values[0])
            except (StopIteration, IndexError, TypeError, ValueError):
                pass
        else:       # "raw": truncations and bit flips of the real record, not re-signed
            data = sm.raw_corruptions(scenario.blob, 1, case["seed"])[0][1]
            names, phrases = (), ("fmi2DeSerializeFMUstate",)
        result = run_state_case(scenario, case, data, names, phrases, record_time, record_phase,
                                record_inputs)
        result["label"] = case.get("mutation") or "raw"
        result["blob_sha"] = hashlib.sha256(scenario.blob).hexdigest()
        out.write(json.dumps(result) + "\n")
        out.flush()
        if result["fatal"]:         # FMI 2.0: no call after fmi2Fatal; start the scenario again
            scenario.fmu._fmu = None
            scenarios.pop(name)


def main() -> int:
    fmu_path, cases_path, out_path = sys.argv[1:4]
    cases = json.loads(pathlib.Path(cases_path).read_text())
    state_cases = [c for c in cases if c["kind"] in ("struct", "raw")]
    cases = [c for c in cases if c["kind"] not in ("struct", "raw")]
    with open(out_path, "w") as out:
        if state_cases:
            run_state_cases(fmu_path, state_cases, out)
        if not cases:
            return 0
        fmu = CastorFMU(fmu_path, "fuzz")
        for case in cases:
            fmu.messages.clear()
            result = run_case(fmu, case)
            out.write(json.dumps(result) + "\n")
            out.flush()
            if result["fatal"]:
                fmu._fmu = None              # FMI 2.0: no call after fmi2Fatal; abandon it
            else:
                fmu._free()
            fmu._instantiate()
    return 0


if __name__ == "__main__":
    sys.exit(main())
