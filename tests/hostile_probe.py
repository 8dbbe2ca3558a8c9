"""One hostile master's probe of a castor FMU through fmpy's low-level FMU2Slave, in its own process.

    python hostile_probe.py PROBE FMU [JSON-ARGUMENTS]

prints one JSON line with what it measured (statuses, sizes, memory). Used by
tests/test_fmi_hostile.py, which runs every probe in a subprocess with a timeout: a probe that
crashes the host (SIGSEGV, an abort of glibc's heap check) shows as its exit code, not as a dead
test session.
"""

from __future__ import annotations

import ctypes
import json
import math
import pathlib
import shutil
import sys
import tempfile
import zipfile
from ctypes import byref, c_size_t, create_string_buffer

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CoSimulation, fmi2FMUstate, fmi2Terminated

from castor.host.runner import _LogRouter

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))   # state_mutations

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
fmi2LastSuccessfulTime = 2


class _Router(_LogRouter):
    """castor's logger router (messages as "[status] text" per instance name), also keeping each
    message's (status, category, text): the category is what a host filters on."""

    def __init__(self) -> None:
        super().__init__()
        self.records: dict[str, list[tuple[int, str, str]]] = {}

    def _log(self, component, instance, status, category, message) -> None:
        super()._log(component, instance, status, category, message)
        name = instance.decode("utf-8", "replace") if instance else ""
        self.records.setdefault(name, []).append(
            (int(status), category.decode("utf-8", "replace") if category else "",
             message.decode("utf-8", "replace") if message else ""))


ROUTER = _Router()


def rss_kb() -> int:
    for line in pathlib.Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def status_of(fn, *args):
    try:
        return OK, fn(*args)
    except FMICallException as exc:
        return int(getattr(exc, "status", ERROR)), None


class Host:
    """An extracted FMU and instances of it, their messages collected per instance name."""

    def __init__(self, fmu: str, folder: pathlib.Path | None = None) -> None:
        self.md = read_model_description(fmu)
        self.dir = folder or pathlib.Path(tempfile.mkdtemp(prefix="probe_"))
        self.dir.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(fmu) as z:
            z.extractall(self.dir)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.kinds = {v.name: v.type for v in self.md.modelVariables}
        self.outputs = [v.valueReference for v in self.md.modelVariables
                        if v.causality == "output" and v.type == "Real"]
        self.messages: dict[str, list[str]] = {}

    def slave(self, name: str = "probe", guid: str | None = None, instantiate: bool = True) -> FMU2Slave:
        f = FMU2Slave(guid=guid or self.md.guid, unzipDirectory=str(self.dir),
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        sink = self.messages.setdefault(name, [])
        f.callbacks_ = ROUTER.register(name, sink)
        if instantiate:
            f.instantiate(callbacks=f.callbacks_, loggingOn=True)
        return f

    def raw_instantiate(self, f: FMU2Slave, resource_location: str, guid: str | None = None):
        """fmi2Instantiate with the resource location as given (fmpy would build it from the folder)."""
        return f.fmi2Instantiate(f.instanceName.encode("utf-8"), fmi2CoSimulation,
                                 (guid or self.md.guid).encode("utf-8"), resource_location.encode("utf-8"),
                                 byref(f.callbacks_), False, True)

    def start(self, f: FMU2Slave, values: dict | None = None, start_time: float = 0.0, steps: int = 0,
              h: float = 1e-3) -> float:
        f.setupExperiment(None, start_time)
        f.enterInitializationMode()
        self.set(f, values or {})
        f.exitInitializationMode()
        t = start_time
        for _ in range(steps):
            f.doStep(t, h)
            t += h
        return t

    def set(self, f: FMU2Slave, values: dict) -> None:
        for name, value in values.items():
            kind = self.kinds[name]
            if kind == "Real":
                f.setReal([self.vr[name]], [float(value)])
            elif kind == "Integer":
                f.setInteger([self.vr[name]], [int(value)])
            else:
                f.setBoolean([self.vr[name]], [bool(value)])

    def close(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


# ------------------------------------------------------------------ probes

def _printf_case(fmu: str, root: pathlib.Path, folder: str, name: str) -> dict:
    import state_mutations as sm
    host = Host(fmu, root / folder)
    f = host.slave(name)
    t = host.start(f, steps=2)
    statuses = {"setReal": status_of(f.setReal, [host.vr["F_load"]], [math.nan])[0]}
    statuses["doStep"] = status_of(f.doStep, t, 1e-3)[0]
    blob = bytes(f.serializeFMUstate(f.getFMUstate()))
    crafted = sm.mutate(blob, "value", "time", 1).blob
    statuses["deSerialize"] = status_of(f.deSerializeFMUstate, crafted)[0]
    statuses["truncated"] = status_of(f.deSerializeFMUstate, blob[:40])[0]
    # a resource folder without the slave (Castor.fmu names it in its refusal)
    empty = root / folder / "empty%n%s"
    empty.mkdir()
    g = host.slave(name + "-2", instantiate=False)
    null = not host.raw_instantiate(g, empty.as_uri())
    f.terminate()
    f.fmi2FreeInstance(f.component)
    return {"folder_name": folder, "instance": name, "statuses": statuses, "messages": host.messages[name],
            "messages_2": host.messages[name + "-2"], "null_without_slave": null,
            "resources": (host.dir / "resources").as_uri(), "folder": str(host.dir), "empty": str(empty)}


def probe_printf(fmu: str, args: dict) -> dict:
    """The FMU extracted under folders with printf directives and URI-special characters, instances
    named with directives; a refused value, a step, a crafted blob: the messages arrive, routed by
    the instance name, with their '%' text intact."""
    root = pathlib.Path(tempfile.mkdtemp(prefix="printf_"))
    # one extraction per case: a library in use is never overwritten in place
    cases = [_printf_case(fmu, root / str(i), folder, name)
             for i, (folder, name) in enumerate((f, n) for f in args["folders"] for n in args["instances"])]
    return {"cases": cases}


def probe_resource_locations(fmu: str, args: dict) -> dict:
    """fmi2Instantiate with each spelling of the resources folder as a file URI."""
    host = Host(fmu, pathlib.Path(tempfile.mkdtemp(prefix="uri_")) / args.get("folder", "plain"))
    path = str(host.dir / "resources")
    encoded = "".join(c if c == "/" else f"%{ord(c):02X}" for c in path)
    locations = {"file:///": "file://" + path, "file:/": "file:" + path,
                 "file://localhost/": "file://localhost" + path, "percent-encoded": "file://" + encoded,
                 "other host": "file://example.org" + path, "http": "http://localhost" + path,
                 "relative": "resources", "bad escape": "file://" + path + "%zz",
                 "nul escape": "file://" + path + "%00"}
    out = {}
    for i, (label, uri) in enumerate(locations.items()):
        f = host.slave(f"uri{i}", instantiate=False)
        component = host.raw_instantiate(f, uri)
        ok = bool(component)
        if ok:
            f.component = component
            try:
                host.start(f, steps=2)
                ran = True
            except FMICallException:
                ran = False
            f.fmi2FreeInstance(component)
            out[label] = "ran" if ran else "instantiated"
        else:
            out[label] = "null"
    host.close()
    return out


def probe_guid(fmu: str, args: dict) -> dict:
    host = Host(fmu)
    f = host.slave("foreign", guid="{11111111-2222-3333-4444-555555555555}", instantiate=False)
    component = f.fmi2Instantiate(b"foreign", fmi2CoSimulation, b"{11111111-2222-3333-4444-555555555555}",
                                  (host.dir / "resources").as_uri().encode(), byref(f.callbacks_), False, True)
    g = host.slave("own")
    ok = status_of(host.start, g)[0]
    return {"foreign_null": not component, "messages": host.messages["foreign"], "own": ok}


def probe_get_state_reuse(fmu: str, args: dict) -> dict:
    """20000 fmi2GetFMUstate calls into one non-NULL handle: the memory stays (reuse, not leak)."""
    host = Host(fmu)
    f = host.slave()
    host.start(f, steps=5)
    state = fmi2FMUstate()
    f.fmi2GetFMUstate(f.component, byref(state))
    first = state.value
    for _ in range(2000):
        f.fmi2GetFMUstate(f.component, byref(state))
    before = rss_kb()
    for _ in range(args.get("calls", 20000)):
        f.fmi2GetFMUstate(f.component, byref(state))
    after = rss_kb()
    size = c_size_t()
    f.fmi2SerializedFMUstateSize(f.component, state, byref(size))
    return {"growth_kb": after - before, "state_size": size.value, "same_handle": state.value == first}


def probe_free_state(fmu: str, args: dict) -> dict:
    """fmi2FreeFMUstate clears the caller's handle; the freed, a foreign and a forged handle are
    refused with fmi2Error by every state call, and the instance goes on."""
    host = Host(fmu)
    f, other = host.slave("a"), host.slave("b")
    t = host.start(f, steps=3)
    host.start(other, steps=3)
    state = f.getFMUstate()
    stale = fmi2FMUstate(state.value)
    f.freeFMUstate(state)
    foreign = other.getFMUstate()
    forged_memory = create_string_buffer(b"\x53\x54\x53\x43" + b"\0" * 252)
    forged = fmi2FMUstate(ctypes.addressof(forged_memory))
    size = c_size_t()
    out = {"cleared": state.value is None}
    for label, handle in (("freed", stale), ("foreign", foreign), ("forged", forged)):
        out[label] = {
            "set": status_of(f.setFMUstate, handle)[0],
            "size": status_of(f.fmi2SerializedFMUstateSize, f.component, handle, byref(size))[0],
            "serialize": status_of(f.fmi2SerializeFMUstate, f.component, handle, create_string_buffer(4096),
                                   4096)[0],
            "free": status_of(f.freeFMUstate, fmi2FMUstate(handle.value))[0],
        }
    out["step_after"] = status_of(f.doStep, t, 1e-3)[0]
    out["foreign_still_usable"] = status_of(other.setFMUstate, foreign)[0]
    return out


def probe_serialize_buffers(fmu: str, args: dict) -> dict:
    """fmi2SerializeFMUstate into a buffer one byte short, 100 bytes, or larger than the state:
    guard bytes after the size given are never written; a larger buffer gets exactly the state."""
    host = Host(fmu)
    f = host.slave()
    host.start(f, steps=4)
    state = f.getFMUstate()
    size = c_size_t()
    f.fmi2SerializedFMUstateSize(f.component, state, byref(size))
    n = size.value
    reference = bytes(f.serializeFMUstate(state))
    out = {"size": n, "reference_size": len(reference)}
    for label, given in (("short", n - 1), ("100", 100), ("zero", 0), ("exact", n), ("larger", n + 4000)):
        buffer = create_string_buffer(b"\xAA" * (given + 4096), given + 4096)
        status = status_of(f.fmi2SerializeFMUstate, f.component, state, buffer, given)[0]
        raw = buffer.raw
        out[label] = {"status": status, "guard_intact": raw[given:] == b"\xAA" * 4096,
                      "copied_state": raw[:n] == reference if given >= n else None,
                      "after_state_intact": raw[n:given + 4096] == b"\xAA" * (given + 4096 - n) if given >= n else None}
    return out


def probe_big_refused_blobs(fmu: str, args: dict) -> dict:
    """30 refused 10 MB blobs to fmi2DeSerializeFMUstate: the memory stays within a few MB."""
    import state_mutations as sm
    host = Host(fmu)
    f = host.slave()
    host.start(f, steps=3)
    blob = bytes(f.serializeFMUstate(f.getFMUstate()))
    record = sm.parse(blob)
    record.extra = b"\x5A" * (10 * 2**20)            # re-signed: refused after the last field
    signed = record.encode()
    garbage = b"CASTOR-FMU-STATE" + bytes(10 * 2**20)
    statuses = []
    for data in (signed, garbage):                      # warm-up
        statuses.append(status_of(f.deSerializeFMUstate, data)[0])
    before = rss_kb()
    for k in range(30):
        statuses.append(status_of(f.deSerializeFMUstate, signed if k % 2 else garbage)[0])
    after = rss_kb()
    return {"growth_kb": after - before, "statuses": sorted(set(statuses)),
            "messages": host.messages["probe"][-2:]}


def probe_refused_set_real(fmu: str, args: dict) -> dict:
    """fmi2SetReal([v, F_load], [30, nan]) is refused and changes nothing: v stays, the next steps
    equal those of an instance that never saw the call (no impulse of a jump to v = 30); the same
    for parameters in initialization mode."""
    host = Host(fmu)
    names = ["delta", "delta_dot", "J_A_x", "F_A_x"]
    refs = [host.vr[n] for n in names]

    def run(refuse: bool) -> dict:
        f = host.slave(f"set{int(refuse)}")
        f.setupExperiment(None, 0.0)
        f.enterInitializationMode()
        out = {}
        if refuse:
            out["parameters"] = status_of(f.setReal, [host.vr["sigma"], host.vr["m_arm"]], [60.0, -1.0])[0]
        out["sigma"] = f.getReal([host.vr["sigma"]])[0]
        f.exitInitializationMode()
        t = 0.0
        rows = []
        for k in range(6):
            if refuse and k == 3:
                out["inputs"] = status_of(f.setReal, [host.vr["v"], host.vr["F_load"]], [30.0, math.nan])[0]
                out["v_after"] = f.getReal([host.vr["v"], host.vr["F_load"]])
            f.doStep(t, 1e-3)
            t += 1e-3
            rows.append(f.getReal(refs))
        out["rows"] = rows
        return out

    return {"refused": run(True), "plain": run(False)}


def probe_strings(fmu: str, args: dict) -> dict:
    host = Host(fmu)
    f = host.slave()
    t = host.start(f, steps=1)
    return {"get0": status_of(f.getString, [])[0], "set0": status_of(f.setString, [], [])[0],
            "get1": status_of(f.getString, [0])[0], "set1": status_of(f.setString, [0], ["x"])[0],
            "get_unknown": status_of(f.getString, [99999])[0],
            "step_after": status_of(f.doStep, t, 1e-3)[0], "messages": host.messages["probe"][-3:]}


def probe_reset(fmu: str, args: dict) -> dict:
    """A discarded step sets fmi2Terminated; fmi2Reset clears it and the instance runs again, with
    the results of a fresh instance."""
    host = Host(fmu)
    f = host.slave()
    host.start(f, {"delta_dot_0": 100.0, "sigma": 0.0})
    out = {"discard": status_of(f.doStep, 0.0, 0.5)[0]}
    out["terminated_after_discard"] = f.getBooleanStatus(fmi2Terminated)
    out["reset"] = status_of(f.reset)[0]
    out["terminated_after_reset"] = f.getBooleanStatus(fmi2Terminated)
    t = host.start(f, steps=5)
    out["runs_after_reset"] = f.getReal(host.outputs)
    g = host.slave("fresh")
    host.start(g, steps=5)
    out["fresh"] = g.getReal(host.outputs)
    out["terminated_after_run"] = f.getBooleanStatus(fmi2Terminated)
    out["t"] = t
    return out


def probe_step_times(fmu: str, args: dict) -> dict:
    """A doStep 2 ns off the model's time is fmi2Error and the instance goes on from its own time;
    at t = 1e6 s a step 0.9 ms late is refused too."""
    host = Host(fmu)
    f = host.slave("a")
    t = host.start(f, steps=3)
    out = {"off_2ns": status_of(f.doStep, t + 2e-9, 1e-3)[0],
           "off_2ns_early": status_of(f.doStep, t - 2e-9, 1e-3)[0],
           "time_status": status_of(f.getRealStatus, fmi2LastSuccessfulTime)[1]}
    out["then"] = status_of(f.doStep, t, 1e-3)[0]
    out["after"] = f.getReal(host.outputs)
    g = host.slave("b")
    u = host.start(g, steps=4)
    out["reference"] = g.getReal(host.outputs)
    out["expected_time"] = u
    h = host.slave("c")
    t = host.start(h, start_time=1e6, steps=3)
    out["late_at_1e6"] = status_of(h.doStep, t + 0.9e-3, 1e-3)[0]
    out["on_time_at_1e6"] = status_of(h.doStep, t, 1e-3)[0]
    return out


def probe_last_time_after_restore(fmu: str, args: dict) -> dict:
    """fmi2LastSuccessfulTime after fmi2SetFMUstate to a state of t = 2 ms, from t = 5 ms."""
    host = Host(fmu)
    f = host.slave()
    t = host.start(f, steps=2)
    state = f.getFMUstate()
    for k in range(3):
        f.doStep(t + k * 1e-3, 1e-3)
    f.setFMUstate(state)
    return {"state_time": t, "reported": f.getRealStatus(fmi2LastSuccessfulTime)}


def probe_null_status_value(fmu: str, args: dict) -> dict:
    """fmi2GetRealStatus and fmi2GetBooleanStatus with a NULL value pointer: refused, not a crash."""
    host = Host(fmu)
    f = host.slave()
    host.start(f, steps=1)
    out = {}
    for label, name, kind in (("real", "fmi2GetRealStatus", fmi2LastSuccessfulTime),
                              ("boolean", "fmi2GetBooleanStatus", fmi2Terminated)):
        fn = getattr(f.dll, name)
        fn.argtypes, fn.restype = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p], ctypes.c_int
        sys.stderr.write(f"calling {name} with NULL\n")
        sys.stderr.flush()
        out[label] = fn(f.component, kind, None)
    return out


def probe_inputs_in_range(fmu: str, args: dict) -> dict:
    """In-range inputs held by the master over many steps (set again at every communication point, so
    that each step starts from them): never refused mid-step."""
    host = Host(fmu)
    f = host.slave()
    host.start(f, args.get("parameters", {}))
    t, statuses = 0.0, []
    for _ in range(args.get("steps", 20)):
        host.set(f, args["inputs"])
        statuses.append(status_of(f.doStep, t, 1e-3)[0])
        t += 1e-3
    return {"statuses": statuses, "messages": [m for m in host.messages["probe"] if "illegal" not in m][-4:]}


def probe_fatal_then_reset(fmu: str, args: dict) -> dict:
    """A fatal error (args["values"] set in initialization mode make fmi2ExitInitializationMode
    raise in the slave: Chassis.fmu's m_chassis = 0), then fmi2Reset twice and the other calls a
    careless master might still make, then fmi2FreeInstance: the statuses and the messages."""
    host = Host(fmu)
    f = host.slave("fatal")
    f.setupExperiment(None, 0.0)
    f.enterInitializationMode()
    host.set(f, args["values"])
    out: dict = {"exit": status_of(f.exitInitializationMode)[0]}
    fatal_messages = len(host.messages["fatal"])
    out["reset"] = status_of(f.reset)[0]
    out["reset_messages"] = host.messages["fatal"][fatal_messages:]
    out["reset_again"] = status_of(f.reset)[0]
    later = {"doStep": (f.doStep, 0.0, 1e-3), "getReal": (f.getReal, [0]), "setReal": (f.setReal, [0], [1.0]),
             "getFMUstate": (f.getFMUstate,), "terminate": (f.terminate,)}
    out["later"] = {}
    for label, call in later.items():
        seen = len(host.messages["fatal"])
        out["later"][label] = [status_of(*call)[0], host.messages["fatal"][seen:]]
    f.fmi2FreeInstance(f.component)
    # the FMU's library still serves a new instance in this process
    g = host.slave("after")
    out["new_instance"] = status_of(host.start, g, {}, 0.0, 3)[0]
    out["messages"] = host.messages["fatal"]
    return out


def probe_instantiate(fmu: str, args: dict) -> dict:
    """fmi2Instantiate alone, with the extracted resources: NULL or not, and the messages with
    their FMI status and category."""
    host = Host(fmu)
    f = host.slave("inst", instantiate=False)
    component = host.raw_instantiate(f, (host.dir / "resources").as_uri())
    out = {"null": not component, "records": ROUTER.records["inst"]}
    if component:
        f.component = component
        out["start"] = status_of(host.start, f, {}, 0.0, 2)[0]
        f.fmi2FreeInstance(component)
    host.close()
    return out


def probe_declared_ranges(fmu: str, args: dict) -> dict:
    """Every parameter and input that declares a min or max in the model description, set to that
    exact value and to the next representable value outside it (the next integer for an Integer):
    a parameter in initialization mode of a fresh instance (then fmi2ExitInitializationMode and one
    step), an input in initialization mode and at a communication point; args["base"] set first
    (e.g. the elastic tyre, so that its parameters take part). The statuses and the messages."""
    host = Host(fmu)
    base = args.get("base", {})
    out = []
    k = 0
    for var in host.md.modelVariables:
        if var.name in base:
            continue
        if var.causality not in ("parameter", "input") or var.type not in ("Real", "Integer"):
            continue
        for side, bound in (("min", var.min), ("max", var.max)):
            if bound is None:
                continue
            if var.type == "Integer":
                edge, outside = int(bound), int(bound) + (-1 if side == "min" else 1)
            else:
                edge = float(bound)
                outside = math.nextafter(edge, -math.inf if side == "min" else math.inf)
            for label, value in (("edge", edge), ("outside", outside)):
                k += 1
                name = f"r{k}"
                f = host.slave(name)
                f.setupExperiment(None, 0.0)
                f.enterInitializationMode()
                host.set(f, base)
                case = {"name": var.name, "causality": var.causality, "side": side, "where": label,
                        "value": value, "bound": bound}
                seen = len(host.messages[name])
                case["set"] = status_of(host.set, f, {var.name: value})[0]
                case["set_messages"] = host.messages[name][seen:]
                case["exit"] = status_of(f.exitInitializationMode)[0]
                if case["exit"] == 0:
                    case["step"] = status_of(f.doStep, 0.0, 1e-3)[0]
                case["messages"] = [m for m in host.messages[name] if not m.startswith("[ok]")][-3:]
                f.fmi2FreeInstance(f.component)
                if var.causality == "input":
                    # again at a communication point, after a step at the default values
                    g = host.slave(name + "-run")
                    t = host.start(g, base, steps=1)
                    seen = len(host.messages[name + "-run"])
                    case["set_running"] = status_of(host.set, g, {var.name: value})[0]
                    case["set_running_messages"] = host.messages[name + "-run"][seen:]
                    case["step_running"] = status_of(g.doStep, t, 1e-3)[0]
                    g.fmi2FreeInstance(g.component)
                out.append(case)
    return {"cases": out}


def probe_discard(fmu: str, args: dict) -> dict:
    """For each args["cases"] label: parameters, the step size: one doStep that the FMU discards,
    then another at the model's time. Their statuses, fmi2Terminated, fmi2LastSuccessfulTime and
    each message with its status and category."""
    host = Host(fmu)
    out = {}
    for label, (parameters, h) in args["cases"].items():
        f = host.slave(label)
        host.start(f, parameters)
        seen = len(ROUTER.records.get(label, []))
        case = {"step": status_of(f.doStep, 0.0, h)[0]}
        case["records"] = ROUTER.records[label][seen:]
        case["terminated"] = f.getBooleanStatus(fmi2Terminated)
        case["last_time"] = f.getRealStatus(fmi2LastSuccessfulTime)
        seen = len(ROUTER.records[label])
        case["again"] = status_of(f.doStep, 0.0, h)[0]
        case["again_records"] = ROUTER.records[label][seen:]
        f.fmi2FreeInstance(f.component)
        out[label] = case
    return out


PROBES = {name[len("probe_"):]: fn for name, fn in globals().items() if name.startswith("probe_")}


def main() -> int:
    probe, fmu = sys.argv[1:3]
    args = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
    result = PROBES[probe](fmu, args)
    sys.stdout.write("\nRESULT " + json.dumps(result) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
