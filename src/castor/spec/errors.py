"""Exception hierarchy of the castor model.

Every error subclasses a built-in so that callers can catch either the
specific castor error or the usual ``ValueError`` / ``RuntimeError``.
"""

from __future__ import annotations

import math

__all__ = ["CastorError", "ParameterError", "InputError", "OperatingPointError", "IntegrationError",
           "ArgumentError"]


class CastorError(Exception):
    """Base class of every error raised by the castor model."""


class ParameterError(CastorError, ValueError):
    """A model parameter is outside its allowed range.

    Attributes:
        name: the parameter's name (an FMU variable name).
        value: the refused value.
        allowed: a human-readable description of the allowed range.
    """

    def __init__(self, name: str, value: object, allowed: str) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"parameter '{name}' = {value!r} is invalid: allowed {allowed}")


class InputError(CastorError, ValueError):
    """An input (v, y_support, vy_support, F_load, M_steer, ay_support, psi_support, r_support, ...) is outside its
    range."""

    def __init__(self, name: str, value: object, t: float, allowed: str = "a finite number") -> None:
        self.name = name
        self.value = value
        self.t = t
        self.allowed = allowed
        super().__init__(f"input '{name}' = {value!r} at t = {t:.6g} s is invalid: allowed {allowed}")


class OperatingPointError(InputError):
    """The operating point of a linearization or a sweep (speed v, load F_load) is outside the
    model's range: the catalogue's, the contact condition or the tyre's minimum speed
    (`castor.physics.operating_point`). Not tied to a time, unlike its base class.

    Attributes:
        name: the input's name (v or F_load). value: the refused value.
        allowed: a human-readable description of the allowed range.
    """

    def __init__(self, name: str, value: object, allowed: str) -> None:
        self.name = name
        self.value = value
        self.t = math.nan
        self.allowed = allowed
        ValueError.__init__(self, f"operating point '{name}' = {value!r} is invalid: allowed {allowed}")


class IntegrationError(CastorError, RuntimeError):
    """The integrator failed (step size underflow, singular constraints, lift-off...)."""


class ArgumentError(CastorError, ValueError):
    """An argument of an analysis or a harness call is invalid: a list of speeds, a count, a size
    too large to finish, a method name, a time step. The message names it and its allowed range."""
