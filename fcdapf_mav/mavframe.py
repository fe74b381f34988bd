"""MAVLink frame layout, for code that walks raw bytes without decoding them: the ground
station's receiver (``gcs/links/receiver.py``) and the fault relay (``relay/frames.py``).

Everything here is pymavlink's: start markers, header and signature lengths and the signed flag
are constants of its generated dialect, the checksum is its ``x25crc``. The layout (MAVLink 2
serialisation spec; MAVLink 1 has a 6-byte header ``STX len seq sysid compid msgid``):

    STX 0xFD | len | incompat | compat | seq | sysid | compid | msgid (3 bytes LE) | payload | CRC16
    [+ signature (13 bytes) when incompat has MAVLINK_IFLAG_SIGNED]

The emulator keeps its own framing on purpose, as an independent implementation to test against
(``emulator/codec.py``).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

MAGIC_V1 = mavlink2.PROTOCOL_MARKER_V1
MAGIC_V2 = mavlink2.PROTOCOL_MARKER_V2
HEADER_V1 = mavlink2.HEADER_LEN_V1
HEADER_V2 = mavlink2.HEADER_LEN_V2
CHECKSUM_LEN = 2
"""The CRC16 after the payload (pymavlink packs it as ``<H``)."""
SIGNATURE_LEN = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN
IFLAG_SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED

_MAGIC_V1_BYTE = bytes((MAGIC_V1,))
_MAGIC_V2_BYTE = bytes((MAGIC_V2,))


def frame_length(buf: bytes | bytearray, i: int) -> int:
    """Length of the frame starting at ``buf[i]`` (a start marker) as its header claims, or 0 if
    the bytes that say it (length, and for v2 the incompat flags) are not all there yet."""
    if buf[i] == MAGIC_V2:
        if len(buf) - i < 3:
            return 0
        n = HEADER_V2 + buf[i + 1] + CHECKSUM_LEN
        return n + SIGNATURE_LEN if buf[i + 2] & IFLAG_SIGNED else n
    if len(buf) - i < 2:
        return 0
    return HEADER_V1 + buf[i + 1] + CHECKSUM_LEN


def header_fields(buf: bytes | bytearray, i: int) -> tuple[int, int, int, int]:
    """``(seq, sysid, compid, msgid)`` of the frame whose whole header starts at ``buf[i]``."""
    if buf[i] == MAGIC_V2:
        msgid = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
        return buf[i + 4], buf[i + 5], buf[i + 6], msgid
    return buf[i + 2], buf[i + 3], buf[i + 4], buf[i + 5]


def next_magic(buf: bytes | bytearray, start: int) -> int:
    """Index of the next start marker (v1 or v2) at or after ``start``; ``len(buf)`` if none."""
    a = buf.find(_MAGIC_V2_BYTE, start)
    b = buf.find(_MAGIC_V1_BYTE, start)
    if a < 0:
        return b if b >= 0 else len(buf)
    return a if b < 0 or a < b else b


def crc16_mcrf4xx(data: bytes | bytearray, extra: int | None = None) -> int:
    """MAVLink's checksum (CRC-16/MCRF4XX, pymavlink's ``x25crc``) of ``data``, then of the
    message's CRC_EXTRA byte if given."""
    crc = mavlink2.x25crc(bytes(data))
    if extra is not None:
        crc.accumulate(bytes((extra,)))
    return crc.crc


__all__ = [
    "CHECKSUM_LEN",
    "HEADER_V1",
    "HEADER_V2",
    "IFLAG_SIGNED",
    "MAGIC_V1",
    "MAGIC_V2",
    "SIGNATURE_LEN",
    "crc16_mcrf4xx",
    "frame_length",
    "header_fields",
    "next_magic",
]
