"""MAVLink 2 on the wire: framing, a hostile-input-proof frame splitter, payload packing, signing.

This is the only module that touches bytes. What comes from pymavlink and what is the emulator's
own, on purpose:

- **From pymavlink's generated ``ardupilotmega`` dialect** (a superset of ``common``): the message
  definitions only, i.e. each message's id, CRC_EXTRA, field order on the wire (``orders``,
  ``lengths``) and ``struct`` layout (``unpacker``); and ``decode_frame``, which hands a frame that
  already passed the checks here to pymavlink's decoder.
- **The emulator's own**: the frame header and MAVLink 2 trailing-zero truncation
  (``frame_v2``), the splitter and its length / flag / CRC checks (``FrameParser``), the
  CRC-16/MCRF4XX (``fastcrc`` or the fallback below), and signing (``SigningState``: signature
  block, SHA-256 prefix, replay window, the signature compared in constant time with
  ``hmac.compare_digest``). The protocol numbers the vehicle uses (MAV_RESULT, mode flags,
  capabilities in ``flavour.py``, command ids in ``commands.py``, flight-mode tables in
  ``modes.py``, frames in ``setpoints.py``, sensor bits in ``telemetry.py``) are written by hand
  there for the same reason.

Keeping these independent of pymavlink makes the emulator a second implementation that the
ground station (which uses pymavlink) is tested against, rather than pymavlink talking to itself.
They are cross-checked against pymavlink by ``tests/emulator/test_codec_matches_pymavlink.py``
(every message type the emulator sends, byte for byte, unsigned and signed, and decoded back) and
``tests/emulator/test_tables_match_pymavlink.py`` (the hand-written numbers and mode tables).

The frame layout (MAVLink 2 serialisation spec):

    STX 0xFD | len | incompat | compat | seq | sysid | compid | msgid (3 bytes LE) | payload | CRC16
    [+ signature: link_id (1) | timestamp (6, 10 us since 2015-01-01) | SHA-256 prefix (6)]

MAVLink 1 frames (STX 0xFE, 6-byte header) are accepted on input (pymavlink starts in v1 until it
hears v2) and never produced.

Incoming frames are checked here (length, incompat flags, CRC with the message's CRC extra); the
caller decides about signatures (``SigningState``) and decodes with ``decode_frame``.
"""

from __future__ import annotations

import hashlib
import hmac
import operator
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

try:  # fastcrc is a pymavlink dependency; keep a pure-Python fallback anyway
    from fastcrc import crc16 as _fastcrc16

    def crc16_mcrf4xx(data: bytes, crc: int = 0xFFFF) -> int:
        """CRC-16/MCRF4XX (the MAVLink X.25 checksum) of ``data`` continuing from ``crc``."""
        return _fastcrc16.mcrf4xx(data, crc)

except ImportError:  # pragma: no cover - depends on the environment

    def crc16_mcrf4xx(data: bytes, crc: int = 0xFFFF) -> int:
        """CRC-16/MCRF4XX (the MAVLink X.25 checksum) of ``data`` continuing from ``crc``."""
        for b in data:
            tmp = b ^ (crc & 0xFF)
            tmp = (tmp ^ (tmp << 4)) & 0xFF
            crc = (crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)
        return crc & 0xFFFF


STX_V2 = 0xFD
STX_V1 = 0xFE
HEADER_LEN_V2 = 10
HEADER_LEN_V1 = 6
CRC_LEN = 2
SIGNATURE_LEN = 13
IFLAG_SIGNED = 0x01
MAX_FRAME_LEN = HEADER_LEN_V2 + 255 + CRC_LEN + SIGNATURE_LEN

SIGNING_EPOCH_UNIX_S = 1420070400
"""2015-01-01T00:00:00Z: origin of the MAVLink signing timestamp (units of 10 us)."""
SIGNING_NEW_STREAM_WINDOW = 6_000_000
"""A new signed stream may start at most one minute (in 10 us units) behind our timestamp."""

_HDR_V2 = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_SIG_TS = struct.Struct("<Q")
_CRC_EXTRA_BYTE = tuple(bytes((b,)) for b in range(256))

MSG_CLASSES: dict[int, type[mavlink.MAVLink_message]] = dict(mavlink.mavlink_map)
"""Message id -> pymavlink class for every message of the dialect."""


@dataclass(slots=True)
class Frame:
    """One CRC-checked frame as received (not yet signature-checked or decoded)."""

    msgid: int
    sysid: int
    compid: int
    seq: int
    raw: bytes
    """The whole frame, header to signature."""
    version: int
    """1 or 2."""
    signed: bool = False
    link_id: int = 0
    sig_timestamp: int = 0
    """Signing timestamp (10 us since 2015-01-01), 0 if unsigned."""
    src: tuple[str, int] | None = None
    """UDP: the sender's address (set by the link)."""


@dataclass(slots=True)
class ParseCounters:
    """What the frame splitter threw away (cumulative)."""

    frames: int = 0
    garbage_bytes: int = 0
    bad_crc: int = 0
    bad_header: int = 0
    unknown_msgid: int = 0
    truncated: int = 0

    def total_dropped(self) -> int:
        """Frames or fragments dropped for any reason (garbage bytes count as one per run)."""
        return self.bad_crc + self.bad_header + self.unknown_msgid + self.truncated


class FrameParser:
    """Splits bytes into CRC-valid frames; anything else is skipped and counted, never raised.

    ``stream=True`` (TCP) keeps an incomplete tail for the next ``feed``; ``stream=False`` (UDP)
    parses each datagram on its own and drops a truncated tail, so a corrupt datagram can never
    damage the next one. The buffer is bounded by ``max_buffer`` bytes.
    """

    def __init__(self, stream: bool = False, max_buffer: int = 65536) -> None:
        self.stream = stream
        self.max_buffer = max_buffer
        self.counters = ParseCounters()
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Frame]:
        """Frames found in ``data`` (plus any carried-over tail in stream mode)."""
        if self.stream:
            self._buf += data
            if len(self._buf) > self.max_buffer:
                drop = len(self._buf) - self.max_buffer
                del self._buf[:drop]
                self.counters.garbage_bytes += drop
            buf = self._buf
        else:
            buf = data
        frames: list[Frame] = []
        pos = self._split(buf, frames)
        if self.stream:
            del self._buf[:pos]
        elif pos < len(buf):
            self.counters.truncated += 1
        return frames

    def _split(self, buf: bytes | bytearray, out: list[Frame]) -> int:
        """Append frames of ``buf`` to ``out``; return the index of the first unconsumed byte."""
        c = self.counters
        n = len(buf)
        pos = 0
        while pos < n:
            stx = buf[pos]
            if stx != STX_V2 and stx != STX_V1:
                nxt = _next_stx(buf, pos + 1)
                c.garbage_bytes += nxt - pos
                pos = nxt
                continue
            if stx == STX_V2:
                if n - pos < HEADER_LEN_V2:
                    return pos
                plen = buf[pos + 1]
                incompat = buf[pos + 2]
                if incompat & ~IFLAG_SIGNED:
                    c.bad_header += 1
                    pos += 1
                    continue
                signed = bool(incompat & IFLAG_SIGNED)
                total = HEADER_LEN_V2 + plen + CRC_LEN + (SIGNATURE_LEN if signed else 0)
                if n - pos < total:
                    return pos
                msgid = buf[pos + 7] | (buf[pos + 8] << 8) | (buf[pos + 9] << 16)
                crc_end = pos + HEADER_LEN_V2 + plen
                sysid, compid, seq = buf[pos + 5], buf[pos + 6], buf[pos + 4]
            else:
                if n - pos < HEADER_LEN_V1:
                    return pos
                plen = buf[pos + 1]
                signed = False
                total = HEADER_LEN_V1 + plen + CRC_LEN
                if n - pos < total:
                    return pos
                msgid = buf[pos + 5]
                crc_end = pos + HEADER_LEN_V1 + plen
                seq, sysid, compid = buf[pos + 2], buf[pos + 3], buf[pos + 4]
            cls = MSG_CLASSES.get(msgid)
            if cls is None:
                # Cannot verify without the CRC extra. Skip one byte, not the claimed length, so a
                # fake header cannot swallow a real frame that follows it.
                c.unknown_msgid += 1
                pos += 1
                continue
            crc = crc16_mcrf4xx(bytes(buf[pos + 1 : crc_end]))
            crc = crc16_mcrf4xx(bytes((cls.crc_extra,)), crc)
            if crc != _CRC.unpack_from(buf, crc_end)[0]:
                c.bad_crc += 1
                pos += 1
                continue
            raw = bytes(buf[pos : pos + total])
            frame = Frame(msgid, sysid, compid, seq, raw, 2 if stx == STX_V2 else 1)
            if signed:
                frame.signed = True
                frame.link_id = raw[-13]
                frame.sig_timestamp = _SIG_TS.unpack(raw[-12:-6] + b"\x00\x00")[0]
            out.append(frame)
            c.frames += 1
            pos += total
        return pos


def _next_stx(buf: bytes | bytearray, start: int) -> int:
    """Index of the next 0xFD or 0xFE at or after ``start`` (``len(buf)`` if none)."""
    a = buf.find(b"\xfd", start)
    b = buf.find(b"\xfe", start)
    if a < 0:
        return b if b >= 0 else len(buf)
    return a if b < 0 else min(a, b)


class DecodeError(ValueError):
    """A CRC-valid frame whose payload pymavlink cannot turn into a message."""


_decoder = mavlink.MAVLink(None)
_decoder.robust_parsing = False


def decode_frame(frame: Frame) -> mavlink.MAVLink_message:
    """The pymavlink message object of a CRC-checked ``frame``; ``DecodeError`` if malformed."""
    try:
        msg = _decoder.decode(bytearray(frame.raw))
    except (mavlink.MAVError, struct.error, ValueError, TypeError, IndexError) as exc:
        raise DecodeError(f"msgid {frame.msgid}: {exc}") from exc
    if isinstance(msg, mavlink.MAVLink_unknown):  # pragma: no cover - filtered by the splitter
        raise DecodeError(f"msgid {frame.msgid}: unknown message")
    return msg


# --- outgoing ------------------------------------------------------------------------------------
class PayloadPacker:
    """Packs one message type's fields, given in declaration order, into its wire payload.

    MAVLink reorders fields by size on the wire; pymavlink's class attributes ``orders`` (wire slot
    of each declared field) and ``lengths`` (items per wire slot) describe it.
    """

    __slots__ = (
        "_arrays",
        "_has_arrays",
        "_nfields",
        "_struct",
        "_wire",
        "crc_extra",
        "msgid",
        "name",
    )

    def __init__(self, cls: type[mavlink.MAVLink_message]) -> None:
        self.msgid: int = cls.id
        self.name: str = cls.msgname
        self.crc_extra: int = cls.crc_extra
        self._struct = cls.unpacker
        self._nfields = len(cls.fieldnames)
        # cls.orders: decl index -> wire slot; slot length > 1 means a numeric array
        self._arrays = [length > 1 for length in cls.lengths]
        self._has_arrays = any(self._arrays)
        # The wire order is one C-level gather of the declared values: telemetry is packed
        # several hundred times per vehicle-second, and a Python loop over the fields was the
        # emulator's largest single cost at full speed.
        decl_of_slot = [0] * self._nfields
        for decl, slot in enumerate(cls.orders):
            decl_of_slot[slot] = decl
        gather = operator.itemgetter(*decl_of_slot)
        self._wire: Callable[[Sequence[Any]], tuple[Any, ...]] = (
            gather if self._nfields > 1 else lambda v, g=gather: (g(v),)
        )

    def pack(self, values: Sequence[Any]) -> bytes:
        """Wire payload (not truncated) for field ``values`` in declaration order."""
        if len(values) != self._nfields:
            raise ValueError(f"{self.name}: {len(values)} values, expected {self._nfields}")
        wire = self._wire(values)
        if not self._has_arrays:
            return self._struct.pack(*wire)
        flat: list[Any] = []
        for v, is_array in zip(wire, self._arrays, strict=True):
            if is_array:
                flat.extend(v)
            else:
                flat.append(v)
        return self._struct.pack(*flat)


_PACKERS: dict[str, PayloadPacker] = {}


def packer(name: str) -> PayloadPacker:
    """The (cached) packer of message ``name``, e.g. ``"ATTITUDE"``."""
    p = _PACKERS.get(name)
    if p is None:
        msgid = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        p = PayloadPacker(MSG_CLASSES[msgid])
        _PACKERS[name] = p
    return p


def frame_v2(
    msgid: int,
    crc_extra: int,
    payload: bytes,
    seq: int,
    sysid: int,
    compid: int,
    signing: SigningState | None = None,
) -> bytes:
    """A complete MAVLink 2 frame; trailing zero bytes of the payload are truncated (as the spec
    allows) and, with ``signing``, the frame is signed."""
    # trailing zeros go (at least one byte stays): rstrip runs in C, a byte loop did not
    body_payload = payload.rstrip(b"\x00") or payload[:1]
    n = len(body_payload)
    incompat = IFLAG_SIGNED if signing is not None else 0
    head = _HDR_V2.pack(STX_V2, n, incompat, 0, seq, sysid, compid, msgid & 0xFFFF, msgid >> 16)
    body = head + body_payload
    # the checksum runs over everything after the magic byte, then the message's CRC_EXTRA
    crc = crc16_mcrf4xx(body[1:] + _CRC_EXTRA_BYTE[crc_extra])
    out = body + _CRC.pack(crc)
    if signing is not None:
        out += signing.signature_block(out)
    return out


# --- signing -----------------------------------------------------------------------------------
def signing_now(unix_s: float | None = None) -> int:
    """The signing clock for wall time ``unix_s`` (default now): 10 us units since 2015-01-01."""
    t = time.time() if unix_s is None else unix_s
    return max(0, int((t - SIGNING_EPOCH_UNIX_S) * 100_000))


@dataclass(slots=True)
class SigningCounters:
    """Incoming-signature outcomes (cumulative)."""

    good: int = 0
    bad_signature: int = 0
    unsigned_rejected: int = 0
    unsigned_allowed: int = 0
    replayed: int = 0


class SigningState:
    """MAVLink 2 signing for one vehicle: verifies incoming frames and signs outgoing ones.

    The signing timestamp is a protocol clock tied to wall time (so clients that start their own
    at the current time accept ours), never behind the newest timestamp heard. Replay protection
    is per stream ``(link_id, sysid, compid)``: a timestamp must be strictly newer than the last
    accepted one of its stream; a new stream may start at most a minute behind our clock. A stream
    is only recorded after its signature verified, so forged frames cannot poison it.
    """

    def __init__(
        self, key: bytes, allow_unsigned: frozenset[int] = frozenset(), link_id: int = 0
    ) -> None:
        if len(key) != 32:
            raise ValueError(f"signing key has {len(key)} bytes: expected 32")
        self.key = bytes(key)
        self.allow_unsigned = allow_unsigned
        self.link_id = link_id
        self.timestamp = signing_now()
        self.counters = SigningCounters()
        self._streams: dict[tuple[int, int, int], int] = {}

    def signature_block(self, frame_without_sig: bytes) -> bytes:
        """The 13 trailing bytes for an outgoing frame whose incompat flag already says signed."""
        self.timestamp = max(self.timestamp + 1, signing_now())
        tail = bytes((self.link_id,)) + _SIG_TS.pack(self.timestamp)[:6]
        digest = hashlib.sha256(self.key + frame_without_sig + tail).digest()[:6]
        return tail + digest

    def accept(self, frame: Frame) -> bool:
        """Whether ``frame`` passes signature policy; updates counters and replay state."""
        c = self.counters
        if not frame.signed:
            if frame.msgid in self.allow_unsigned:
                c.unsigned_allowed += 1
                return True
            c.unsigned_rejected += 1
            return False
        raw = frame.raw
        digest = hashlib.sha256(self.key + raw[:-6]).digest()[:6]
        if not hmac.compare_digest(digest, raw[-6:]):  # constant time: no timing oracle
            c.bad_signature += 1
            return False
        stream = (frame.link_id, frame.sysid, frame.compid)
        ts = frame.sig_timestamp
        last = self._streams.get(stream)
        if (last is not None and ts <= last) or (
            last is None and ts + SIGNING_NEW_STREAM_WINDOW < self.timestamp
        ):
            c.replayed += 1
            return False
        self._streams[stream] = ts
        self.timestamp = max(self.timestamp, ts)
        c.good += 1
        return True


__all__ = [
    "MSG_CLASSES",
    "DecodeError",
    "Frame",
    "FrameParser",
    "ParseCounters",
    "PayloadPacker",
    "SigningCounters",
    "SigningState",
    "crc16_mcrf4xx",
    "decode_frame",
    "frame_v2",
    "mavlink",
    "packer",
    "signing_now",
]
