"""Typed errors of the flight controller and the fleet simulation.

Every error is a ``ValueError`` subclass whose message names the input, the bad value and what was
expected; the offending name and value are also attributes so callers (the emulator's PARAM_SET and
SET_POSITION_TARGET_LOCAL_NED handlers) can map them to a result code without parsing text.
"""

from __future__ import annotations

from typing import Any

from fcdapf_mav.model.airframe import ParameterError


class ControlParamError(ParameterError):
    """A controller parameter is unknown, non-finite or outside its range."""

    def __init__(self, name: str, value: Any, expected: str) -> None:
        self.name = name
        self.value = value
        self.expected = expected
        super().__init__(f"control parameter {name} = {value!r}: expected {expected}")


class SetpointError(ValueError):
    """A setpoint field is non-finite or of the wrong shape, or the flags are unsupported."""

    def __init__(self, vehicle: int, field: str, value: Any, expected: str) -> None:
        self.vehicle = vehicle
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"vehicle {vehicle}: setpoint {field} = {value!r}: expected {expected}")


class BehaviourError(ValueError):
    """A behaviour request has unknown or non-finite arguments."""

    def __init__(self, vehicle: int, what: str, value: Any, expected: str) -> None:
        self.vehicle = vehicle
        self.what = what
        self.value = value
        self.expected = expected
        super().__init__(f"vehicle {vehicle}: {what} = {value!r}: expected {expected}")


class VehicleIndexError(IndexError, ValueError):
    """A vehicle index outside ``0 .. n-1``."""

    def __init__(self, index: Any, n: int) -> None:
        self.index = index
        self.n = n
        super().__init__(f"vehicle index {index!r}: expected an int in 0..{n - 1}")


class NonFiniteStateError(FloatingPointError, ValueError):
    """The compiled step found a non-finite state or rotor command; the step was not integrated."""

    def __init__(self, vehicle: int, detail: str) -> None:
        self.vehicle = vehicle
        super().__init__(f"vehicle {vehicle}: {detail}")
