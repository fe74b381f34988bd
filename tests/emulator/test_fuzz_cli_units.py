"""Hostile input (fuzz while holding), the CLI, the harness, and the pure wire helpers."""

from __future__ import annotations

import math
import os
import random
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fcdapf_mav.emulator import Emulator, EmulatorConfig, EmulatorConfigError, emulated_vehicles
from fcdapf_mav.emulator.cli import main
from fcdapf_mav.emulator.codec import FrameParser, SigningState, frame_v2, mavlink, packer
from fcdapf_mav.emulator.harness import free_udp_ports
from fcdapf_mav.emulator.params import decode_value, encode_value
from fcdapf_mav.emulator.setpoints import flags_from_type_mask
from fcdapf_mav.geo import GeoPoint, geodetic_to_ned, ned_to_geodetic

FLOOD_HEARTBEATS = 25
"""Heartbeats the fuzz test waits for while it floods (at least 3,000 datagrams too)."""
FLOOD_BACKSTOP_WALL_S = 60.0
"""Wall seconds after which the flood gives up waiting for them (25 s of vehicle time take
2.5 s at 10x): a bound against a hang, not a measure of speed."""
HEARTBEAT_GAP_SLACK_S = 0.1
"""Heartbeats are scheduled at 1 Hz of vehicle time; the ATTITUDE stamp that dates them is
0.01 s coarse and a scheduler pass may batch a few ticks (s)."""


@pytest.mark.timeout(120)
def test_fuzz_while_holding(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, speedup=10)
    c = client_factory(fleet.connection_strings[0])
    c.wait_ready()
    assert c.command(400, 1) == 0
    assert c.command(22, 0, 0, 0, math.nan, math.nan, math.nan, math.nan) == 0
    c.heartbeat(30, lambda m: m.custom_mode == 50593792)
    hold = c.recv("LOCAL_POSITION_NED", 20, lambda m: abs(m.z + 2.5) < 0.1 and abs(m.vz) < 0.05)
    rng = random.Random(1234)
    valid = [
        c.mav.command_long_encode(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0).pack(c.mav),  # disarm!
        c.mav.set_position_target_local_ned_encode(
            0, 1, 1, 1, 0x09F8, 50, 50, -50, 0, 0, 0, 0, 0, 0, 0, 0
        ).pack(c.mav),
        c.mav.param_set_encode(1, 1, b"MPC_XY_VEL_MAX", 0.0, 9).pack(c.mav),
    ]
    sock = c.conn.port  # the client's own socket: hostile bytes from the trusted peer
    addr = fleet.emulator.vehicles[0].links[0].local_address()
    sent = 0
    beats_ms: list[int] = []  # each heartbeat's vehicle time (ms)
    backstop = time.monotonic() + FLOOD_BACKSTOP_WALL_S
    while sent < 3000 or len(beats_ms) < FLOOD_HEARTBEATS:
        assert time.monotonic() < backstop, (
            f"{len(beats_ms)} of {FLOOD_HEARTBEATS} heartbeats after {sent} hostile datagrams"
        )
        kind = rng.random()
        if kind < 0.3:
            data = rng.randbytes(rng.randint(1, 600))
        elif kind < 0.6:  # a valid frame with one corrupted byte (CRC must catch it)
            buf = bytearray(rng.choice(valid))
            i = rng.randrange(1, len(buf))
            buf[i] ^= 1 << rng.randrange(8)
            data = bytes(buf)
        elif kind < 0.8:  # truncated
            f = rng.choice(valid)
            data = f[: rng.randrange(1, len(f))]
        else:  # a header claiming an unknown message id, or garbage around STX bytes
            data = bytes(
                [0xFD, rng.randrange(256), 0, 0, 0, 1, 1, 0xFF, 0xFF, 0xFF]
            ) + rng.randbytes(rng.randint(0, 300))
        try:
            sock.sendto(data, addr)
        except BlockingIOError:
            pass
        sent += 1
        if sent % 50 == 0:
            # stamped with the vehicle's own clock: the time_boot_ms of the last ATTITUDE
            # (100 Hz) read before the heartbeat in the vehicle's stream
            m = c.conn.recv_match(type="HEARTBEAT", blocking=False)
            while m is not None:
                beats_ms.append(c.conn.messages["ATTITUDE"].time_boot_ms)
                m = c.conn.recv_match(type="HEARTBEAT", blocking=False)
    # heartbeats kept coming at 1 Hz of vehicle time throughout the flood, none lost
    gaps_s = np.diff(beats_ms) / 1000.0
    assert np.all(np.abs(gaps_s - 1.0) <= HEARTBEAT_GAP_SLACK_S), gaps_s
    final = c.recv("LOCAL_POSITION_NED")
    assert math.dist((final.x, final.y, final.z), (hold.x, hold.y, hold.z)) < 0.1
    status = fleet.status(0)
    assert status.armed and status.mode == "AUTO.LOITER"
    stats = fleet.emulator.stats()
    assert stats.dropped() > 1000
    parse = stats.links[0]["parse"]
    assert parse["bad_crc"] > 0 and parse["truncated"] > 0 and parse["garbage_bytes"] > 0
    assert fleet.emulator.running


def test_cli_bad_arguments_exit_2(capsys):
    assert main(["--vehicles", "0"]) == 2
    assert "--vehicles" in capsys.readouterr().err
    assert main(["--autopilot", "inav"]) == 2
    assert main(["--home", "91,0,0"]) == 2
    assert "home" in capsys.readouterr().err
    assert main(["--config", "/nonexistent/x.yaml"]) == 2


def test_cli_runs_and_stops_on_sigterm(tmp_path):
    (port,) = free_udp_ports(1)
    cfg = tmp_path / "sitl.yaml"
    cfg.write_text(f"n_vehicles: 1\nlocal_port_base: 0\nremote_ports: [{port}]\nspeedup: 5\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "fcdapf_mav.emulator.cli", "--config", str(cfg)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert f"udpin:127.0.0.1:{port}" in line
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", port))
        s.settimeout(10)
        data, _ = s.recvfrom(65535)
        s.close()
        frames = FrameParser().feed(data)
        assert frames and frames[0].sysid == 1
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()


def test_context_manager_manual_clock_and_clean_stop():
    with emulated_vehicles(n=2, clock="manual") as fleet:
        emu = fleet.emulator
        assert len(fleet) == 2 and emu.time_s == 0.0
        assert emu.advance(1.5) == pytest.approx(1.5)
        assert fleet.status(1).sysid == 2 and fleet.status(1).t_s == pytest.approx(1.5)
        ports = [v.links[0].local_address() for v in emu.vehicles]
    assert not emu.running
    for host, port in ports:  # sockets released: the ports can be bound again
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind((host, port))
        s.close()


def test_constructor_opens_nothing_and_validates():
    emu = Emulator(EmulatorConfig(n_vehicles=2))
    assert not emu.running and emu.vehicles == []
    with pytest.raises(EmulatorConfigError, match="host"):
        EmulatorConfig(host="192.168.1.10")
    with pytest.raises(EmulatorConfigError, match="tick_s"):
        EmulatorConfig(tick_s=0.003)
    with pytest.raises(EmulatorConfigError, match="params"):
        with emulated_vehicles(n=1, params={"NOT_A_PARAM": 1.0}):
            pass


def test_ardupilot_default_ports():
    cfg = EmulatorConfig(n_vehicles=2, autopilot="ardupilot")
    assert [lk.local[1] for lk in cfg.links(1)] == [5770, 0]
    assert cfg.links(1)[1].remote == ("127.0.0.1", 14560)
    px4 = EmulatorConfig(n_vehicles=3)
    assert px4.links(2)[0].local == ("127.0.0.1", 14582)
    assert px4.links(2)[0].remote == ("127.0.0.1", 14542)


# --- pure helpers -------------------------------------------------------------------------
def test_frames_match_pymavlink_and_signing_roundtrip():
    p = packer("ATTITUDE")
    ours = frame_v2(p.msgid, p.crc_extra, p.pack([5, 0.1, 0.2, 0.3, 0.01, 0.02, 0.03]), 0, 1, 1)
    mav = mavlink.MAVLink(None, 1, 1)
    theirs = mavlink.MAVLink_attitude_message(5, 0.1, 0.2, 0.3, 0.01, 0.02, 0.03).pack(mav)
    assert ours == theirs
    key = os.urandom(32)
    tx, rx = SigningState(key), SigningState(key)
    hb = packer("HEARTBEAT")
    signed = frame_v2(hb.msgid, hb.crc_extra, hb.pack([6, 8, 0, 0, 0, 3]), 1, 255, 0, tx)
    (frame,) = FrameParser().feed(signed)
    assert rx.accept(frame) and not rx.accept(frame)  # second time: replay
    assert rx.counters.replayed == 1
    tampered = bytearray(signed)
    tampered[-1] ^= 1
    (bad,) = FrameParser().feed(bytes(tampered))
    assert not SigningState(key).accept(bad)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=2000))
def test_parser_never_raises(data):
    parser = FrameParser(stream=True)
    parser.feed(data)
    parser.feed(data[::-1])
    assert len(parser._buf) <= parser.max_buffer


# Integers whose bit pattern is a *signalling* NaN float (e.g. -4194305 = 0xFFBFFFFF) cannot survive
# a trip through a Python float (pymavlink's param_value) on any client; PX4 parameters never
# take such values, so the property is checked on the rest of the range.
@given(st.integers(-4194304, 0x7F800000))
def test_px4_bytewise_int_roundtrip(v):
    assert decode_value(encode_value(v, 6, True), 6, True) == v


@given(
    st.floats(-3000, 3000),
    st.floats(-3000, 3000),
    st.floats(-100, 100),
)
def test_geo_roundtrip(n, e, d):
    home = GeoPoint(47.397742, 8.545594, 488.0)
    lat, lon, alt = ned_to_geodetic(n, e, d, home)
    n2, e2, d2 = geodetic_to_ned(lat, lon, alt, home)
    assert math.isclose(n, n2, abs_tol=1e-4) and math.isclose(e, e2, abs_tol=1e-4)
    assert math.isclose(d, d2, abs_tol=1e-6)


def test_type_mask_combinations():
    assert flags_from_type_mask(0x09F8) == 1 | 8  # MAVSDK set_position_ned: pos + yaw
    assert flags_from_type_mask(0x0DC7) == 2  # velocity only (no yaw, no rate)
    assert flags_from_type_mask(0x05C0) == 1 | 2 | 16  # pos + vel + yaw rate
    assert flags_from_type_mask(0x0C00) == 1 | 2 | 4  # everything
    assert flags_from_type_mask(0x0FFB) is None  # x only
    assert flags_from_type_mask(0x0E38 | 0x200) is None  # force
    assert flags_from_type_mask(0x0DBF) is None  # vel z + acc x... mixed axes
