"""Time integration of the castor and its output quantities.

:class:`Simulator` carries one DOP853 integrator across calls (the FMU
steps it at every communication point and restarts it only when an input
changes); :func:`simulate` runs a whole time history.
"""

from __future__ import annotations

import copy
import csv
import math
import os
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np
from scipy.integrate import DOP853

from .dynamics import IY, CastorDynamics
from .errors import IntegrationError
from .inputs import InputSchedule, InputValues, PiecewiseInputs, Signal, Steps
from .integrator import STEP_ERRORS, CStepper
from .kernel import CKernel, make_kernel, output_values  # noqa: F401  (re-exported)
from .manifold import Manifold
from .parameters import Parameters
from .variables import IMPULSE_OUTPUTS, OUTPUTS

__all__ = ["OUTPUT_NAMES", "OUTPUT_UNITS", "OUTPUT_DESCRIPTIONS", "IMPULSE_DESCRIPTIONS", "Simulator",
           "SimulationResult", "simulate"]

MAX_ANGLE = 1.3  # rad; steer or camber beyond this: the castor has diverged (axle near vertical)

OUTPUT_DESCRIPTIONS: dict[str, tuple[str, str]] = {v.name: (v.unit, v.description) for v in OUTPUTS}
OUTPUT_NAMES: tuple[str, ...] = tuple(OUTPUT_DESCRIPTIONS)
# Step-level outputs (not functions of the state): the impulse of an input jump.
IMPULSE_DESCRIPTIONS: dict[str, tuple[str, str]] = {v.name: (v.unit, v.description) for v in IMPULSE_OUTPUTS}
OUTPUT_UNITS: dict[str, str] = {k: v[0] for k, v in OUTPUT_DESCRIPTIONS.items()}


def dense_value(dense, t: float) -> np.ndarray:
    """DOP853 dense output at one time t [s], as scipy's Dop853DenseOutput computes it.

    scipy evaluates the 7th-order interpolant with 14 array operations per
    call; here its nested form y_old + F6 x + ... is collapsed into scalar
    weights and one matrix product (same polynomial, rounding aside; tested).
    Falls back to scipy's own call for any other interpolant.
    """
    F = getattr(dense, "F", None)
    if F is None or not hasattr(dense, "y_old"):
        return dense(t)
    x = (t - dense.t_old) / dense.h
    n = len(F)
    weights = [0.0] * n
    w = 1.0
    # scipy: for i, f in enumerate(reversed(F)): y += f; y *= x if i even else (1 - x)
    for i in range(n - 1, -1, -1):
        w *= x if i % 2 == 0 else 1.0 - x
        weights[n - 1 - i] = w
    return dense.y_old + np.dot(weights, F)


class Simulator:
    """Stateful integrator of one castor (constraint-exact coordinate partitioning).

    Args:
        params: castor parameters (initial conditions and tolerances included).
        inputs: an :class:`InputSchedule` or :class:`PiecewiseInputs`.
        t0: initial time [s].
        t_bound: time the integrator may not step past [s] (inf: unbounded).
    """

    def __init__(self, params: Parameters, inputs: InputSchedule | PiecewiseInputs,
                 t0: float = 0.0, t_bound: float = math.inf, backend: str | None = None) -> None:
        self.params = params
        self.dyn = CastorDynamics(params)
        self.manifold = Manifold(self.dyn)
        self.kernel = make_kernel(self.dyn, self.manifold, backend)
        self._stepper = self._make_stepper()
        self.inputs = inputs
        self.t_bound = t_bound
        u = self._inputs_at(t0)
        q, qd = self.manifold.consistent_initial_state(params.delta_0, params.psi_0,
                                                       params.delta_dot_0, params.y_0, u)
        self.t = t0
        self.s = self.manifold.reduce(q, qd, params.y_tyre_0)
        self._solver: DOP853 | None = None
        self._dense = None
        self.n_rhs = 0
        # [x, y] impulse [N s] the castor gave the support at the last input jump
        self.impulse_on_support = np.zeros(2)

    # ------------------------------------------------------------ dynamics
    def _make_stepper(self) -> CStepper | None:
        """The compiled DOP853 loop when the C kernel runs (numpy keeps scipy's DOP853);
        ``CASTOR_INTEGRATOR=scipy`` keeps scipy's Python loop around the C kernel (for comparison)."""
        if isinstance(self.kernel, CKernel) and os.environ.get("CASTOR_INTEGRATOR", "compiled") != "scipy":
            return CStepper(self.kernel.lib, self.kernel, self.manifold.n_state)
        return None

    def _held_inputs(self) -> PiecewiseInputs | None:
        """The inputs as held values the compiled loop evaluates itself, or None (functions of time)."""
        inputs = self.inputs
        if isinstance(inputs, PiecewiseInputs):
            return inputs
        constant = getattr(inputs, "_constant", None)
        if constant is not None:
            return PiecewiseInputs(0.0, constant.v, constant.y_s, 0.0, constant.F_load, constant.M_steer)
        return None

    def _compiled_advance(self, solver: DOP853, held: PiecewiseInputs, t_target: float,
                          max_steps: int | None) -> np.ndarray:
        """The state at t_target by the compiled loop; raises IntegrationError as the Python path does."""
        code, y = self._stepper.advance(solver, held, t_target, max_steps, MAX_ANGLE)
        self.n_rhs += int(self._stepper._sc[8])
        if code == 0:
            return y.copy()
        self._compiled_failure(code, solver, max_steps, t_target)

    def _compiled_failure(self, code: int, solver: DOP853, max_steps: int | None, t_target: float) -> None:
        self._solver = None
        t = float(solver.t)
        if code in (3, 4):
            man = self.manifold
            name, value = (("delta", solver.y[man.delta_index]) if code == 3
                           else ("psi", solver.y[man.psi_index]))
            raise IntegrationError(f"{name} = {value:.4g} rad at t = {t:.6g} s left the model's range "
                                   f"(|{name}| <= {MAX_ANGLE} rad): the castor diverged")
        if code == 6:
            raise IntegrationError(
                f"the integrator needed more than {max_steps} steps between t = {self.t:.9g} s and "
                f"{t_target:.9g} s (reached {t:.9g} s): the castor is too stiff or too fast "
                "for this communication step; use shorter steps or other parameters")
        raise IntegrationError(f"integration failed near t = {t:.6g} s: {STEP_ERRORS.get(code, code)}")

    def _inputs_at(self, t: float) -> InputValues:
        u = self.inputs.at(t)
        u.check(t)
        return u

    def rhs(self, t: float, s: np.ndarray) -> np.ndarray:
        """ds/dt of the integrator state [independent positions, velocities]."""
        self.n_rhs += 1
        return self.kernel.rhs(s, self.inputs.at(t))

    def full_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current (q, qd) on the constraint manifold."""
        return self.kernel.full_state(self.s, self._inputs_at(self.t))

    # ------------------------------------------------------------ stepping
    def set_inputs(self, inputs: PiecewiseInputs) -> bool:
        """Switch to new inputs at the current time; returns True if the integrator restarted.

        If the new inputs do not continue the old ones, the state is made
        consistent with the new constraints: y jumps to y_s (rigid support)
        and the velocities take the mass-weighted least change (an impulse).
        """
        old = self.inputs
        if isinstance(old, PiecewiseInputs) and old.continues(inputs):
            self.inputs = inputs
            return False
        u_old, u_new = self._inputs_at(self.t) if old is not None else None, None
        self.inputs = inputs
        u_new = self._inputs_at(self.t)
        q, qd = self.manifold.full_state(self.s, u_old)
        if self.dyn.rigid:
            q[IY] = u_new.y_s
        qd, multipliers = self.manifold.impulse_and_multipliers(q, qd, u_new)
        # the castor's impulse on the support is the opposite of the support's on the castor
        rows = self.dyn.rows
        self.impulse_on_support = np.array([-multipliers[rows.index("x")],
                                            -multipliers[rows.index("y")] if self.dyn.rigid else 0.0])
        self.s = self.manifold.reduce(q, qd, self.manifold.tyre_deflection(self.s))
        self._solver, self._dense = None, None
        return True

    def _solver_or_new(self) -> DOP853:
        if self._solver is None:
            self._solver = DOP853(self.rhs, self.t, self.s, t_bound=self.t_bound,
                                  rtol=self.params.rtol, atol=self.params.atol)
            self._dense = None
        return self._solver

    def _step_solver(self, solver: DOP853, t_target: float | None = None) -> None:
        """One solver step and the range check. A step that went past ``t_target`` (a
        communication point) and left the range there is taken again, ending at t_target, and
        judged there: a valid state is never refused for a step that only overshot."""
        try:
            message = solver.step()
            self._dense = None
            if solver.status == "failed":
                raise IntegrationError(f"integration failed at t = {solver.t:.6g} s: {message}")
            try:
                self._check_range(solver.t, solver.y)
            except IntegrationError:
                if t_target is None or not solver.t_old < t_target < solver.t:
                    raise
                self._retake_step_to(solver, t_target)
                self._check_range(solver.t, solver.y)
        except IntegrationError:
            self._solver = None
            raise
        except (np.linalg.LinAlgError, ArithmeticError, ValueError) as exc:
            self._solver = None
            raise IntegrationError(f"integration failed near t = {solver.t:.6g} s: {exc}") from exc

    def _retake_step_to(self, solver: DOP853, t_target: float) -> None:
        """Undo the last step of ``solver`` and take it again so that it ends at t_target."""
        bound = solver.t_bound
        solver.y, solver.f = solver.y_old.copy(), solver.K[0].copy()
        solver.t, solver.h_abs = solver.t_old, abs(solver.h_previous)
        solver.t_bound, solver.status = t_target, "running"
        message = solver.step()
        solver.t_bound = bound
        solver.status = "running" if solver.t < bound else "finished"
        if message is not None and solver.status == "failed":
            raise IntegrationError(f"integration failed at t = {solver.t:.6g} s: {message}")

    def advance(self, t_target: float, bounded: bool = False, max_steps: int | None = None) -> None:
        """Integrate to t_target [s] (>= current time). Raises IntegrationError.

        The FMU's doStep: one target, no array bookkeeping. ``bounded``: the
        integrator takes no step past t_target (a communication point), so the
        range check never judges a state beyond it. ``max_steps``: the most
        integrator steps this call may take (a bound on its work).
        """
        if t_target < self.t:
            raise IntegrationError(f"cannot integrate backwards from t = {self.t} to {t_target}")
        if t_target == self.t:
            return
        if bounded:
            self.t_bound = t_target
            if self._solver is not None:
                self._solver.t_bound = t_target
                self._solver.status = "running"
        solver = self._solver_or_new()
        held = self._held_inputs() if self._stepper is not None else None
        if held is not None:
            self.s = self._compiled_advance(solver, held, t_target, max_steps)
            self.t = t_target
            return
        steps = 0
        while solver.t < t_target:
            if max_steps is not None and steps >= max_steps:
                self._solver = None
                raise IntegrationError(
                    f"the integrator needed more than {max_steps} steps between t = {self.t:.9g} s and "
                    f"{t_target:.9g} s (reached {solver.t:.9g} s): the castor is too stiff or too fast "
                    "for this communication step; use shorter steps or other parameters")
            self._step_solver(solver, t_target)
            steps += 1
        if solver.t == t_target:
            self.s = solver.y.copy()
        else:
            if self._dense is None:
                self._dense = solver.dense_output()
            self.s = dense_value(self._dense, t_target)
        self.t = t_target

    def advance_with_outputs(self, t_target: float, max_steps: int | None = None) -> "np.ndarray | list[float]":
        """:meth:`advance` to t_target [s], then the outputs there (OUTPUT_NAMES order, contact_ok as
        1.0 / 0.0): the FMU's doStep. With the compiled loop and held inputs this is one compiled
        call, and the result is the stepper's buffer (valid until the next call; read it or copy
        it). Raises IntegrationError, also for a non-finite output (naming it)."""
        stepper, held = self._stepper, self.inputs
        if stepper is None or type(held) is not PiecewiseInputs or t_target <= self.t:
            self.advance(t_target, max_steps=max_steps)
            out = self.output_list()
            self._check_outputs(out)
            return out
        solver = self._solver
        if solver is None:
            solver = self._solver_or_new()
        code, nfev = stepper.advance_with_outputs(solver, held, t_target, float(max_steps or 1e18), MAX_ANGLE)
        self.n_rhs += nfev
        if code:
            if code == 7:
                self.s, self.t = stepper._out.copy(), t_target
                self._check_outputs(stepper.outputs.tolist())
            self._compiled_failure(code, solver, max_steps, t_target)
        self.s, self.t = stepper._out.copy(), t_target
        if held.vy_support != 0.0 or held.ay_support != 0.0:
            self._inputs_at(t_target)          # a moving support: the range check at the new time
        return stepper.outputs

    def _check_outputs(self, out: list[float]) -> None:
        if not math.isfinite(sum(out)):       # one NaN or inf makes the sum non-finite
            self._solver = None
            bad = [name for name, x in zip(OUTPUT_NAMES, out) if not math.isfinite(x)]
            raise IntegrationError(f"non-finite outputs at t = {self.t:.9g} s ({', '.join(bad)}): the castor "
                                   "diverged")

    def advance_many(self, times: np.ndarray) -> np.ndarray:
        """Integrate through increasing times [s] (>= current time); the states there.

        The dense output of each integrator step is built once and
        evaluated at all requested times inside it. Ends at times[-1].
        """
        times = np.asarray(times, dtype=float)
        if len(times) == 0:
            return np.empty((0, self.manifold.n_state))
        if times[0] < self.t or np.any(np.diff(times) < 0):
            raise IntegrationError(f"cannot integrate backwards from t = {self.t} (times {times[0]}...)")
        states = np.empty((len(times), self.manifold.n_state))
        i = 0
        while i < len(times) and times[i] == self.t:
            states[i] = self.s
            i += 1
        if i == len(times):
            return states
        solver = self._solver_or_new()
        held = self._held_inputs() if self._stepper is not None else None
        if held is not None:
            code, computed, done = self._stepper.advance_many(solver, held, times[i:], MAX_ANGLE)
            self.n_rhs += int(self._stepper._sc[8])
            if code:
                self._compiled_failure(code, solver, None, float(times[i + done]))
            states[i:] = computed
            self.t = float(times[-1])
            self.s = states[-1].copy()
            return states
        while i < len(times):
            if solver.t < times[i]:
                self._step_solver(solver)
                continue
            j = i + int(np.searchsorted(times[i:], solver.t, side="right"))
            if times[j - 1] == solver.t and j - 1 == i:
                states[i] = solver.y
            else:
                if self._dense is None:
                    self._dense = solver.dense_output()
                states[i:j] = self._dense(times[i:j]).T
            i = j
        self.t = float(times[-1])
        self.s = states[-1].copy()
        return states

    # ------------------------------------------------------------ state
    def get_state(self) -> dict:
        """The whole state, integrator internals included, as plain data (picklable).

        Restoring it with :meth:`from_state` continues bit for bit: the
        DOP853 step size, stages and error history are saved, not only y.
        """
        solver = None
        if self._solver is not None:
            solver = {k: copy.deepcopy(v) for k, v in self._solver.__dict__.items()
                      if not callable(v) and k not in ("K",)}
        return {"params": self.params.as_dict(), "inputs": copy.deepcopy(self.inputs), "t": self.t,
                "s": self.s.copy(), "t_bound": self.t_bound, "n_rhs": self.n_rhs, "solver": solver,
                "backend": self.kernel.name, "impulse_on_support": self.impulse_on_support.copy()}

    @classmethod
    def from_state(cls, state: dict) -> "Simulator":
        """A simulator that continues exactly from a :meth:`get_state` snapshot."""
        sim = cls.__new__(cls)
        sim.params = Parameters(**state["params"])
        sim.dyn = CastorDynamics(sim.params)
        sim.manifold = Manifold(sim.dyn)
        sim.kernel = make_kernel(sim.dyn, sim.manifold, state.get("backend"))
        sim._stepper = sim._make_stepper()
        sim.inputs = copy.deepcopy(state["inputs"])
        sim.t_bound = state["t_bound"]
        sim.t = state["t"]
        sim.s = state["s"].copy()
        sim.n_rhs = state["n_rhs"]
        sim.impulse_on_support = np.array(state.get("impulse_on_support", (0.0, 0.0)), dtype=float)
        sim._solver, sim._dense = None, None
        saved = state["solver"]
        if saved is not None:
            solver = DOP853(sim.rhs, saved["t"], saved["y"], t_bound=saved["t_bound"],
                            rtol=sim.params.rtol, atol=sim.params.atol)
            for k, v in saved.items():
                setattr(solver, k, copy.deepcopy(v))
            solver.K = solver.K_extended[:solver.n_stages + 1]
            sim._solver = solver
            sim.n_rhs = state["n_rhs"]
        return sim

    def _check_range(self, t: float, s: np.ndarray) -> None:
        if not np.all(np.isfinite(s)):
            raise IntegrationError(f"state became non-finite at t = {t:.6g} s")
        man = self.manifold
        checked = (("delta", s[man.delta_index]),) + (() if man.psi_index is None else (("psi", s[man.psi_index]),))
        for name, value in checked:
            if abs(value) > MAX_ANGLE:
                raise IntegrationError(
                    f"{name} = {value:.4g} rad at t = {t:.6g} s left the model's range "
                    f"(|{name}| <= {MAX_ANGLE} rad): the castor diverged")

    # ------------------------------------------------------------ outputs
    def outputs(self) -> dict[str, float]:
        """All output quantities (docs/fmu_interface.md) at the current time."""
        return self.kernel.outputs(self.s, self._inputs_at(self.t))

    def output_list(self) -> list[float]:
        """The outputs at the current time in OUTPUT_NAMES order (contact_ok as 1.0 or 0.0)."""
        return self.kernel.output_list(self.s, self._inputs_at(self.t))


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

    def to_csv(self, path: str) -> None:
        """Write time and all outputs as CSV (header: names, SI units as in OUTPUT_UNITS)."""
        # repr of Python floats: the shortest text that reads back exactly (not numpy's repr)
        columns = [np.asarray(c, dtype=float).tolist() for c in (self.t, *self.data.values())]
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["time", *self.data])
            writer.writerows([repr(x) for x in row] for row in zip(*columns))


def _output_rows(sim: Simulator, times: np.ndarray, states: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(outputs, q, qd) at the sampled times: one compiled call for all of them where possible."""
    held = sim._held_inputs()
    if isinstance(sim.kernel, CKernel):
        if held is not None:
            tau = times - held.t0
            U = np.empty((len(times), 7))
            U[:, 0], U[:, 1] = held.v, 0.0
            U[:, 2] = held.y_support + (held.vy_support + 0.5 * held.ay_support * tau) * tau
            U[:, 3] = held.vy_support + held.ay_support * tau
            U[:, 4], U[:, 5], U[:, 6] = held.ay_support, held.F_load, held.M_steer
            sim._inputs_at(float(times[0]))          # the range check of the held values
            if len(times) > 1:
                sim._inputs_at(float(times[-1]))
        else:
            rows = [sim._inputs_at(float(t)) for t in times]
            U = np.array([(u.v, u.v_dot, u.y_s, u.vy_s, u.ay_s, u.F_load, u.M_steer) for u in rows])
        return sim.kernel.output_table(states, U)
    table, qs, qds = np.empty((len(times), len(OUTPUT_NAMES))), np.empty((len(times), 6)), np.empty((len(times), 6))
    for j, state in enumerate(states):
        table[j], qs[j], qds[j] = sim.kernel.output_row(state, sim._inputs_at(float(times[j])))
    return table, qs, qds


def simulate(params: Parameters | None = None, *, v: Signal = 40.0, t_end: float = 1.0,
             dt_out: float = 1e-3, delta_dot_0: float | None = None, y_support: Signal = 0.0,
             vy_support: Signal | None = None, F_load: Signal = 0.0, M_steer: Signal = 0.0,
             t_eval: np.ndarray | None = None, backend: str | None = None) -> SimulationResult:
    """Simulate the castor from a consistent initial state.

    Args:
        params: parameters (default: Table 1, sigma = 30, rake = 0).
        v: forward speed of A [m/s], a constant, a function of time, or
            :class:`~castor.physics.inputs.Steps` (jumps at breakpoints, applied
            as the FMU applies an input change at a communication point; every
            input accepts Steps).
        t_end: end time [s].
        dt_out: output interval [s] (ignored when ``t_eval`` is given).
        delta_dot_0: initial steer rate [rad/s] (default ``params.delta_dot_0``).
        y_support, vy_support: lateral support position [m] and velocity [m/s]
            (constants: a ramp from y_support at t = 0; a function without
            vy_support is differentiated numerically).
        F_load: vertical load on A [N]; M_steer: steer moment [N m].
        t_eval: output times [s], increasing, within [0, t_end].
        backend: "c" (compiled kernel), "numpy", or None for the default (see
            :mod:`castor.physics.kernel`).

    Returns:
        SimulationResult with the outputs of docs/fmu_interface.md.

    Raises:
        ParameterError, InputError, IntegrationError.
    """
    params = Parameters() if params is None else params
    if delta_dot_0 is not None:
        params = params.replace(delta_dot_0=delta_dot_0)
    if params.tyre:     # the tyre model's low-speed validity (LowSpeedWarning, at the caller's line)
        from .operating_point import low_speed_warning, signal_speeds
        low_speed_warning(params, signal_speeds(v, t_end), stacklevel=2)
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end = {t_end!r} is invalid: allowed a finite number > 0")
    if t_eval is None:
        if not (math.isfinite(dt_out) and 0 < dt_out <= t_end):
            raise ValueError(f"dt_out = {dt_out!r} is invalid: allowed 0 < dt_out <= t_end")
        n = int(round(t_end / dt_out))
        t_eval = np.linspace(0.0, n * dt_out, n + 1)
    t_eval = np.asarray(t_eval, dtype=float)
    signals = {"v": v, "y_support": y_support, "vy_support": vy_support, "F_load": F_load, "M_steer": M_steer}
    breaks = sorted({tb for sig in signals.values() if isinstance(sig, Steps) for tb in sig.times
                     if t_eval[0] < tb < t_eval[-1]})
    edges = [float(t_eval[0]), *breaks, float(t_eval[-1])]

    def segment_schedule(t_start: float) -> InputSchedule:
        # each Steps input frozen at its value on [t_start, next breakpoint)
        frozen = {k: (sig(t_start) if isinstance(sig, Steps) else sig) for k, sig in signals.items()}
        vy = signals["vy_support"]
        if isinstance(vy, Steps) and not callable(y_support):
            # a constant y_support with a stepped rate: the support position stays continuous,
            # y_s(t) = y_support + integral of vy_support, written as the ramp y0 + vy t
            knots = [0.0, *[tb for tb in vy.times if 0.0 < tb < t_start], t_start]
            travelled = sum(vy(a) * (b - a) for a, b in zip(knots, knots[1:]))
            frozen["y_support"] = float(y_support) + travelled - vy(t_start) * t_start
        return InputSchedule(**frozen)

    sim = Simulator(params, segment_schedule(edges[0]), t0=edges[0], t_bound=edges[1], backend=backend)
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
            table[k:stop], qs[k:stop], qds[k:stop] = _output_rows(sim, times, states)
        k = stop
    data = {name: table[:, i] for i, name in enumerate(OUTPUT_NAMES)}
    data["contact_ok"] = data["contact_ok"] > 0.5
    data["J_A_x"], data["J_A_y"] = impulses[:, 0], impulses[:, 1]
    return SimulationResult(t_eval, data, params, qs, qds, sim.n_rhs)
