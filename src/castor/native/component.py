"""The castor co-simulation component (csrc/castor_component.h) in Python, through ctypes.

This is what Castor.fmu's pythonfmu slave delegates to, and what tests and the
builder drive in process: the co-simulation semantics both FMUs share, in one C
implementation that knows no FMI version. Every call returns a `Status`
(the numbers of FMI's statuses); the reasons reach the ``logger`` as plain text in
the component's words, without a call name: a glue (the slave) prefixes its own
(docs/fmu_interface.md).

It is also the library's one binding: `SIGNATURES` declares every function of its C
API (the model, one castor over time, the component) once, and `declare` applies it,
with one status check for the calls that return a status (fmpy's ``_fmi2Function``
pattern): they return a `Status`, and `call_logger`, when set, sees each of
them. castor.physics.kernel and castor.physics.simulation call the library through it.

Standard library only (no numpy): Castor.fmu carries it in its resources, with
castor.spec.schema, next to the compiled library; hence the relative import below, which
resolves in castor and in the bundle alike (the bundle keeps the package layout).
"""

from __future__ import annotations

import ctypes
import pathlib
import weakref
from collections.abc import Callable, Sequence

from ..spec.continuous import CONTINUOUS_STATES, EVENT_INDICATORS
from ..spec.schema import MAX_STATE, Interface, Phase, Status

__all__ = ["Status", "Phase", "Interface", "EventInfo",
           "Component", "ComponentLibrary", "LoggerFunction", "SIGNATURES", "declare",
           "abi_version_of", "call_logger"]

LoggerFunction = Callable[[int, str, str], None]       # (status, category, message)
_LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
_UINTS = ctypes.POINTER(ctypes.c_uint)


class _Experiment(ctypes.Structure):
    """castor_experiment (castor_component.h)."""

    _fields_ = [("start_time", ctypes.c_double), ("has_stop_time", ctypes.c_int), ("stop_time", ctypes.c_double),
                ("has_tolerance", ctypes.c_int), ("tolerance", ctypes.c_double)]


class EventInfo(ctypes.Structure):
    """castor_event_info (castor_component.h): what the event iteration tells the host."""

    _fields_ = [("new_discrete_states_needed", ctypes.c_int), ("terminate_simulation", ctypes.c_int),
                ("nominals_changed", ctypes.c_int), ("values_changed", ctypes.c_int),
                ("next_event_time_defined", ctypes.c_int), ("next_event_time", ctypes.c_double)]


# ---------------------------------------------------------------- the library's C API, declared once

_P = ctypes.c_void_p               # castor_model *, castor_sim *, castor_component *, castor_inputs *: opaque
_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)
_INT, _DBL, _SIZE, _TEXT = ctypes.c_int, ctypes.c_double, ctypes.c_size_t, ctypes.c_char_p

# name: (argument types, result type); a result of Status goes through the one status check (_checked).
SIGNATURES: dict[str, tuple[tuple, object]] = {
    "castor_abi_version": ((), ctypes.c_uint),
    # the model (castor_model.h): 0, or nonzero for a singular mass matrix or constraints
    "castor_model_size": ((), _SIZE),
    "castor_model_init": ((_P, _D), _INT),
    "castor_model_state_size": ((_P,), _INT),
    "castor_rhs": ((_P, _P, _D, _D), _INT),
    "castor_full_state": ((_P, _P, _D, _D, _D), _INT),
    "castor_outputs": ((_P, _P, _D, _D, _D), _INT),
    "castor_outputs_many": ((_P, _P, _D, _INT, _D, _D), _INT),
    "castor_initial_state": ((_P, _D, _P, _D), _INT),
    "castor_jump": ((_P, _P, _P, _D, _D), _INT),
    # the batched linearization (castor_linearize.h): the number of failed points; -1 for bad arguments
    "castor_linearize_many": ((_D, _INT, _I, _P, _TEXT, _D, _INT, _DBL, _I, _D, _D, _D, _TEXT), _INT),
    "castor_reduced_size_many": ((_D, _INT, _I), _INT),
    "castor_check_parameters_many": ((_D, _INT, _TEXT, _TEXT, _SIZE), _INT),
    # one castor over time (castor_sim.h): 0, or a StepStatus
    "castor_sim_size": ((), _SIZE),
    "castor_sim_start": ((_P, _D, _D, _DBL, _DBL, _DBL), _INT),
    "castor_sim_set_inputs": ((_P, _D, _DBL), _INT),
    "castor_sim_advance": ((_P, _DBL, _DBL, _D), _INT),
    "castor_sim_advance_many": ((_P, _D, _INT, _D, _I), _INT),
    "castor_sim_outputs": ((_P, _D, _D), _INT),
    "castor_sim_outputs_many": ((_P, _D, _D, _INT, _D, _D), _INT),
    "castor_sim_inputs_at": ((_P, _DBL, _P), None),
    "castor_sim_restart": ((_P, _DBL, _D, _DBL), None),
    "castor_sim_set_bound": ((_P, _DBL), None),
    "castor_sim_time": ((_P,), _DBL),
    "castor_sim_state": ((_P, _D), _INT),
    "castor_sim_nfev": ((_P,), _DBL),
    "castor_sim_solver_time": ((_P,), _DBL),
    "castor_sim_impulse": ((_P, _D), None),
    "castor_sim_message": ((_P, _INT, _TEXT, _SIZE), _INT),
    "castor_sim_friction_warning": ((_P, _DBL, _TEXT, _SIZE), _INT),
    # the co-simulation component (castor_component.h): a Status each
    "castor_component_new": ((_TEXT, _LOGGER, _P), _P),
    "castor_component_free": ((_P,), None),
    "castor_component_set_debug_logging": ((_P, _INT), None),
    "castor_component_reset": ((_P,), Status),
    "castor_setup_experiment": ((_P, _P), Status),
    "castor_enter_initialization_mode": ((_P,), Status),
    "castor_exit_initialization_mode": ((_P,), Status),
    "castor_do_step": ((_P, _DBL, _DBL), Status),
    "castor_terminate": ((_P,), Status),
    "castor_set_real": ((_P, _UINTS, _SIZE, _D), Status),
    "castor_get_real": ((_P, _UINTS, _SIZE, _D), Status),
    "castor_set_integer": ((_P, _UINTS, _SIZE, _I), Status),
    "castor_get_integer": ((_P, _UINTS, _SIZE, _I), Status),
    "castor_set_boolean": ((_P, _UINTS, _SIZE, _I), Status),
    "castor_get_boolean": ((_P, _UINTS, _SIZE, _I), Status),
    "castor_no_strings": ((_P, _UINTS, _SIZE), Status),
    "castor_phase": ((_P,), _INT),
    "castor_last_successful_time": ((_P,), _DBL),
    "castor_state_size": ((_P,), _SIZE),
    "castor_state_save": ((_P, _TEXT, _SIZE), Status),
    "castor_state_restore": ((_P, _TEXT, _SIZE), Status),
    "castor_state_check": ((_P, _TEXT, _SIZE), Status),
    # derivatives (castor_derivatives.c)
    "castor_directional_derivative": ((_P, _UINTS, _SIZE, _UINTS, _SIZE, _D, _D), Status),
    "castor_get_output_derivatives": ((_P, _UINTS, _SIZE, _I, _D), Status),
    "castor_set_input_derivatives": ((_P, _UINTS, _SIZE, _I, _D), Status),
    # the continuous-time API (castor_continuous.c): Model Exchange's half of the component
    "castor_component_set_interface": ((_P, _INT, _INT), Status),
    "castor_set_time": ((_P, _DBL), Status),
    "castor_set_continuous_states": ((_P, _D, _SIZE), Status),
    "castor_get_continuous_states": ((_P, _D, _SIZE), Status),
    "castor_get_derivatives": ((_P, _D, _SIZE), Status),
    "castor_get_event_indicators": ((_P, _D, _SIZE), Status),
    "castor_get_nominal_states": ((_P, _D, _SIZE), Status),
    "castor_enter_event_mode": ((_P,), Status),
    "castor_new_discrete_states": ((_P, _P), Status),
    "castor_enter_continuous_time_mode": ((_P,), Status),
    "castor_completed_integrator_step": ((_P, _I, _I), Status),
    "castor_continuous_slots": ((_P, _I), _INT),
}

call_logger: Callable[[str, Status], None] | None = None
"""When set, called with the name and the status of every call that returns a Status (fmpy's call logger)."""


def _checked(result: int, function, arguments) -> Status:
    """The one status check: a Status (ValueError for a number that is none)."""
    status = Status(result)
    if call_logger is not None:
        call_logger(function.__name__, status)
    return status


def _bind(lib: ctypes.CDLL, name: str) -> None:
    argtypes, restype = SIGNATURES[name]
    function = getattr(lib, name)
    function.argtypes = list(argtypes)
    if restype is Status:
        function.restype = ctypes.c_int
        function.errcheck = _checked
    else:
        function.restype = restype


_DECLARED: weakref.WeakSet[ctypes.CDLL] = weakref.WeakSet()   # not ids: a freed library's id is reused


def abi_version_of(lib: ctypes.CDLL) -> int:
    """The library's ABI version, the one call made before the version is known to match
    (OSError when it is no castor library)."""
    try:
        _bind(lib, "castor_abi_version")
    except AttributeError:
        raise OSError(f"{lib._name} is not a castor library (no castor_abi_version)") from None
    return int(lib.castor_abi_version())


def declare(lib: ctypes.CDLL) -> ctypes.CDLL:
    """Declare every function of `SIGNATURES` on ``lib`` (once per library object); returns it.
    Call it after the ABI version matched (`abi_version_of`)."""
    if lib not in _DECLARED:
        for name in SIGNATURES:
            _bind(lib, name)
        _DECLARED.add(lib)
    return lib


class ComponentLibrary:
    """The compiled library, its ABI checked against ``abi_version`` before any other call."""

    def __init__(self, path: str | pathlib.Path | ctypes.CDLL, abi_version: int) -> None:
        lib = path if isinstance(path, ctypes.CDLL) else ctypes.CDLL(str(path))
        found = abi_version_of(lib)
        if found != abi_version:
            raise OSError(f"the castor library's ABI version {found} is not this package's {abi_version}: "
                          "it was built from another catalogue or state schema; refused")
        self.lib = declare(lib)
        self.abi_version = abi_version



class Component:
    """One instance of the component. ``logger(status, category, message)`` receives every message
    (OK-status ones only with debug logging on); ``model`` is the model identifier they name
    (``"Castor"``; None: "this model")."""

    def __init__(self, library: ComponentLibrary, logger: LoggerFunction | None = None,
                 debug_logging: bool = False, model: str | None = None) -> None:
        self._library = library
        lib = self._lib = library.lib
        self._logger = logger

        def forward(env, status, category, message) -> None:
            if self._logger is not None:
                self._logger(int(status), category.decode("utf-8", "replace"), message.decode("utf-8", "replace"))

        self._callback = _LOGGER(forward)        # kept alive as long as the instance
        self._handle = lib.castor_component_new(None if model is None else model.encode(), self._callback, None)
        if not self._handle:
            raise MemoryError("castor_component_new failed")
        lib.castor_component_set_debug_logging(self._handle, int(debug_logging))

    # ---------------------------------------------------------------- life cycle
    def close(self) -> None:
        if self._handle:
            self._lib.castor_component_free(self._handle)
            self._handle = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:      # interpreter shutdown
            pass

    def set_debug_logging(self, on: bool) -> None:
        self._lib.castor_component_set_debug_logging(self._handle, int(on))

    def reset(self) -> Status:
        return self._lib.castor_component_reset(self._handle)

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> Status:
        """The experiment: its start time [s], and optionally its stop time [s] and tolerance."""
        experiment = _Experiment(float(start_time), stop_time is not None,
                                 0.0 if stop_time is None else float(stop_time), tolerance is not None,
                                 0.0 if tolerance is None else float(tolerance))
        return self._lib.castor_setup_experiment(self._handle, ctypes.byref(experiment))

    def enter_initialization_mode(self) -> Status:
        return self._lib.castor_enter_initialization_mode(self._handle)

    def exit_initialization_mode(self) -> Status:
        return self._lib.castor_exit_initialization_mode(self._handle)

    def do_step(self, current_time: float, step_size: float) -> Status:
        return self._lib.castor_do_step(self._handle, float(current_time), float(step_size))

    def terminate(self) -> Status:
        return self._lib.castor_terminate(self._handle)

    @property
    def phase(self) -> Phase:
        """The life-cycle phase (castor.spec.schema.Phase)."""
        return Phase(self._lib.castor_phase(self._handle))

    @property
    def last_successful_time(self) -> float:
        """The model's time [s] (of its last good step)."""
        return float(self._lib.castor_last_successful_time(self._handle))

    @property
    def wants_to_terminate(self) -> bool:
        """True after a discarded step, until a state is restored or the instance reset."""
        return self.phase == Phase.STEP_FAILED

    # ---------------------------------------------------------------- variables
    @staticmethod
    def _refs(vrs: Sequence[int]) -> ctypes.Array:
        return (ctypes.c_uint * len(vrs))(*vrs)

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> Status:
        return self._lib.castor_set_real(self._handle, self._refs(vrs), len(vrs),
                                         (ctypes.c_double * len(vrs))(*values))

    def get_real(self, vrs: Sequence[int]) -> tuple[Status, list[float]]:
        out = (ctypes.c_double * len(vrs))()
        status = self._lib.castor_get_real(self._handle, self._refs(vrs), len(vrs), out)
        return status, list(out)

    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> Status:
        return self._lib.castor_set_integer(self._handle, self._refs(vrs), len(vrs),
                                            (ctypes.c_int * len(vrs))(*values))

    def get_integer(self, vrs: Sequence[int]) -> tuple[Status, list[int]]:
        out = (ctypes.c_int * len(vrs))()
        status = self._lib.castor_get_integer(self._handle, self._refs(vrs), len(vrs), out)
        return status, list(out)

    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> Status:
        return self._lib.castor_set_boolean(self._handle, self._refs(vrs), len(vrs),
                                            (ctypes.c_int * len(vrs))(*(1 if v else 0 for v in values)))

    def get_boolean(self, vrs: Sequence[int]) -> tuple[Status, list[bool]]:
        out = (ctypes.c_int * len(vrs))()
        status = self._lib.castor_get_boolean(self._handle, self._refs(vrs), len(vrs), out)
        return status, [bool(x) for x in out]

    def no_strings(self, vrs: Sequence[int]) -> Status:
        """Getting or setting String values: the model has none (OK for no reference)."""
        return self._lib.castor_no_strings(self._handle, self._refs(vrs), len(vrs))

    # ---------------------------------------------------------------- saved states
    def save_state(self) -> tuple[Status, bytes]:
        size = int(self._lib.castor_state_size(self._handle))
        buffer = ctypes.create_string_buffer(size)
        status = self._lib.castor_state_save(self._handle, buffer, size)
        return status, buffer.raw if status == Status.OK else b""

    def restore_state(self, data: bytes) -> Status:
        data = bytes(data)
        return self._lib.castor_state_restore(self._handle, data, len(data))

    def check_state(self, data: bytes) -> Status:
        data = bytes(data)
        return self._lib.castor_state_check(self._handle, data, len(data))

    # ---------------------------------------------------------------- the continuous-time API (Model Exchange)
    def set_interface(self, interface: Interface, declares_states: bool = True) -> Status:
        """Serve ``interface`` (in the phase "instantiated"); ``declares_states``: the state variables
        ``state.<slot>`` and their derivatives are readable by value reference."""
        return self._lib.castor_component_set_interface(self._handle, int(interface), int(declares_states))

    def set_time(self, time: float) -> Status:
        """The model's time [s] (event or continuous-time mode)."""
        return self._lib.castor_set_time(self._handle, float(time))

    def set_continuous_states(self, x: Sequence[float]) -> Status:
        """The continuous states, one value per slot of castor.spec.continuous.CONTINUOUS_STATES."""
        return self._lib.castor_set_continuous_states(self._handle, (ctypes.c_double * len(x))(*x), len(x))

    def _vector(self, function: Callable, n: int) -> tuple[Status, list[float]]:
        out = (ctypes.c_double * n)()
        status = function(self._handle, out, n)
        return status, list(out)

    def get_continuous_states(self) -> tuple[Status, list[float]]:
        return self._vector(self._lib.castor_get_continuous_states, len(CONTINUOUS_STATES))

    def get_derivatives(self) -> tuple[Status, list[float]]:
        """The continuous states' time derivatives at the current time, states and inputs."""
        return self._vector(self._lib.castor_get_derivatives, len(CONTINUOUS_STATES))

    def get_event_indicators(self) -> tuple[Status, list[float]]:
        """castor.spec.continuous.EVENT_INDICATORS' values (each changes sign at its event)."""
        return self._vector(self._lib.castor_get_event_indicators, len(EVENT_INDICATORS))

    def get_nominal_states(self) -> tuple[Status, list[float]]:
        return self._vector(self._lib.castor_get_nominal_states, len(CONTINUOUS_STATES))

    def enter_event_mode(self) -> Status:
        return self._lib.castor_enter_event_mode(self._handle)

    def new_discrete_states(self) -> tuple[Status, EventInfo]:
        """One pass of the event iteration, and what it tells the host."""
        info = EventInfo()
        status = self._lib.castor_new_discrete_states(self._handle, ctypes.byref(info))
        return status, info

    def enter_continuous_time_mode(self) -> Status:
        return self._lib.castor_enter_continuous_time_mode(self._handle)

    def completed_integrator_step(self) -> tuple[Status, bool, bool]:
        """(status, enter event mode, terminate simulation) after the host's integrator step."""
        enter, terminate = ctypes.c_int(), ctypes.c_int()
        status = self._lib.castor_completed_integrator_step(self._handle, ctypes.byref(enter), ctypes.byref(terminate))
        return status, bool(enter.value), bool(terminate.value)

    def continuous_slots(self) -> list[int]:
        """The slot (castor.spec.continuous.CONTINUOUS_STATES' index) of each integrator state; [] before
        initialization ends."""
        out = (ctypes.c_int * MAX_STATE)()
        n = int(self._lib.castor_continuous_slots(self._handle, out))
        return list(out)[:n]

    # ---------------------------------------------------------------- derivatives (castor_derivatives.c)
    def directional_derivative(self, unknowns: Sequence[int], knowns: Sequence[int],
                               seed: Sequence[float]) -> tuple[Status, list[float]]:
        """Σ_j ∂unknown/∂known_j · seed_j: outputs (and declared state derivatives) with respect to inputs
        (and declared states), at the current state (docs/fmu_interface.md, "Directional derivatives")."""
        out = (ctypes.c_double * len(unknowns))()
        status = self._lib.castor_directional_derivative(self._handle, self._refs(unknowns), len(unknowns),
                                                         self._refs(knowns), len(knowns),
                                                         (ctypes.c_double * len(seed))(*seed), out)
        return status, list(out)

    def output_derivatives(self, vrs: Sequence[int]) -> tuple[Status, list[float]]:
        """The outputs' first time derivatives at the current time."""
        out = (ctypes.c_double * len(vrs))()
        orders = (ctypes.c_int * len(vrs))(*([1] * len(vrs)))
        status = self._lib.castor_get_output_derivatives(self._handle, self._refs(vrs), len(vrs), orders, out)
        return status, list(out)

    def set_input_derivatives(self, vrs: Sequence[int], rates: Sequence[float]) -> Status:
        """First derivatives [unit/s] of inputs held constant over a step: they ramp from now on."""
        orders = (ctypes.c_int * len(vrs))(*([1] * len(vrs)))
        return self._lib.castor_set_input_derivatives(self._handle, self._refs(vrs), len(vrs), orders,
                                                      (ctypes.c_double * len(rates))(*rates))
