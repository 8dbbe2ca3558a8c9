"""The castor co-simulation component (csrc/castor_component.h) in Python, through ctypes.

This is what Castor.fmu's pythonfmu slave delegates to, and what tests and the
builder drive in process: the co-simulation semantics both FMUs share, in one C
implementation that knows no FMI version. Every call returns a :class:`Status`
(the numbers of FMI's statuses); the reasons reach the ``logger`` as plain text in
the component's words, without a call name: a glue (the slave) prefixes its own
(docs/fmu_interface.md).

Standard library only (no numpy): Castor.fmu carries it in its resources, with
castor.native.schema, next to the compiled library.
"""

from __future__ import annotations

import ctypes
import pathlib
from collections.abc import Callable, Sequence

from .schema import Phase, Status

__all__ = ["Status", "Phase", "Component", "ComponentLibrary", "LoggerFunction"]

LoggerFunction = Callable[[int, str, str], None]       # (status, category, message)
_LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
_UINTS = ctypes.POINTER(ctypes.c_uint)


class _Experiment(ctypes.Structure):
    """castor_experiment (castor_component.h)."""

    _fields_ = [("start_time", ctypes.c_double), ("has_stop_time", ctypes.c_int), ("stop_time", ctypes.c_double),
                ("has_tolerance", ctypes.c_int), ("tolerance", ctypes.c_double)]


class ComponentLibrary:
    """The compiled library, its ABI checked against ``abi_version`` before any other call."""

    def __init__(self, path: str | pathlib.Path | ctypes.CDLL, abi_version: int) -> None:
        lib = path if isinstance(path, ctypes.CDLL) else ctypes.CDLL(str(path))
        try:
            lib.castor_abi_version.restype = ctypes.c_uint
            lib.castor_abi_version.argtypes = []
            found = int(lib.castor_abi_version())
        except AttributeError:
            raise OSError(f"{path} is not a castor library (no castor_abi_version)") from None
        if found != abi_version:
            raise OSError(f"the castor library's ABI version {found} is not this package's {abi_version}: "
                          "it was built from another catalogue or state schema; refused")
        p, size, dbl, uint, cint = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_double, _UINTS, ctypes.c_int
        signatures: dict[str, tuple[list, object]] = {
            "castor_component_new": ([ctypes.c_char_p, _LOGGER, p], p),
            "castor_component_free": ([p], None),
            "castor_component_set_debug_logging": ([p, cint], None),
            "castor_component_reset": ([p], cint),
            "castor_setup_experiment": ([p, ctypes.POINTER(_Experiment)], cint),
            "castor_enter_initialization_mode": ([p], cint),
            "castor_exit_initialization_mode": ([p], cint),
            "castor_do_step": ([p, dbl, dbl], cint),
            "castor_terminate": ([p], cint),
            "castor_set_real": ([p, uint, size, ctypes.POINTER(dbl)], cint),
            "castor_get_real": ([p, uint, size, ctypes.POINTER(dbl)], cint),
            "castor_set_integer": ([p, uint, size, ctypes.POINTER(cint)], cint),
            "castor_get_integer": ([p, uint, size, ctypes.POINTER(cint)], cint),
            "castor_set_boolean": ([p, uint, size, ctypes.POINTER(cint)], cint),
            "castor_get_boolean": ([p, uint, size, ctypes.POINTER(cint)], cint),
            "castor_no_strings": ([p, uint, size], cint),
            "castor_phase": ([p], cint),
            "castor_last_successful_time": ([p], dbl),
            "castor_state_size": ([p], size),
            "castor_state_save": ([p, ctypes.c_char_p, size], cint),
            "castor_state_restore": ([p, ctypes.c_char_p, size], cint),
            "castor_state_check": ([p, ctypes.c_char_p, size], cint),
        }
        for name, (argtypes, restype) in signatures.items():
            fn = getattr(lib, name)
            fn.argtypes = argtypes
            fn.restype = restype
        self.lib = lib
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
        return Status(self._lib.castor_component_reset(self._handle))

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> Status:
        """The experiment: its start time [s], and optionally its stop time [s] and tolerance."""
        experiment = _Experiment(float(start_time), stop_time is not None,
                                 0.0 if stop_time is None else float(stop_time), tolerance is not None,
                                 0.0 if tolerance is None else float(tolerance))
        return Status(self._lib.castor_setup_experiment(self._handle, ctypes.byref(experiment)))

    def enter_initialization_mode(self) -> Status:
        return Status(self._lib.castor_enter_initialization_mode(self._handle))

    def exit_initialization_mode(self) -> Status:
        return Status(self._lib.castor_exit_initialization_mode(self._handle))

    def do_step(self, current_time: float, step_size: float) -> Status:
        return Status(self._lib.castor_do_step(self._handle, float(current_time), float(step_size)))

    def terminate(self) -> Status:
        return Status(self._lib.castor_terminate(self._handle))

    @property
    def phase(self) -> Phase:
        """The life-cycle phase (castor.native.schema.Phase)."""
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
        return Status(self._lib.castor_set_real(self._handle, self._refs(vrs), len(vrs),
                                                (ctypes.c_double * len(vrs))(*values)))

    def get_real(self, vrs: Sequence[int]) -> tuple[Status, list[float]]:
        out = (ctypes.c_double * len(vrs))()
        status = Status(self._lib.castor_get_real(self._handle, self._refs(vrs), len(vrs), out))
        return status, list(out)

    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> Status:
        return Status(self._lib.castor_set_integer(self._handle, self._refs(vrs), len(vrs),
                                                   (ctypes.c_int * len(vrs))(*values)))

    def get_integer(self, vrs: Sequence[int]) -> tuple[Status, list[int]]:
        out = (ctypes.c_int * len(vrs))()
        status = Status(self._lib.castor_get_integer(self._handle, self._refs(vrs), len(vrs), out))
        return status, list(out)

    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> Status:
        return Status(self._lib.castor_set_boolean(self._handle, self._refs(vrs), len(vrs),
                                                   (ctypes.c_int * len(vrs))(*(1 if v else 0 for v in values))))

    def get_boolean(self, vrs: Sequence[int]) -> tuple[Status, list[bool]]:
        out = (ctypes.c_int * len(vrs))()
        status = Status(self._lib.castor_get_boolean(self._handle, self._refs(vrs), len(vrs), out))
        return status, [bool(x) for x in out]

    def no_strings(self, vrs: Sequence[int]) -> Status:
        """Getting or setting String values: the model has none (OK for no reference)."""
        return Status(self._lib.castor_no_strings(self._handle, self._refs(vrs), len(vrs)))

    # ---------------------------------------------------------------- saved states
    def save_state(self) -> tuple[Status, bytes]:
        size = int(self._lib.castor_state_size(self._handle))
        buffer = ctypes.create_string_buffer(size)
        status = Status(self._lib.castor_state_save(self._handle, buffer, size))
        return status, buffer.raw if status == Status.OK else b""

    def restore_state(self, data: bytes) -> Status:
        data = bytes(data)
        return Status(self._lib.castor_state_restore(self._handle, data, len(data)))

    def check_state(self, data: bytes) -> Status:
        data = bytes(data)
        return Status(self._lib.castor_state_check(self._handle, data, len(data)))
