"""Apply a direction's fault rules to one datagram: the pure core of the relay.

``apply_rules`` takes the datagram, its chunks (``frames.split``), the rules and the direction's
seeded generator, and returns the units to send: each a list of pieces (chunk bytes, in their
original order) with a delay, a number of copies and whether it is held back for reordering.
Counters are updated and every fault applied is reported through ``emit``; no I/O, no clock, so
the same traffic and seed give the same decisions.

Draws per unit and rule, in this order and only for non-zero settings: drop, corrupt (frame,
offset, xor value), duplicate, jitter, reorder.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from typing import Any

from fcdapf_mav.relay.counters import DirectionCounters
from fcdapf_mav.relay.faults import Faults
from fcdapf_mav.relay.frames import FRAME, Chunk

Emit = Callable[..., Any]
"""``emit(event_name, **fields)``."""


class Piece:
    """One chunk's bytes (a bytearray once corrupted) and where it came from."""

    __slots__ = ("chunk", "data")

    def __init__(self, data: bytes | bytearray, chunk: Chunk) -> None:
        self.data = data
        self.chunk = chunk


class Unit:
    """What leaves the relay as one datagram (``copies`` times, after ``delay_s``)."""

    __slots__ = ("copies", "delay_s", "frame_unit", "held", "hold_max_s", "pieces")

    def __init__(self, pieces: list[Piece], frame_unit: bool = False) -> None:
        self.pieces = pieces
        self.frame_unit = frame_unit
        self.delay_s = 0.0
        self.copies = 1
        self.held = False
        self.hold_max_s = 0.0

    def payload(self) -> bytes:
        return b"".join(p.data for p in self.pieces)

    def names(self) -> list[str]:
        return [p.chunk.name for p in self.pieces]

    def n_frames(self) -> int:
        return sum(1 for p in self.pieces if p.chunk.kind == FRAME)

    def child(self, piece: Piece) -> Unit:
        """A frame taken out of this unit: it keeps what earlier rules did to the unit."""
        u = Unit([piece], frame_unit=True)
        u.delay_s, u.copies, u.held, u.hold_max_s = (
            self.delay_s,
            self.copies,
            self.held,
            self.hold_max_s,
        )
        return u


def apply_rules(
    data: bytes,
    chunks: Sequence[Chunk],
    rules: Sequence[Faults],
    rng: random.Random,
    counters: DirectionCounters,
    emit: Emit,
) -> list[Unit]:
    """The units to send for ``data`` after ``rules`` (possibly none: all dropped)."""
    units = [Unit([Piece(data[c.start : c.end], c) for c in chunks])]
    for rule in rules:
        if not rule.active:
            continue
        if rule.messages is None:
            units = [u for u in units if _apply(rule, u, rng, counters, emit)]
            continue
        wanted = rule.messages
        out: list[Unit] = []
        for u in units:
            keep: list[Piece] = []
            taken: list[Unit] = []
            for piece in u.pieces:
                if piece.chunk.name not in wanted:
                    keep.append(piece)
                    continue
                fu = u.child(piece)
                if not _apply(rule, fu, rng, counters, emit):
                    continue
                if (fu.delay_s, fu.copies, fu.held) == (u.delay_s, u.copies, u.held):
                    keep.append(fu.pieces[0])  # only corrupted (or untouched): stays packed
                else:
                    taken.append(fu)
            if keep:
                u.pieces = keep
                out.append(u)
            out.extend(taken)
        units = out
    return units


def _apply(rule: Faults, u: Unit, rng: random.Random, c: DirectionCounters, emit: Emit) -> bool:
    """Apply one rule to one unit; False if the unit is dropped."""
    kind = "frame" if u.frame_unit else "datagram"
    if rule.drop and rng.random() < rule.drop:
        c.dropped += 1
        c.dropped_frames += u.n_frames()
        emit("drop", unit=kind, messages=u.names(), bytes=sum(len(p.data) for p in u.pieces))
        return False
    if rule.corrupt and rng.random() < rule.corrupt and u.pieces:
        k = rng.randrange(len(u.pieces))
        piece = u.pieces[k]
        lo, hi = piece.chunk.corrupt_range(rule.corrupt_where)
        offset = rng.randrange(lo, hi) - piece.chunk.start
        xor = rng.randint(1, 255)
        buf = bytearray(piece.data)
        buf[offset] ^= xor
        piece.data = buf
        c.corrupted += 1
        emit(
            "corrupt",
            unit=kind,
            message=piece.chunk.name,
            where=rule.corrupt_where if piece.chunk.kind == FRAME else "junk",
            offset=offset,
            xor=xor,
        )
    if rule.duplicate and rng.random() < rule.duplicate:
        u.copies += 1
        c.duplicated += 1
        emit("duplicate", unit=kind, messages=u.names(), copies=u.copies)
    if rule.delay_ms or rule.jitter_ms:
        d_ms = rule.delay_ms
        if rule.jitter_ms:
            d_ms = max(0.0, d_ms + rng.uniform(-rule.jitter_ms, rule.jitter_ms))
        u.delay_s += d_ms / 1000.0
        c.delayed += 1
        emit("delay", unit=kind, messages=u.names(), delay_ms=round(d_ms, 3))
    if rule.reorder and rng.random() < rule.reorder:
        u.held = True
        u.hold_max_s = max(u.hold_max_s, rule.reorder_max_ms / 1000.0)
        c.reordered += 1
        emit("reorder", unit=kind, messages=u.names())
    return True
