"""Split a UDP datagram into MAVLink frames without decoding them.

PX4 packs several frames into one datagram, so a fault that targets one message (drop only
HEARTBEAT) has to see frame boundaries. ``split`` walks the datagram by the header's length
field and returns contiguous chunks that cover every byte: frames (v1 or v2), junk (bytes before
the next start marker) and a truncated tail (a header whose length runs past the end). Joining the
chunks gives back the datagram byte for byte, so a relay that applies no fault is transparent.

The CRC (CRC-16/MCRF4XX with the message's CRC_EXTRA) is checked only on demand: it decides
whether a frame may teach the relay the vehicle's system id or time.

The frame layout, the header walk and the CRC are :mod:`fcdapf_mav.mavframe`'s (pymavlink's
constants and checksum), shared with the ground station's receiver; the relay keeps no wire table
of its own.
"""

from __future__ import annotations

import re
import struct

from pymavlink.dialects.v20 import ardupilotmega as _dialect

from fcdapf_mav.mavframe import (
    CHECKSUM_LEN,
    HEADER_V1,
    HEADER_V2,
    MAGIC_V1,
    MAGIC_V2,
    crc16_mcrf4xx,
    frame_length,
    header_fields,
    next_magic,
)
from fcdapf_mav.relay.errors import RelayConfigError

FRAME = 0
JUNK = 1
TRUNCATED = 2
JUNK_NAME = "<junk>"
TRUNCATED_NAME = "<truncated>"

NAMES: dict[int, str] = {i: c.msgname for i, c in _dialect.mavlink_map.items()}
"""Message id → name (common + ardupilotmega, which includes everything PX4 sends)."""
IDS: dict[str, int] = {name: i for i, name in NAMES.items()}
CRC_EXTRA: dict[int, int] = {i: c.crc_extra for i, c in _dialect.mavlink_map.items()}


def _time_boot_offsets() -> dict[int, int]:
    """Byte offset of ``time_boot_ms`` (uint32) in the payload of every message that has one.

    Fields go on the wire sorted by type size; pymavlink's unpack format is in wire order, so the
    offset is the size of the format up to that field."""
    out: dict[int, int] = {}
    for msgid, cls in _dialect.mavlink_map.items():
        names = list(cls.ordered_fieldnames)
        if "time_boot_ms" not in names:
            continue
        tokens = re.findall(r"(\d*)([a-zA-Z?])", cls.unpacker.format)
        if len(tokens) != len(names):  # pragma: no cover - a dialect we do not understand
            continue
        k = names.index("time_boot_ms")
        if tokens[k][1] != "I":  # pragma: no cover - not a uint32
            continue
        prefix = "<" + "".join(count + code for count, code in tokens[:k])
        out[msgid] = struct.calcsize(prefix)
    return out


TIME_BOOT_OFFSETS = _time_boot_offsets()
"""Message id → offset of ``time_boot_ms`` in its payload (ATTITUDE, SYSTEM_TIME, ...)."""
HEARTBEAT_ID = IDS["HEARTBEAT"]


class Chunk:
    """One contiguous piece of a datagram: ``data[start:end]``.

    ``name`` is the message name, ``MSG_<id>`` for an id outside the dialect, or ``<junk>`` /
    ``<truncated>`` for bytes that are not a whole frame."""

    __slots__ = (
        "compid",
        "end",
        "header_len",
        "kind",
        "msgid",
        "name",
        "payload_len",
        "start",
        "sysid",
    )

    def __init__(
        self,
        kind: int,
        start: int,
        end: int,
        msgid: int = -1,
        sysid: int = 0,
        compid: int = 0,
        header_len: int = 0,
        payload_len: int = 0,
    ) -> None:
        self.kind = kind
        self.start = start
        self.end = end
        self.msgid = msgid
        self.sysid = sysid
        self.compid = compid
        self.header_len = header_len
        self.payload_len = payload_len
        if kind == FRAME:
            self.name = NAMES.get(msgid) or f"MSG_{msgid}"
        else:
            self.name = JUNK_NAME if kind == JUNK else TRUNCATED_NAME

    def crc_ok(self, data: bytes) -> bool:
        """Whether this frame's CRC is right (False for junk, truncated or unknown ids)."""
        if self.kind != FRAME:
            return False
        extra = CRC_EXTRA.get(self.msgid)
        if extra is None:
            return False
        body_end = self.start + self.header_len + self.payload_len
        got = data[body_end] | (data[body_end + 1] << 8)
        return crc16_mcrf4xx(data[self.start + 1 : body_end], extra) == got

    def payload(self, data: bytes) -> bytes:
        """The payload bytes (MAVLink 2 trims trailing zeros; callers pad)."""
        p = self.start + self.header_len
        return data[p : p + self.payload_len]

    def corrupt_range(self, where: str) -> tuple[int, int]:
        """Absolute byte range a corruption may flip: ``payload`` = payload + CRC (the CRC
        then fails: CRC-16 catches every single-byte error), ``header`` = the header."""
        if self.kind != FRAME:
            return self.start, self.end
        if where == "header":
            return self.start, self.start + self.header_len
        body = self.start + self.header_len
        return body, body + self.payload_len + CHECKSUM_LEN


def split(data: bytes) -> list[Chunk]:
    """Chunks covering ``data`` in order (see the module doc). Never raises."""
    out: list[Chunk] = []
    n = len(data)
    i = 0
    while i < n:
        b = data[i]
        if b != MAGIC_V2 and b != MAGIC_V1:
            j = next_magic(data, i + 1)
            out.append(Chunk(JUNK, i, j))
            i = j
            continue
        header = HEADER_V2 if b == MAGIC_V2 else HEADER_V1
        if i + header > n:  # a header cut short: the rest is a truncated tail
            out.append(Chunk(TRUNCATED, i, n))
            break
        total = frame_length(data, i)
        if i + total > n:
            out.append(Chunk(TRUNCATED, i, n))
            break
        _, sysid, compid, msgid = header_fields(data, i)
        out.append(Chunk(FRAME, i, i + total, msgid, sysid, compid, header, data[i + 1]))
        i += total
    return out


def time_boot_ms(chunk: Chunk, data: bytes) -> int | None:
    """``time_boot_ms`` carried by this frame, or None (no such field; CRC not checked here)."""
    off = TIME_BOOT_OFFSETS.get(chunk.msgid)
    if off is None or chunk.kind != FRAME:
        return None
    p = chunk.payload(data)
    if len(p) < off + 4:
        p = p + bytes(off + 4 - len(p))
    return int.from_bytes(p[off : off + 4], "little")


def check_names(where: str, names: object) -> tuple[str, ...]:
    """Validated message names (upper case); ``RelayConfigError`` names an unknown one."""
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, (list, tuple)) or not names:
        raise RelayConfigError(where, names, "a non-empty list of MAVLink message names")
    out = []
    for k, name in enumerate(names):
        if not isinstance(name, str):
            raise RelayConfigError(f"{where}[{k}]", name, "a MAVLink message name")
        upper = name.upper()
        if name.lower() in (JUNK_NAME, TRUNCATED_NAME):
            out.append(name.lower())
        elif upper in IDS:
            out.append(upper)
        else:
            raise RelayConfigError(
                f"{where}[{k}]",
                name,
                "a MAVLink message name of the common/ardupilotmega dialect "
                f"(e.g. HEARTBEAT), {JUNK_NAME} or {TRUNCATED_NAME}",
            )
    return tuple(out)
