"""The frame splitter against pymavlink's encoder: chunks cover the datagram, names, CRC, time."""

from __future__ import annotations

import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from pymavlink.generator.mavcrc import x25crc_slow

from fcdapf_mav.relay.errors import RelayConfigError
from fcdapf_mav.relay.frames import (
    FRAME,
    JUNK,
    TIME_BOOT_OFFSETS,
    TRUNCATED,
    check_names,
    crc16_mcrf4xx,
    split,
    time_boot_ms,
)

from .helpers import Frames


def test_crc_matches_pymavlink_reference():
    rng = random.Random(1)
    for n in (0, 1, 2, 7, 64, 255, 280):
        data = rng.randbytes(n)
        assert crc16_mcrf4xx(data) == x25crc_slow(data).crc
        ref = x25crc_slow(data)
        ref.accumulate(bytes([0x32]))
        assert crc16_mcrf4xx(data, 0x32) == ref.crc


def test_packed_datagram_splits_into_named_frames():
    f = Frames(sysid=3)
    parts = [f.heartbeat(), f.attitude(4321), f.sys_status(), f.setpoint()]
    data = b"".join(parts)
    chunks = split(data)
    assert [c.name for c in chunks] == [
        "HEARTBEAT",
        "ATTITUDE",
        "SYS_STATUS",
        "SET_POSITION_TARGET_LOCAL_NED",
    ]
    assert [data[c.start : c.end] for c in chunks] == parts
    assert all(c.kind == FRAME and c.sysid == 3 and c.compid == 1 for c in chunks)
    assert all(c.crc_ok(data) for c in chunks)
    assert time_boot_ms(chunks[1], data) == 4321
    assert time_boot_ms(chunks[0], data) is None


def test_time_boot_offsets_follow_wire_order():
    # SYSTEM_TIME puts the uint64 first; ATTITUDE starts with time_boot_ms.
    assert TIME_BOOT_OFFSETS[mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME] == 8
    assert TIME_BOOT_OFFSETS[mavlink2.MAVLINK_MSG_ID_ATTITUDE] == 0
    mav = mavlink2.MAVLink(None, 1, 1)
    data = mavlink2.MAVLink_system_time_message(1_700_000_000_000_000, 987654).pack(mav)
    assert time_boot_ms(split(data)[0], data) == 987654
    # MAVLink 2 trims trailing zeros: a time of 0 with all-zero fields still reads as 0.
    zero = mavlink2.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0).pack(mav)
    assert len(zero) < 12 + 28
    assert time_boot_ms(split(zero)[0], zero) == 0


def test_junk_truncated_and_v1_are_kept_byte_for_byte():
    f = Frames()
    v1 = mavlink2.MAVLink_heartbeat_message(2, 3, 1, 0, 3, 3)
    mav1 = mavlink2.MAVLink(None, 1, 1)
    mav1.WIRE_PROTOCOL_VERSION = "1.0"
    frame_v1 = v1.pack(mav1, force_mavlink1=True)
    assert frame_v1[0] == 0xFE
    hb = f.heartbeat()
    data = b"\x01\x02junk" + frame_v1 + hb + bytes((0xFD, 250, 0, 0, 0, 1, 1, 0, 0, 0)) + b"ab"
    chunks = split(data)
    assert [c.kind for c in chunks] == [JUNK, FRAME, FRAME, TRUNCATED]
    assert chunks[1].name == "HEARTBEAT" and chunks[1].crc_ok(data)
    assert b"".join(data[c.start : c.end] for c in chunks) == data


def test_corrupt_ranges_break_the_crc():
    f = Frames()
    data = f.attitude(1000)
    (c,) = split(data)
    lo, hi = c.corrupt_range("payload")
    assert (lo, hi) == (10, len(data))
    for off in range(lo, hi):
        bad = bytearray(data)
        bad[off] ^= 0x5A
        assert not split(bytes(bad))[0].crc_ok(bytes(bad)), off
    assert c.corrupt_range("header") == (0, 10)


def test_random_bytes_never_raise_and_always_cover():
    rng = random.Random(7)
    for _ in range(2000):
        data = rng.randbytes(rng.randint(0, 300))
        chunks = split(data)
        assert b"".join(data[c.start : c.end] for c in chunks) == data
        for c in chunks:
            c.crc_ok(data)
            time_boot_ms(c, data)


def test_message_names_are_validated():
    assert check_names("m", ["heartbeat", "<JUNK>"]) == ("HEARTBEAT", "<junk>")
    with pytest.raises(RelayConfigError, match=r"m\[1\] = 'HEARTBEET': expected a MAVLink"):
        check_names("m", ["ATTITUDE", "HEARTBEET"])
