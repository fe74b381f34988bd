"""Typed errors of the MAVLink vehicle emulator.

Every error names the input, the bad value and what was expected, so the CLI can print one line and
library callers can branch on the type.
"""

from __future__ import annotations

from typing import Any


class EmulatorError(Exception):
    """Base class of every error the emulator raises on purpose."""


class EmulatorConfigError(EmulatorError, ValueError):
    """A configuration field (CLI flag, config file key, constructor argument) is invalid."""

    def __init__(self, field: str, value: Any, expected: str) -> None:
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{field} = {value!r}: expected {expected}")


class EmulatorStateError(EmulatorError, RuntimeError):
    """An operation was called in the wrong lifecycle state (e.g. ``advance`` before ``start``)."""


class EmulatorIOError(EmulatorError, OSError):
    """A socket could not be opened (port in use, address not loopback, ...)."""

    def __init__(self, what: str, address: tuple[str, int], reason: str) -> None:
        self.what = what
        self.address = address
        self.reason = reason
        super().__init__(f"{what} {address[0]}:{address[1]}: {reason}")
