"""Typed errors of the fault-injection relay.

Every error names what is wrong (a key path, a flag, an argument), the bad value and what was
expected, so the CLI prints one line and tests can branch on the type.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import fields
from typing import Any, TypeVar

T = TypeVar("T")


class RelayError(Exception):
    """Base class of every error the relay raises on purpose."""


class RelayConfigError(RelayError, ValueError):
    """A setting is invalid: ``where`` is its key path (``links[0].to_gcs.drop``) or argument."""

    def __init__(self, where: str, value: Any, expected: str) -> None:
        self.where = where
        self.value = value
        self.expected = expected
        super().__init__(f"{where} = {value!r}: expected {expected}")


class RelayStateError(RelayError, RuntimeError):
    """An operation was called in the wrong lifecycle state (``cut`` before ``start``, ...)."""


class RelayIOError(RelayError, OSError):
    """A socket could not be opened (port in use, ...)."""

    def __init__(self, what: str, address: tuple[str, int], reason: str) -> None:
        self.what = what
        self.address = address
        self.reason = reason
        super().__init__(f"{what} {address[0]}:{address[1]}: {reason}")


def from_plan_mapping(
    cls: type[T],
    where: str,
    data: object,
    *,
    expected: str,
    keys: str = "",
    required: Iterable[str] = (),
) -> T:
    """The dataclass ``cls`` from one mapping of a plan, every error at its key path: not a
    mapping (``expected`` says what it should be), a key ``cls`` has no field for (``one of
    <keys>[...]``), a ``required`` key missing, or a value ``cls`` itself refuses."""
    if not isinstance(data, Mapping):
        raise RelayConfigError(where, data, expected)
    known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    for key in data:
        if key not in known:
            raise RelayConfigError(f"{where}.{key}", data[key], f"one of {keys}{sorted(known)}")
    for key in required:
        if key not in data:
            raise RelayConfigError(f"{where}.{key}", None, "a value (it is required)")
    try:
        return cls(**dict(data))
    except RelayConfigError as exc:
        raise RelayConfigError(f"{where}.{exc.where}", exc.value, exc.expected) from None
