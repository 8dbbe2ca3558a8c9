"""Castor.fmu: the pythonfmu slave, which only maps pythonfmu's calls onto the castor component.

The component (castor_component.h, compiled into the library this FMU carries)
holds every semantic rule, the same code as CastorNative.fmu runs: the life cycle,
the range and combination checks and their messages, input jumps and impulses,
Discard reasons, the saved state. It knows no FMI version: this slave is glue, and
prefixes the FMI call it serves to each of the component's messages before they
reach the host through pythonfmu's logger. A refused call raises FmiCallError (already logged), which the
patched export layer returns as fmi2Error, the instance staying usable
(docs/fmu_interface.md). The builder writes the bundle's unique package name into
BUNDLE, so that two builds in one process run their own code.
"""

from __future__ import annotations

import importlib

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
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
    # no default_experiment: pythonfmu's builder would write it, but this FMU's model description is
    # castor.build.model_description's (DefaultExperiment: castor.spec.defaults.DEFAULT_EXPERIMENT)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._call = ""                   # the FMI call being served: its messages start with its name
        self._c = bundle.component.Component(bundle.library(), self._forward, debug_logging=True,
                                             model=Castor.__name__)
        for var in bundle.variables.CATALOGUE:    # value references in catalogue order
            # the catalogue's variability and initial, as the model description declares them
            variability = getattr(Fmi2Variability, var.variability)
            initial = None if var.initial is None else getattr(Fmi2Initial, var.initial)
            self.register_variable(_KIND[var.kind](var.name, causality=_CAUSALITY[var.causality],
                                                   variability=variability, initial=initial,
                                                   description=var.description, getter=lambda v=var: v.start,
                                                   setter=None))

    def _forward(self, status: int, category: str, message: str) -> None:
        self.log(f"{self._call}: {message}" if self._call else message, Fmi2Status(status), category)

    def _serving(self, call: str):
        """The component, its messages now prefixed with ``call``."""
        self._call = call
        return self._c

    def setup_experiment(self, start_time, stop_time=None, tolerance=None) -> None:
        _checked(self._serving("fmi2SetupExperiment").setup_experiment(start_time, stop_time, tolerance))

    def enter_initialization_mode(self) -> None:
        _checked(self._serving("fmi2EnterInitializationMode").enter_initialization_mode())

    def exit_initialization_mode(self) -> None:
        _checked(self._serving("fmi2ExitInitializationMode").exit_initialization_mode())

    def do_step(self, current_time: float, step_size: float) -> bool:
        status = self._serving("fmi2DoStep").do_step(current_time, step_size)
        _checked(status)
        return status != Status.DISCARD

    def terminate(self) -> None:
        _checked(self._serving("fmi2Terminate").terminate())

    # fmi2GetRealStatus(fmi2LastSuccessfulTime) and fmi2GetBooleanStatus(fmi2Terminated), export-layer patch 18
    def last_successful_time(self) -> float:
        return self._c.last_successful_time

    def wants_to_terminate(self) -> bool:
        return self._c.wants_to_terminate

    def set_real(self, vrs, values) -> None:
        _checked(self._serving("fmi2SetReal").set_real(vrs, values))

    def set_integer(self, vrs, values) -> None:
        _checked(self._serving("fmi2SetInteger").set_integer(vrs, values))

    def set_boolean(self, vrs, values) -> None:
        _checked(self._serving("fmi2SetBoolean").set_boolean(vrs, values))

    def set_string(self, vrs, values) -> None:
        _checked(self._serving("fmi2SetString").no_strings(vrs))

    def get_real(self, vrs) -> list:
        status, values = self._serving("fmi2GetReal").get_real(vrs)
        _checked(status)
        return values

    def get_integer(self, vrs) -> list:
        status, values = self._serving("fmi2GetInteger").get_integer(vrs)
        _checked(status)
        return values

    def get_boolean(self, vrs) -> list:
        status, values = self._serving("fmi2GetBoolean").get_boolean(vrs)
        _checked(status)
        return values

    def get_string(self, vrs) -> list:
        _checked(self._serving("fmi2GetString").no_strings(vrs))
        return []

    # FMU states: the component's validated record (bytes), in memory as serialized
    def _get_fmu_state(self) -> bytes:
        status, record = self._serving("fmi2GetFMUstate").save_state()
        _checked(status)
        return record

    def _set_fmu_state(self, state: bytes) -> None:
        _checked(self._serving("fmi2SetFMUstate").restore_state(state))

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        return state

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> bytes:
        reasons: list[str] = []
        checker = bundle.component.Component(bundle.library(), lambda status, category, text: reasons.append(
            f"fmi2DeSerializeFMUstate: {text}"), model=Castor.__name__)
        if checker.check_state(data) != Status.OK:
            raise FmiCallError("; ".join(reasons))
        return bytes(data)
