"""Driving Castor.fmu with fmpy: one instance, many runs.

:class:`CastorFMU` extracts the FMU and reads its model description once,
instantiates it once and resets it between runs (re-instantiating only
after a fatal error). Every run checks that it reached its stop time: an
FMU that refuses a step returns the part computed so far together with the
error and the FMU's log messages, never a silently truncated result.
"""

from __future__ import annotations

import itertools
import math
import pathlib
import shutil
from ctypes import byref
from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping, Union

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi1 import calloc, free

from .builder import DEFAULT_FMU_PATH

__all__ = ["CastorFMU", "FmuRunResult", "FmuError", "run_fmu", "INPUT_NAMES", "parse_boolean", "parse_integer"]

InputSignal = Union[float, Callable[[float], float]]
from castor.physics.variables import INPUT_NAMES, Variable, typed_value  # noqa: E402  (re-exported)
STATUS_LABELS = ("ok", "warning", "discard", "error", "fatal", "pending")
TIME_EPS = 1e-9  # s; relative slack when checking that a run reached its stop time


def parse_boolean(name: str, value: object) -> bool:
    """A Boolean variable's value: a bool, 0 or 1, or the text true/false (any case); else ValueError."""
    return typed_value(Variable(name, "parameter", "-", "", kind="Boolean"), value)


def parse_integer(name: str, value: object) -> int:
    """An Integer variable's value: an int, an integral float or its text; else ValueError."""
    return typed_value(Variable(name, "parameter", "1", "", kind="Integer"), value)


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

    def raise_for_error(self) -> "FmuRunResult":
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
        path = pathlib.Path(fmu_path)
        if not path.is_file():
            raise FileNotFoundError(f"Castor.fmu not found at {path}: build it with 'castor build' "
                                    "or 'python build_fmu.py'")
        self.path = path
        self.instance_name = f"{instance_name}#{next(_INSTANCE_COUNTER)}"   # unique: logs are routed by it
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
    def _instantiate(self) -> None:
        md = self.model_description
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzip_dir,
                              modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=self.instance_name)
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
            try:
                self._fmu.terminate()
            except FMICallException:
                pass
            self._free()
        _LOG_ROUTER.unregister(self.instance_name)
        shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def __enter__(self) -> "CastorFMU":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- values
    def _check_names(self, names: Iterable[str], causality: str) -> None:
        for name in names:
            var = self.variables.get(name)
            if var is None or var.causality != causality:
                allowed = sorted(n for n, v in self.variables.items() if v.causality == causality)
                raise ValueError(f"unknown {causality} '{name}': allowed {', '.join(allowed)}")

    def _set(self, values: Mapping[str, float | bool]) -> None:
        reals = [(self.variables[n].valueReference, float(v)) for n, v in values.items()
                 if self.variables[n].type == "Real"]
        bools = [(self.variables[n].valueReference, parse_boolean(n, v)) for n, v in values.items()
                 if self.variables[n].type == "Boolean"]
        ints = [(self.variables[n].valueReference, parse_integer(n, v)) for n, v in values.items()
                if self.variables[n].type == "Integer"]
        if reals:
            self._fmu.setReal([r for r, _ in reals], [v for _, v in reals])
        if bools:
            self._fmu.setBoolean([r for r, _ in bools], [v for _, v in bools])
        if ints:
            self._fmu.setInteger([r for r, _ in ints], [v for _, v in ints])

    def get(self, names: Iterable[str]) -> dict[str, float]:
        """Current values of the named variables."""
        names = list(names)
        reals = [n for n in names if self.variables[n].type == "Real"]
        bools = [n for n in names if self.variables[n].type == "Boolean"]
        ints = [n for n in names if self.variables[n].type == "Integer"]
        out: dict[str, float] = {}
        if ints:
            out.update(zip(ints, map(float, self._fmu.getInteger(
                [self.variables[n].valueReference for n in ints]))))
        if reals:
            out.update(zip(reals, self._fmu.getReal([self.variables[n].valueReference for n in reals])))
        if bools:
            out.update(zip(bools, map(float, self._fmu.getBoolean(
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
                   inputs: Mapping[str, InputSignal] | None = None, start_time: float = 0.0,
                   step_size: float = 1e-3) -> None:
        """Reset (if used), set parameters and initial inputs, and initialize at start_time [s]."""
        parameters = dict(parameters or {})
        inputs = dict(inputs or {})
        self._check_names(parameters, "parameter")
        self._check_names(inputs, "input")
        self.messages.clear()
        if self._used:
            self._call("fmi2Reset", self._fmu.reset)
        self._used = True
        self._call("fmi2SetupExperiment", self._fmu.setupExperiment, None, start_time)
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)
        self._call("fmi2SetReal", self._set, parameters)
        self._call("fmi2SetReal", self._set, self.input_values(inputs, start_time, step_size))
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)
        self.time = start_time

    def step(self, step_size: float, inputs: Mapping[str, float] | None = None) -> None:
        """Set the inputs (values for this step) and do one communication step."""
        if inputs:
            self._call("fmi2SetReal", self._set, dict(inputs))
        self._call("fmi2DoStep", self._fmu.doStep, self.time, step_size)
        self.time += step_size

    def get_state(self):
        """FMU state (fmi2GetFMUstate)."""
        return self._fmu.getFMUstate()

    def set_state(self, state, time: float) -> None:
        """Restore an FMU state taken at ``time`` [s]."""
        self._fmu.setFMUstate(state)
        self.time = time

    def free_state(self, state) -> None:
        """Release an FMU state (fmi2FreeFMUstate)."""
        self._fmu.freeFMUstate(state)

    def serialize_state(self, state) -> bytes:
        return bytes(self._fmu.serializeFMUstate(state))

    def deserialize_state(self, data: bytes):
        return self._fmu.deSerializeFMUstate(bytes(data))

    def run(self, parameters: Mapping[str, float | bool] | None = None,
            inputs: Mapping[str, InputSignal] | None = None, stop_time: float = 1.0,
            step_size: float = 1e-3, outputs: Iterable[str] | None = None,
            start_time: float = 0.0) -> FmuRunResult:
        """One run from start_time to stop_time [s] with fixed communication steps [s].

        Inputs are constants or functions of time, evaluated at the start of
        each step. Returns what was computed, with the error if a call failed.
        """
        if not (math.isfinite(step_size) and step_size > 0):
            raise ValueError(f"step_size = {step_size!r} is invalid: allowed > 0")
        if not (math.isfinite(stop_time) and stop_time > start_time):
            raise ValueError(f"stop_time = {stop_time!r} is invalid: allowed > start_time")
        names = list(self.output_names if outputs is None else outputs)
        self._check_names(names, "output")
        inputs = dict(inputs or {})
        n_steps = int(round((stop_time - start_time) / step_size))
        times: list[float] = []
        rows: list[dict[str, float]] = []
        error = None
        # constants are set once (the FMU holds its inputs); functions of time at every step
        varying = {n: s for n, s in inputs.items() if callable(s)}
        if callable(inputs.get("y_support")) and "vy_support" not in inputs:
            varying["vy_support"] = None      # the secant rate goes with a y_support function
        reals = [n for n in names if self.variables[n].type == "Real"]
        vrs = [self.variables[n].valueReference for n in reals]
        others = [n for n in names if n not in reals]
        try:
            self.initialize(parameters, inputs, start_time, step_size)
            times.append(start_time)
            rows.append(self.get(names))
            do_step, get_real = self._fmu.doStep, self._fmu.getReal
            for i in range(n_steps):
                t = start_time + i * step_size
                if varying:
                    values = self.input_values(inputs, t, step_size)
                    self._call("fmi2SetReal", self._set, {n: values[n] for n in varying})
                self._call("fmi2DoStep", do_step, self.time, step_size)
                self.time = start_time + (i + 1) * step_size     # no accumulated round-off
                times.append(self.time)
                row = dict(zip(reals, self._call("fmi2GetReal", get_real, vrs))) if reals else {}
                if others:
                    row.update(self.get(others))
                rows.append(row)
        except FmuError as exc:
            error = exc
        data = {n: np.array([r[n] for r in rows]) for n in names}
        return FmuRunResult(np.array(times), data, stop_time, error, list(self.messages))


def run_fmu(fmu_path: str | pathlib.Path = DEFAULT_FMU_PATH, **kwargs) -> FmuRunResult:
    """Open Castor.fmu, do one :meth:`CastorFMU.run` and close it."""
    with CastorFMU(fmu_path) as fmu:
        return fmu.run(**kwargs)
