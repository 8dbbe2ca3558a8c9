"""Chassis.fmu: the lateral dynamics of a nose-gear strut / chassis, for co-simulation with Castor.fmu.

A mass on a lateral spring and damper, driven by the force that the castor
exerts on its support (Castor.fmu's F_A_y):

    m_chassis ydd = -k_lateral y - c_lateral yd + F

Each communication step is integrated exactly for the force held over the
step (matrix exponential), so a co-simulation's error is the coupling's
alone. Outputs y, vy, ay (at the end of the step, with the held force) and
the constant forward speed v feed Castor.fmu's y_support, vy_support,
ay_support and v.
"""

from __future__ import annotations

import math

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status
from scipy.linalg import expm

PARAMETERS = {  # name: (default, unit, description)
    "m_chassis": (500.0, "kg", "lateral mass of the chassis / strut"),
    "k_lateral": (2.0e5, "N/m", "lateral stiffness of the strut"),
    "c_lateral": (2.0e3, "N.s/m", "lateral damping of the strut"),
    "v_forward": (40.0, "m/s", "forward speed of the vehicle (output v)"),
    "y_0": (0.0, "m", "initial lateral displacement"),
    "vy_0": (0.0, "m/s", "initial lateral velocity"),
}

INPUTS = {"F": ("N", "lateral force on the chassis (Castor.fmu's F_A_y)"),
          "J": ("N.s", "lateral impulse on the chassis at the start of the step (Castor.fmu's J_A_y): "
                       "vy jumps by J/m")}
OUTPUTS = {"y": ("m", "lateral displacement"), "vy": ("m/s", "lateral velocity"),
           "ay": ("m/s2", "lateral acceleration"), "v": ("m/s", "forward speed")}
# name -> (unit, min, max) of every variable, for the builder's XML post-processing
MIN_MASS = 1e-6   # kg: the declared minimum of m_chassis is the smallest value accepted
VARIABLE_TABLE = {**{n: (u, MIN_MASS if n == "m_chassis" else 0.0 if n in ("k_lateral", "c_lateral") else None, None)
                     for n, (_, u, _) in PARAMETERS.items()},
                  **{n: (u, None, None) for n, (u, _) in {**INPUTS, **OUTPUTS}.items()}}


VERSION = "0+unknown"   # castor-shimmy's version: castor.build.builder writes it in at build time


class Chassis(Fmi2Slave):
    """Lateral mass-spring-damper driven by a force input."""

    author = "castor-shimmy developers"
    description = "Lateral chassis / nose-gear strut: m ydd = -k y - c yd + F, exact per step"
    version = VERSION
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        for name, (value, _unit, desc) in PARAMETERS.items():
            setattr(self, name, value)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=desc))
        for name, (_unit, desc) in INPUTS.items():
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous, description=desc))
        self._y, self._vy = 0.0, 0.0
        self._initialized = False
        # outputs are calculated: before initialization they follow the parameters, and ay
        # follows the force input at once (direct feedthrough)
        getters = {"y": lambda: self._y if self._initialized else self.y_0,
                   "vy": lambda: self._vy if self._initialized else self.vy_0,
                   "ay": lambda: (self._acceleration(self._y, self._vy, self.F) if self._initialized
                                  else self._acceleration(self.y_0, self.vy_0, self.F)),
                   "v": lambda: self.v_forward}
        for name, (_unit, desc) in OUTPUTS.items():
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.calculated,
                                        variability=Fmi2Variability.continuous, description=desc,
                                        getter=getters[name]))
        self._cache: tuple | None = None
        self._failed = False

    def exit_initialization_mode(self) -> None:
        for name in PARAMETERS:
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"parameter '{name}' = {value!r} is invalid: allowed a finite number")
        if not self.m_chassis >= MIN_MASS:
            raise ValueError(f"parameter 'm_chassis' = {self.m_chassis!r} is invalid: allowed >= {MIN_MASS:g} kg")
        for name in ("k_lateral", "c_lateral"):
            if getattr(self, name) < 0:
                raise ValueError(f"parameter '{name}' = {getattr(self, name)!r} is invalid: allowed >= 0")
        self._y, self._vy = float(self.y_0), float(self.vy_0)
        self._initialized = True

    def _acceleration(self, y: float, vy: float, F: float) -> float:
        return (-self.k_lateral * y - self.c_lateral * vy + F) / self.m_chassis

    def _propagator(self, h: float) -> np.ndarray:
        if self._cache is None or self._cache[0] != h:
            m, k, c = self.m_chassis, self.k_lateral, self.c_lateral
            # augmented state [y, vy, F/m]: the held force is a constant third state
            A = np.array([[0.0, 1.0, 0.0], [-k / m, -c / m, 1.0], [0.0, 0.0, 0.0]])
            self._cache = (h, expm(A * h))
        return self._cache[1]

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._failed:
            return False
        for name in ("F", "J"):
            if not math.isfinite(getattr(self, name)):
                self._failed = True
                self.log(f"input '{name}' = {getattr(self, name)!r} at t = {current_time:.9g} s is invalid: "
                         "allowed a finite number", Fmi2Status.error)
                return False
        vy = self._vy + self.J / self.m_chassis        # the impulse at the start of the step
        x = self._propagator(step_size) @ np.array([self._y, vy, self.F / self.m_chassis])
        self._y, self._vy = float(x[0]), float(x[1])
        return True
