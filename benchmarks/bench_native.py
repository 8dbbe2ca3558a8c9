#!/usr/bin/env python3
"""CastorNative.fmu's speed beside Castor.fmu and the toolchain's floor, measured in one run.

    python benchmarks/bench_native.py [--fmu build/Castor.fmu] [--native build/CastorNative.fmu]
                                      [--runs 31] [--json out.json]

Two comparisons (issue 19, "Speed"):

* fmpy's ``simulate_fmu`` (stop 1 s, communication step 1 ms, all outputs recorded, fmpy's defaults
  otherwise) of CastorNative.fmu, Castor.fmu and an empty pythonfmu FMU with Castor.fmu's variables
  (bench_integration.build_empty; its do_step does nothing), the toolchain's floor. The empty FMU is
  measured twice: as pythonfmu builds it (its stock export layer) and with the patched layer that
  Castor.fmu carries. A null FMU, CastorNative.fmu's archive with a binary whose every call returns
  at once (benchmarks/null_fmu.c), measures fmpy's own cost, the floor under any FMU. The same runs
  with ``validate=False`` show how much of each run is fmpy's validation of the model description.
  Goal: the native FMU costs at most a third of the empty FMU.
* the native FMU in a C host (benchmarks/native_timing_host.c: instantiate, initialize, 1000
  doSteps of 1 ms reading all outputs at every point, terminate, free; nothing printed while timed)
  against ``castor.simulate(t_end=1, dt_out=1e-3)`` in process, the same communication grid. Goal:
  at most 1.3x.

Each FMU (and each validate setting), the C host and the in-process simulation run in a worker
process of their own, started once and warmed up by one untimed run. The workers then run in turn,
one timed run each, ``--runs`` times (the order rotated every turn), so that the load of a busy
machine falls on all of them alike. Times are medians over the runs (best in parentheses); a ratio
is the median of the ratios of the runs made in the same turn. Compare ratios, not absolute numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import zipfile

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from bench_integration import build_empty  # noqa: E402  (the floor FMU, built as that benchmark does)

STOP, STEP = 1.0, 1e-3

# one timed run per line read from stdin, its figures as one JSON line
FMPY_WORKER = textwrap.dedent('''
    import json, sys, time
    from fmpy import simulate_fmu
    path, validate = sys.argv[1], sys.argv[2] == "1"
    def run():
        return simulate_fmu(path, stop_time=%r, output_interval=%r, validate=validate)   # all outputs
    run()                                                  # warm-up (imports, first extraction)
    print("ready", flush=True)
    for _ in sys.stdin:
        t0 = time.perf_counter()
        result = run()
        elapsed = time.perf_counter() - t0
        names = result.dtype.names
        print(json.dumps({"t": elapsed, "rows": len(result), "outputs": len(names) - 1}), flush=True)
''' % (STOP, STEP))  # noqa: UP031 (a code template: with format() its braces would need escaping)

SIMULATE_WORKER = textwrap.dedent('''
    import json, sys, time
    import castor
    p = castor.Parameters()
    def run():
        return castor.simulate(p, t_end=%r, dt_out=%r)
    run()                                                  # warm-up (the compiled kernel loaded)
    print("ready", flush=True)
    for _ in sys.stdin:
        t0 = time.perf_counter()
        result = run()
        elapsed = time.perf_counter() - t0
        print(json.dumps({"t": elapsed, "last_delta": float(result["delta"][-1])}), flush=True)
''' % (STOP, STEP))  # noqa: UP031 (a code template, as above)


class Worker:
    """A process that makes one timed run per line it reads and answers with one line."""

    def __init__(self, args: list[str], ready: bool = True):
        self.args = args
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, bufsize=1)
        if ready:
            line = self._readline()
            if line != "ready":
                raise RuntimeError(f"worker {args[-2:]} did not start: {line!r}")

    def _readline(self) -> str:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait(timeout=60)
            assert self.proc.stderr is not None
            raise RuntimeError(f"worker {self.args[-2:]} ended ({self.proc.returncode}): "
                               f"{self.proc.stderr.read().strip()[-2000:]}")
        return line.strip()

    def run(self) -> str:
        assert self.proc.stdin is not None
        self.proc.stdin.write("run\n")
        self.proc.stdin.flush()
        return self._readline()

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        self.proc.wait(timeout=120)


def _cc() -> str:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or "cc"


def _build(dest: pathlib.Path, native: bool) -> pathlib.Path:
    args = [sys.executable, str(REPO / "build_fmu.py"), "--out", str(dest)] + (["--native"] if native else [])
    subprocess.run(args, check=True, capture_output=True, timeout=900)
    return dest


def _replace_binary(src_fmu: pathlib.Path, dest: pathlib.Path, binary: bytes) -> pathlib.Path:
    """A copy of ``src_fmu`` with its linux64 library replaced by ``binary``."""
    with zipfile.ZipFile(src_fmu) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as out:
        for item in src.infolist():
            data = src.read(item)
            if item.filename.startswith("binaries/linux64/") and item.filename.endswith(".so"):
                data = binary
            out.writestr(item, data)
    return dest


def _with_patched_layer(empty: pathlib.Path, dest: pathlib.Path) -> pathlib.Path:
    """The empty FMU with the patched export layer that Castor.fmu carries."""
    from castor.build.export_layer import export_layer_bytes
    return _replace_binary(empty, dest, export_layer_bytes())


def _null_fmu(tmp: pathlib.Path, native: pathlib.Path) -> pathlib.Path:
    """CastorNative.fmu with null_fmu.c as its binary (every call returns at once)."""
    from castor.native.library import CSRC
    lib = tmp / "null.so"
    subprocess.run([_cc(), "-O2", "-shared", "-fPIC", f"-I{CSRC}", "-o", str(lib), str(HERE / "null_fmu.c")],
                   check=True, capture_output=True, timeout=300)
    return _replace_binary(native, tmp / "Null.fmu", lib.read_bytes())


def _host(tmp: pathlib.Path, native: pathlib.Path) -> tuple[list[str], int]:
    """The timing host's command line (one run per stdin line) for the unzipped native FMU, and the
    number of outputs it reads (delta first: it reports the first one)."""
    from fmpy import read_model_description
    exe = tmp / "native_timing_host"
    subprocess.run([_cc(), "-O2", "-o", str(exe), str(HERE / "native_timing_host.c"), "-ldl"], check=True,
                   capture_output=True, timeout=300)
    unzipped = tmp / "CastorNative"
    with zipfile.ZipFile(native) as z:
        z.extractall(unzipped)
    md = read_model_description(str(native))
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    outputs.sort(key=lambda v: v.name != "delta")
    vrs = ",".join(str(v.valueReference) for v in outputs)
    cmd = [str(exe), str(unzipped), md.coSimulation.modelIdentifier, md.guid, repr(STOP), repr(STEP), "0", vrs]
    return cmd, len(outputs)


def _ms(values: list[float]) -> str:
    return f"{statistics.median(values) * 1e3:.2f} ms ({min(values) * 1e3:.2f})"


def _ratio(a: list[float], b: list[float]) -> float:
    """The median of the ratios of the runs made in the same turn."""
    return statistics.median(x / y for x, y in zip(a, b))


LABELS = {"native": "CastorNative.fmu", "castor": "Castor.fmu", "empty_stock": "empty pythonfmu FMU, stock layer",
          "empty_patched": "empty pythonfmu FMU, patched layer", "null": "null FMU (fmpy's own cost)"}
MODES = ("validate", "novalidate")


def measure(castor_fmu: pathlib.Path | None, native_fmu: pathlib.Path | None, runs: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench_native_") as name:
        tmp = pathlib.Path(name)
        castor_fmu = castor_fmu or _build(tmp / "Castor.fmu", native=False)
        native_fmu = native_fmu or _build(tmp / "CastorNative.fmu", native=True)
        (tmp / "empty").mkdir()
        empty_stock = build_empty(tmp / "empty", castor_fmu)
        fmus = {"native": native_fmu, "castor": castor_fmu, "empty_stock": empty_stock,
                "empty_patched": _with_patched_layer(empty_stock, tmp / "EmptyPatched.fmu"),
                "null": _null_fmu(tmp, native_fmu)}
        host_cmd, n_outputs = _host(tmp, native_fmu)
        workers: dict[str, Worker] = {}
        try:
            for key, path in fmus.items():
                for mode in MODES:
                    workers[f"fmpy_{key}_{mode}"] = Worker(
                        [sys.executable, "-c", FMPY_WORKER, str(path), "1" if mode == "validate" else "0"])
            workers["simulate"] = Worker([sys.executable, "-c", SIMULATE_WORKER])
            workers["host"] = Worker(host_cmd, ready=False)
            workers["host"].run()                                          # its warm-up
            samples: dict[str, list[float]] = {}
            recorded: dict[str, list[int]] = {}
            last: dict[str, float] = {}
            order = list(workers)
            for turn in range(runs):
                shift = turn % len(order)
                for key in order[shift:] + order[:shift]:
                    answer = workers[key].run()
                    if key == "host":
                        _, total, steps, value = answer.split()
                        samples.setdefault("host_total", []).append(float(total))
                        samples.setdefault("host_steps", []).append(float(steps))
                        last["host"] = float(value)
                        continue
                    out = json.loads(answer)
                    samples.setdefault(key, []).append(out["t"])
                    if key == "simulate":
                        last["simulate"] = out["last_delta"]
                    else:
                        recorded[key] = [out["rows"], out["outputs"]]
        finally:
            for worker in workers.values():
                worker.close()
    return {"samples": samples, "recorded": recorded, "last": last, "host_outputs": n_outputs, "runs": runs}


def report(figures: dict) -> None:
    samples, last = figures["samples"], figures["last"]
    n_steps = round(STOP / STEP)
    print(f"fmpy simulate_fmu: stop {STOP:g} s, communication step {STEP * 1e3:g} ms, all outputs recorded; "
          f"{figures['runs']} interleaved runs per worker; medians (best); ratios: medians of the per-turn "
          f"ratios; Python {sys.version.split()[0]}")
    print()
    print("| simulate_fmu | validate=True (fmpy's default) | / empty, stock layer | / empty, patched layer "
          "| validate=False | / empty, stock layer | / empty, patched layer |")
    print("|---|---|---|---|---|---|---|")
    for key, label in LABELS.items():
        cells = [label]
        for mode in MODES:
            mine = samples[f"fmpy_{key}_{mode}"]
            cells += [_ms(mine), f"{_ratio(mine, samples[f'fmpy_empty_stock_{mode}']):.2f}x",
                      f"{_ratio(mine, samples[f'fmpy_empty_patched_{mode}']):.2f}x"]
        print("| " + " | ".join(cells) + " |")
    print()
    print("Goal: CastorNative.fmu <= 1/3 of the empty pythonfmu FMU (0.33x).")
    print()
    print("| above fmpy's own cost (each run minus the null FMU's run of the same turn) | validate=True "
          "| / empty, stock layer | / empty, patched layer | validate=False | / empty, stock layer "
          "| / empty, patched layer |")
    print("|---|---|---|---|---|---|---|")
    for key in ("native", "castor", "empty_stock", "empty_patched"):
        cells = [LABELS[key]]
        for mode in MODES:
            null = samples[f"fmpy_null_{mode}"]
            own = {k: [x - y for x, y in zip(samples[f"fmpy_{k}_{mode}"], null)]
                   for k in (key, "empty_stock", "empty_patched")}
            cells += [f"{statistics.median(own[key]) * 1e3:.2f} ms",
                      f"{statistics.median(own[key]) / statistics.median(own['empty_stock']):.2f}x",
                      f"{statistics.median(own[key]) / statistics.median(own['empty_patched']):.2f}x"]
        print("| " + " | ".join(cells) + " |")
    print()
    print(f"| same grid: {n_steps} steps of {STEP * 1e3:g} ms, {figures['host_outputs']} outputs read at every "
          "point | median (best) | per step | / castor.simulate |")
    print("|---|---|---|---|")
    for label, key in (("CastorNative.fmu in a C host: the doStep + getReal loop", "host_steps"),
                       ("CastorNative.fmu in a C host: instantiate to free", "host_total"),
                       ("castor.simulate(t_end=1, dt_out=1e-3), in process", "simulate")):
        print(f"| {label} | {_ms(samples[key])} | {statistics.median(samples[key]) / n_steps * 1e6:.2f} us "
              f"| {_ratio(samples[key], samples['simulate']):.2f}x |")
    print()
    print("Goal: the C host <= 1.3x castor.simulate.")
    print()
    print(f"Check: delta(1 s) from the C host {last['host']!r}, from castor.simulate {last['simulate']!r} "
          f"(|difference| {abs(last['host'] - last['simulate']):.1e}).")
    shapes = {f"{rows} rows x {outputs} outputs" for rows, outputs in figures["recorded"].values()}
    print(f"simulate_fmu recorded {' / '.join(sorted(shapes))} in every run of every FMU"
          if len(shapes) == 1 else f"simulate_fmu recorded: {figures['recorded']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", type=pathlib.Path, default=None, help="Castor.fmu (default: build one)")
    parser.add_argument("--native", type=pathlib.Path, default=None, help="CastorNative.fmu (default: build one)")
    parser.add_argument("--runs", type=int, default=31, help="timed runs per worker (default 31)")
    parser.add_argument("--json", type=pathlib.Path, default=None, help="write the raw figures as JSON")
    args = parser.parse_args(argv)
    figures = measure(args.fmu, args.native, args.runs)
    report(figures)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
