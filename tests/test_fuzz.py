"""Adversarial calls against both castor FMUs: bad parameters and inputs, illegal call sequences and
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

from castor.spec.variables import INPUTS, PARAMETERS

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
    "step behind the model's time": ["setup", "enter", "exit", "step", "step", "step_at:0.001"],
    "zero step": ["setup", "enter", "exit", "step_size:0"],
    "negative step": ["setup", "enter", "exit", "step_size:-0.001"],
    "nan step": ["setup", "enter", "exit", "step_size:nan"],
    "step too small to advance": ["setup", "enter", "exit", "step", "step_size:1e-30"],
    "terminate twice": ["setup", "enter", "exit", "terminate", "terminate"],
}
# the call of each sequence that is illegal (its index; the last call unless listed)
ILLEGAL_CALL = {"fixed parameter after initialization": 3, "set an output": 2, "set the calculated parameter": 2,
                "unknown value reference (set)": 2}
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


@pytest.fixture(scope="module", params=["Castor", "CastorNative"])
def fuzz_results(request, tmp_path_factory):
    """The value and sequence cases run against each FMU (one component, two FMI layers)."""
    castor_fmu = request.getfixturevalue("castor_fmu" if request.param == "Castor" else "native_fmu")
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
            # the illegal call itself gets fmi2Error, every call before it fmi2OK; nothing is fatal
            illegal = ILLEGAL_CALL.get(case["label"], len(case["calls"]) - 1)
            got = [s for _, s in r["statuses"]]
            assert got[:illegal] == [0] * illegal and got[illegal] == 3, (case["label"], r["statuses"])
        if case["kind"] == "state":
            deserialize = [s for name, s in r["statuses"] if name == "fmi2DeSerializeFMUstate"]
            assert deserialize == [3], (case["how"], r["statuses"])
    assert not list(tmp.glob("code_ran_*")), "a crafted state blob ran code in the host"


def test_one_communication_step_is_bounded_work(castor_fmu):
    """The stiffest allowed castor over a 100 s step: the integrator's step budget ends it with
    fmi2Discard and the reason, instead of holding the master for minutes."""
    from castor.host.runner import CastorFMU
    with CastorFMU(castor_fmu) as fmu:
        r = fmu.run(parameters={"K_camber": 1e10, "sigma": 1e5}, stop_time=100.0, step_size=100.0,
                    outputs=["delta"])
    assert not r.ok and r.error.status == 2 and "more than 100000 steps" in str(r.error)


# ------------------------------------------------------------------ structure-aware saved states
#
# Saved states of five scenarios (rigid wheel, tyre, elastic support, moving support, initialization
# mode) decoded, altered field by field (tests/state_mutations.py) and signed again with a valid
# CRC-32, so that only the component's decoder stands between the blob and the instance; plus
# truncations and bit flips of the real blobs, not re-signed. Both FMUs, through fmpy, in
# subprocesses with a timeout; each batch again under glibc's checking allocator.

import os  # noqa: E402

import state_mutations  # noqa: E402
from fuzz_worker import SCENARIOS  # noqa: E402

# hundreds of FMU runs in worker processes: slow
pytestmark = [pytest.mark.slow]

STATE_SEED = 20270101
RAW_CASES = 1000            # per FMU
STATE_TIMEOUT = 120         # s per batch
MALLOC_DEBUG = pathlib.Path("/usr/lib/x86_64-linux-gnu/libc_malloc_debug.so.0")


def checking_allocator_env() -> dict:
    """PYTHONMALLOC=malloc MALLOC_CHECK_=3 (glibc >= 2.34 reads MALLOC_CHECK_ only with its debug
    library preloaded) and MALLOC_PERTURB_, which fills freed and new blocks with a pattern."""
    env = dict(os.environ, PYTHONMALLOC="malloc", MALLOC_CHECK_="3", MALLOC_PERTURB_="165")
    if MALLOC_DEBUG.exists():
        env["LD_PRELOAD"] = " ".join(filter(None, [str(MALLOC_DEBUG), os.environ.get("LD_PRELOAD")]))
    return env


def state_cases() -> list[dict]:
    rng = random.Random(STATE_SEED)
    cases = [dict(c, kind="struct") for c in state_mutations.structured_cases(tuple(SCENARIOS), STATE_SEED)]
    cases += [{"kind": "raw", "scenario": rng.choice(list(SCENARIOS)), "seed": rng.randrange(2**31)}
              for _ in range(RAW_CASES)]
    for i, case in enumerate(cases):
        case["id"] = i
    return cases


def _run_worker(fmu: pathlib.Path, cases: list[dict], folder: pathlib.Path, tag: str, env: dict | None,
                timeout: float = STATE_TIMEOUT, prefix: tuple[str, ...] = ()) -> tuple:
    cases_file, out_file = folder / f"{tag}.json", folder / f"{tag}.jsonl"
    cases_file.write_text(json.dumps(cases))
    try:
        proc = subprocess.run([*prefix, sys.executable, str(WORKER), str(fmu), str(cases_file), str(out_file)],
                              capture_output=True, text=True, timeout=timeout, env=env)
        code, err = proc.returncode, proc.stderr[-3000:]
    except subprocess.TimeoutExpired:
        code, err = "timeout", ""
    lines = out_file.read_text().splitlines() if out_file.exists() else []
    return code, err, [json.loads(line) for line in lines]


@pytest.fixture(scope="module")
def state_results(castor_fmu, native_fmu, tmp_path_factory):
    """{(fmu, allocator): (exit code, stderr, results by case id)} and the cases."""
    tmp = tmp_path_factory.mktemp("states")
    cases = state_cases()
    half = len(cases) // 2
    jobs = [(name, fmu, allocator, part, cases[:half] if part == 0 else cases[half:])
            for name, fmu in (("Castor", castor_fmu), ("CastorNative", native_fmu))
            for allocator in ("default", "checking") for part in (0, 1)]

    def run(job):
        name, fmu, allocator, part, batch = job
        env = checking_allocator_env() if allocator == "checking" else None
        return (name, allocator, part), _run_worker(fmu, batch, tmp, f"{name}-{allocator}-{part}", env)

    with ThreadPoolExecutor(2) as pool:
        done = dict(pool.map(run, jobs))
    results = {}
    for name in ("Castor", "CastorNative"):
        for allocator in ("default", "checking"):
            parts = [done[(name, allocator, part)] for part in (0, 1)]
            codes = [p[0] for p in parts]
            err = "".join(p[1] for p in parts)
            results[(name, allocator)] = (codes, err, {r["id"]: r for p in parts for r in p[2]})
    return cases, results


def _names_its_field(result: dict) -> bool:
    text = " ".join(result["messages"])
    return any(f"'{name}'" in text for name in result["names"]) or any(p in text for p in result["phrases"])


def test_crafted_states_neither_crash_nor_hang(state_results):
    """At least 500 re-signed crafted records and 1000 truncated or bit-flipped ones per FMU, each
    batch in a subprocess with a timeout: a crash (a signal, glibc's heap check aborting) or a hang
    shows as an exit code other than 0 or a case without its result line."""
    cases, results = state_results
    assert sum(c["kind"] == "struct" for c in cases) >= 500
    assert sum(c["kind"] == "raw" for c in cases) >= 1000
    for key, (codes, err, by_id) in results.items():
        missing = [c for c in cases if c["id"] not in by_id]
        assert codes == [0, 0] and not missing, f"{key}: exit {codes}; first case not finished: {missing[:1]}; {err}"


def test_crafted_states_are_never_fatal_and_refusals_are_errors_naming_the_field(state_results):
    """No call returns fmi2Fatal; every refused record is refused with fmi2Error by the call that
    received it, and the message quotes the altered field (or, for a broken header, says what is
    wrong with it). Refusals are the rule: a decoder that accepted everything would fail here."""
    cases, results = state_results
    for key, (_, _, by_id) in results.items():
        fatal = [cases[i] for i, r in by_id.items() if r["fatal"]]
        assert not fatal, (key, fatal[:3])
        refused = [r for r in by_id.values() if r["refused_at"]]
        assert len(refused) >= 0.7 * len(cases), (key, len(refused))
        wrong_status = [(cases[r["id"]], r["statuses"]) for r in refused
                        if [s for n, s in r["statuses"] if n == r["refused_at"]] != [3]]
        assert not wrong_status, (key, wrong_status[:3])
        unnamed = [(cases[r["id"]], r["names"], r["messages"][-1:]) for r in refused if not _names_its_field(r)]
        assert not unnamed, (key, unnamed[:3])
        raw_accepted = [cases[i] for i, r in by_id.items() if cases[i]["kind"] == "raw" and not r["refused_at"]]
        assert not raw_accepted, (key, raw_accepted[:3])       # the CRC-32 finds every one of these


def test_a_refused_state_leaves_the_instance_untouched(state_results):
    """After each refusal the instance's own saved state equals, byte for byte, the one it had
    before, and its next three steps give exactly the outputs of an instance that never saw a
    crafted blob."""
    cases, results = state_results
    for key, (_, _, by_id) in results.items():
        touched = [cases[i] for i, r in by_id.items() if r["refused_at"] and not r["untouched"]]
        assert not touched, (key, touched[:3])


def test_accepted_crafted_states_never_report_ok_with_non_finite_outputs(state_results):
    """A crafted record that passes every check is run for three steps, reading all outputs after the
    restore and after each step: fmi2GetReal never returns fmi2OK with a NaN or an infinity, nor with
    a steer or camber angle outside the model's range (|delta|, |psi| <= MAX_ANGLE, which the reader
    and the integrator enforce). Some must be accepted and run on (values in range, shifted times,
    other flags), or this proves nothing."""
    cases, results = state_results
    for key, (_, _, by_id) in results.items():
        accepted = [r for r in by_id.values() if not r["refused_at"]]
        stepped = [r for r in accepted if ("fmi2DoStep", 0) in map(tuple, r["statuses"])]
        assert len(accepted) >= 50 and len(stepped) >= 30, (key, len(accepted), len(stepped))
        nonfinite = [cases[r["id"]] for r in accepted if not r["finite_when_ok"]]
        assert not nonfinite, (key, nonfinite[:3])
        out_of_range = [cases[r["id"]] for r in accepted if not r["angles_in_range"]]
        assert not out_of_range, (key, out_of_range[:3])


def test_both_fmus_and_both_allocators_agree_on_every_crafted_state(state_results):
    """Castor.fmu and CastorNative.fmu run one component: from the same scenario they save the same
    bytes, and every crafted record gets the same statuses and the same outputs from both, with the
    default and with the checking allocator (a read of uninitialized or freed memory would differ)."""
    cases, results = state_results
    reference = results[("CastorNative", "default")][2]
    for key, (_, _, by_id) in results.items():
        for i, r in by_id.items():
            other = reference[i]
            assert r["blob_sha"] == other["blob_sha"], (key, cases[i]["scenario"])
            assert (r["trace"], r["values"]) == (other["trace"], other["values"]), (key, cases[i], r["statuses"],
                                                                                   other["statuses"])


def test_no_accepted_state_is_discarded_unless_a_real_run_is(state_results):
    """The accepted-then-Discard detector: a crafted record that passes validation and whose next steps
    end in fmi2Discard is a state the model could not be in, unless a real run from the scenario's
    point, with the record's inputs set by fmi2SetReal, discards at the same steps (issue 30: seven
    such records were accepted before the integrator's fields were bounded by a replay of its step)."""
    cases, results = state_results
    for key, (_, _, by_id) in results.items():
        unreachable = [(cases[i], r["steps"], r["real_steps"], r["messages"][-1:]) for i, r in by_id.items()
                       if not r["refused_at"] and 2 in r["steps"] and r["real_steps"] != r["steps"]]
        assert not unreachable, (key, unreachable[:3])


def test_reachable_variants_are_accepted(state_results):
    """Records altered only in ways a real run reaches (inputs set since the last step, a parameter set
    to its own value, more evaluations counted, a pending lift-off message, an earlier start, stale
    dense-output stages) are accepted and step on: the bounds refuse no state the model can be in."""
    cases, results = state_results
    for key, (_, _, by_id) in results.items():
        reachable = [(c, by_id[c["id"]]) for c in cases if c.get("mutation") in state_mutations.REACHABLE]
        assert len(reachable) >= 30
        refused = [(c, r["messages"][-1:]) for c, r in reachable if r["refused_at"]]
        assert not refused, (key, refused[:3])


@pytest.mark.parametrize("fmu_name", ["Castor", "CastorNative"])
def test_the_crafted_records_of_issue_30_are_refused(fmu_name, castor_fmu, native_fmu, tmp_path):
    """The fixtures (state_mutations.CRAFTED): h_abs = 1e300 with t_bound = solver_t (the next step was
    a Discard), impulse = 1e300 (reported as J_A_x = 1e300 N s), and five fuzzed records accepted and
    then discarded. Each is refused by fmi2DeSerializeFMUstate with fmi2Error and one line that quotes
    the field, and the instance is untouched."""
    fmu = castor_fmu if fmu_name == "Castor" else native_fmu
    cases = [{"kind": "struct", "scenario": scenario, "mutation": "crafted", "target": name, "seed": 0, "id": i}
             for i, (name, (scenario, _)) in enumerate(state_mutations.CRAFTED.items())]
    code, err, results = _run_worker(fmu, cases, tmp_path, "crafted", None)
    assert code == 0 and len(results) == len(cases), err
    for case, r in zip(cases, results):
        assert r["refused_at"] == "fmi2DeSerializeFMUstate" and r["statuses"][0] == ["fmi2DeSerializeFMUstate", 3], (
            case["target"], r["statuses"], r["messages"])
        assert _names_its_field(r) and "saved state is refused" in r["messages"][-1], (case["target"], r["messages"])
        assert r["untouched"], case["target"]
