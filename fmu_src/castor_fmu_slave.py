"""Castor.fmu: the FMI 2.0 co-simulation slave (pythonfmu).

This class only maps FMI variables onto the model package, which travels
in the FMU's resources under the distinctive name ``castor_fmu_physics``
(pythonfmu puts the resources folder on sys.path; every FMU in a process
shares one interpreter, so names must not collide with other packages).

Status policy (with the patched export layer, castor.fmu.pythonfmu_export):
    a call that is illegal in the current FMI 2.0 state (section 4.2.4), a
        value outside its range, an invalid parameter at
        exitInitializationMode -> FmiCallError -> fmi2Error with a message
        naming the call and the state, or the variable and its range; the
        instance stays usable (reset it after a failed initialization);
    an input outside its range or an integration failure in doStep, a
        non-finite output -> logged error, fmi2Discard; the instance stays at
        the last good time and refuses further steps;
    anything else (a bug) -> fmi2Fatal with its message.
"""

from __future__ import annotations

import copy
import math
import operator
import warnings

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from castor_fmu_physics.errors import CastorError
from castor_fmu_physics.inputs import PiecewiseInputs
from castor_fmu_physics.parameters import InertiaWarning, Parameters, blame_the_change
from castor_fmu_physics.simulation import Simulator
from castor_fmu_physics import variables as catalogue
from castor_fmu_physics.state_codec import decode as decode_state, encode as encode_state

INPUTS = catalogue.INPUT_NAMES      # in PiecewiseInputs' order
_input_tuple = operator.attrgetter(*INPUTS)
OUT = {name: i for i, name in enumerate(catalogue.OUTPUT_NAMES)}    # index in the output list
I_CONTACT, I_NORMAL = OUT["contact_ok"], OUT["F_normal"]
TIME_TOLERANCE = 1e-9  # s; a doStep must start where the previous one ended
MODEL_VERSION = "0.2.0"     # 0.2.0: the elastic tyre, K_steer and rigid_camber (state layout changed)
MAX_INTEGRATOR_STEPS = 100_000   # per doStep: bounds its work (a few seconds), else fmi2Discard


class FmiCallError(Exception):
    """A refused call: the patched export layer returns fmi2Error and keeps the instance."""

    fmi2_status = 3


# FMI 2.0 co-simulation states (section 4.2.4) and the calls each allows
INSTANTIATED, INITIALIZATION, STEPPING, STEP_FAILED, TERMINATED, ERROR = (
    "instantiated", "initialization mode", "slave initialized", "step failed", "terminated", "error")
ALLOWED = {
    "fmi2SetupExperiment": (INSTANTIATED,),
    "fmi2EnterInitializationMode": (INSTANTIATED,),
    "fmi2ExitInitializationMode": (INITIALIZATION,),
    "fmi2DoStep": (STEPPING,),
    "fmi2Terminate": (STEPPING, STEP_FAILED),
}


def _check_inputs(values: tuple[float, ...], t: float | None) -> None:
    """Refuse an input outside its catalogue range, naming it and the range (CastorError)."""
    for var, value in zip(catalogue.INPUTS, values):
        if not catalogue.in_range(var, value):
            when = "at initialization" if t is None else f"at t = {t:.9g} s"
            raise CastorError(f"input '{var.name}' = {value!r} {when} is invalid: allowed "
                              f"{catalogue.range_text(var)}")


class Castor(Fmi2Slave):
    """3D castor shimmy model (de Falco, Di Massa & Pagano 2010), rolling without slip."""

    author = "castor-shimmy developers"
    description = ("3D castor of de Falco, Di Massa & Pagano (2010): trailing arm and wheel rolling "
                   "without slip, camber and lateral compliance, gyroscopic effects, steer damper; "
                   "Udwadia-Kalaba equations")
    version = "0.1.0"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        # every variable from the catalogue (castor_fmu_physics.variables), in its order
        for var in catalogue.PARAMETERS:
            setattr(self, var.name, var.start)
            kind = Boolean if var.is_boolean else Integer if var.is_integer else Real
            self.register_variable(kind(var.name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=var.description))
        for var in catalogue.CALCULATED:
            self.register_variable(Real(var.name, causality=Fmi2Causality.calculatedParameter,
                                        variability=Fmi2Variability.fixed, initial=Fmi2Initial.calculated,
                                        description=var.description, getter=self._offset))
        for var in catalogue.INPUTS:
            setattr(self, var.name, var.start)
            self.register_variable(Real(var.name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous, description=var.description))
        self._start_time = 0.0
        self._sources: dict = {}         # variable type -> {valueReference: output index or getter}
        self._inputs_dirty = True       # an input was set since the simulator last took the inputs
        self._last_inputs: tuple[float, ...] = ()
        self._sim: Simulator | None = None
        self._state = INSTANTIATED
        self._changed: dict = {}        # parameters set by the master, to name the one at fault
        self._failed = False
        self._lifted_off = False
        self._out: list | None = []     # the outputs in catalogue order (contact_ok as 1.0 / 0.0); None:
        self._out_buffer = None           # not read yet since the step, which left them in this buffer
        self._out_key: tuple | None = None      # parameters and inputs _out was computed for (init mode)
        self._impulse = (0.0, 0.0)              # J_A of the jump that started the last step [N s]
        self._pending_impulse = [0.0, 0.0]      # jumps applied at the current time, before the next step
        # Outputs are calculated (FMI 2.0): before and in initialization mode they follow the
        # parameters and inputs set so far; afterwards an input change is applied when an
        # output is read (direct feedthrough), as doStep would apply it.
        for var in catalogue.OUTPUTS:
            name = var.name
            self.register_variable((Boolean if var.is_boolean else Real)(
                                        name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.discrete if var.is_boolean
                                        else Fmi2Variability.continuous,
                                        initial=Fmi2Initial.calculated, description=var.description,
                                        getter=(lambda i=OUT[name]: self._fresh_outputs()[i] > 0.5)
                                        if var.is_boolean else (lambda i=OUT[name]: self._fresh_outputs()[i])))
        for i, var in enumerate(catalogue.IMPULSE_OUTPUTS):
            self.register_variable(Real(var.name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, initial=Fmi2Initial.calculated,
                                        description=var.description, getter=lambda i=i: self._impulse[i]))

    # ------------------------------------------------------------------ FMI state machine
    def _require(self, call: str) -> None:
        if self._state not in ALLOWED[call]:
            raise FmiCallError(f"{call} is illegal in state '{self._state}' (allowed in: "
                               f"{', '.join(ALLOWED[call])})")

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        """fmi2SetReal with the rules of FMI 2.0: fixed parameters only before initialization ends,
        inputs until termination, never an output or a calculated parameter; values in range."""
        self._set_values(vrs, values, Real)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set_values(vrs, values, Boolean)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set_values(vrs, values, Integer)

    def _set_values(self, vrs, values, kind) -> None:
        if self._state in (TERMINATED, ERROR):
            raise FmiCallError(f"fmi2Set{kind.__name__} is illegal in state '{self._state}'")
        for vr, value in zip(vrs, values):
            var = self.vars.get(vr)
            if var is None:
                raise FmiCallError(f"valueReference {vr} is not a variable of Castor.fmu (allowed 0 to "
                                   f"{len(self.vars) - 1})")
            if not isinstance(var, kind):
                raise FmiCallError(f"variable '{var.name}' (valueReference {vr}) is not of type {kind.__name__}")
            causality = var.causality
            if causality in (Fmi2Causality.output, Fmi2Causality.calculatedParameter):
                raise FmiCallError(f"variable '{var.name}' is an {causality.name}: it cannot be set")
            if causality == Fmi2Causality.parameter and self._state not in (INSTANTIATED, INITIALIZATION):
                raise FmiCallError(f"parameter '{var.name}' is fixed: it can be set only before "
                                   f"fmi2ExitInitializationMode, not in state '{self._state}'")
            if kind is not Boolean:
                entry = catalogue.by_name(var.name)
                if not catalogue.in_range(entry, value):
                    raise FmiCallError(f"{causality.name} '{var.name}' = {value!r} is invalid: allowed "
                                       f"{catalogue.range_text(entry)}")
            var.setter(value)
            if causality == Fmi2Causality.parameter:
                self._changed[var.name] = value
            elif causality == Fmi2Causality.input:
                self._inputs_dirty = True

    # ------------------------------------------------------------------ helpers
    def _offset(self) -> float:
        try:
            return self._parameters().offset
        except CastorError:
            return math.nan

    def _parameters(self) -> Parameters:
        return Parameters(**{name: getattr(self, name) for name in Parameters.names()})

    def _inputs(self, t0: float) -> PiecewiseInputs:
        return PiecewiseInputs(t0, *_input_tuple(self))

    def _initial_outputs(self, params: Parameters) -> list:
        sim = Simulator(params, self._inputs(self._start_time), t0=self._start_time)
        return sim.output_list()

    def _input_values(self) -> tuple[float, ...]:
        return _input_tuple(self)

    def _fresh_outputs(self) -> list:
        """The outputs consistent with the current parameters, inputs and state (FmiCallError
        naming the variable when a value set so far is refused)."""
        try:
            return self._compute_outputs()
        except CastorError as exc:
            if self._sim is not None:
                self._error(f"outputs at t = {self._sim.t:.9g} s: {exc}")
            raise FmiCallError(str(exc)) from None

    def _compute_outputs(self) -> list:
        sim = self._sim
        values = self._input_values() if sim is None or self._inputs_dirty else None
        if sim is None:      # instantiated or initialization mode: the initial state of these settings
            key = (tuple(getattr(self, n) for n in Parameters.names()), values, self._start_time)
            if key != self._out_key:
                _check_inputs(values, None)
                self._out = self._initial_outputs(self._parameters())
                self._out_key = key
        elif self._inputs_dirty and not self._failed:
            if values != self._last_inputs:
                self._apply_inputs(values)     # direct feedthrough: the jump happens now, at sim.t
            self._inputs_dirty = False
        out = self._out
        if out is None:                    # the step's outputs, read once from the compiled buffer
            buffer = self._out_buffer
            out = self._out = buffer if type(buffer) is list else buffer.tolist()
        return out

    def _apply_inputs(self, values: tuple[float, ...]) -> None:
        """Switch the simulator to the input values at its current time (an impulse if they jump)."""
        sim = self._sim
        _check_inputs(values, sim.t)
        if sim.set_inputs(PiecewiseInputs(sim.t, *values)):
            self._pending_impulse[0] += float(sim.impulse_on_support[0])
            self._pending_impulse[1] += float(sim.impulse_on_support[1])
        self._last_inputs = values
        self._out = sim.output_list()

    def _error(self, message: str) -> bool:
        self._failed = True
        if self._state == STEPPING:
            self._state = STEP_FAILED
        self.log(message, Fmi2Status.error)
        return False

    def _picked(self, vrs: list[int], kind) -> list:
        """For each valueReference, its index in the output list or its getter (looked up once per
        type); FmiCallError for an unknown reference or one of another type."""
        sources = self._sources.get(kind)
        if sources is None:
            sources = self._sources[kind] = {vr: (OUT[v.name] if v.name in OUT else v.getter)
                                             for vr, v in self.vars.items() if isinstance(v, kind)}
        try:
            return [sources[vr] for vr in vrs]
        except KeyError as exc:
            vr = exc.args[0]
            var = self.vars.get(vr)
            raise FmiCallError(f"valueReference {vr} is not a variable of Castor.fmu (allowed 0 to "
                               f"{len(self.vars) - 1})" if var is None else
                               f"variable '{var.name}' (valueReference {vr}) is not of type {kind.__name__}"
                               ) from None

    def get_real(self, vrs: list[int]) -> list[float]:
        """pythonfmu's get_real, faster (called every step): an output from the output list, any other
        Real through its getter."""
        picked = self._picked(vrs, Real)
        out = self._fresh_outputs()
        return [out[src] if type(src) is int else float(src()) for src in picked]

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        """pythonfmu's get_boolean, faster (fmpy reads contact_ok every step when recording all)."""
        picked = self._picked(vrs, Boolean)
        out = self._fresh_outputs() if any(type(src) is int for src in picked) else None
        return [out[src] > 0.5 if type(src) is int else bool(src()) for src in picked]

    # ------------------------------------------------------------------ FMI
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self._require("fmi2SetupExperiment")
        if not math.isfinite(start_time):
            raise FmiCallError(f"fmi2SetupExperiment: startTime = {start_time!r} is invalid: allowed a "
                               "finite time")
        self._start_time = float(start_time)

    def enter_initialization_mode(self) -> None:
        self._require("fmi2EnterInitializationMode")
        self._state = INITIALIZATION

    def exit_initialization_mode(self) -> None:
        self._require("fmi2ExitInitializationMode")
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", InertiaWarning)
                params = self._parameters()   # an invalid parameter: ParameterError naming it
            for warning in caught:            # e.g. inertias that no rigid body has: accepted, said
                self.log(f"{warning.message}", Fmi2Status.warning)
            inputs = self._inputs(self._start_time)
            _check_inputs(self._input_values(), None)
            sim = Simulator(params, inputs, t0=self._start_time)
        except CastorError as exc:
            self._state = ERROR
            raise FmiCallError(str(blame_the_change(exc, self._changed))) from None
        self._sim = sim
        self._state = STEPPING
        self._last_inputs = _input_tuple(self)
        self._inputs_dirty = False
        self._out = self._sim.output_list()
        self._out_key = None
        self.log(f"castor kernel backend: {self._sim.kernel.name}", Fmi2Status.ok)

    def terminate(self) -> None:
        self._require("fmi2Terminate")
        self._state = TERMINATED

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._state is not STEPPING:
            self._require("fmi2DoStep")
        sim = self._sim
        if self._failed:
            return self._error(f"the model failed earlier and stays at t = {sim.t:.9g} s; reset it")
        t = sim.t
        if abs(current_time - t) > TIME_TOLERANCE * max(1.0, abs(t)):
            return self._error(f"doStep at t = {current_time:.12g} s but the model is at "
                               f"t = {t:.12g} s (no rollback without FMU state)")
        if not (step_size > 0 and math.isfinite(step_size)) or current_time + step_size == current_time:
            return self._error(f"communication step size {step_size!r} at t = {current_time!r} s is invalid: "
                               "allowed > 0 and large enough to advance the time")
        try:
            # unchanged constant inputs continue the integrator as they are (the common case)
            changed = False
            if self._inputs_dirty:       # an input was set: did it change?
                values = _input_tuple(self)
                changed = values != self._last_inputs
                if changed:
                    self._apply_inputs(values)
                self._inputs_dirty = False
            else:
                values = self._last_inputs
            if not changed and (values[2] != 0.0 or values[5] != 0.0):
                # a moving support: the step's inputs start from the held values at sim.t
                sim.set_inputs(PiecewiseInputs(t, *values))
            pending = self._pending_impulse
            if pending[0] or pending[1] or self._impulse[0] or self._impulse[1]:
                self._impulse = (pending[0], pending[1])
                self._pending_impulse = [0.0, 0.0]
            # the integrator steps freely (its steps span several communication points); a step
            # that overshoots and leaves the range past the point is retaken to end at it. One call
            # advances and computes the outputs (a non-finite one raises, naming it); they are
            # converted for the master only when it reads one
            buffer = sim.advance_with_outputs(current_time + step_size, max_steps=MAX_INTEGRATOR_STEPS)
            self._out, self._out_buffer = None, buffer
        except CastorError as exc:
            return self._error(f"step from t = {current_time:.9g} s failed: {exc}")
        except Exception as exc:  # a model bug must not become fmi2Fatal without its cause
            return self._error(f"step from t = {current_time:.9g} s failed unexpectedly: "
                               f"{type(exc).__name__}: {exc}")
        lifted = buffer[I_CONTACT] < 0.5
        if lifted != self._lifted_off:      # log the transitions only, not every step
            self._lifted_off = lifted = bool(lifted)
            if lifted:
                self.log(f"t = {sim.t:.9g} s: normal force {buffer[I_NORMAL]:.4g} N < 0, the wheel "
                         "would lift off (the model keeps a bilateral contact; logged once until "
                         "contact is regained)", Fmi2Status.warning)
            else:
                self.log(f"t = {sim.t:.9g} s: normal force {buffer[I_NORMAL]:.4g} N >= 0 again, "
                         "contact regained", Fmi2Status.warning)
        return True

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict:
        """The whole state: variables, the simulator and its integrator's internals."""
        state = {name: getattr(self, name) for name in (*Parameters.names(), *INPUTS)}
        state["_start_time"] = self._start_time
        state["_failed"] = self._failed
        state["_state"] = self._state
        state["_last_inputs"] = self._last_inputs
        out = self._out if self._out is not None else self._out_buffer
        state["_out"] = out.tolist() if hasattr(out, "tolist") else list(out)    # a copy, as floats
        state["_out_key"] = self._out_key
        state["_lifted_off"] = self._lifted_off
        state["_impulse"] = tuple(self._impulse)
        state["_pending_impulse"] = list(self._pending_impulse)
        state["_sim"] = None if self._sim is None else self._sim.get_state()
        return state

    def _set_fmu_state(self, state: dict) -> None:
        state = copy.deepcopy(state)
        sim_state = state.pop("_sim")
        for name, value in state.items():
            setattr(self, name, value)
        self._sim = None if sim_state is None else Simulator.from_state(sim_state)
        self._out_buffer = None
        self._inputs_dirty = True

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        """Serialized state: tagged JSON behind a header (castor_fmu_physics.state_codec), no pickle."""
        return encode_state(state, "Castor", MODEL_VERSION)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict:
        """The state of serialized bytes; a truncated, corrupted, foreign or crafted blob is refused."""
        try:
            state = decode_state(data, "Castor", MODEL_VERSION)
        except CastorError as exc:
            raise FmiCallError(f"fmi2DeSerializeFMUstate: {exc}") from None
        expected = {"_start_time", "_failed", "_state", "_last_inputs", "_out", "_out_key", "_lifted_off",
                    "_impulse", "_pending_impulse", "_sim", *Parameters.names(), *INPUTS}
        if set(state) != expected:
            raise FmiCallError("fmi2DeSerializeFMUstate: the state's variables are not Castor.fmu's "
                               f"(missing {sorted(expected - set(state))}, extra {sorted(set(state) - expected)})")
        return state
