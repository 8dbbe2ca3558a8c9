"""The runs the fit method fits (`castor.analysis.sweep`, method "fit"): one steer response per
point, on a fixed grid of communication points, from straight rolling with a small initial steer
rate. Two ways to one response:

- `library_run` (the default): in this process, on the compiled castor library's castor_sim
  (`castor.physics.simulation.CompiledStepper`), advanced to each communication point as both
  FMUs' fmi2DoStep advances it: castor_sim_advance with the same step budget
  (MAX_STEPS_PER_DO_STEP) and the same check of the outputs there, from the same start
  (t_bound infinite, the inputs held from the start time). Castor.fmu carries this library's
  bytes and CastorNative.fmu is compiled from its sources, so the response is the FMUs' bit for
  bit (tests/test_fit_runs.py). A worker needs no FMU and no embedded Python.
- `fmu_run`: through an FMU under fmpy (`castor.host.runner.CastorFMU`, Castor.fmu or
  CastorNative.fmu), one instance per process and thread, opened on its first run and reset
  between runs: the FMU-driven sweep, for an FMU built elsewhere or to check the FMU itself.

A run that stops early (the castor diverged past the model's range, a step's budget ran out)
returns the part computed so far and the reason, as `castor.host.runner.CastorFMU.run` does.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from castor.spec.errors import CastorError, IntegrationError
from castor.spec.inputs import PiecewiseInputs
from castor.spec.parameters import Parameters
from castor.spec.schema import MAX_STEPS_PER_DO_STEP
from castor.spec.variables import OUTPUT_NAMES

__all__ = ["Response", "library_run", "fmu_run", "library_available", "preload", "WorkerStartError"]

_DELTA = OUTPUT_NAMES.index("delta")


@dataclass(frozen=True)
class Response:
    """The steer angle delta [rad] at the communication points t [s] of one run; ``error`` says
    why the run stopped before its stop time ("" when it reached it)."""

    t: np.ndarray
    delta: np.ndarray
    error: str = ""


class WorkerStartError(CastorError, RuntimeError):
    """What the runs of a sweep need could not be set up (the compiled library, an FMU that does
    not open, a worker process that died): one error that names the cause."""


def library_available() -> None:
    """Nothing if the compiled castor library loads; else WorkerStartError saying why (then the fit
    runs only through an FMU: pass its path)."""
    from castor.native.library import component_library
    from castor.native.toolchain import CompileError
    try:
        component_library()
    except CompileError as exc:
        raise WorkerStartError(f"the fit method in process needs the compiled castor library ({exc}); or run it "
                               "through an FMU: pass its path (--fmu build/Castor.fmu)") from None


def preload() -> None:
    """Import and load what `library_run` and the fit need (scipy, through the simulation module and
    the fit; the harness's grid; the compiled library, if it loads): in a process about to fork
    workers, so that each starts with them (importing them takes a worker about half a second)."""
    from castor.host import runner  # noqa: F401
    from castor.native.library import load_library
    from castor.physics import simulation  # noqa: F401
    from . import fit  # noqa: F401
    load_library()           # None when unavailable: `library_available` says why


def library_run(params: Parameters, v: float, F_load: float, stop_time: float, step: float) -> Response:
    """delta [rad] of ``params`` from t = 0 to ``stop_time`` [s] in communication steps of ``step``
    [s] at forward speed v [m/s] and vertical load F_load [N], in this process: the FMUs' own
    sequence of castor_sim_advance calls (see the module's docstring)."""
    from castor.host.runner import plan_steps        # the FMU harness's grid: one rule for both
    from castor.native.library import component_library
    from castor.physics.simulation import CompiledStepper
    library_available()
    lib = component_library().lib
    start = 0.0
    n_full, last = plan_steps(start, stop_time, step)
    n_steps = n_full + (1 if last > 0 else 0)
    times = np.empty(n_steps + 1)
    delta = np.empty(n_steps + 1)
    times[0] = start
    try:
        stepper = CompiledStepper(lib, params, PiecewiseInputs(v=v, F_load=F_load, t0=start), start, math.inf)
        delta[0] = stepper.output_list()[_DELTA]
    except IntegrationError as exc:
        return Response(times[:0], delta[:0], f"initialization failed: {exc}")
    advance = stepper.advance_with_outputs
    for i in range(n_steps):
        h = step if i < n_full else last
        try:
            delta[i + 1] = advance(times[i] + h, MAX_STEPS_PER_DO_STEP)[_DELTA]
        except IntegrationError as exc:
            return Response(times[:i + 1], delta[:i + 1], f"step from t = {times[i]:.9g} s failed: {exc}")
        # the harness's times (CastorFMU.run): no accumulated round-off, the last step ends on stop_time
        times[i + 1] = start + (i + 1) * step if i < n_full else stop_time
    return Response(times, delta)


_WORKER_FMUS: dict[tuple[str, int], object] = {}   # per process and thread: one open CastorFMU


def _worker_fmu(fmu_path: str):
    from castor.host.runner import CastorFMU
    key = (fmu_path, threading.get_ident())
    fmu = _WORKER_FMUS.get(key)
    if fmu is None:
        try:
            fmu = CastorFMU(fmu_path, instance_name="sweep")
        except Exception as exc:       # fmpy's and the FMU's own errors, whatever their type: one message
            raise WorkerStartError(f"the FMU {fmu_path} does not open: {type(exc).__name__}: "
                                   f"{str(exc).splitlines()[0] if str(exc) else 'no message'}") from None
        _WORKER_FMUS[key] = fmu
    return fmu


def fmu_run(fmu_path: str, params: dict, v: float, F_load: float, stop_time: float, step: float) -> Response:
    """delta [rad] of the FMU at ``fmu_path`` with the parameters ``params`` (a Parameters dict),
    as `library_run` (one open instance per process and thread, reset between runs)."""
    run = _worker_fmu(fmu_path).run(parameters=params, inputs={"v": v, "F_load": F_load}, stop_time=stop_time,
                                    step_size=step, outputs=["delta"])
    return Response(run.t, run["delta"], "" if run.error is None else str(run.error))

