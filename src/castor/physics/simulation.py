"""Time integration of the castor and its output quantities.

`Simulator` carries one DOP853 integrator across calls (the FMU steps it at
every communication point and restarts it only when an input jumps); `simulate`
runs a whole time history. A Simulator advances through a `Stepper`:

- `CompiledStepper`: the compiled library's castor_sim (model, integrator and
  held inputs in C: castor.native.csrc.castor_sim), the path the FMUs run;
- `ScipyStepper`: scipy's DOP853 through its public API, over the C or the numpy
  dynamics, for inputs given as functions of time and as the test oracle.

Both take the same integrator steps (the compiled DOP853 is scipy's algorithm with its
coefficients), start from the same consistent state and project input jumps alike.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
import pathlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from scipy.integrate import DOP853

from castor.native.component import declare as _declare   # the library's one signature table
from castor.io.csv_files import write_columns
from castor.oracle.dynamics import CastorDynamics
from castor.oracle.manifold import Manifold
from castor.spec.defaults import DEFAULT_EXPERIMENT
from castor.spec.errors import IntegrationError
from castor.spec.inputs import (CONSTANT_INPUTS, SCHEDULED_MOTION, InputSchedule, InputValues, PiecewiseInputs, Signal,
                                Steps)
from castor.spec.parameters import Parameters
from castor.spec.schema import FULL, MAX_ANGLE, N_FULL
from castor.spec.variables import IMPULSE_OUTPUTS, INPUT_NAMES, OUTPUTS, by_name, closest_names

from .kernel import CKernel, NumpyKernel, input_table, make_kernel, output_values, parameter_vector  # noqa: F401

__all__ = ["OUTPUT_NAMES", "OUTPUT_UNITS", "OUTPUT_DESCRIPTIONS", "IMPULSE_DESCRIPTIONS", "Simulator",
           "SimulationResult", "simulate", "Stepper", "CompiledStepper", "ScipyStepper", "MAX_ANGLE"]

OUTPUT_DESCRIPTIONS: dict[str, tuple[str, str]] = {v.name: (v.unit, v.description) for v in OUTPUTS}
OUTPUT_NAMES: tuple[str, ...] = tuple(OUTPUT_DESCRIPTIONS)
# Step-level outputs (not functions of the state): the impulse of an input jump.
IMPULSE_DESCRIPTIONS: dict[str, tuple[str, str]] = {v.name: (v.unit, v.description) for v in IMPULSE_OUTPUTS}
OUTPUT_UNITS: dict[str, str] = {k: v[0] for k, v in OUTPUT_DESCRIPTIONS.items()}
N_OUTPUTS = len(OUTPUT_NAMES)
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_MESSAGE_SIZE = 1024


def _held(inputs: InputSchedule | PiecewiseInputs) -> PiecewiseInputs | None:
    """The inputs as values held from a time on (what the compiled integrator evaluates), or None
    when they are functions of time."""
    return inputs if isinstance(inputs, PiecewiseInputs) else inputs.held()


def _held_vector(inputs: PiecewiseInputs) -> np.ndarray:
    """The held inputs in catalogue order (castor_sim's in[])."""
    return np.array([float(getattr(inputs, name)) for name in INPUT_NAMES], dtype=float)


class Stepper(Protocol):
    """How a `Simulator` advances its state and evaluates its outputs: the whole interface,
    so that the Simulator never asks which stepper it holds.

    The rules for a stepper (`CompiledStepper` and `ScipyStepper` follow them):

    - it owns its inputs (``inputs``) and evaluates the outputs with them, the inputs it integrates
      with (after `set_inputs`, held inputs carry the support point's x on);
    - a failure raises IntegrationError and leaves it at its last good time and state;
    - the outputs are in OUTPUT_NAMES order, contact_ok as 1.0 / 0.0 in lists and tables and as a
      bool in `outputs`;
    - it checks the inputs' ranges at the times it evaluates them (InputError).
    """

    @property
    def inputs(self) -> InputSchedule | PiecewiseInputs: ...
    @property
    def t(self) -> float: ...
    @property
    def s(self) -> np.ndarray: ...
    @property
    def n_rhs(self) -> int: ...
    @property
    def impulse(self) -> np.ndarray: ...
    @property
    def solver_time(self) -> float: ...
    def copy(self) -> Stepper: ...
    def advance(self, t_target: float, max_steps: float) -> None: ...
    def advance_with_outputs(self, t_target: float, max_steps: float) -> np.ndarray | list[float]:
        """`advance` to t_target [s] (>= t), then `output_list` there; IntegrationError also for
        a non-finite output (naming it)."""
    def advance_many(self, times: np.ndarray) -> np.ndarray: ...
    def set_inputs(self, inputs: InputSchedule | PiecewiseInputs) -> bool: ...
    def restart(self, t: float, s: np.ndarray, t_bound: float) -> None: ...
    def set_bound(self, t_bound: float) -> None: ...
    def outputs(self) -> dict[str, float]:
        """The outputs at the current time by name."""
    def output_list(self) -> list[float]:
        """The outputs at the current time in OUTPUT_NAMES order."""
    def output_table(self, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(outputs (n x N_OUTPUTS), q, qd (n x 6)) of states at their times [s] with the current inputs."""
    def friction_warning(self, step: float) -> str | None:
        """The FMUs' warning of stiff friction for steps of ``step`` [s] at the current state (the text
        of the compiled library's castor_sim_friction_warning, its one source), "" when there is none,
        None when it cannot be measured (no compiled library)."""


class CompiledStepper:
    """castor_sim (castor_sim.h): the model, DOP853 and the held inputs in the compiled library."""

    def __init__(self, lib: ctypes.CDLL, params: Parameters, inputs: PiecewiseInputs, t0: float,
                 t_bound: float) -> None:
        _declare(lib)
        self._lib = lib
        self._buffer = ctypes.create_string_buffer(int(lib.castor_sim_size()))
        self._par = parameter_vector(params)
        self._in = _held_vector(inputs)
        n = Manifold(CastorDynamics(params)).n_state
        self._s = np.zeros(n)
        self._out = np.zeros(N_OUTPUTS)
        self._full = np.zeros(N_FULL)
        self._impulse = np.zeros(2)
        self._p_s, self._p_out = self._s.ctypes.data_as(_DOUBLE_P), self._out.ctypes.data_as(_DOUBLE_P)
        self._p_in = self._in.ctypes.data_as(_DOUBLE_P)
        if lib.castor_sim_start(self._buffer, self._par.ctypes.data_as(_DOUBLE_P), self._p_in, inputs.t0, t0,
                                t_bound):
            raise IntegrationError("the initial velocity constraints are singular")
        self.inputs = inputs

    def copy(self) -> CompiledStepper:
        """An independent stepper in the same state (its integrator included)."""
        other = CompiledStepper.__new__(CompiledStepper)
        other.__dict__.update(self.__dict__)
        other._buffer = ctypes.create_string_buffer(self._buffer.raw, len(self._buffer))
        for name in ("_par", "_in", "_s", "_out", "_full", "_impulse"):
            setattr(other, name, getattr(self, name).copy())
        other._p_s, other._p_out = other._s.ctypes.data_as(_DOUBLE_P), other._out.ctypes.data_as(_DOUBLE_P)
        other._p_in = other._in.ctypes.data_as(_DOUBLE_P)
        return other

    def friction_warning(self, step: float) -> str:
        """The FMUs' warning of stiff friction for steps of ``step`` [s] at the current state, or ""
        (castor_sim_friction_warning: the one text both say)."""
        text = ctypes.create_string_buffer(_MESSAGE_SIZE)
        said = self._lib.castor_sim_friction_warning(self._buffer, step, text, _MESSAGE_SIZE)
        return text.value.decode("utf-8", "replace") if said else ""

    def _fail(self, code: int) -> IntegrationError:
        text = ctypes.create_string_buffer(_MESSAGE_SIZE)
        self._lib.castor_sim_message(self._buffer, code, text, _MESSAGE_SIZE)
        return IntegrationError(text.value.decode("utf-8", "replace"))

    @property
    def t(self) -> float:
        return float(self._lib.castor_sim_time(self._buffer))

    @property
    def s(self) -> np.ndarray:
        self._lib.castor_sim_state(self._buffer, self._p_s)
        return self._s.copy()

    @property
    def n_rhs(self) -> int:
        return int(self._lib.castor_sim_nfev(self._buffer))

    @property
    def impulse(self) -> np.ndarray:
        self._lib.castor_sim_impulse(self._buffer, self._impulse.ctypes.data_as(_DOUBLE_P))
        return self._impulse.copy()

    @property
    def solver_time(self) -> float:
        return float(self._lib.castor_sim_solver_time(self._buffer))

    def advance(self, t_target: float, max_steps: float = 1e18) -> None:
        code = self._lib.castor_sim_advance(self._buffer, t_target, max_steps, None)
        if code:
            raise self._fail(code)

    def advance_with_outputs(self, t_target: float, max_steps: float = 1e18) -> np.ndarray:
        """`advance`, then the outputs there (OUTPUT_NAMES order; a buffer valid until the
        next call): one compiled call, as the FMU's doStep (the library checks the outputs)."""
        code = self._lib.castor_sim_advance(self._buffer, t_target, max_steps, self._p_out)
        if code:
            raise self._fail(code)
        return self._out

    def advance_many(self, times: np.ndarray) -> np.ndarray:
        times = np.ascontiguousarray(times, dtype=float)
        states = np.empty((len(times), len(self._s)))
        done = ctypes.c_int(0)
        code = self._lib.castor_sim_advance_many(self._buffer, times.ctypes.data_as(_DOUBLE_P), len(times),
                                                 states.ctypes.data_as(_DOUBLE_P), ctypes.byref(done))
        if code:
            raise self._fail(code)
        return states

    def _output_buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """(outputs, full: q, qd, qdd and the constraint forces) at the current time, in the stepper's
        buffers (valid until the next call)."""
        if self._lib.castor_sim_outputs(self._buffer, self._p_out, self._full.ctypes.data_as(_DOUBLE_P)):
            raise IntegrationError(f"singular mass matrix or constraints at t = {self.t:.9g} s")
        return self._out, self._full

    def outputs(self) -> dict[str, float]:
        out = dict(zip(OUTPUT_NAMES, self._output_buffers()[0].tolist()))
        out["contact_ok"] = bool(out["contact_ok"])
        return out

    def output_list(self) -> list[float]:
        return self._output_buffers()[0].tolist()

    def output_table(self, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outputs (n x N_OUTPUTS), q and qd (n x 6) of states at their times with the held inputs."""
        self.inputs.at(float(times[0])).check(float(times[0]))        # the range check of the held values
        times = np.ascontiguousarray(times, dtype=float)
        states = np.ascontiguousarray(states, dtype=float)
        out, full = np.empty((len(times), N_OUTPUTS)), np.empty((len(times), N_FULL))
        code = self._lib.castor_sim_outputs_many(self._buffer, times.ctypes.data_as(_DOUBLE_P),
                                                 states.ctypes.data_as(_DOUBLE_P), len(times),
                                                 out.ctypes.data_as(_DOUBLE_P), full.ctypes.data_as(_DOUBLE_P))
        if code:
            raise IntegrationError(f"singular mass matrix or constraints at t = {times[code - 1]:.9g} s")
        return out, full[:, FULL["q"]], full[:, FULL["qd"]]

    def set_inputs(self, inputs: InputSchedule | PiecewiseInputs) -> bool:
        held = _held(inputs)
        if held is None:
            raise TypeError("the compiled stepper holds inputs over a step; inputs that are functions of time "
                            "need the scipy stepper")
        self._in[:] = _held_vector(held)
        code = self._lib.castor_sim_set_inputs(self._buffer, self._p_in, held.t0)
        if code < 0:
            raise IntegrationError(f"the constraints after the input jump at t = {self.t:.9g} s are singular")
        self.inputs = held
        return code == 1

    def restart(self, t: float, s: np.ndarray, t_bound: float) -> None:
        s = np.ascontiguousarray(s, dtype=float)
        self._lib.castor_sim_restart(self._buffer, t, s.ctypes.data_as(_DOUBLE_P), t_bound)

    def set_bound(self, t_bound: float) -> None:
        self._lib.castor_sim_set_bound(self._buffer, t_bound)


class ScipyStepper:
    """scipy's DOP853 (public API) over a kernel's dynamics, for any inputs."""

    def __init__(self, kernel: CKernel | NumpyKernel, params: Parameters,
                 inputs: InputSchedule | PiecewiseInputs, t0: float, t_bound: float) -> None:
        self.kernel = kernel
        self.manifold = kernel.manifold
        self.params = params
        self.inputs = inputs
        self._t, self._s = float(t0), kernel.initial_state(self._inputs_at(t0))
        self._t_bound = t_bound
        self._solver: DOP853 | None = None
        self._dense: Callable[[float | np.ndarray], np.ndarray] | None = None    # the last step's interpolant
        self._first_step: float | None = None     # the step to restart with after a retaken step
        self._n_rhs = 0
        self._impulse = np.zeros(2)

    def copy(self) -> ScipyStepper:
        raise NotImplementedError("copying a simulator needs the compiled stepper")

    def friction_warning(self, step: float) -> str | None:
        """The compiled library's text (castor_sim_friction_warning) for the current state and the inputs
        at the current time, held: the same integrator (DOP853) takes the same stable step. None over
        the numpy kernel: without the library there is no text to say."""
        if not isinstance(self.kernel, CKernel):
            return None
        u = self._inputs_at(self._t)
        held = PiecewiseInputs(self._t, **{n: getattr(u, n) for n in INPUT_NAMES}, x_support=u.x_support)
        probe = CompiledStepper(self.kernel.lib, self.params, held, self._t, math.inf)
        probe.restart(self._t, self._s, math.inf)
        return probe.friction_warning(step)

    def _inputs_at(self, t: float) -> InputValues:
        u = self.inputs.at(t)
        u.check(t)
        return u

    def _rhs(self, t: float, s: np.ndarray) -> np.ndarray:
        self._n_rhs += 1
        return self.kernel.rhs(s, self.inputs.at(t))

    @property
    def t(self) -> float:
        return self._t

    @property
    def s(self) -> np.ndarray:
        return self._s.copy()

    @property
    def n_rhs(self) -> int:
        return self._n_rhs

    @property
    def impulse(self) -> np.ndarray:
        return self._impulse.copy()

    @property
    def solver_time(self) -> float:
        return self._solver.t if self._solver is not None else self._t

    def _solver_or_new(self) -> DOP853:
        if self._solver is None:
            self._solver = DOP853(self._rhs, self._t, self._s, t_bound=self._t_bound, rtol=self.params.rtol,
                                  atol=self.params.atol, first_step=self._first_step)
            self._first_step, self._dense = None, None
        return self._solver

    def _check_range(self, t: float, s: np.ndarray) -> None:
        if not np.all(np.isfinite(s)):
            raise IntegrationError(f"integration failed near t = {t:.6g} s: state became non-finite")
        man = self.manifold
        checked = (("delta", s[man.delta_index]),) + (() if man.psi_index is None else (("psi", s[man.psi_index]),))
        for name, value in checked:
            if abs(value) > MAX_ANGLE:
                raise IntegrationError(f"{name} = {value:.4g} rad at t = {t:.6g} s left the model's range "
                                       f"(|{name}| <= {MAX_ANGLE:g} rad): the castor diverged")

    def _step(self, solver: DOP853, t_target: float | None) -> DOP853:
        """One solver step and the range check; a step past ``t_target`` that leaves the range there is
        taken again from its start, ending at t_target, and judged there. Returns the solver in use."""
        message = solver.step()
        self._dense = None
        if solver.status == "failed":
            raise IntegrationError(f"integration failed near t = {solver.t:.6g} s: {message}")
        try:
            self._check_range(solver.t, solver.y)
        except IntegrationError:
            if t_target is None or not solver.t_old < t_target < solver.t:
                raise
            start, y_start = solver.t_old, solver.dense_output()(solver.t_old)
            retake = DOP853(self._rhs, start, y_start, t_bound=t_target, rtol=self.params.rtol,
                            atol=self.params.atol, first_step=solver.step_size)
            while retake.status == "running":
                message = retake.step()
                if retake.status == "failed":
                    raise IntegrationError(f"integration failed near t = {retake.t:.6g} s: {message}") from None
            self._check_range(retake.t, retake.y)
            self._first_step = retake.step_size
            return retake
        return solver

    def advance(self, t_target: float, max_steps: float = 1e18) -> None:
        solver = self._solver_or_new()
        steps = 0
        try:
            while solver.t < t_target:
                if steps >= max_steps:
                    raise IntegrationError(
                        f"the integrator needed more than {max_steps:.0f} steps between t = {self._t:.9g} s and "
                        f"{t_target:.9g} s (reached {solver.t:.9g} s): the castor is too stiff or too fast for "
                        "this communication step; use shorter steps or other parameters")
                solver = self._step(solver, t_target)
                steps += 1
                if solver.t_bound == t_target and self._t_bound != t_target:    # a retaken step
                    self._s, self._t, self._solver = solver.y.copy(), t_target, None
                    return
        except (np.linalg.LinAlgError, ArithmeticError, ValueError) as exc:
            self._solver = None
            raise IntegrationError(f"integration failed near t = {solver.t:.6g} s: {exc}") from exc
        except IntegrationError:
            self._solver = None
            raise
        if solver.t == t_target:
            self._s = solver.y.copy()
        else:
            if self._dense is None:
                self._dense = solver.dense_output()
            self._s = self._dense(t_target)
        self._t = t_target

    def advance_many(self, times: np.ndarray) -> np.ndarray:
        states = np.empty((len(times), self.manifold.n_state))
        i = 0
        while i < len(times) and times[i] == self._t:
            states[i] = self._s
            i += 1
        if i == len(times):
            return states
        solver = self._solver_or_new()
        try:
            while i < len(times):
                if solver.t < times[i]:
                    solver = self._step(solver, None)
                    continue
                j = i + int(np.searchsorted(times[i:], solver.t, side="right"))
                if times[j - 1] == solver.t and j - 1 == i:
                    states[i] = solver.y
                else:
                    if self._dense is None:
                        self._dense = solver.dense_output()
                    states[i:j] = self._dense(times[i:j]).T
                i = j
        except (np.linalg.LinAlgError, ArithmeticError, ValueError) as exc:
            self._solver = None
            raise IntegrationError(f"integration failed near t = {solver.t:.6g} s: {exc}") from exc
        except IntegrationError:
            self._solver = None
            raise
        self._t, self._s = float(times[-1]), states[-1].copy()
        return states

    def advance_with_outputs(self, t_target: float, max_steps: float = 1e18) -> list[float]:
        if t_target < self._t:
            raise IntegrationError(f"cannot integrate backwards from t = {self._t} to {t_target}")
        if t_target > self._t:
            self.advance(t_target, max_steps)
        out = self.output_list()
        if not math.isfinite(sum(out)):
            bad = [name for name, x in zip(OUTPUT_NAMES, out) if not math.isfinite(x)]
            raise IntegrationError(f"non-finite outputs at t = {self._t:.9g} s ({', '.join(bad)}): the castor "
                                   "diverged")
        return out

    def outputs(self) -> dict[str, float]:
        return self.kernel.outputs(self._s, self._inputs_at(self._t))

    def output_list(self) -> list[float]:
        return self.kernel.output_list(self._s, self._inputs_at(self._t))

    def output_table(self, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.kernel.output_rows(states, [self._inputs_at(float(t)) for t in times])

    def set_inputs(self, inputs: InputSchedule | PiecewiseInputs) -> bool:
        old = self.inputs
        if isinstance(old, PiecewiseInputs) and isinstance(inputs, PiecewiseInputs):
            # the support point's x is not an input: it carries on (castor_sim's held_x_support)
            inputs = dataclasses.replace(inputs, x_support=old.x_support_at(inputs.t0))
        if isinstance(old, PiecewiseInputs) and isinstance(inputs, PiecewiseInputs) and old.continues(inputs):
            self.inputs = inputs
            return False
        u_old = self._inputs_at(self._t)
        self.inputs = inputs
        self._s, self._impulse = self.kernel.jump(self._s, u_old, self._inputs_at(self._t))
        self._solver, self._dense = None, None
        return True

    def restart(self, t: float, s: np.ndarray, t_bound: float) -> None:
        self._t, self._s, self._t_bound = float(t), np.array(s, dtype=float), t_bound
        self._solver, self._dense, self._first_step = None, None, None

    def set_bound(self, t_bound: float) -> None:
        self._t_bound = t_bound
        if self._solver is not None:
            self._solver.t_bound = t_bound
            self._solver.status = "running" if self._solver.t < t_bound else "finished"


class Simulator:
    """Stateful integrator of one castor (constraint-exact coordinate partitioning).

    Args:
        params: castor parameters (initial conditions and tolerances included).
        inputs: an `InputSchedule` or `PiecewiseInputs`.
        t0: initial time [s].
        t_bound: time the integrator may not step past [s] (inf: unbounded).
        backend: "c", "numpy" or None (`castor.physics.kernel.make_kernel`).
    """

    def __init__(self, params: Parameters, inputs: InputSchedule | PiecewiseInputs,
                 t0: float = 0.0, t_bound: float = math.inf, backend: str | None = None) -> None:
        self.params = params
        self.dyn = CastorDynamics(params)
        self.manifold = Manifold(self.dyn)
        self.kernel = make_kernel(self.dyn, self.manifold, backend)
        self.inputs = inputs
        self._t_bound = t_bound
        inputs.at(t0).check(t0)
        held = _held(inputs)
        # the one choice of stepper: the compiled one where it applies (a compiled kernel, held inputs)
        self.stepper: Stepper
        if (isinstance(self.kernel, CKernel) and held is not None
                and os.environ.get("CASTOR_INTEGRATOR", "compiled") != "scipy"):
            self.stepper = CompiledStepper(self.kernel.lib, params, held, t0, t_bound)
        else:
            self.stepper = ScipyStepper(self.kernel, params, inputs, t0, t_bound)

    # ------------------------------------------------------------ state
    @property
    def t(self) -> float:
        """The current time [s]."""
        return self.stepper.t

    @property
    def s(self) -> np.ndarray:
        """The integrator state at the current time (a copy)."""
        return self.stepper.s

    @property
    def n_rhs(self) -> int:
        """Right-hand side evaluations so far."""
        return self.stepper.n_rhs

    @property
    def impulse_on_support(self) -> np.ndarray:
        """[x, y] impulse [N s] the castor gave the support at the last input jump."""
        return self.stepper.impulse

    @property
    def solver_time(self) -> float:
        """The integrator's own time [s] (its free steps may pass the current time)."""
        return self.stepper.solver_time

    @property
    def t_bound(self) -> float:
        """The time [s] the integrator may not step past."""
        return self._t_bound

    @t_bound.setter
    def t_bound(self, value: float) -> None:
        self._t_bound = value
        self.stepper.set_bound(value)

    def copy(self) -> Simulator:
        """An independent simulator in the same state, its integrator included (compiled stepper)."""
        other = Simulator.__new__(Simulator)
        other.__dict__.update(self.__dict__)
        other.stepper = self.stepper.copy()
        return other

    def restart(self, t: float, s: np.ndarray, t_bound: float = math.inf) -> None:
        """Start the integrator afresh at time t [s] from the state s (the inputs stay)."""
        self._t_bound = t_bound
        self.stepper.restart(t, s, t_bound)

    def _inputs_at(self, t: float) -> InputValues:
        u = self.inputs.at(t)
        u.check(t)
        return u

    def full_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current (q, qd) on the constraint manifold."""
        return self.kernel.full_state(self.s, self._inputs_at(self.t))

    # ------------------------------------------------------------ stepping
    def set_inputs(self, inputs: InputSchedule | PiecewiseInputs) -> bool:
        """Switch to new inputs at the current time; returns True if the integrator restarted.

        If the new inputs do not continue the old ones, the state is made consistent with the new
        constraints: y jumps to y_s (rigid support) and the velocities take the mass-weighted least
        change (an impulse, `impulse_on_support`).
        """
        restarted = self.stepper.set_inputs(inputs)
        self.inputs = inputs
        return restarted

    def advance(self, t_target: float, bounded: bool = False, max_steps: int | None = None) -> None:
        """Integrate to t_target [s] (>= current time). Raises IntegrationError.

        ``bounded``: the integrator takes no step past t_target (a communication point).
        ``max_steps``: the most integrator steps this call may take (a bound on its work).
        """
        if t_target < self.t:
            raise IntegrationError(f"cannot integrate backwards from t = {self.t} to {t_target}")
        if t_target == self.t:
            return
        if bounded:
            self.t_bound = t_target
        self.stepper.advance(t_target, float(max_steps) if max_steps is not None else 1e18)

    def advance_with_outputs(self, t_target: float, max_steps: int | None = None) -> np.ndarray | list[float]:
        """`advance` to t_target [s], then the outputs there (OUTPUT_NAMES order, contact_ok as
        1.0 / 0.0): the FMU's doStep, one compiled call with the compiled stepper (its result is the
        stepper's buffer, valid until the next call). Raises IntegrationError, also for a non-finite
        output (naming it)."""
        return self.stepper.advance_with_outputs(t_target, float(max_steps) if max_steps is not None else 1e18)

    def advance_many(self, times: np.ndarray) -> np.ndarray:
        """Integrate through increasing times [s] (>= current time); the states there. Ends at times[-1]."""
        times = np.asarray(times, dtype=float)
        if len(times) == 0:
            return np.empty((0, self.manifold.n_state))
        if times[0] < self.t or np.any(np.diff(times) < 0):
            raise IntegrationError(f"cannot integrate backwards from t = {self.t} (times {times[0]}...)")
        return self.stepper.advance_many(times)

    # ------------------------------------------------------------ outputs
    def outputs(self) -> dict[str, float]:
        """All output quantities (docs/fmu_interface.md) at the current time."""
        return self.stepper.outputs()

    def output_list(self) -> list[float]:
        """The outputs at the current time in OUTPUT_NAMES order (contact_ok as 1.0 or 0.0)."""
        return self.stepper.output_list()

    def output_rows(self, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(outputs, q, qd) of states sampled at times [s] with the current inputs."""
        return self.stepper.output_table(times, states)


@dataclass
class SimulationResult:
    """Time histories of the outputs: ``result.t`` [s] and ``result["delta"]`` etc."""

    t: np.ndarray
    data: dict[str, np.ndarray]
    params: Parameters
    q: np.ndarray = field(repr=False)      # (n, 6) generalized coordinates
    qd: np.ndarray = field(repr=False)     # (n, 6) generalized velocities
    n_rhs: int = 0

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.t
        return self.data[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.data)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.data)

    def to_csv(self, path: str | pathlib.Path) -> pathlib.Path:
        """Write time and all outputs as CSV (header: names, SI units as in OUTPUT_UNITS; numbers as the
        shortest text that reads back exactly, contact_ok as 1.0 / 0.0), whole or not at all
        (`castor.io.csv_files.write_columns`: a temporary file renamed onto ``path``). Returns the path."""
        return write_columns(path, ["time", *self.data], [self.t, *self.data.values()])


def simulate(params: Parameters | None = None, *, t_end: float = DEFAULT_EXPERIMENT.stop_time,
             dt_out: float = DEFAULT_EXPERIMENT.step_size,
             delta_dot_0: float | None = None, t_eval: np.ndarray | None = None, backend: str | None = None,
             **inputs: Signal | None) -> SimulationResult:
    """Simulate the castor from a consistent initial state.

    Args:
        params: parameters (default: Table 1, sigma = 30, rake = 0).
        t_end: end time [s].
        dt_out: output interval [s] (ignored when ``t_eval`` is given).
        delta_dot_0: initial steer rate [rad/s] (default ``params.delta_dot_0``).
        t_eval: output times [s], increasing, within [0, t_end].
        backend: "c" (compiled kernel), "numpy", or None for the default (see
            `castor.physics.kernel`).
        **inputs: the inputs by their catalogue names (docs/fmu_interface.md; default: their start
            values), e.g. ``v`` [m/s], ``F_load`` [N], ``M_steer`` [N m], ``delta_command`` [rad].
            v, y_support, vy_support and the inputs held constant (F_load, M_steer, ...) are
            constants, functions of time, or `Steps` (jumps at
            breakpoints, applied as the FMU applies an input change at a communication point).
            y_support and vy_support: constants give a ramp from y_support at t = 0; a function
            without vy_support is differentiated numerically. psi_support, r_support, rd_support:
            the support's heading [rad] at t = 0, yaw rate [rad/s] and yaw acceleration [rad/s2];
            ax_support, ay_support: the support point's acceleration along the support's axes
            [m/s2]. Numbers, held from t = 0 as over one FMU step
            (`PiecewiseInputs`); when one is nonzero, v, y_support
            and vy_support are support-frame values at t = 0 and must be numbers too, and no
            input may be Steps.

    Returns:
        SimulationResult with the outputs of docs/fmu_interface.md.

    Raises:
        TypeError: an unknown input name (with the closest names).
        ParameterError: a parameter out of its range.
        InputError: an input out of its range.
        IntegrationError: the integrator failed.
        OperatingPointError: a pulling normal force with the elastic tyre. A pulling normal force
            on the rigid wheel (its contact is bilateral) warns once (LiftOffWarning).
    """
    for name in inputs:
        if name not in INPUT_NAMES:
            raise TypeError(f"simulate() got an unknown input '{name}': {closest_names(name, INPUT_NAMES)}")
    v: Any = inputs.get("v", by_name("v").start)
    F_load: Any = inputs.get("F_load", by_name("F_load").start)
    params = Parameters() if params is None else params
    if delta_dot_0 is not None:
        params = params.replace(delta_dot_0=delta_dot_0)
    if params.tyre:     # the tyre model's low-speed validity (LowSpeedWarning, at the caller's line)
        from .operating_point import check_contact, low_speed_warning, signal_speeds
        low_speed_warning(params, signal_speeds(v, t_end), stacklevel=2)
        # a pulling normal force would reverse the tyre's side force C_F_alpha F_N f(alpha): refused
        for load in signal_speeds(F_load, t_end):
            check_contact(params, load)
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end = {t_end!r} is invalid: allowed a finite number > 0")
    if t_eval is None:
        if not (math.isfinite(dt_out) and 0 < dt_out <= t_end):
            raise ValueError(f"dt_out = {dt_out!r} is invalid: allowed 0 < dt_out <= t_end")
        n = int(round(t_end / dt_out))
        t_eval = np.linspace(0.0, n * dt_out, n + 1)
    t_eval = np.asarray(t_eval, dtype=float)
    # the signals of time (SCHEDULED_MOTION and the inputs held constant), the support's other motion held
    signals: dict[str, Any] = {n: inputs[n] for n in inputs if n in SCHEDULED_MOTION or n in CONSTANT_INPUTS}
    signals.setdefault("vy_support", None)
    motion: dict[str, Any] = {n: x for n, x in inputs.items() if n not in signals}
    y_support = signals.get("y_support", 0.0)
    breaks = sorted({tb for sig in signals.values() if isinstance(sig, Steps) for tb in sig.times
                     if t_eval[0] < tb < t_eval[-1]})
    if breaks and any(not callable(x) and float(x) != 0.0 for x in motion.values()):
        raise TypeError("Steps inputs with a yawing or accelerating support: step castor.Simulator with "
                        "PiecewiseInputs instead (the heading must continue across the jumps)")
    edges = [float(t_eval[0]), *breaks, float(t_eval[-1])]

    def segment_schedule(t_start: float) -> InputSchedule:
        # each Steps input frozen at its value on [t_start, next breakpoint)
        frozen: dict[str, Any] = {k: (sig(t_start) if isinstance(sig, Steps) else sig) for k, sig in signals.items()}
        vy = signals["vy_support"]
        if isinstance(vy, Steps) and not callable(y_support):
            # a constant y_support with a stepped rate: the support position stays continuous,
            # y_s(t) = y_support + integral of vy_support, written as the ramp y0 + vy t
            knots = [0.0, *[tb for tb in vy.times if 0.0 < tb < t_start], t_start]
            travelled = sum(vy(a) * (b - a) for a, b in zip(knots, knots[1:]))
            frozen["y_support"] = float(y_support) + travelled - vy(t_start) * t_start
        return InputSchedule(**frozen, **motion)

    sim = Simulator(params, segment_schedule(edges[0]), t0=edges[0], t_bound=edges[1], backend=backend)
    # stiff friction, as the FMUs say it (StiffFrictionWarning); nothing where it cannot be measured
    stiff = sim.stepper.friction_warning(float(np.min(np.diff(t_eval))) if len(t_eval) > 1 else t_end)
    if stiff:
        import warnings

        from .operating_point import StiffFrictionWarning
        warnings.warn(stiff, StiffFrictionWarning, stacklevel=2)
    n = len(t_eval)
    table, qs, qds = np.empty((n, len(OUTPUT_NAMES))), np.empty((n, 6)), np.empty((n, 6))
    impulses = np.zeros((n, 2))
    k = 0
    for i, (a, b) in enumerate(zip(edges, edges[1:])):
        if i > 0:   # the jump at a: integrate on from the state the FMU would reach (impulse)
            sim.t_bound = b
            sim.set_inputs(segment_schedule(a))
            if k < n:
                impulses[k] = sim.impulse_on_support     # reported at the first output after it
        last = i == len(edges) - 2
        stop = n if last else int(np.searchsorted(t_eval, b, side="right"))   # times in (a, b]
        times = t_eval[k:stop]
        states = sim.advance_many(times) if len(times) else np.empty((0, sim.manifold.n_state))
        if not last and sim.t < b:
            sim.advance(b)
        if len(times):
            table[k:stop], qs[k:stop], qds[k:stop] = sim.output_rows(times, states)
        k = stop
    data: dict[str, np.ndarray] = {name: table[:, i] for i, name in enumerate(OUTPUT_NAMES)}
    data["contact_ok"] = data["contact_ok"] > 0.5
    data["J_A_x"], data["J_A_y"] = impulses[:, 0], impulses[:, 1]
    from .operating_point import lift_off_warning       # as the FMUs log it
    lift_off_warning(t_eval, data["contact_ok"], stacklevel=2)
    return SimulationResult(t_eval, data, params, qs, qds, sim.n_rhs)
