"""Vehicle.fmu: a planar vehicle that carries one or two castors (Castor.fmu), for co-simulation.

The equations are castor.vehicle's (shipped in this FMU as castor_vehicle_equations.py): a rigid
body in the plane with a main gear of linear side-force tyres, a speed governor, a yaw moment
(differential braking: an input plus an S-turn program) and the castors' wrenches at their mounts.

Per communication step the state is integrated by classical Runge-Kutta in substeps of at most
SUBSTEP s, with the castor wrenches changing linearly from their values as set at the rates
dFx_k, dFy_k, dMz_k (0: held constant). The outputs are the state and each mount's motion for its
castor (v_k, vy_k, ax_k, ay_k, y_k, and psi, r, rd for all), with the accelerations of the current
inputs: direct feedthrough of the wrenches to rd, ax_k and ay_k (after a step, the wrenches'
held signal continued to its end). FMU states are supported (fmi2GetFMUstate/SetFMUstate, and
serialized), so a master can retake a step.

VehicleNative.fmu is the same vehicle in C (castor/native/csrc/vehicle_*.c, no Python in the host):
this FMU, running castor.vehicle's equations, is the test oracle of that implementation.
"""

from __future__ import annotations

import json
import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

import castor_vehicle_equations as eq

STATE_VERSION = 1
# the variable catalogue (value references in this order) is the equations module's, shared with
# VehicleNative.fmu's C (castor.native.vehicle_layout generates its header from it)
PARAMETERS, INPUTS, OUTPUTS = eq.PARAMETERS, eq.INPUTS, eq.OUTPUTS
VARIABLE_TABLE = eq.variable_table()      # name -> (unit, min, max), for the builder's XML post-processing
DEFAULTS = eq.VehicleParameters()


VERSION = "0+unknown"   # castor-shimmy's version: castor.build.builder writes it in at build time


class Vehicle(Fmi2Slave):
    """Planar vehicle (rigid body, main gear, speed governor, yaw moment) carrying one or two castors."""

    author = "castor-shimmy developers"
    description = "Planar vehicle carrying one or two castors (Castor.fmu): rigid body, main gear, S-turn program"
    version = VERSION
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=8.0, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._values: dict[str, float] = {}
        for name, (_unit, desc, kind) in PARAMETERS.items():
            self._values[name] = getattr(DEFAULTS, name)
            cls = Integer if kind == "Integer" else Real
            self.register_variable(cls(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                       description=desc, getter=lambda n=name: self._values[n],
                                       setter=lambda x, n=name: self._set(n, x)))
        for name, (_unit, desc) in INPUTS.items():
            self._values[name] = 0.0
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description=desc, getter=lambda n=name: self._values[n],
                                        setter=lambda x, n=name: self._set(n, x)))
        for name, (_unit, desc) in OUTPUTS.items():
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.calculated,
                                        variability=Fmi2Variability.continuous, description=desc,
                                        getter=lambda n=name: self._outputs()[n]))
        self._names = {vr: var.name for vr, var in self.vars.items()}
        self._t = 0.0
        self._x: list[float] = []
        self._since = 0.0            # time since the inputs were set (the wrenches' held signal runs on)
        self._initialized = False
        self._failed = False
        self._p: eq.VehicleParameters | None = None
        self._cache: dict[str, float] | None = None

    # ---------------------------------------------------------------- values
    def _set(self, name: str, value: float) -> None:
        self._values[name] = value
        if name in INPUTS:
            self._since = 0.0
        self._cache = None

    def set_real(self, vrs, values) -> None:
        for vr, value in zip(vrs, values):
            self._set(self._names[vr], float(value))

    def set_integer(self, vrs, values) -> None:
        for vr, value in zip(vrs, values):
            self._set(self._names[vr], int(value))

    def get_real(self, vrs) -> list:
        out = None
        result = []
        for vr in vrs:
            name = self._names[vr]
            if name in OUTPUTS:
                out = out or self._outputs()
                result.append(out[name])
            else:
                result.append(float(self._values[name]))
        return result

    def _parameters(self) -> eq.VehicleParameters:
        return eq.VehicleParameters(**{n: (int(self._values[n]) if k == "Integer" else float(self._values[n]))
                                       for n, (_, _, k) in PARAMETERS.items()})

    def _wrenches(self, tau: float) -> tuple[list[list[float]], list[list[float]]]:
        v = self._values
        now = [[v[f"Fx_{k}"] + v[f"dFx_{k}"] * tau, v[f"Fy_{k}"] + v[f"dFy_{k}"] * tau,
                v[f"Mz_{k}"] + v[f"dMz_{k}"] * tau] for k in (1, 2)]
        rates = [[v[f"dFx_{k}"], v[f"dFy_{k}"], v[f"dMz_{k}"]] for k in (1, 2)]
        return now, rates

    def _outputs(self) -> dict[str, float]:
        if self._cache is not None:
            return self._cache
        p = self._p if self._initialized and self._p is not None else self._parameters()
        x = self._x if self._initialized else [0.0, 0.0, 0.0, p.v_0, 0.0, 0.0]
        wrenches, _ = self._wrenches(self._since)
        acc = eq.accelerations(p, x, self._t, wrenches, self._values["M_brake"], self._values["F_thrust"])
        out = dict(zip(eq.STATE_NAMES, x))
        out["rd"] = acc[2]
        loads = eq.static_loads(p)
        for k in (1, 2):
            for name, value in eq.mount_motion(p, x, acc, k).items():
                out[f"{name}_{k}"] = value
            out[f"F_load_{k}"] = loads[k - 1]
        self._cache = out
        return out

    # ---------------------------------------------------------------- FMI
    def setup_experiment(self, start_time, stop_time=None, tolerance=None) -> None:
        self._t = float(start_time)

    def exit_initialization_mode(self) -> None:
        self._p = self._parameters()          # ValueError naming the parameter and its range
        self._x = [0.0, 0.0, 0.0, self._p.v_0, 0.0, 0.0]
        self._initialized = True
        self._cache = None

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._failed:
            return False
        for name in INPUTS:
            if not math.isfinite(self._values[name]):
                self._failed = True
                self.log(f"input '{name}' = {self._values[name]!r} at t = {current_time:.9g} s is invalid: allowed a "
                         "finite number", Fmi2Status.error)
                return False
        wrenches, rates = self._wrenches(self._since)
        n_sub = eq.substeps(step_size)
        x = eq.rk4_step(self._p, self._x, current_time, step_size, wrenches, rates, self._values["M_brake"],
                        self._values["F_thrust"], n_sub)
        if not all(math.isfinite(a) for a in x) or x[3] <= 0.0:
            self._failed = True
            self.log(f"the vehicle's state left its range in the step from t = {current_time:.9g} s (forward speed "
                     f"{x[3]:.4g} m/s; allowed > 0)", Fmi2Status.error)
            return False
        self._x = x
        self._t = current_time + step_size
        self._since += step_size
        self._cache = None
        return True

    # FMU states: the values, the state and the held inputs' clock (JSON)
    def _get_fmu_state(self) -> dict:
        return {"version": STATE_VERSION, "values": dict(self._values), "t": self._t, "x": list(self._x),
                "since": self._since, "initialized": self._initialized, "failed": self._failed}

    def _set_fmu_state(self, state: dict) -> None:
        if not isinstance(state, dict) or state.get("version") != STATE_VERSION:
            raise ValueError("not a Vehicle.fmu state of this version")
        self._values = dict(state["values"])
        self._t, self._x, self._since = float(state["t"]), [float(a) for a in state["x"]], float(state["since"])
        self._initialized, self._failed = bool(state["initialized"]), bool(state["failed"])
        self._p = self._parameters() if self._initialized else None
        self._cache = None

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict:
        return json.loads(bytes(data).decode("utf-8"))
