"""A hostile master at the FMI API's edges, through fmpy's low-level FMU2Slave, against both FMUs.

Every probe (tests/hostile_probe.py) runs in its own process with a timeout, so a crash of the
host is a failed exit code here, not a dead test session. Each test says what it measures.
"""

from __future__ import annotations

import json
import os
import re
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import pytest

from castor.spec.variables import INPUTS, PARAMETERS

PROBE = pathlib.Path(__file__).with_name("hostile_probe.py")
PARAMETERS_WITH_RANGES = [v.name for v in PARAMETERS if v.kind in ("Real", "Integer")
                          and (v.low is not None or v.high is not None)]
TIMEOUT = 120
PRINTF_FOLDERS = ("x_%n%s%n%s_dir", "x_%n%s #hash?q=1&r=%41 sp", "%25%2F%00%x%ZZ", "ünï %c%d%%")
INSTANCE_NAMES = ("%s%n%x", "%n%n%n%n%s%s%s%s%p%p")


_DONE: dict = {}          # results of probes run ahead, in parallel (the fixture below)


def probe(name: str, fmu: pathlib.Path, args: dict | None = None, env: dict | None = None,
          prefix: tuple[str, ...] = (), timeout: float = TIMEOUT) -> dict:
    key = (name, str(fmu), json.dumps(args or {}), env is not None, prefix)
    if key in _DONE:
        return _DONE[key]()
    return _probe(name, fmu, args, env, prefix, timeout)


def _probe(name, fmu, args=None, env=None, prefix=(), timeout=TIMEOUT) -> dict:
    proc = subprocess.run([*prefix, sys.executable, str(PROBE), name, str(fmu), json.dumps(args or {})],
                          capture_output=True, text=True, timeout=timeout, env=env)
    assert proc.returncode == 0, f"probe {name} exited with {proc.returncode}: {proc.stderr[-3000:]}"
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def _checking_env() -> dict:
    from test_fuzz import checking_allocator_env
    return checking_allocator_env()


# the test that reads each probe: a probe runs ahead only when its test is selected (-m "not slow")
PROBE_TESTS = {
    "guid": "test_a_foreign_guid_is_refused_at_instantiate",
    "get_state_reuse": "test_get_fmu_state_into_a_live_handle_reuses_it",
    "free_state": "test_a_freed_foreign_or_forged_state_is_refused",
    "serialize_buffers": "test_serialize_into_short_and_long_buffers",
    "big_refused_blobs": "test_refused_ten_megabyte_blobs_do_not_grow_the_memory",
    "refused_set_real": "test_a_refused_set_changes_nothing",
    "strings": "test_string_calls",
    "reset": "test_reset_clears_terminated_and_runs_again",
    "step_times": "test_step_time_checks",
    "printf": "test_printf_directives_in_the_path_the_instance_name_and_blobs_reach_the_logger_intact",
    "resource_locations": "test_resource_locations_in_every_file_uri_spelling",
    "last_time_after_restore": "test_last_successful_time_after_a_restored_state",
    "null_status_value": "test_status_queries_with_a_null_value_pointer",
    "inputs_in_range": "test_in_range_inputs_are_never_refused_mid_step",
    "declared_ranges": "test_declared_min_and_max_are_accepted_and_the_next_value_out_is_refused",
    "discard": "test_a_discarded_step_is_status_discard_in_category_log_status_discard",
}
DISCARDS = {"cases": {"diverged": [{"delta_dot_0": 100.0, "sigma": 0.0}, 0.5],
                      "step budget": [{"K_camber": 1e10, "sigma": 1e5}, 100.0]}}
RANGE_BASES = ({}, {"tyre": 1})     # the rigid wheel, and the elastic tyre (its parameters take part)


@pytest.fixture(scope="module", autouse=True)
def _probes_ahead(request, castor_fmu, native_fmu):
    """The plain probes of this module run two at a time before its tests read them (each still in
    its own process with its timeout): the module takes half the time on 2 cores. Only the probes
    of the selected tests run."""
    from concurrent.futures import ThreadPoolExecutor
    plan = [(p, fmu, None) for fmu in (castor_fmu, native_fmu)
            for p in ("guid", "get_state_reuse", "free_state", "serialize_buffers", "big_refused_blobs",
                      "refused_set_real", "strings", "reset", "step_times")]
    plan += [("printf", fmu, {"folders": PRINTF_FOLDERS, "instances": INSTANCE_NAMES})
             for fmu in (castor_fmu, native_fmu)]
    plan += [("resource_locations", castor_fmu, None), ("resource_locations", native_fmu, None),
             ("resource_locations", castor_fmu, {"folder": "sp %n #?"}),
             ("last_time_after_restore", native_fmu, None), ("null_status_value", native_fmu, None)]
    plan += [("inputs_in_range", fmu, args) for fmu in (castor_fmu, native_fmu)
             for args in ({"inputs": {"vy_support": 99.0, "ay_support": 1e4}, "parameters": {"rigid_lateral": False}},
                          {"inputs": {"vy_support": 99.0, "ay_support": 1e4}})]
    plan += [("declared_ranges", fmu, {"base": base}) for fmu in (castor_fmu, native_fmu) for base in RANGE_BASES]
    plan += [("discard", fmu, DISCARDS) for fmu in (castor_fmu, native_fmu)]
    selected = {item.originalname for item in request.session.items
                if getattr(item, "module", None) is request.module}
    assert set(PROBE_TESTS.values()) <= {name for name in dir(request.module) if name.startswith("test_")}
    plan = [(name, fmu, args) for name, fmu, args in plan if PROBE_TESTS[name] in selected]
    with ThreadPoolExecutor(2) as pool:
        for name, fmu, args in plan:
            future = pool.submit(_probe, name, fmu, args)
            _DONE[(name, str(fmu), json.dumps(args or {}), False, ())] = future.result
        yield
    _DONE.clear()


# ------------------------------------------------------------------ printf directives

@pytest.mark.slow
@pytest.mark.parametrize("allocator", ["default", "checking"])
def test_printf_directives_in_the_path_the_instance_name_and_blobs_reach_the_logger_intact(any_fmu, allocator):
    """The FMU extracted under folders with printf directives, '#', '?', spaces and percent-encoded
    text (fmpy passes a percent-encoded file URI), instances named with directives, a refused value
    and crafted blobs: no crash (also under the checking allocator), the messages arrive routed by
    the instance name, and the texts with '%' in them arrive as written (a logger that took them as
    a format would print stack words or crash on %n)."""
    env = _checking_env() if allocator == "checking" else None
    r = probe("printf", any_fmu, {"folders": PRINTF_FOLDERS, "instances": INSTANCE_NAMES}, env=env)
    assert len(r["cases"]) == len(PRINTF_FOLDERS) * len(INSTANCE_NAMES)
    for case in r["cases"]:
        name = case["instance"]
        assert case["statuses"] == {"setReal": 3, "doStep": 0, "deSerialize": 3, "truncated": 3}, case
        text = "\n".join(case["messages"])
        assert "'F_load' = nan" in text and "'time'" in text and "truncated or padded" in text, case
        if any_fmu.name == "Castor.fmu":
            # the export layer names the folder it could not use: the decoded path, '%' intact
            assert case["null_without_slave"], case
            assert any(case["empty"] + "/slavemodule.txt" in m for m in case["messages_2"]), case
        else:
            # the native FMU echoes its instance name and resource URI in a debug message
            assert f"instance '{name}'" in text and case["resources"] in text, case
            assert any(f"instance '{name}-2'" in m for m in case["messages_2"]), case


@pytest.mark.slow
def test_resource_locations_in_every_file_uri_spelling(castor_fmu, native_fmu):
    """Castor.fmu reads its resources: file:///path, file:/path, file://localhost/path and a fully
    percent-encoded path all instantiate and run; another host, another scheme, a relative path, a
    broken or a NUL escape give NULL (with a logged reason), never a crash. CastorNative.fmu needs
    no resources and runs with any of them."""
    r = probe("resource_locations", castor_fmu)
    accepted = ("file:///", "file:/", "file://localhost/", "percent-encoded")
    assert all(r[k] == "ran" for k in accepted), r
    assert all(r[k] == "null" for k in r if k not in accepted), r
    r = probe("resource_locations", castor_fmu, {"folder": "sp %n #?"})
    assert r["percent-encoded"] == "ran", r
    r = probe("resource_locations", native_fmu)
    assert set(r.values()) == {"ran"}, r


@pytest.mark.slow
def test_a_foreign_guid_is_refused_at_instantiate(any_fmu):
    """fmi2Instantiate with a GUID of another build returns NULL with a reason; the FMU's own runs."""
    r = probe("guid", any_fmu)
    assert r["foreign_null"] and r["own"] == 0, r
    assert any("fmuGUID" in m for m in r["messages"]), r["messages"]


# ------------------------------------------------------------------ FMU states

@pytest.mark.slow
def test_get_fmu_state_into_a_live_handle_reuses_it(any_fmu):
    """20000 fmi2GetFMUstate calls with the same non-NULL *FMUstate: the handle keeps its address
    (Castor.fmu returned a new pointer until export-layer patch 20), and a leak of the old state would
    grow the memory by about 20000 x 2 kB = 40 MB; it stays within 2 MB."""
    r = probe("get_state_reuse", any_fmu)
    assert r["state_size"] > 1000 and r["same_handle"], r
    assert r["growth_kb"] < 2048, r


def test_a_freed_foreign_or_forged_state_is_refused(any_fmu):
    """fmi2FreeFMUstate sets *FMUstate to NULL; the freed handle, another instance's and a forged
    pointer to bytes that look like a state are each refused with fmi2Error by fmi2SetFMUstate,
    fmi2SerializedFMUstateSize, fmi2SerializeFMUstate and fmi2FreeFMUstate (never dereferenced),
    the instance steps on, and the other instance's state still works there."""
    r = probe("free_state", any_fmu)
    assert r["cleared"], r
    for label in ("freed", "foreign", "forged"):
        assert r[label] == {"set": 3, "size": 3, "serialize": 3, "free": 3}, (label, r[label])
    assert r["step_after"] == 0 and r["foreign_still_usable"] == 0, r


def test_serialize_into_short_and_long_buffers(any_fmu):
    """A buffer one byte short, of 100 bytes or of 0 bytes is fmi2Error and no byte past the size
    given is written (guard bytes); an exact or larger buffer gets exactly the state's bytes and
    nothing after them."""
    r = probe("serialize_buffers", any_fmu)
    assert r["size"] == r["reference_size"] > 100
    for label in ("short", "100", "zero"):
        assert r[label]["status"] == 3 and r[label]["guard_intact"], (label, r[label])
    for label in ("exact", "larger"):
        assert r[label] == {"status": 0, "guard_intact": True, "copied_state": True, "after_state_intact": True}, \
            (label, r[label])


@pytest.mark.slow
def test_refused_ten_megabyte_blobs_do_not_grow_the_memory(any_fmu):
    """30 refused 10 MB blobs (a re-signed record with 10 MB after its last field, and a header with
    10 MB of zeros): each is fmi2Error; keeping them would take 300 MB, the memory grows < 4 MB."""
    r = probe("big_refused_blobs", any_fmu)
    assert r["statuses"] == [3], r
    assert r["growth_kb"] < 4096, r
    assert any("follow the last field 'F'" in m for m in r["messages"]), r["messages"]


@pytest.mark.slow
def test_last_successful_time_after_a_restored_state(any_fmu):
    """fmi2LastSuccessfulTime after fmi2SetFMUstate is the restored state's time (Castor.fmu reported
    the time before the restore, 0.005 for a state of 0.002, until export-layer patch 18)."""
    r = probe("last_time_after_restore", any_fmu)
    assert r["reported"] == r["state_time"], r


@pytest.mark.slow
def test_status_queries_with_a_null_value_pointer(any_fmu):
    """fmi2GetRealStatus and fmi2GetBooleanStatus with value = NULL are fmi2Error, not a crash (Castor.fmu
    wrote through the pointer, a SIGSEGV in the host, until export-layer patch 18)."""
    r = probe("null_status_value", any_fmu)
    assert r["real"] == 3 and r["boolean"] == 3, r


# ------------------------------------------------------------------ values, strings, reset, time

def test_a_refused_set_changes_nothing(any_fmu):
    """fmi2SetReal([v, F_load], [30, nan]) is fmi2Error and v stays 40: the next steps equal, bit for
    bit, those of an instance that never saw the call (a v set to 30 would show as an impulse J_A_x);
    fmi2SetReal([sigma, m_arm], [60, -1]) in initialization mode leaves sigma at 30."""
    r = probe("refused_set_real", any_fmu)
    refused, plain = r["refused"], r["plain"]
    assert refused["parameters"] == 3 and refused["sigma"] == 30.0, refused
    assert refused["inputs"] == 3 and refused["v_after"] == [40.0, 0.0], refused
    assert refused["rows"] == plain["rows"]
    assert all(row[2] == 0.0 for row in refused["rows"])


def test_string_calls(any_fmu):
    """fmi2GetString/fmi2SetString with 0 references are fmi2OK; with any reference fmi2Error (the
    FMU has no String variable), not fatal: the instance steps on."""
    r = probe("strings", any_fmu)
    assert (r["get0"], r["set0"], r["get1"], r["set1"], r["get_unknown"], r["step_after"]) == (0, 0, 3, 3, 3, 0), r


def test_reset_clears_terminated_and_runs_again(any_fmu):
    """A diverging castor (delta_dot_0 = 100 rad/s, no damping) ends a 0.5 s step in fmi2Discard and
    fmi2Terminated is true; after fmi2Reset it is false and the instance runs again, with exactly the
    outputs of a fresh instance."""
    r = probe("reset", any_fmu)
    assert r["discard"] == 2 and r["terminated_after_discard"] is True, r
    assert r["reset"] == 0 and r["terminated_after_reset"] is False and r["terminated_after_run"] is False, r
    assert r["runs_after_reset"] == r["fresh"]


@pytest.mark.slow
def test_a_discarded_step_is_status_discard_in_category_log_status_discard(any_fmu):
    """Through fmpy, two of the Discard reasons of docs/fmu_interface.md: the castor diverging
    (delta_dot_0 = 100 rad/s, no damping, a 0.5 s step) and more than 100000 integrator steps in one
    communication step (K_camber = 1e10, sigma = 1e5, a 100 s step). The step returns fmi2Discard
    (2) and its one message arrives with status fmi2Discard in category logStatusDiscard (issue 21:
    logged as fmi2Error in logStatusError), naming the reason; fmi2Terminated is true, the last
    successful time stays 0, and a further step is fmi2Error in logStatusError. The in-process
    component test checks the status only; this is what a host's log filter sees."""
    r = probe("discard", any_fmu, DISCARDS)
    reasons = {"diverged": "the castor diverged", "step budget": "more than 100000 steps"}
    for label, reason in reasons.items():
        case = r[label]
        assert case["step"] == 2 and case["terminated"] is True and case["last_time"] == 0.0, (label, case)
        assert len(case["records"]) == 1, (label, case["records"])
        status, category, text = case["records"][0]
        assert (status, category) == (2, "logStatusDiscard") and reason in text, (label, case["records"])
        assert case["again"] == 3 and [(s, c) for s, c, _ in case["again_records"]] == [(3, "logStatusError")], \
            (label, case["again_records"])


def test_step_time_checks(any_fmu):
    """doStep at the model's time +- 2 ns is fmi2Error (not Discard: the instance is not dead), and
    the next doStep at the right time goes on with the outputs of an instance that never saw the
    wrong one; at t = 1e6 s a step 0.9 ms late is refused as well, one on time is not."""
    r = probe("step_times", any_fmu)
    assert r["off_2ns"] == 3 and r["off_2ns_early"] == 3 and r["then"] == 0, r
    assert r["time_status"] == pytest.approx(0.003, abs=1e-15)
    assert r["after"] == r["reference"]
    assert r["late_at_1e6"] == 3 and r["on_time_at_1e6"] == 0, r


@pytest.mark.slow
def test_reset_after_a_fatal_error_refuses_and_does_not_crash(chassis_fmu):
    """After fmi2Fatal the slave's objects are released; fmi2Reset called them through a NULL
    pointer (a SIGSEGV in the host, issue 21) and pythonfmu's stock layer answers fmi2OK on freed
    objects. Castor.fmu returns Fatal for no input, so Chassis.fmu (the same patched export layer)
    is made fatal: m_chassis = 0 raises in the slave at fmi2ExitInitializationMode. Then, under
    glibc's checking allocator: fmi2Reset (twice) is fmi2Fatal with its reason, the calls a careless
    master might still make are fmi2Fatal with the same reason (export-layer patch 21; before it they
    said "SystemError: null argument to internal routine"), fmi2FreeInstance returns, the probe
    exits 0 and a new instance of the same library runs."""
    r = probe("fatal_then_reset", chassis_fmu, {"values": {"m_chassis": 0.0}}, env=_checking_env())
    assert r["exit"] == 4 and "m_chassis" in r["messages"][0], r
    assert r["reset"] == 4 and r["reset_again"] == 4, r               # fmi2Fatal (patch 15)
    assert r["reset_messages"] and "fmi2Reset" in r["reset_messages"][0] \
        and "failed fatally before" in r["reset_messages"][0], r["reset_messages"]
    for label, (status, messages) in r["later"].items():
        assert status == 4 and len(messages) == 1 and "failed fatally before" in messages[0] \
            and "SystemError" not in messages[0], (label, status, messages)
    assert r["new_instance"] == 0, r


@pytest.mark.slow
def test_in_range_inputs_are_never_refused_mid_step(any_fmu):
    """vy_support = 99 m/s with ay_support = 1e4 m/s2 (both in range) from y_support = 0, set by the
    master at each of 20 steps (each step starts from them): on an elastic support every step is
    fmi2OK; on the rigid one the castor may diverge (a Discard with the castor's own reason), but no
    step refuses an input the master set in range."""
    inputs = {"y_support": 0.0, "vy_support": 99.0, "ay_support": 1e4}
    r = probe("inputs_in_range", any_fmu, {"inputs": inputs, "parameters": {"rigid_lateral": False}})
    assert r["statuses"] == [0] * 20, r
    r = probe("inputs_in_range", any_fmu, {"inputs": inputs})
    first_bad = next((s for s in r["statuses"] if s != 0), 0)
    assert first_bad in (0, 2), r
    text = "\n".join(r["messages"])
    assert "vy_support" not in text and "ay_support" not in text and "allowed" not in text, text


@pytest.mark.slow
def test_declared_min_and_max_are_accepted_and_the_next_value_out_is_refused(any_fmu):
    """Every parameter and input with a min or max in the model description (37 parameters, 10
    inputs), with the rigid wheel and with the elastic tyre: set to exactly that bound it is fmi2OK,
    and so are fmi2ExitInitializationMode and a step (an input also when set at a communication
    point): a declared bound is a value the FMU takes (issue 21: sigma_tyre declared min 0 and
    refused 0). The next double outside the bound (the next integer for tyre) is fmi2Error at the
    set, with a message naming the variable and its allowed range, and changes nothing: the
    initialization and the step that follow are fmi2OK. (The fuzz tries the bounds x (1 +- 0.1) only.)"""
    for base in RANGE_BASES:
        cases = probe("declared_ranges", any_fmu, {"base": base})["cases"]
        assert {c["name"] for c in cases} == set(PARAMETERS_WITH_RANGES + [v.name for v in INPUTS]) - set(base)
        assert len(cases) == 4 * len({c["name"] for c in cases}), len(cases)     # min and max, on and out
        for c in cases:
            where = (base, c["name"], c["side"], c["where"], c["value"])
            if c["where"] == "edge":
                assert (c["set"], c["exit"], c["step"]) == (0, 0, 0), (where, c["messages"])
                if c["causality"] == "input":
                    assert (c["set_running"], c["step_running"]) == (0, 0), (where, c["set_running_messages"])
            else:
                assert c["set"] == 3 and (c["exit"], c["step"]) == (0, 0), (where, c["messages"])
                refusals = c["set_messages"] + c.get("set_running_messages", [])
                assert refusals and all(f"'{c['name']}'" in m and "allowed" in m for m in refusals), (where, refusals)
                if c["causality"] == "input":
                    assert (c["set_running"], c["step_running"]) == (3, 0), (where, c["set_running_messages"])


# ------------------------------------------------------------------ declared dependencies with the tyre

def _structure(fmu) -> tuple[dict, dict]:
    root = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    variables = list(root.find("ModelVariables"))
    name = {i: sv.get("name") for i, sv in enumerate(variables, start=1)}

    def deps(section):
        return {name[int(u.get("index"))]: {name[int(d)] for d in u.get("dependencies", "").split()}
                for u in root.find("ModelStructure").find(section)}
    return deps("Outputs"), deps("InitialUnknowns")


def test_declared_dependencies_cover_what_the_fmu_does_with_the_tyre(any_fmu):
    """With the elastic tyre, rake and a camber start: perturb each input at a communication point
    (from a saved state) and each parameter before initialization, and read every output. Any output
    that moves must declare the input (ModelStructure/Outputs) or the parameter (InitialUnknowns):
    e.g. M_tyre on vy_support and ay_support, F_A_y on sigma_tyre, C_M_alpha and y_tyre_0."""
    from castor.host.runner import CastorFMU
    outputs_deps, initial_deps = _structure(any_fmu)
    base_parameters = {"tyre": 1, "rake": 0.1, "psi_0": 0.02, "y_tyre_0": 0.003, "rigid_lateral": False,
                       "delta_0": 0.01}
    inputs = {"vy_support": 0.2, "ay_support": 1.0, "F_load": 800.0, "M_steer": 5.0, "y_support": 0.001}

    def moving(t: float) -> dict:
        # a consistent master: the support's position and rate set where its motion has taken them
        return {**inputs, "y_support": 0.001 + 0.2 * t + 0.5 * t * t, "vy_support": 0.2 + t}
    undeclared = []
    with CastorFMU(any_fmu) as fmu:
        names = [n for n in fmu.output_names if fmu.variables[n].type == "Real" and n not in ("J_A_x", "J_A_y")]
        fmu.initialize(base_parameters, inputs)
        for k in range(10):
            fmu.step(1e-3, moving(k * 1e-3))
        fmu._set(moving(fmu.time))
        state = fmu.get_state()
        base = fmu.get(names)
        for name in (*inputs, "v"):
            fmu.set_state(state, fmu.time)
            value = fmu.get([name])[name]
            fmu._set({name: value * 1.05 + 0.01})
            moved = fmu.get(names)
            undeclared += [(out, name) for out in names if abs(moved[out] - base[out]) > 1e-7 * (1 + abs(base[out]))
                           and name not in outputs_deps[out]]
        fmu.initialize(base_parameters, inputs)
        reference = fmu.get(names)
        for name in ("sigma_tyre", "C_M_alpha", "C_F_alpha", "y_tyre_0", "I_arm_y", "a_contact", "rake", "psi_0"):
            value = base_parameters.get(name, fmu.get([name])[name] if name in fmu.variables else None)
            fmu.initialize({**base_parameters, name: value * 1.1 + 0.001}, inputs)
            moved = fmu.get(names)
            undeclared += [(out, name) for out in names
                           if abs(moved[out] - reference[out]) > 1e-7 * (1 + abs(reference[out]))
                           and name not in initial_deps.get(out, set())]
    assert not undeclared, undeclared
    assert {"vy_support", "ay_support"} <= outputs_deps["M_tyre"]
    assert {"sigma_tyre", "C_M_alpha", "y_tyre_0"} <= initial_deps["F_A_y"]


# ------------------------------------------------------------------ valgrind

CASTOR_OBJECTS = re.compile(r"CastorNative\.so|/Castor\.so|libcastor\.so|castor_[a-z0-9_]+ \(|dop853")


def _castor_errors(folder: pathlib.Path) -> tuple[list[str], int]:
    """Memcheck's error reports that have a castor object (the component library, the native FMU,
    the patched export layer) in their stack, and the number of logs that reached their summary.
    CPython and numpy report their own uninitialised reads under valgrind; those are not ours."""
    found, summaries = [], 0
    for log in folder.glob("valgrind-*.log"):
        text = log.read_text(errors="replace")
        summaries += "ERROR SUMMARY" in text
        for block in re.split(r"\n==\d+== \n", text):
            if re.search(r"==\d+== (Invalid|Conditional|Use of|Syscall|Mismatched|Source and|Argument)", block) \
                    and CASTOR_OBJECTS.search(block):
                found.append(block[:3000])
    return found, summaries


@pytest.mark.c_host
@pytest.mark.slow
def test_under_valgrind(request, castor_fmu, native_fmu, tmp_path):
    """Memcheck (--error-exitcode=99) over crafted states (80 re-signed records, 80 bit flips) and
    the printf probe, for both FMUs: no invalid read or write, no branch on uninitialised memory and
    no invalid free with a castor object in its stack (leaks are not counted: the interpreter keeps
    memory to the end; CPython's own reports under valgrind are set aside), every case finished.
    About 2 to 3 minutes: marked slow (the fast loop, -m "not slow", leaves it out; CI runs it)."""
    import shutil
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed (Debian: apt-get install valgrind)")
    from test_fuzz import _run_worker, state_cases
    env = dict(os.environ, PYTHONMALLOC="malloc")
    cases = state_cases()
    struct = [c for c in cases if c["kind"] == "struct"]
    sample = struct[::max(1, len(struct) // 80)][:80] + [c for c in cases if c["kind"] == "raw"][:80]
    for fmu in (castor_fmu, native_fmu):
        logs = tmp_path / fmu.stem
        logs.mkdir()
        valgrind = ("valgrind", "--tool=memcheck", "--error-exitcode=99", "--leak-check=no", "--num-callers=40",
                    f"--log-file={logs}/valgrind-%p.log")
        code, err, results = _run_worker(fmu, sample, logs, "cases", env, timeout=900, prefix=valgrind)
        assert code in (0, 99) and len(results) == len(sample), (fmu.name, code, err[-2000:])
        proc = subprocess.run([*valgrind, sys.executable, str(PROBE), "printf", str(fmu),
                               json.dumps({"folders": PRINTF_FOLDERS[:2], "instances": INSTANCE_NAMES[:1]})],
                              capture_output=True, text=True, timeout=600, env=env)
        assert proc.returncode in (0, 99) and "RESULT " in proc.stdout, (fmu.name, proc.returncode, proc.stderr[-2000:])
        found, summaries = _castor_errors(logs)
        assert summaries >= 2, f"valgrind did not finish its runs of {fmu.name}"
        assert not found, (fmu.name, len(found), found[:2])
