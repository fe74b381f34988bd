"""Parameters (PX4 bytewise INT32, list/read/set, read-only, behaviour change) and MAVLink 2
signing (accept, reject unsigned / wrong key / replay, sign our own)."""

from __future__ import annotations

import math
import struct

import pytest
from pymavlink import mavutil

KEY = bytes(range(32))


def _i2f(v: int) -> float:
    return struct.unpack("<f", struct.pack("<i", v))[0]


def _f2i(v: float) -> int:
    return struct.unpack("<i", struct.pack("<f", v))[0]


def test_param_list_read_set_px4(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=10)
    c = client_factory(fleet.connection_strings[0])
    c.heartbeat()
    c.mav.param_request_list_send(1, 1)
    seen = {}
    first = c.recv("PARAM_VALUE")
    seen[first.param_index] = first
    while len(seen) < first.param_count:
        p = c.recv("PARAM_VALUE")
        seen[p.param_index] = p
    assert sorted(seen) == list(range(first.param_count))
    names = {p.param_id: p for p in seen.values()}
    for name in ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MIS_TAKEOFF_ALT", "MPC_XY_VEL_MAX"):
        assert name in names
    assert names["COM_OBL_RC_ACT"].param_type == 6  # INT32, bytewise
    assert _f2i(names["MAV_SYS_ID"].param_value) == 1
    assert names["MIS_TAKEOFF_ALT"].param_type == 9 and names["MIS_TAKEOFF_ALT"].param_value == 2.5
    # read by index
    idx = names["COM_DISARM_LAND"].param_index
    c.mav.param_request_read_send(1, 1, b"", idx)
    assert c.recv("PARAM_VALUE", cond=lambda m: m.param_index == idx).param_id == "COM_DISARM_LAND"
    # integer set, bytewise
    c.mav.param_set_send(1, 1, b"NAV_DLL_ACT", _i2f(3), 6)
    p = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "NAV_DLL_ACT")
    assert _f2i(p.param_value) == 3 and p.param_type == 6
    # type mismatch (REAL32 for an INT32): refused without a reply (PX4), value unchanged
    c.mav.param_set_send(1, 1, b"NAV_DLL_ACT", 1.0, 9)
    c.mav.param_request_read_send(1, 1, b"NAV_DLL_ACT", -1)
    p = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "NAV_DLL_ACT")
    assert _f2i(p.param_value) == 3
    c.heartbeat()
    assert fleet.status(0).counters["params_rejected"] >= 1
    # read-only
    c.mav.param_set_send(1, 1, b"MAV_SYS_ID", _i2f(7), 6)
    assert _f2i(c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "MAV_SYS_ID").param_value) == 1
    # out of range float: refused
    c.mav.param_set_send(1, 1, b"MPC_XY_VEL_MAX", 1000.0, 9)
    p = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "MPC_XY_VEL_MAX")
    assert p.param_value == 12.0
    # unknown: ignored and counted
    c.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, 9)
    c.heartbeat()
    assert fleet.status(0).counters["params_rejected"] >= 4


def test_changed_param_changes_takeoff_altitude(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=20)
    c = client_factory(fleet.connection_strings[0])
    c.wait_ready()
    c.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 6.0, 9)
    assert c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "MIS_TAKEOFF_ALT").param_value == 6.0
    assert c.command(400, 1) == 0
    assert c.command(22, 0, 0, 0, math.nan, math.nan, math.nan, math.nan) == 0
    c.heartbeat(30, lambda m: m.custom_mode == 50593792)  # Hold after takeoff
    c.recv("LOCAL_POSITION_NED", 20, lambda m: abs(m.z + 6.0) < 0.15 and abs(m.vz) < 0.1)


def _signed_client(conn_str, key, link_id=1):
    conn = mavutil.mavlink_connection(conn_str, source_system=255)
    conn.setup_signing(key, sign_outgoing=True, link_id=link_id)
    return conn


def _ack(conn, command, timeout=2.0):
    m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=timeout)
    while m is not None and m.command != command:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=timeout)
    return m


@pytest.fixture
def conns():
    opened = []
    yield opened
    for conn in opened:
        conn.close()


def test_signing_accept_reject_replay(emulated_vehicles, conns):
    fleet = emulated_vehicles(n=1, speedup=10, signing_key=KEY)
    good = _signed_client(fleet.connection_strings[0], KEY)
    conns.append(good)
    hb = good.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    assert hb is not None and hb.get_signed()  # our frames are signed and verify with the key
    assert good.mav.signing.goodsig_count >= 1
    # correctly signed command: answered
    good.mav.command_long_send(1, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = _ack(good, 31000)
    assert ack is not None and ack.result == 3
    # replay: the very same bytes again are dropped
    msg = good.mav.command_long_encode(1, 1, 31001, 0, 0, 0, 0, 0, 0, 0, 0)
    raw = msg.pack(good.mav)
    good.write(raw)
    assert _ack(good, 31001) is not None
    good.write(raw)
    assert _ack(good, 31001, timeout=0.5) is None
    # unsigned command: dropped; unsigned HEARTBEAT: allowed (PX4 list)
    # other senders talk to the vehicle's own port (udpout), as a second GCS would
    host, port = fleet.emulator.vehicles[0].links[0].local_address()
    plain = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=254)
    conns.append(plain)
    plain.mav.command_long_send(1, 1, 31002, 0, 0, 0, 0, 0, 0, 0, 0)
    plain.mav.heartbeat_send(6, 8, 0, 0, 0)
    # wrong key: dropped
    wrong = _signed_client(f"udpout:{host}:{port}", bytes(32 * [7]), link_id=2)
    conns.append(wrong)
    wrong.mav.command_long_send(1, 1, 31003, 0, 0, 0, 0, 0, 0, 0, 0)
    good.mav.command_long_send(1, 1, 31004, 0, 0, 0, 0, 0, 0, 0, 0)
    assert _ack(good, 31004) is not None  # still serving the good client
    counters = fleet.emulator.stats().vehicles[0]["signing"]
    assert counters["replayed"] == 1
    assert counters["unsigned_rejected"] >= 1
    assert counters["unsigned_allowed"] >= 1
    assert counters["bad_signature"] >= 1
    v = fleet.status(0).counters
    assert v["commands"] == 3  # 31000, 31001, 31004 only


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_setup_signing_installs_key(emulated_vehicles, client_factory, autopilot):
    fleet = emulated_vehicles(n=1, speedup=10, autopilot=autopilot)
    c = client_factory(fleet.connection_strings[0])
    c.heartbeat()
    c.mav.setup_signing_send(1, 1, list(KEY), 0)
    c.heartbeat(cond=lambda m: m.get_header().incompat_flags & 1)
    c.mav.command_long_send(1, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0)  # unsigned: now dropped
    c.heartbeat()
    assert fleet.emulator.stats().vehicles[0]["signing"]["unsigned_rejected"] >= 1
