"""Runs adversarial cases against Castor.fmu in this process; one JSON line of findings per case.

    python fuzz_worker.py Castor.fmu cases.json results.jsonl

Used by test_fuzz.py, which runs each batch in a subprocess with a timeout
(a crash or a hang of the FMU then shows as a missing line, not a dead test
session). Every case gets a fresh instance; calls go through fmpy's FMU2Slave,
whose exceptions carry the FMI status.
"""

from __future__ import annotations

import json
import math
import pathlib
import pickle
import sys

from fmpy.fmi1 import FMICallException

from castor.fmu.runner import CastorFMU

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


def main() -> int:
    fmu_path, cases_path, out_path = sys.argv[1:4]
    cases = json.loads(pathlib.Path(cases_path).read_text())
    fmu = CastorFMU(fmu_path, "fuzz")
    with open(out_path, "w") as out:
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
