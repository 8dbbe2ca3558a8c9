"""Castor.fmu: the pythonfmu slave, which only maps pythonfmu's calls onto the castor component.

The component (castor_component.h, compiled into the library this FMU carries)
holds every semantic rule, the same code as CastorNative.fmu runs: the FMI state
machine, the range and combination checks and their messages, input jumps and
impulses, Discard reasons, the saved state. Its messages reach the host through
pythonfmu's logger; a refused call raises FmiCallError (already logged), which the
patched export layer returns as fmi2Error, the instance staying usable
(docs/fmu_interface.md). The builder writes the bundle's unique package name into
BUNDLE, so that two builds in one process run their own code.
"""

from __future__ import annotations

import importlib

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

BUNDLE = "castor_fmu_bundle"          # replaced by the builder
bundle = importlib.import_module(BUNDLE)
Status = bundle.component.Status
_KIND = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_CAUSALITY = {"parameter": Fmi2Causality.parameter, "calculatedParameter": Fmi2Causality.calculatedParameter,
              "input": Fmi2Causality.input, "output": Fmi2Causality.output}


class FmiCallError(Exception):
    """A call the component refused (its reason already logged): fmi2Error, the instance usable."""

    fmi2_status = 3


def _checked(status: int) -> None:
    if status >= Status.ERROR:
        raise FmiCallError("")


class Castor(Fmi2Slave):
    """3D castor shimmy model (de Falco, Di Massa & Pagano 2010), rolling without slip."""

    author = "castor-shimmy developers"
    description = bundle.DESCRIPTION
    version = bundle.VERSION
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._c = bundle.component.Component(bundle.library(), self._forward, debug_logging=True)
        for var in bundle.variables.CATALOGUE:    # value references in catalogue order
            fixed = var.causality in ("parameter", "calculatedParameter")
            variability = (Fmi2Variability.fixed if fixed else Fmi2Variability.discrete if var.is_boolean
                           else Fmi2Variability.continuous)
            initial = Fmi2Initial.calculated if var.causality in ("output", "calculatedParameter") else None
            self.register_variable(_KIND[var.kind](var.name, causality=_CAUSALITY[var.causality],
                                                   variability=variability, initial=initial,
                                                   description=var.description, getter=lambda v=var: v.start,
                                                   setter=None))

    def _forward(self, status: int, category: str, message: str) -> None:
        self.log(message, Fmi2Status(status), category)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None) -> None:
        _checked(self._c.setup_experiment(start_time, stop_time, tolerance))

    def enter_initialization_mode(self) -> None:
        _checked(self._c.enter_initialization_mode())

    def exit_initialization_mode(self) -> None:
        _checked(self._c.exit_initialization_mode())

    def do_step(self, current_time: float, step_size: float) -> bool:
        status = self._c.do_step(current_time, step_size)
        _checked(status)
        return status != Status.DISCARD

    def terminate(self) -> None:
        _checked(self._c.terminate())

    # fmi2GetRealStatus(fmi2LastSuccessfulTime) and fmi2GetBooleanStatus(fmi2Terminated), export-layer patch 18
    def last_successful_time(self) -> float:
        return self._c.last_successful_time

    def wants_to_terminate(self) -> bool:
        return self._c.wants_to_terminate

    def set_real(self, vrs, values) -> None:
        _checked(self._c.set_real(vrs, values))

    def set_integer(self, vrs, values) -> None:
        _checked(self._c.set_integer(vrs, values))

    def set_boolean(self, vrs, values) -> None:
        _checked(self._c.set_boolean(vrs, values))

    def set_string(self, vrs, values) -> None:
        _checked(self._c.no_strings("fmi2SetString", vrs))

    def get_real(self, vrs) -> list:
        status, values = self._c.get_real(vrs)
        _checked(status)
        return values

    def get_integer(self, vrs) -> list:
        status, values = self._c.get_integer(vrs)
        _checked(status)
        return values

    def get_boolean(self, vrs) -> list:
        status, values = self._c.get_boolean(vrs)
        _checked(status)
        return values

    def get_string(self, vrs) -> list:
        _checked(self._c.no_strings("fmi2GetString", vrs))
        return []

    # FMU states: the component's validated record (bytes), in memory as serialized
    def _get_fmu_state(self) -> bytes:
        status, record = self._c.save_state("fmi2GetFMUstate")
        _checked(status)
        return record

    def _set_fmu_state(self, state: bytes) -> None:
        _checked(self._c.restore_state(state, "fmi2SetFMUstate"))

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        return state

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> bytes:
        reasons: list[str] = []
        checker = bundle.component.Component(bundle.library(), lambda status, category, text: reasons.append(text))
        if checker.check_state(data, "fmi2DeSerializeFMUstate") != Status.OK:
            raise FmiCallError("; ".join(reasons))
        return bytes(data)
