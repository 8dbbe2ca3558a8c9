"""Driving Castor.fmu with fmpy: one instance, many runs.

`CastorFMU` extracts the FMU and reads its model description once,
instantiates it once and resets it between runs (re-instantiating only
after a fatal error). Every run checks that it reached its stop time: an
FMU that refuses a step returns the part computed so far together with the
error and the FMU's log messages, never a silently truncated result. A stop
time that is no multiple of the step ends with one shorter step, as fmpy's
own simulate_fmu does.

Interrupts: the slave's Python code runs in this interpreter, and pythonfmu
turns a KeyboardInterrupt raised inside it into fmi2Fatal (the run would end
as an FMU error and be kept as a shortened response). While FMI calls run,
SIGINT is therefore only recorded (`deferred_interrupts`), and the
harness raises KeyboardInterrupt between two calls: an interrupted run never
returns, it raises.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import pathlib
import re
import shutil
import signal
import threading
import zipfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from ctypes import byref
from dataclasses import dataclass, field
from types import FrameType
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi1 import calloc, free

from castor.spec.defaults import DEFAULT_EXPERIMENT, DEFAULT_FMU_PATH

__all__ = ["CastorFMU", "FmuRunResult", "FmuError", "run_fmu", "INPUT_NAMES", "parse_boolean", "parse_integer",
           "deferred_interrupts", "interrupt_pending", "plan_steps", "check_fmu_file", "MAX_STEPS"]

InputSignal = float | Callable[[float], float]
from castor.spec.errors import ArgumentError  # noqa: E402
from castor.spec.variables import INPUT_NAMES, Variable, closest_names, typed_value  # noqa: E402  (re-exported)
STATUS_LABELS = ("ok", "warning", "discard", "error", "fatal", "pending")
TIME_EPS = 1e-9  # s; relative slack when checking that a run reached its stop time
# Communication steps of one run: ~60 us each with every output recorded, so about a minute, and
# 28 columns of 1e6 rows (220 MB in memory, ~430 MB as CSV).
MAX_STEPS = 1_000_000


# ---------------------------------------------------------------- interrupts
class _Deferral:
    """SIGINT recorded instead of raised, in the main thread, while ``depth`` > 0."""

    def __init__(self) -> None:
        self.depth = 0
        self.pending = False
        self.previous: Callable[[int, FrameType | None], Any] | int | None = None    # what signal.signal returned

    def record(self, signum: int, frame: object) -> None:
        self.pending = True

    def deliver(self) -> None:
        """Hand a recorded SIGINT to the handler it was taken from (KeyboardInterrupt by default)."""
        if self.pending:
            self.pending = False
            handler = self.previous if callable(self.previous) else signal.default_int_handler
            handler(signal.SIGINT, None)


_DEFERRAL = _Deferral()


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """A block of FMI calls during which SIGINT is recorded, not raised inside the slave.

    The recorded interrupt is raised (KeyboardInterrupt, or whatever the previous handler does)
    when the outermost block ends, or earlier by `interrupt_pending` between calls. Nested
    blocks share one deferral; outside the main thread (where no handler can be set) and under an
    ignored SIGINT it does nothing.
    """
    d = _DEFERRAL
    if d.depth > 0:
        d.depth += 1
        try:
            yield
        finally:
            d.depth -= 1
        return
    if threading.current_thread() is not threading.main_thread() or not callable(signal.getsignal(signal.SIGINT)):
        yield
        return
    d.previous = signal.signal(signal.SIGINT, d.record)
    d.depth = 1
    try:
        yield
    finally:
        d.depth = 0
        signal.signal(signal.SIGINT, d.previous)
        d.deliver()     # an interrupt wins over any other exception of the block


def interrupt_pending() -> None:
    """Raise a SIGINT recorded by `deferred_interrupts` now (call it between FMI calls)."""
    if _DEFERRAL.pending:
        _DEFERRAL.deliver()


def plan_steps(start_time: float, stop_time: float, step_size: float) -> tuple[int, float]:
    """(number of full steps, length of a last shorter step or 0.0) from start_time to stop_time [s].

    A span within TIME_EPS (relative) of a whole number of steps is that number of steps, exactly
    as before; otherwise the last step is the remainder, so the run ends at stop_time.
    """
    ratio = (stop_time - start_time) / step_size
    n = int(round(ratio))
    if n >= 1 and abs(ratio - n) <= TIME_EPS * max(1.0, ratio):
        return n, 0.0
    n = int(math.floor(ratio))
    return n, stop_time - (start_time + n * step_size)


def check_fmu_file(path: str | pathlib.Path) -> pathlib.Path:
    """``path`` if it is an FMU archive (a zip file with a modelDescription.xml); else
    FileNotFoundError (no such file) or ArgumentError (a file of another kind)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Castor.fmu not found at {path}: build it with 'castor build'")
    try:
        with zipfile.ZipFile(path) as archive:
            has_description = "modelDescription.xml" in archive.namelist()
            head = archive.read("modelDescription.xml")[:4096] if has_description else b""
    except (zipfile.BadZipFile, OSError):
        raise ArgumentError(f"{path} is not an FMU: not a zip archive (build one with 'castor build')") from None
    if not has_description:
        raise ArgumentError(f"{path} is not an FMU: the archive has no modelDescription.xml")
    version = re.search(rb'fmiVersion="([^"]*)"', head)
    if version and not version.group(1).startswith(b"2."):
        raise ArgumentError(f"{path} is an FMI {version.group(1).decode(errors='replace')} FMU: castor runs FMI 2.0 "
                            "co-simulation FMUs (CastorNative3.fmu's FMI 2.0 twin is CastorNative.fmu, 'castor build "
                            "--native'; fmpy runs either)")
    return path


def parse_boolean(name: str, value: object) -> bool:
    """A Boolean variable's value: a bool, 0 or 1, or the text true/false (any case); else ValueError."""
    return bool(typed_value(Variable(name, "parameter", "-", "", kind="Boolean"), value))


def parse_integer(name: str, value: object) -> int:
    """An Integer variable's value: an int, an integral float or its text; else ValueError."""
    return int(typed_value(Variable(name, "parameter", "1", "", kind="Integer"), value))


class FmuError(RuntimeError):
    """An FMI call failed; carries the call, the status and the FMU's log messages."""

    def __init__(self, call: str, status: int, messages: list[str]) -> None:
        self.call = call
        self.status = status
        self.messages = list(messages)
        label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else "illegal"
        detail = messages[-1] if messages else "no log message"
        super().__init__(f"{call} returned {label}: {detail}")


@dataclass
class FmuRunResult:
    """Outputs of one FMU run; ``ok`` is False when it stopped before its stop time."""

    t: np.ndarray
    data: dict[str, np.ndarray]
    stop_time: float
    error: FmuError | None = None
    messages: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.error is None and len(self.t) > 0 and \
            abs(self.t[-1] - self.stop_time) <= TIME_EPS * max(1.0, abs(self.stop_time))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.t if name == "time" else self.data[name]

    def raise_for_error(self) -> FmuRunResult:
        """Raise the run's FmuError (or a RuntimeError if it stopped short); return self if ok."""
        if self.error is not None:
            raise self.error
        if not self.ok:
            raise RuntimeError(f"FMU run stopped at t = {self.t[-1] if len(self.t) else math.nan} s "
                               f"before its stop time {self.stop_time} s")
        return self


class _LogRouter:
    """One FMI logger for every instance in the process, routing by instance name.

    fmpy's native logger proxy (which formats the variadic message) keeps a
    single global slot: the last callbacks registered would receive every
    instance's messages. All instances therefore share one callbacks struct.
    """

    def __init__(self) -> None:
        self.sinks: dict[str, list[str]] = {}
        self.callbacks: fmi2CallbackFunctions | None = None

    def _log(self, component, instance, status, category, message) -> None:
        sink = self.sinks.get(instance.decode("utf-8", "replace") if instance else "")
        if sink is not None:
            text = message.decode("utf-8", "replace") if message else ""
            label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else str(status)
            sink.append(f"[{label}] {text}")

    def register(self, instance_name: str, sink: list[str]) -> fmi2CallbackFunctions:
        if self.callbacks is None:
            from fmpy.logging import addLoggerProxy
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(byref(callbacks))
            self.callbacks = callbacks
        self.sinks[instance_name] = sink
        return self.callbacks

    def unregister(self, instance_name: str) -> None:
        self.sinks.pop(instance_name, None)


_LOG_ROUTER = _LogRouter()
_LOADED_LIBRARIES: list = []   # pythonfmu libraries are never unloaded (see CastorFMU._free)
_ABANDONED_INSTANCES: list = []  # instances after fmi2Fatal: never freed (see CastorFMU._call)
_INSTANCE_COUNTER = itertools.count()


class CastorFMU:
    """A Castor.fmu instance driven through fmpy.

    Args:
        fmu_path: path of Castor.fmu (default: build/Castor.fmu in the working directory).
        instance_name: FMI instance name.
    """

    def __init__(self, fmu_path: str | pathlib.Path = DEFAULT_FMU_PATH, instance_name: str = "castor") -> None:
        path = check_fmu_file(fmu_path)
        self.path = path
        self.instance_name = f"{instance_name}#{next(_INSTANCE_COUNTER)}"   # unique: logs are routed by it
        # SIGINT held: a KeyboardInterrupt raised early in the first import of lxml (fmpy's XML parser;
        # lxml 6.2) is lost there, and the interrupted command ran on to the end
        with deferred_interrupts():
            self.model_description = read_model_description(str(path))
        self.unzip_dir = extract(str(path))
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.parameter_names = tuple(n for n, v in self.variables.items() if v.causality == "parameter")
        self.output_names = tuple(n for n, v in self.variables.items() if v.causality == "output")
        self.messages: list[str] = []
        self._callbacks = _LOG_ROUTER.register(self.instance_name, self.messages)
        self._fmu: FMU2Slave | None = None
        self._used = False
        self.time = math.nan
        self._instantiate()

    # ---------------------------------------------------------------- set-up
    @property
    def _slave(self) -> FMU2Slave:
        """The FMU instance; RuntimeError once it is closed."""
        if self._fmu is None:
            raise RuntimeError(f"the FMU instance {self.instance_name} is closed")
        return self._fmu

    def _instantiate(self) -> None:
        md = self.model_description
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzip_dir,
                              modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=self.instance_name)
        with deferred_interrupts():       # the slave's constructor runs Python code
            self._fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        self._used = False

    def _free(self) -> None:
        """fmi2FreeInstance without unloading the shared library.

        Unloading a pythonfmu library in a Python host corrupts the heap
        (PythonFMU issues #228, #229; FMPy #147 suggests keeping it loaded):
        the library stays mapped until the process ends.
        """
        if self._fmu is not None:
            self._fmu.fmi2FreeInstance(self._fmu.component)
            _LOADED_LIBRARIES.append(self._fmu.dll)
            self._fmu = None

    def close(self) -> None:
        """Free the instance and remove the extracted files."""
        if self._fmu is not None:
            with deferred_interrupts():
                try:
                    self._fmu.terminate()
                except FMICallException:
                    pass
                self._free()
        _LOG_ROUTER.unregister(self.instance_name)
        shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def __enter__(self) -> CastorFMU:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- values
    def _check_names(self, names: Iterable[str], causality: str) -> None:
        for name in names:
            var = self.variables.get(name)
            if var is None or var.causality != causality:
                allowed = sorted(n for n, v in self.variables.items() if v.causality == causality)
                raise ArgumentError(f"unknown {causality} '{name}': {closest_names(name, allowed)}")

    def _set(self, values: Mapping[str, float | bool]) -> None:
        reals = [(self.variables[n].valueReference, float(v)) for n, v in values.items()
                 if self.variables[n].type == "Real"]
        bools = [(self.variables[n].valueReference, parse_boolean(n, v)) for n, v in values.items()
                 if self.variables[n].type == "Boolean"]
        ints = [(self.variables[n].valueReference, parse_integer(n, v)) for n, v in values.items()
                if self.variables[n].type == "Integer"]
        if reals:
            self._slave.setReal([r for r, _ in reals], [v for _, v in reals])
        if bools:
            self._slave.setBoolean([r for r, _ in bools], [v for _, v in bools])
        if ints:
            self._slave.setInteger([r for r, _ in ints], [v for _, v in ints])

    def get(self, names: Iterable[str]) -> dict[str, float]:
        """Current values of the named variables."""
        names = list(names)
        reals = [n for n in names if self.variables[n].type == "Real"]
        bools = [n for n in names if self.variables[n].type == "Boolean"]
        ints = [n for n in names if self.variables[n].type == "Integer"]
        out: dict[str, float] = {}
        if ints:
            out.update(zip(ints, map(float, self._slave.getInteger(
                [self.variables[n].valueReference for n in ints]))))
        if reals:
            out.update(zip(reals, self._slave.getReal([self.variables[n].valueReference for n in reals])))
        if bools:
            out.update(zip(bools, map(float, self._slave.getBoolean(
                [self.variables[n].valueReference for n in bools]))))
        return out

    @staticmethod
    def input_values(inputs: Mapping[str, InputSignal], t: float, h: float) -> dict[str, float]:
        """Input values for the step [t, t + h]; a y_support function without vy_support
        gets the secant rate, so the FMU's linear ramp meets y_support(t + h)."""
        values = {n: (float(s(t)) if callable(s) else float(s)) for n, s in inputs.items()}
        y = inputs.get("y_support")
        if callable(y) and "vy_support" not in inputs:
            values["vy_support"] = (float(y(t + h)) - values["y_support"]) / h
        return values

    # ---------------------------------------------------------------- stepping
    def _call(self, name: str, fn: Callable, *args):
        try:
            return fn(*args)
        except FMICallException as exc:
            status = getattr(exc, "status", 3)
            if status >= 4:
                # fatal: pythonfmu has already released the instance's Python objects
                # (cleanPyObject) without clearing its pointers, so fmi2FreeInstance would
                # release them twice and corrupt the heap. Abandon it; use a new one.
                _ABANDONED_INSTANCES.append(self._fmu)
                self._fmu = None
                self._instantiate()
            raise FmuError(name, status, [m for m in self.messages]) from None

    def initialize(self, parameters: Mapping[str, float | bool] | None = None,
                   inputs: Mapping[str, InputSignal] | None = None,
                   start_time: float = DEFAULT_EXPERIMENT.start_time,
                   step_size: float = DEFAULT_EXPERIMENT.step_size) -> None:
        """Reset (if used), set parameters and initial inputs, and initialize at start_time [s]."""
        parameters = dict(parameters or {})
        inputs = dict(inputs or {})
        self._check_names(parameters, "parameter")
        self._check_names(inputs, "input")
        self.messages.clear()
        with deferred_interrupts():
            if self._used:
                self._call("fmi2Reset", self._slave.reset)
            self._used = True
            self._call("fmi2SetupExperiment", self._slave.setupExperiment, None, start_time)
            self._call("fmi2EnterInitializationMode", self._slave.enterInitializationMode)
            self._call("fmi2SetReal", self._set, parameters)
            self._call("fmi2SetReal", self._set, self.input_values(inputs, start_time, step_size))
            self._call("fmi2ExitInitializationMode", self._slave.exitInitializationMode)
        self.time = start_time

    def set(self, values: Mapping[str, float | bool]) -> None:
        """Set variables by name (FmuError naming the FMU's message when refused)."""
        with deferred_interrupts():
            self._call("fmi2SetReal", self._set, dict(values))

    def step(self, step_size: float, inputs: Mapping[str, float] | None = None) -> None:
        """Set the inputs (values for this step) and do one communication step."""
        with deferred_interrupts():
            if inputs:
                self._call("fmi2SetReal", self._set, dict(inputs))
            self._call("fmi2DoStep", self._slave.doStep, self.time, step_size)
            self.time += step_size

    def get_state(self):
        """FMU state (fmi2GetFMUstate)."""
        with deferred_interrupts():
            return self._slave.getFMUstate()

    def set_state(self, state, time: float) -> None:
        """Restore an FMU state taken at ``time`` [s]."""
        with deferred_interrupts():
            self._slave.setFMUstate(state)
        self.time = time

    def free_state(self, state) -> None:
        """Release an FMU state (fmi2FreeFMUstate)."""
        self._slave.freeFMUstate(state)

    def serialize_state(self, state) -> bytes:
        return bytes(self._slave.serializeFMUstate(state))

    def deserialize_state(self, data: bytes):
        return self._slave.deSerializeFMUstate(bytes(data))

    def run(self, parameters: Mapping[str, float | bool] | None = None,
            inputs: Mapping[str, InputSignal] | None = None, stop_time: float = DEFAULT_EXPERIMENT.stop_time,
            step_size: float = DEFAULT_EXPERIMENT.step_size, outputs: Iterable[str] | None = None,
            start_time: float = DEFAULT_EXPERIMENT.start_time, on_step: Callable[[int], None] | None = None
            ) -> FmuRunResult:
        """One run from start_time to stop_time [s] with fixed communication steps [s] (a last
        shorter one when the span is no multiple of the step, see `plan_steps`).

        Inputs are constants or functions of time, evaluated at the start of
        each step. Constants are set once: the FMU holds them, and a support moved by
        constants (vy_support, ay_support, r_support, rd_support, ax_support nonzero) carries
        on from start_time as in castor.simulate (docs/fmu_interface.md, Communication steps);
        ``on_step`` is called with the number of steps done after each
        (a progress bar). Returns what was computed, with the error if a call failed;
        ArgumentError for a step, a stop time or more than MAX_STEPS steps that
        cannot run; KeyboardInterrupt (never an FMU error) on SIGINT.
        """
        if not (math.isfinite(step_size) and step_size > 0):
            raise ArgumentError(f"step_size = {step_size!r} is invalid: allowed a finite number > 0 [s]")
        if not (math.isfinite(stop_time) and stop_time > start_time):
            raise ArgumentError(f"stop_time = {stop_time!r} is invalid: allowed a finite number > start_time "
                                f"= {start_time!r} [s]")
        n_full, last = plan_steps(start_time, stop_time, step_size)
        n_steps = n_full + (1 if last > 0 else 0)
        if n_steps > MAX_STEPS:
            raise ArgumentError(f"a run of {stop_time - start_time:g} s in steps of {step_size:g} s is "
                                f"{n_steps:.3g} communication steps: allowed at most {MAX_STEPS:.0e} per run")
        names = list(self.output_names if outputs is None else outputs)
        self._check_names(names, "output")
        inputs = dict(inputs or {})
        # constants are set once (the FMU holds its inputs); functions of time at every step
        varying: dict[str, InputSignal | None] = {n: s for n, s in inputs.items() if callable(s)}
        if callable(inputs.get("y_support")) and "vy_support" not in inputs:
            varying["vy_support"] = None      # the secant rate goes with a y_support function
        reals = [n for n in names if self.variables[n].type == "Real"]
        vrs = [self.variables[n].valueReference for n in reals]
        others = [n for n in names if n not in reals]
        times = np.empty(n_steps + 1)
        table = np.empty((n_steps + 1, len(reals)))
        other_table = np.empty((n_steps + 1, len(others)))
        filled = 0
        error = None
        with deferred_interrupts():
            try:
                self.initialize(parameters, inputs, start_time, step_size)
                times[0] = start_time
                self._record(0, reals, vrs, others, table, other_table)
                filled = 1
                do_step = self._slave.doStep
                for i in range(n_steps):
                    h = step_size if i < n_full else last
                    t = start_time + i * step_size
                    interrupt_pending()
                    if varying:
                        values = self.input_values(inputs, t, h)
                        self._call("fmi2SetReal", self._set, {n: values[n] for n in varying})
                    self._call("fmi2DoStep", do_step, self.time, h)
                    # no accumulated round-off; the last shorter step ends on stop_time itself
                    self.time = start_time + (i + 1) * step_size if i < n_full else stop_time
                    times[i + 1] = self.time
                    self._record(i + 1, reals, vrs, others, table, other_table)
                    filled = i + 2
                    if on_step is not None:
                        on_step(i + 1)
                interrupt_pending()
            except FmuError as exc:
                error = exc
        data = {n: table[:filled, k] for k, n in enumerate(reals)}
        data.update({n: other_table[:filled, k] for k, n in enumerate(others)})
        return FmuRunResult(times[:filled], {n: data[n] for n in names}, stop_time, error, list(self.messages))

    def _record(self, row: int, reals: list[str], vrs: list[int], others: list[str], table: np.ndarray,
                other_table: np.ndarray) -> None:
        """The outputs after a step into row ``row`` of the run's tables."""
        if reals:
            table[row] = self._call("fmi2GetReal", self._slave.getReal, vrs)
        if others:
            got = self.get(others)
            other_table[row] = [got[n] for n in others]


def run_fmu(fmu_path: str | pathlib.Path = DEFAULT_FMU_PATH, **kwargs) -> FmuRunResult:
    """Open Castor.fmu, do one `CastorFMU.run` and close it."""
    with CastorFMU(fmu_path) as fmu:
        return fmu.run(**kwargs)
