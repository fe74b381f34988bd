"""Observation records of the conformance sequences, and how two of them are compared.

A sequence writes what a client saw into an ``Observations`` record: ``key -> value`` with
JSON-able values normalised so that two runs of the same autopilot agree (ack results, mode
numbers, message types, rates rounded to a ladder, booleans for "reached the target").

The real autopilots' records are kept in ``recorded/<autopilot>.json`` (written by the real-SITL
half with ``FCDAPF_SITL_RECORD=1``); the emulator half compares the emulator against them. Keys
whose difference is deliberate are listed, with the two values and the reason, in one table in
``docs/emulator.md`` ("Deliberate differences from the real autopilots"): that table is the data
the tests read, so a listed key is checked against its documented values and every other key
must be equal.
"""

from __future__ import annotations

import json
import math
import struct
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
RECORDED = HERE / "recorded"
DOC = HERE.parents[1] / "docs" / "emulator.md"
DELIBERATE_HEADING = "### Deliberate differences from the real autopilots"
RATE_LADDER_HZ = (0.1, 0.2, 0.5, 1.0, 2.0, 4.0, 5.0, 10.0, 20.0, 30.0, 50.0, 100.0, 200.0)
"""Rates are reported as the nearest rung (log scale); 0 = not seen."""


def rate_class(count: int, window_s: float) -> float:
    """``count`` messages in ``window_s`` vehicle seconds as the nearest rate rung (Hz)."""
    if count <= 0:
        return 0.0
    hz = count / window_s
    return min(RATE_LADDER_HZ, key=lambda r: abs(math.log(hz / r)))


def int_of_bytewise(value: float) -> int:
    """PX4 INT32 parameter value: the float's bit pattern as an integer."""
    return struct.unpack("<i", struct.pack("<f", value))[0]


def float_of_bytewise(value: int) -> float:
    """PX4 INT32 parameter as PARAM_SET carries it: the integer's bits as a float."""
    return struct.unpack("<f", struct.pack("<i", value))[0]


def param_record(msg: Any, bytewise: bool) -> list[Any] | None:
    """[type, value] of a PARAM_VALUE (None if none arrived): integers decoded as the
    autopilot encodes them, floats rounded to 4 significant digits."""
    if msg is None:
        return None
    ptype = int(msg.param_type)
    if ptype in (1, 2, 3, 4, 5, 6):
        value: Any = int_of_bytewise(msg.param_value) if bytewise else round(msg.param_value)
    else:
        value = float(f"{msg.param_value:.4g}")
    return [ptype, value]


def dedup(values: Iterable[Any]) -> list[Any]:
    """Consecutive repeats removed: the sequence of states a client saw."""
    out: list[Any] = []
    for v in values:
        if not out or out[-1] != v:
            out.append(v)
    return out


class Observations(dict):
    """``key -> normalised value``; keys are ``<sequence>.<case>[.<detail>]``."""

    def __init__(self, autopilot: str) -> None:
        super().__init__()
        self.autopilot = autopilot
        self.sequences: list[str] = []
        self.wall_s: dict[str, float] = {}
        """Wall time each sequence took (reported, never compared)."""
        self._current: tuple[str, float] | None = None

    def begin(self, sequence: str | None) -> None:
        """Sequence ``sequence`` starts now (None: the last one ended)."""
        now = time.monotonic()
        if self._current is not None:
            name, t0 = self._current
            self.wall_s[name] = now - t0
        self._current = None if sequence is None else (sequence, now)
        if sequence is not None:
            self.sequences.append(sequence)

    def put(self, key: str, value: Any) -> None:
        if key in self:
            raise KeyError(f"observation {key!r} recorded twice")
        json.dumps(value)  # JSON-able, or a TypeError naming the value
        self[key] = value

    def to_json(self) -> str:
        return json.dumps(dict(sorted(self.items())), indent=1) + "\n"


def load_recorded(autopilot: str) -> dict[str, Any]:
    """The real autopilot's recorded observations."""
    path = RECORDED / f"{autopilot}.json"
    return json.loads(path.read_text())


def save_recorded(obs: Observations) -> Path:
    RECORDED.mkdir(exist_ok=True)
    path = RECORDED / f"{obs.autopilot}.json"
    path.write_text(obs.to_json())
    return path


@dataclass(frozen=True)
class Deliberate:
    """One documented, deliberate difference: the key, what each side shows, why."""

    autopilot: str
    key: str
    real: Any
    emulator: Any
    reason: str


def _cell_value(cell: str) -> Any:
    text = cell.strip().strip("`")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{DOC.name}: cell {cell!r}: expected a JSON value in backticks") from exc


def deliberate_differences(doc: Path = DOC) -> dict[tuple[str, str], Deliberate]:
    """The table under ``DELIBERATE_HEADING``: rows ``| autopilot | `key` | `real` |
    `emulator` | reason |`` keyed by (autopilot, key)."""
    lines = doc.read_text().splitlines()
    try:
        start = lines.index(DELIBERATE_HEADING)
    except ValueError as exc:
        raise ValueError(f"{doc}: expected a heading {DELIBERATE_HEADING!r}") from exc
    out: dict[tuple[str, str], Deliberate] = {}
    for line in lines[start + 1 :]:
        if line.startswith("#"):
            break
        if not line.startswith("|") or line.startswith("| ---") or line.startswith("| autopilot"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 5:
            raise ValueError(f"{doc.name}: deliberate-difference row {line!r}: expected 5 cells")
        autopilot, key, real, emu, reason = cells
        entry = Deliberate(autopilot, key.strip("`"), _cell_value(real), _cell_value(emu), reason)
        if (entry.autopilot, entry.key) in out:
            raise ValueError(f"{doc.name}: {entry.key} listed twice for {entry.autopilot}")
        out[(entry.autopilot, entry.key)] = entry
    return out


@dataclass
class Comparison:
    """Result of comparing an observed record with a reference record."""

    equal: list[str]
    deliberate: list[str]
    differing: list[tuple[str, Any, Any]]
    """(key, reference value, observed value) for undocumented differences."""
    deliberate_mismatch: list[tuple[str, Any, Any]]
    """(key, documented value, observed value) where a documented difference moved."""

    def ok(self) -> bool:
        return not self.differing and not self.deliberate_mismatch

    def report(self) -> str:
        lines = [f"{len(self.equal)} equal, {len(self.deliberate)} deliberate"]
        lines += [f"  DIFFERS {k}: real {a!r}, emulator {b!r}" for k, a, b in self.differing]
        lines += [
            f"  DELIBERATE ENTRY STALE {k}: documented {a!r}, seen {b!r}"
            for k, a, b in self.deliberate_mismatch
        ]
        return "\n".join(lines)


def compare(
    autopilot: str,
    real: dict[str, Any],
    emulator: dict[str, Any],
    side: str,
    deliberate: dict[tuple[str, str], Deliberate] | None = None,
) -> Comparison:
    """Compare a real record with an emulator record over the union of their keys. ``side``
    says which record was just observed (``"emulator"`` or ``"real"``): the documented value
    of that side is checked for deliberate keys."""
    table = deliberate_differences() if deliberate is None else deliberate
    out = Comparison([], [], [], [])
    for key in sorted(set(real) | set(emulator)):
        a, b = real.get(key), emulator.get(key)
        entry = table.get((autopilot, key))
        if entry is not None:
            out.deliberate.append(key)
            documented, seen = (entry.emulator, b) if side == "emulator" else (entry.real, a)
            if documented != seen:
                out.deliberate_mismatch.append((key, documented, seen))
        elif a == b:
            out.equal.append(key)
        else:
            out.differing.append((key, a, b))
    return out


__all__ = [
    "Comparison",
    "Deliberate",
    "Observations",
    "compare",
    "dedup",
    "deliberate_differences",
    "float_of_bytewise",
    "int_of_bytewise",
    "load_recorded",
    "param_record",
    "rate_class",
    "save_recorded",
]
