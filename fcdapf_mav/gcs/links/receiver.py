"""The receive path of one vehicle link: frames by sender, only the vehicle's kept.

A datagram (or a stream read) is split into MAVLink frames by their headers here; each frame is
decoded, CRC- and (with a key) signature-checked by pymavlink (``MAVLink.decode``). What makes it
robust against strangers and corruption:

* **one parser per sender** - bytes from different addresses never meet in one buffer, so a
  stranger's half frame cannot eat the vehicle's next one;
* **datagrams parsed alone** - a UDP datagram holds whole frames (PX4 and ArduPilot never split
  one), so a corrupt or truncated frame costs at most the rest of its own datagram;
* **the vehicle's address is locked** by its first autopilot HEARTBEAT (component 1, not a
  GCS, the expected system id); from then on other senders are counted and dropped unparsed,
  and frames from the vehicle's address with another system id are dropped too (ADSB_VEHICLE
  traffic excepted: a receiver on board may report it under its own id);
* with a signing key, unsigned frames and bad or replayed signatures are rejected and counted;
* **only what the ground station reads is decoded**: once the address is locked, a frame whose
  message id is not in ``decode_ids`` is passed on as a :class:`RawFrame` (header fields only, no
  CRC check) for the ``.tlog`` and the sequence count. PX4's onboard link streams about 400
  messages per second of vehicle time (ATTITUDE at 100 Hz, HIGHRES_IMU at 50 Hz, ...); three
  vehicles at speed factor 5 are 6000 a second, more than one Python thread decodes, and a
  receiver that falls behind loses whole seconds of them, acknowledgements included, in the
  socket buffer. With signing every frame is decoded: an unverified frame is never kept.

Nothing here raises for bad bytes.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.gcs.links.wire import Address
from fcdapf_mav.mavframe import (
    IFLAG_SIGNED,
    MAGIC_V1,
    MAGIC_V2,
    frame_length,
    header_fields,
    next_magic,
)

logger = logging.getLogger(__name__)

MAV_TYPE_GCS = mavlink2.MAV_TYPE_GCS
MAX_CANDIDATES = 16
"""Senders parsed at once before the vehicle's address is locked (least recent dropped)."""
MAX_RESYNC = 64
"""Failed frame starts tolerated per datagram before the rest of it is dropped (bounds the
work a hostile datagram of magic bytes can cause)."""
STREAM_TAIL_LIMIT = 1 << 16


@dataclass
class RxCounters:
    """What the receive path saw and kept (cumulative)."""

    datagrams: int = 0
    bytes: int = 0
    frames: int = 0
    """Frames accepted (delivered to the link)."""
    foreign_datagrams: int = 0
    """Datagrams from an address other than the vehicle's (dropped unparsed)."""
    other_system: int = 0
    """Frames from the vehicle's address with another system id (dropped)."""
    before_lock: int = 0
    """Frames received before the vehicle's first heartbeat locked its address (dropped)."""
    bad_crc: int = 0
    bad_signature: int = 0
    """Signed frames whose signature or timestamp did not verify (dropped)."""
    unsigned_rejected: int = 0
    """Unsigned frames dropped because this link signs."""
    signed_unverified: int = 0
    """Signed frames accepted without a check because this link has no key."""
    unknown_msgid: int = 0
    garbage_bytes: int = 0
    truncated: int = 0

    def as_dict(self) -> dict[str, int]:
        """Plain dict (for summaries and messages)."""
        return {f.name: int(getattr(self, f.name)) for f in fields(self)}


class RawFrame:
    """A frame from the vehicle passed on undecoded: its bytes and header fields.

    Quacks like a pymavlink message for what the link does with every frame (log it, count its
    sequence, note its type); its type name is looked up only when asked.
    """

    __slots__ = ("comp", "msgid", "raw", "seq", "src")

    def __init__(self, raw: bytes) -> None:
        self.raw = raw
        self.seq, self.src, self.comp, self.msgid = header_fields(raw, 0)

    def get_type(self) -> str:
        cls = mavlink2.mavlink_map.get(self.msgid)
        return cls.msgname if cls is not None else f"UNKNOWN_{self.msgid}"

    def get_msgbuf(self) -> bytes:
        return self.raw

    def get_seq(self) -> int:
        return self.seq

    def get_srcSystem(self) -> int:
        return self.src

    def get_srcComponent(self) -> int:
        return self.comp


class _Sender:
    """Parse state of one remote: a decoder (own signing streams) and, for streams, a tail."""

    __slots__ = ("mav", "tail")

    def __init__(self, mav: Any) -> None:
        self.mav = mav
        self.tail = bytearray()


class Receiver:
    """Splits, decodes and filters one vehicle link's incoming bytes. See the module docstring.

    Args:
        make_decoder: a new pymavlink ``MAVLink`` instance (signing set up if the link signs).
        stream: bytes arrive as a stream (TCP, serial) rather than whole datagrams.
        sysid: the vehicle's expected system id (None = the first autopilot heard).
        on_lock: called with the vehicle's address once its first heartbeat locks it.
        locks_on: which message locks the sender's address (default: an autopilot HEARTBEAT of
            the expected system id); after the lock ``only`` (if given) names the message types
            kept, from any system id (an ADS-B receiver's traffic).
        decode_ids: message ids decoded once the address is locked; other frames from the
            vehicle's system become :class:`RawFrame` (None = decode everything; with signing
            everything is decoded, so that every kept frame is verified).
    """

    def __init__(
        self,
        make_decoder: Callable[[], Any],
        stream: bool = False,
        sysid: int | None = None,
        on_lock: Callable[[Address], None] | None = None,
        signing: bool = False,
        locks_on: Callable[[Any], bool] | None = None,
        only: frozenset[str] | None = None,
        decode_ids: frozenset[int] | None = None,
    ) -> None:
        self._make = make_decoder
        self._locks_on = locks_on or self._is_vehicle_heartbeat
        self._only = only
        self._decode_ids = None if signing else decode_ids
        self.stream = stream
        self.sysid = sysid
        self.peer: Address | None = None
        self.signing = signing
        self._on_lock = on_lock
        self._senders: OrderedDict[Address, _Sender] = OrderedDict()
        self.counters = RxCounters()

    def feed(self, address: Address, data: bytes) -> list[Any]:
        """The vehicle's messages in ``data`` received from ``address`` (others are counted)."""
        c = self.counters
        c.datagrams += 1
        c.bytes += len(data)
        if self.peer is not None and address != self.peer:
            c.foreign_datagrams += 1
            return []
        sender = self._sender(address)
        if self.stream:
            buf = sender.tail + data
            frames, rest = self._split(buf, keep_tail=True)
            sender.tail = bytearray(rest[-STREAM_TAIL_LIMIT:])
        else:
            frames, _ = self._split(data, keep_tail=False)
        out: list[Any] = []
        ids = self._decode_ids if self.peer is not None else None
        for raw in frames:
            if ids is not None:
                head = RawFrame(raw)
                if head.msgid not in ids:
                    if head.src == self.sysid:
                        out.append(head)
                    else:
                        c.other_system += 1
                    continue
            msg = self._decode(sender, raw)
            if msg is not None and self._admit(address, msg):
                out.append(msg)
        c.frames += len(out)
        return out

    def _sender(self, address: Address) -> _Sender:
        s = self._senders.get(address)
        if s is None:
            s = _Sender(self._make())
            self._senders[address] = s
            while len(self._senders) > MAX_CANDIDATES:
                self._senders.popitem(last=False)
        else:
            self._senders.move_to_end(address)
        return s

    def _split(self, buf: bytes | bytearray, keep_tail: bool) -> tuple[list[bytes], bytes]:
        """Candidate frames of ``buf`` (by header length) and the unparsed tail."""
        c = self.counters
        out: list[bytes] = []
        i, n, misses = 0, len(buf), 0
        while i < n:
            if buf[i] != MAGIC_V2 and buf[i] != MAGIC_V1:
                j = next_magic(buf, i + 1)
                c.garbage_bytes += j - i
                i = j
                continue
            length = frame_length(buf, i)
            if length == 0 or i + length > n:
                if keep_tail:
                    return out, bytes(buf[i:])
                c.truncated += 1
                # maybe a stray magic byte inside junk: look for a real frame after it
                misses += 1
                if misses > MAX_RESYNC:
                    c.garbage_bytes += n - i
                    return out, b""
                c.garbage_bytes += 1
                i += 1
                continue
            out.append(bytes(buf[i : i + length]))
            i += length
        return out, b""

    def _decode(self, sender: _Sender, raw: bytes) -> Any | None:
        c = self.counters
        signed = raw[0] == MAGIC_V2 and raw[2] & IFLAG_SIGNED
        try:
            msg = sender.mav.decode(bytearray(raw))
        except mavlink2.MAVError as exc:
            text = str(getattr(exc, "message", exc))
            if "signature" in text.lower():
                if signed:
                    c.bad_signature += 1
                else:
                    c.unsigned_rejected += 1
            else:
                c.bad_crc += 1
            return None
        except Exception:  # a malformed payload pymavlink cannot unpack
            c.bad_crc += 1
            return None
        if isinstance(msg, mavlink2.MAVLink_unknown):
            c.unknown_msgid += 1
            return None
        if signed and not self.signing:
            c.signed_unverified += 1
        return msg

    def _admit(self, address: Address, msg: Any) -> bool:
        c = self.counters
        src = msg.get_srcSystem()
        if self.peer is None:
            if not self._locks_on(msg):
                c.before_lock += 1
                return False
            self.peer = address
            self.sysid = src
            self._senders = OrderedDict([(address, self._senders[address])])
            if self._on_lock is not None:
                self._on_lock(address)
            return True
        if self._only is not None:
            if msg.get_type() in self._only:
                return True
            c.other_system += 1
            return False
        if src != self.sysid and msg.get_type() != "ADSB_VEHICLE":
            c.other_system += 1
            return False
        return True

    def _is_vehicle_heartbeat(self, msg: Any) -> bool:
        return (
            msg.get_type() == "HEARTBEAT"
            and msg.get_srcComponent() == mavlink2.MAV_COMP_ID_AUTOPILOT1
            and msg.type != MAV_TYPE_GCS
            and (self.sysid is None or msg.get_srcSystem() == self.sysid)
        )
