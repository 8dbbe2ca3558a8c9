"""Adversarial calls against Castor.fmu: bad parameters and inputs, illegal call sequences and
corrupted state blobs. Seeded; the cases run in subprocesses with a timeout (tests/fuzz_worker.py).

Required: 0 crashes, 0 hangs, 0 non-finite outputs reported with fmi2OK, 0 fatal statuses, and
every refusal names what it refused (the variable, or the call and the FMI state).
"""

from __future__ import annotations

import json
import math
import pathlib
import random
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

from castor.physics.variables import INPUTS, PARAMETERS

SEED = 20261215
BATCH = 60
TIMEOUT = 240          # s per batch: a hang of any case fails it
WORKER = pathlib.Path(__file__).with_name("fuzz_worker.py")
BAD_REALS = (-1.0, 0.0, math.nan, math.inf, -math.inf, 1e300, 1e-300)
BAD_INTEGERS = (-1, 2, 7, -2**31, 2**31 - 1)
SEQUENCES = {
    "exit twice": ["setup", "enter", "exit", "step", "exit"],
    "enter twice": ["setup", "enter", "enter"],
    "exit without enter": ["setup", "exit"],
    "step before initialization": ["setup", "step"],
    "step after terminate": ["setup", "enter", "exit", "step", "terminate", "step"],
    "setup after initialization": ["setup", "enter", "exit", "setup"],
    "fixed parameter after initialization": ["setup", "enter", "exit", "set:sigma:60", "step", "get"],
    "boolean parameter after initialization": ["setup", "enter", "exit", "set_bool:rigid_lateral:false"],
    "set an output": ["setup", "enter", "set:delta:1", "exit"],
    "set the calculated parameter": ["setup", "enter", "set:offset:1", "exit"],
    "unknown value reference (set)": ["setup", "enter", "set_vr:999", "exit"],
    "unknown value reference (get)": ["setup", "enter", "exit", "get_vr:999"],
    "step at the wrong time": ["setup", "enter", "exit", "step_at:1e20"],
    "zero step": ["setup", "enter", "exit", "step_size:0"],
    "negative step": ["setup", "enter", "exit", "step_size:-0.001"],
    "nan step": ["setup", "enter", "exit", "step_size:nan"],
    "step too small to advance": ["setup", "enter", "exit", "step_at:1e20"],
    "terminate twice": ["setup", "enter", "exit", "terminate", "terminate"],
}
BLOBS = ("truncated", "bitflip", "foreign", "pickle", "other_version", "empty")


def _cases(tmp_path: pathlib.Path) -> list[dict]:
    rng = random.Random(SEED)
    cases = []
    for var in PARAMETERS:
        if var.is_integer:
            cases += [{"kind": "parameter", "name": var.name, "value": v, "integer": True} for v in BAD_INTEGERS]
        elif not var.is_boolean:
            cases += [{"kind": "parameter", "name": var.name, "value": v} for v in BAD_REALS]
    for var in INPUTS:
        for value in (math.nan, math.inf, -math.inf, 1e300, -1e300, (var.high or 1.0) * 10 + 1):
            cases += [{"kind": kind, "name": var.name, "value": value} for kind in ("input_init", "input_run")]
    # random values around each range's ends, valid or not: either refused by name or finite results
    for _ in range(60):
        var = rng.choice([v for v in PARAMETERS if v.kind == "Real"])
        edge = rng.choice([x for x in (var.low, var.high) if x is not None] or [0.0])
        cases.append({"kind": "parameter", "name": var.name, "value": edge * (1 + rng.uniform(-0.1, 0.1))})
    cases += [{"kind": "sequence", "label": k, "calls": v} for k, v in SEQUENCES.items()]
    cases += [{"kind": "state", "how": how, "marker": str(tmp_path / f"code_ran_{how}")} for how in BLOBS]
    for i, case in enumerate(cases):
        case["id"] = i
    return cases


def _refusal_names_its_cause(case: dict, result: dict) -> bool:
    text = " ".join(result["messages"])
    if case["kind"] in ("parameter", "input_init", "input_run"):
        return f"'{case['name']}'" in text and "allowed" in text
    if case["kind"] == "sequence":
        return any(word in text for word in ("illegal in state", "is not a variable", "cannot be set", "is fixed",
                                             "is invalid", "but the model is at"))
    return "fmi2DeSerializeFMUstate" in text


@pytest.fixture(scope="module")
def fuzz_results(castor_fmu, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    cases = _cases(tmp)
    batches = [cases[i:i + BATCH] for i in range(0, len(cases), BATCH)]

    def run(index_batch):
        index, batch = index_batch
        cases_file, out_file = tmp / f"cases{index}.json", tmp / f"results{index}.jsonl"
        cases_file.write_text(json.dumps(batch))
        try:
            proc = subprocess.run([sys.executable, str(WORKER), str(castor_fmu), str(cases_file), str(out_file)],
                                  capture_output=True, text=True, timeout=TIMEOUT)
            code = proc.returncode
            err = proc.stderr[-2000:]
        except subprocess.TimeoutExpired:
            code, err = "timeout", ""
        lines = out_file.read_text().splitlines() if out_file.exists() else []
        return code, err, [json.loads(line) for line in lines]

    with ThreadPoolExecutor(2) as pool:
        outcomes = list(pool.map(run, enumerate(batches)))
    return cases, batches, outcomes, tmp


def test_no_crash_and_no_hang(fuzz_results):
    cases, batches, outcomes, _ = fuzz_results
    assert len(cases) >= 250
    for batch, (code, err, results) in zip(batches, outcomes):
        done = {r["id"] for r in results}
        missing = [c for c in batch if c["id"] not in done]
        assert code == 0 and not missing, f"exit {code}; first case not finished: {missing[:1]}; {err}"


def test_no_fatal_and_no_non_finite_output_with_ok(fuzz_results):
    cases, _, outcomes, _ = fuzz_results
    results = {r["id"]: r for _, _, rs in outcomes for r in rs}
    fatal = [cases[i] for i, r in results.items() if r["fatal"]]
    nonfinite = [cases[i] for i, r in results.items() if not r["finite_when_ok"]]
    assert not fatal, fatal[:3]
    assert not nonfinite, nonfinite[:3]


def test_every_refusal_names_its_cause(fuzz_results):
    cases, _, outcomes, _ = fuzz_results
    unnamed = []
    refused = 0
    for _, _, results in outcomes:
        for r in results:
            case = cases[r["id"]]
            if any(status >= 2 for _, status in r["statuses"]):
                refused += 1
                if not _refusal_names_its_cause(case, r):
                    unnamed.append((case, r["messages"][-2:]))
    assert refused >= 200
    assert not unnamed, unnamed[:3]


def test_illegal_sequences_and_bad_blobs_are_refused_with_error(fuzz_results):
    cases, _, outcomes, tmp = fuzz_results
    results = {r["id"]: r for _, _, rs in outcomes for r in rs}
    for case in cases:
        r = results[case["id"]]
        if case["kind"] == "sequence":
            # the illegal call itself gets fmi2Error (or Discard for a refused step); nothing is fatal
            assert any(s in (2, 3) for _, s in r["statuses"]), (case["label"], r["statuses"])
        if case["kind"] == "state":
            deserialize = [s for name, s in r["statuses"] if name == "fmi2DeSerializeFMUstate"]
            assert deserialize == [3], (case["how"], r["statuses"])
    assert not list(tmp.glob("code_ran_*")), "a crafted state blob ran code in the host"


def test_one_communication_step_is_bounded_work(castor_fmu):
    """The stiffest allowed castor over a 100 s step: the integrator's step budget ends it with
    fmi2Discard and the reason, instead of holding the master for minutes."""
    from castor.fmu.runner import CastorFMU
    with CastorFMU(castor_fmu) as fmu:
        r = fmu.run(parameters={"K_camber": 1e10, "sigma": 1e5}, stop_time=100.0, step_size=100.0,
                    outputs=["delta"])
    assert not r.ok and r.error.status == 2 and "more than 100000 steps" in str(r.error)
