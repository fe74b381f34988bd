"""The receive path decodes what the ground station reads and passes the rest through raw."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.link_io import DECODED_IDS
from fcdapf_mav.gcs.links.receiver import RawFrame, Receiver
from fcdapf_mav.gcs.signing import Signing

VEHICLE = ("127.0.0.1", 14580)
KEY = bytes(range(32))


def _encoder(sysid: int = 1) -> mavlink2.MAVLink:
    return mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)


def _heartbeat(mav: mavlink2.MAVLink) -> bytes:
    return bytes(mav.heartbeat_encode(2, 12, 0, 0, 3).pack(mav))


def _imu(mav: mavlink2.MAVLink) -> bytes:
    return bytes(mav.highres_imu_encode(1, *([0.0] * 13), 0).pack(mav))


def _position(mav: mavlink2.MAVLink) -> bytes:
    return bytes(mav.local_position_ned_encode(1234, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0).pack(mav))


def _receiver(signing: Signing | None = None) -> Receiver:
    return Receiver(
        lambda: codec.new_mavlink(0, 0, signing, verify=True),
        sysid=1,
        signing=signing is not None,
        decode_ids=DECODED_IDS,
    )


def test_after_the_lock_unread_messages_pass_raw_with_their_header_and_read_ones_decode() -> None:
    rx = _receiver()
    mav = _encoder()
    assert [m.get_type() for m in rx.feed(VEHICLE, _heartbeat(mav))] == ["HEARTBEAT"]
    mav.seq = 41
    imu, pos = _imu(mav), _position(mav)
    out = rx.feed(VEHICLE, imu + pos)
    assert isinstance(out[0], RawFrame) and not isinstance(out[1], RawFrame)
    raw = out[0]
    assert raw.get_type() == "HIGHRES_IMU" and raw.get_msgbuf() == imu
    assert (raw.get_srcSystem(), raw.get_srcComponent(), raw.get_seq()) == (1, 1, 41)
    assert out[1].get_type() == "LOCAL_POSITION_NED" and out[1].time_boot_ms == 1234
    assert rx.counters.frames == 3


def test_an_unread_frame_of_another_system_is_dropped_and_counted() -> None:
    rx = _receiver()
    rx.feed(VEHICLE, _heartbeat(_encoder()))
    assert rx.feed(VEHICLE, _imu(_encoder(sysid=7))) == []
    assert rx.counters.other_system == 1


def test_before_the_lock_everything_is_decoded() -> None:
    rx = _receiver()
    assert rx.feed(VEHICLE, _imu(_encoder())) == []
    assert rx.counters.before_lock == 1


def test_with_signing_every_frame_is_decoded_and_verified() -> None:
    signing = Signing(key=KEY)
    rx = _receiver(signing)
    mav = codec.new_mavlink(1, 1, signing)
    rx.feed(VEHICLE, _heartbeat(mav))
    out = rx.feed(VEHICLE, _imu(mav))
    assert len(out) == 1 and not isinstance(out[0], RawFrame)
    assert out[0].get_type() == "HIGHRES_IMU" and out[0].get_signed()
    # an unsigned HIGHRES_IMU is rejected like any other unsigned frame, not passed through
    assert rx.feed(VEHICLE, _imu(_encoder())) == []
    assert rx.counters.unsigned_rejected == 1
