"""Per-link, per-direction traffic and fault counters (cumulative since ``Relay.start``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any


@dataclass(slots=True)
class DirectionCounters:
    """One direction of one link. A "unit" is a datagram, or a frame for a rule with
    ``messages``."""

    rx_datagrams: int = 0
    rx_bytes: int = 0
    rx_frames: int = 0
    """Whole MAVLink frames seen (CRC not checked)."""
    rx_junk: int = 0
    """Chunks of bytes that were not a frame (before the next start marker)."""
    rx_truncated: int = 0
    """Datagrams ending in a frame whose header claims more bytes than arrived."""
    tx_datagrams: int = 0
    tx_bytes: int = 0
    dropped: int = 0
    """Units lost to a ``drop`` rule."""
    dropped_frames: int = 0
    """Frames inside those units."""
    cut: int = 0
    """Datagrams lost to a cut (at arrival or, if delayed, at departure)."""
    corrupted: int = 0
    duplicated: int = 0
    reordered: int = 0
    delayed: int = 0
    no_destination: int = 0
    """To the vehicle before its address was learned (nothing heard from it yet)."""
    send_errors: int = 0
    """``sendto`` failed (nobody listening, full buffer): the datagram is lost."""
    internal_errors: int = 0
    """Datagrams the relay failed to process (forwarded unchanged; a bug, logged)."""
    messages: dict[str, int] = field(default_factory=dict)
    """Frames seen per message name."""

    def copy(self) -> DirectionCounters:
        c = DirectionCounters(**{f.name: getattr(self, f.name) for f in fields(self)})
        c.messages = dict(self.messages)
        return c


@dataclass(slots=True)
class LinkCounters:
    """Both directions of one link plus what was injected on it."""

    to_gcs: DirectionCounters = field(default_factory=DirectionCounters)
    to_vehicle: DirectionCounters = field(default_factory=DirectionCounters)
    injected_to_gcs: int = 0
    injected_to_vehicle: int = 0
    inject_no_destination: int = 0
    """Injections toward the vehicle skipped: its address was not known yet."""
    inject_errors: int = 0

    def copy(self) -> LinkCounters:
        return LinkCounters(
            self.to_gcs.copy(),
            self.to_vehicle.copy(),
            self.injected_to_gcs,
            self.injected_to_vehicle,
            self.inject_no_destination,
            self.inject_errors,
        )

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready)."""
        return asdict(self)


def format_counters(counters: dict[str, LinkCounters]) -> str:
    """A small table of the main counters, one line per link and direction (printed at exit)."""
    cols = (
        "rx_datagrams",
        "tx_datagrams",
        "dropped",
        "cut",
        "corrupted",
        "duplicated",
        "reordered",
        "delayed",
        "no_destination",
        "send_errors",
    )
    head = ["link", "direction", *cols]
    rows = [head]
    for name, c in counters.items():
        for direction in ("to_gcs", "to_vehicle"):
            d = getattr(c, direction)
            rows.append([name, direction, *(str(getattr(d, k)) for k in cols)])
        rows.append(
            [
                name,
                "injected",
                f"gcs {c.injected_to_gcs}",
                f"vehicle {c.injected_to_vehicle}",
                f"skipped {c.inject_no_destination}",
                *[""] * (len(cols) - 3),
            ]
        )
    widths = [max(len(r[k]) for r in rows) for k in range(len(head))]
    return "\n".join(
        "  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)).rstrip() for r in rows
    )
