"""Typed errors of the sweep: each names the input, the bad value and what was expected."""

from __future__ import annotations


class SweepError(Exception):
    """Base class of every error raised by ``fcdapf_mav.sweep``."""


class SweepSpecError(SweepError, ValueError):
    """A sweep spec (YAML) is invalid; ``key_path`` is the dotted path of the offending key."""

    def __init__(self, key_path: str, value: object, expected: str, source: str = "<mapping>"):
        self.key_path = key_path
        self.value = value
        self.expected = expected
        self.source = source
        super().__init__(f"{source}: {key_path} = {str(value)[:80]}: expected {expected}")


class GeneratorError(SweepError, RuntimeError):
    """No valid scenario could be drawn for an index within the attempt budget."""


class OutputDirError(SweepError, ValueError):
    """The output folder holds a sweep of a different spec, or is unusable."""


class MavlinkRunError(SweepError, RuntimeError):
    """A MAVLink run of a sweep stopped for a reason other than the formation's time limit
    (a refusal, a fault, a lockstep stall, a port taken on every attempt); the message is the
    ground station's reason."""
