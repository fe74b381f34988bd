"""What the relay does to traffic: one ``Faults`` rule, applied per link and direction.

A rule without ``messages`` acts on whole datagrams, as a lossy network does (a datagram PX4 packed
with ten frames is lost, delayed or duplicated as one). A rule with ``messages`` acts on each
matching frame on its own: a hit takes that frame out of its datagram (dropped, or sent as its own
datagram when delayed, duplicated or held back) and leaves the other frames where they were.

Several rules may be given for one direction; they are applied in order to what the previous ones
left. Probabilities are per unit (datagram or frame), drawn from the link's seeded generator.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

from fcdapf_mav.relay.errors import RelayConfigError, from_plan_mapping
from fcdapf_mav.relay.frames import check_names

TO_GCS = "to_gcs"
"""Direction vehicle → ground station."""
TO_VEHICLE = "to_vehicle"
"""Direction ground station → vehicle."""
DIRECTIONS = (TO_GCS, TO_VEHICLE)
BOTH = "both"
CORRUPT_WHERE = ("payload", "header")
MAX_DELAY_MS = 60_000.0


@dataclass(frozen=True)
class Faults:
    """One fault rule. Probabilities in [0, 1]; times in wall-clock milliseconds."""

    drop: float = 0.0
    """Probability that a unit is lost."""
    duplicate: float = 0.0
    """Probability that a unit is sent twice (the copy right after the original)."""
    reorder: float = 0.0
    """Probability that a unit is held back and sent just after the next unit of the same
    direction (or after ``reorder_max_ms`` if nothing follows)."""
    corrupt: float = 0.0
    """Probability that one byte of one frame of the unit is flipped (see ``corrupt_where``)."""
    corrupt_where: str = "payload"
    """``payload``: a byte of payload or CRC, so the frame's CRC fails; ``header``: a byte of the
    header (start marker, length, ids, sequence), so the frame is lost or misframed."""
    delay_ms: float = 0.0
    """Extra latency of every unit (ms)."""
    jitter_ms: float = 0.0
    """Uniform ± spread around ``delay_ms`` (ms, latency clipped at 0); as with netem, jitter
    larger than the spacing of units reorders them."""
    reorder_max_ms: float = 100.0
    """Longest time a held-back unit waits for a successor (ms)."""
    messages: tuple[str, ...] | None = None
    """Message names this rule applies to, each frame on its own; None = whole datagrams."""

    def __post_init__(self) -> None:
        for name in ("drop", "duplicate", "reorder", "corrupt"):
            _check_number(name, getattr(self, name), 0.0, 1.0)
        for name in ("delay_ms", "jitter_ms"):
            _check_number(name, getattr(self, name), 0.0, MAX_DELAY_MS)
        _check_number("reorder_max_ms", self.reorder_max_ms, 0.0, MAX_DELAY_MS)
        if self.corrupt_where not in CORRUPT_WHERE:
            raise RelayConfigError("corrupt_where", self.corrupt_where, "'payload' or 'header'")
        if self.messages is not None:
            object.__setattr__(self, "messages", check_names("messages", self.messages))

    @property
    def active(self) -> bool:
        """Whether this rule can change anything."""
        return bool(
            self.drop
            or self.duplicate
            or self.reorder
            or self.corrupt
            or self.delay_ms
            or self.jitter_ms
        )

    def as_dict(self) -> dict[str, Any]:
        """The non-default fields (for the event log and ``--help`` output)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value != f.default:
                out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    @classmethod
    def from_mapping(cls, where: str, data: object) -> Faults:
        """A rule from a plan mapping; errors carry the key path ``where.<field>``."""
        return from_plan_mapping(
            cls,
            where,
            data,
            expected="a mapping of fault settings (drop, delay_ms, ...)",
            keys="the fault keys ",
        )


def rules_from(where: str, data: object) -> tuple[Faults, ...]:
    """One rule (a ``Faults`` or a mapping) or a list of them → a tuple of rules."""
    if isinstance(data, Faults):
        return (data,)
    if isinstance(data, Mapping):
        return (Faults.from_mapping(where, data),)
    if isinstance(data, Sequence) and not isinstance(data, (str, bytes)):
        out = []
        for k, item in enumerate(data):
            out.append(
                item if isinstance(item, Faults) else Faults.from_mapping(f"{where}[{k}]", item)
            )
        return tuple(out)
    if data is None:
        return ()
    raise RelayConfigError(where, data, "a fault mapping, a Faults or a list of them")


def check_direction(where: str, value: object, allow_both: bool = False) -> str:
    """``to_gcs`` / ``to_vehicle`` (and ``both`` if allowed), else an error."""
    allowed = (*DIRECTIONS, BOTH) if allow_both else DIRECTIONS
    if value not in allowed:
        raise RelayConfigError(where, value, " or ".join(repr(a) for a in allowed))
    return str(value)


def _check_number(name: str, value: object, low: float, high: float) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or not low <= value <= high
    ):
        raise RelayConfigError(name, value, f"a number in [{low:g}, {high:g}]")
