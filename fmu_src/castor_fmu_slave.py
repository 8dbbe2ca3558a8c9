"""Castor.fmu: the FMI 2.0 co-simulation slave (pythonfmu).

This class only maps FMI variables onto the model package, which travels
in the FMU's resources under the distinctive name ``castor_fmu_physics``
(pythonfmu puts the resources folder on sys.path; every FMU in a process
shares one interpreter, so names must not collide with other packages).

Status policy:
    invalid parameter at exitInitializationMode -> exception -> fmi2Fatal,
        its message names the parameter, the value and the allowed range
        (pythonfmu turns every Python exception into fmi2Fatal);
    NaN input or integration failure in doStep -> logged error, fmi2Discard;
        the instance stays at the last good time and refuses further steps.
"""

from __future__ import annotations

import copy
import math
import pickle

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from castor_fmu_physics.errors import CastorError
from castor_fmu_physics.inputs import PiecewiseInputs
from castor_fmu_physics.parameters import Parameters
from castor_fmu_physics.simulation import Simulator
from castor_fmu_physics import variables as catalogue

INPUTS = catalogue.INPUT_NAMES      # in PiecewiseInputs' order
TIME_TOLERANCE = 1e-9  # s; a doStep must start where the previous one ended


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
            kind = Boolean if var.is_boolean else Real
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
        self._real_getters: dict | None = None
        self._last_inputs: tuple[float, ...] = ()
        self._sim: Simulator | None = None
        self._failed = False
        self._lifted_off = False
        self._out: dict = {}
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
                                        getter=(lambda name=name: self._fresh_outputs()[name]) if var.is_boolean
                                        else (lambda name=name: self._out[name])))
        for i, var in enumerate(catalogue.IMPULSE_OUTPUTS):
            self.register_variable(Real(var.name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, initial=Fmi2Initial.calculated,
                                        description=var.description, getter=lambda i=i: self._impulse[i]))

    # ------------------------------------------------------------------ helpers
    def _offset(self) -> float:
        try:
            return self._parameters().offset
        except CastorError:
            return math.nan

    def _parameters(self) -> Parameters:
        return Parameters(**{name: getattr(self, name) for name in Parameters.names()})

    def _inputs(self, t0: float) -> PiecewiseInputs:
        return PiecewiseInputs(t0, *(float(getattr(self, name)) for name in INPUTS))

    def _initial_outputs(self, params: Parameters) -> dict:
        sim = Simulator(params, self._inputs(self._start_time), t0=self._start_time)
        return sim.outputs()

    def _input_values(self) -> tuple[float, ...]:
        return tuple(float(getattr(self, name)) for name in INPUTS)

    def _fresh_outputs(self) -> dict:
        """The outputs consistent with the current parameters, inputs and state."""
        sim = self._sim
        values = self._input_values()
        if sim is None:      # instantiated or initialization mode: the initial state of these settings
            key = (tuple(getattr(self, n) for n in Parameters.names()), values, self._start_time)
            if key != self._out_key:
                _check_inputs(values, None)
                self._out = self._initial_outputs(self._parameters())
                self._out_key = key
        elif values != self._last_inputs and not self._failed:
            self._apply_inputs(values)     # direct feedthrough: the jump happens now, at sim.t
        return self._out

    def _apply_inputs(self, values: tuple[float, ...]) -> None:
        """Switch the simulator to the input values at its current time (an impulse if they jump)."""
        sim = self._sim
        _check_inputs(values, sim.t)
        if sim.set_inputs(PiecewiseInputs(sim.t, *values)):
            self._pending_impulse[0] += float(sim.impulse_on_support[0])
            self._pending_impulse[1] += float(sim.impulse_on_support[1])
        self._last_inputs = values
        self._out = sim.outputs()

    def _error(self, message: str) -> bool:
        self._failed = True
        self.log(message, Fmi2Status.error)
        return False

    def get_real(self, vrs: list[int]) -> list[float]:
        """pythonfmu's get_real with the getters looked up once (called every step)."""
        getters = self._real_getters
        if getters is None:
            getters = self._real_getters = {vr: v.getter for vr, v in self.vars.items()
                                            if isinstance(v, Real)}
        try:
            self._fresh_outputs()
        except CastorError as exc:
            self._error(f"outputs at t = {self._sim.t if self._sim else self._start_time:.9g} s: {exc}")
            raise
        try:
            return [float(getters[vr]()) for vr in vrs]
        except KeyError as exc:
            raise TypeError(f"variable with valueReference={exc.args[0]} is not of type Real") from None

    # ------------------------------------------------------------------ FMI
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self._start_time = float(start_time)

    def exit_initialization_mode(self) -> None:
        # an invalid parameter raises ParameterError naming it: pythonfmu reports fmi2Fatal
        params = self._parameters()
        inputs = self._inputs(self._start_time)
        _check_inputs(self._input_values(), None)
        self._sim = Simulator(params, inputs, t0=self._start_time)
        self._last_inputs = tuple(float(getattr(self, name)) for name in INPUTS)
        self._out = self._sim.outputs()
        self._out_key = None
        self.log(f"castor kernel backend: {self._sim.kernel.name}", Fmi2Status.ok)

    def do_step(self, current_time: float, step_size: float) -> bool:
        sim = self._sim
        if sim is None:
            return self._error("doStep called before exitInitializationMode")
        if self._failed:
            return self._error(f"the model failed earlier and stays at t = {sim.t:.9g} s; reset it")
        if abs(current_time - sim.t) > TIME_TOLERANCE * max(1.0, abs(sim.t)):
            return self._error(f"doStep at t = {current_time:.12g} s but the model is at "
                               f"t = {sim.t:.12g} s (no rollback without FMU state)")
        if not (math.isfinite(step_size) and step_size > 0):
            return self._error(f"communication step size {step_size!r} is invalid: allowed > 0")
        values = tuple(float(getattr(self, name)) for name in INPUTS)
        try:
            # unchanged constant inputs continue the integrator as they are (the common case)
            if values != self._last_inputs:
                self._apply_inputs(values)
            elif values[2] != 0.0 or values[5] != 0.0:
                # a moving support: the step's inputs start from the held values at sim.t
                sim.set_inputs(PiecewiseInputs(sim.t, *values))
            self._impulse = tuple(self._pending_impulse)
            self._pending_impulse = [0.0, 0.0]
            sim.advance(current_time + step_size, bounded=True)
            self._out = sim.outputs()
        except CastorError as exc:
            return self._error(f"step from t = {current_time:.9g} s failed: {exc}")
        except Exception as exc:  # a model bug must not become fmi2Fatal without its cause
            return self._error(f"step from t = {current_time:.9g} s failed unexpectedly: "
                               f"{type(exc).__name__}: {exc}")
        lifted = not self._out["contact_ok"]
        if lifted != self._lifted_off:      # log the transitions only, not every step
            self._lifted_off = lifted
            if lifted:
                self.log(f"t = {sim.t:.9g} s: normal force {self._out['F_normal']:.4g} N < 0, the wheel "
                         "would lift off (the model keeps a bilateral contact; logged once until "
                         "contact is regained)", Fmi2Status.warning)
            else:
                self.log(f"t = {sim.t:.9g} s: normal force {self._out['F_normal']:.4g} N >= 0 again, "
                         "contact regained", Fmi2Status.warning)
        return True

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict:
        """The whole state: variables, the simulator and its integrator's internals."""
        state = {name: getattr(self, name) for name in (*Parameters.names(), *INPUTS)}
        state["_start_time"] = self._start_time
        state["_failed"] = self._failed
        state["_last_inputs"] = self._last_inputs
        state["_out"] = dict(self._out)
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

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict:
        return pickle.loads(data)
