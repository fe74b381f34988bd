"""Typed errors of the planner library.

Every error names the input, the bad value and what was expected; the same three facts are
attributes so a caller (the ground station's mission loader, the experiments CLI) can report them
without parsing text. All are ``ValueError`` subclasses except :class:`NoSafeSetpointError`, which
is a runtime fault.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class PlannerError(Exception):
    """Base class of every error raised by ``fcdapf_mav.planner``."""


class PlannerInputError(PlannerError, ValueError):
    """An argument of a planner call has the wrong shape, is non-finite or is out of range."""

    def __init__(self, name: str, value: Any, expected: str) -> None:
        self.name = name
        self.value = value
        self.expected = expected
        super().__init__(f"{name} = {_short(value)}: expected {expected}")


class ScenarioError(PlannerError, ValueError):
    """A scenario / mission mapping is invalid.

    ``key_path`` is the dotted path of the offending key in the YAML document, e.g.
    ``vehicles[1].goal_cells``; ``source`` is the file it came from (or ``"<mapping>"``).
    """

    def __init__(self, key_path: str, value: Any, expected: str, source: str = "<mapping>") -> None:
        self.key_path = key_path
        self.value = value
        self.expected = expected
        self.source = source
        super().__init__(f"{source}: {key_path} = {_short(value)}: expected {expected}")


class UnknownAlgorithmError(PlannerError, KeyError):
    """An algorithm name that is not in the registry."""

    def __init__(self, name: str, available: tuple[str, ...]) -> None:
        self.name = name
        self.available = available
        super().__init__(f"algorithm {name!r}: expected one of {', '.join(available)}")

    def __str__(self) -> str:
        return str(self.args[0])


class NoSafeSetpointError(PlannerError, RuntimeError):
    """No cell of the map is free of known obstacles for this vehicle: no safe setpoint exists."""

    def __init__(self, vehicle: int, position_ne_m: Any) -> None:
        self.vehicle = vehicle
        self.position_ne_m = position_ne_m
        super().__init__(
            f"vehicle {vehicle} at {_short(position_ne_m)} m: no map cell is free of known"
            " obstacles; expected at least one free cell (check obstacle sizes and the safety"
            " radius)"
        )


def _short(value: Any, limit: int = 120) -> str:
    """One-line description of a value: small arrays in full, larger ones by shape."""
    if isinstance(value, np.ndarray):
        if value.size <= 6:
            text = "array(" + " ".join(np.array2string(value, separator=", ").split()) + ")"
        else:
            text = f"<array of shape {value.shape}, dtype {value.dtype}>"
    else:
        text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
