"""PX4's telemetry partner (the first sender, for good, as measured on PX4 SITL) and MAVLink 2
signing cross-checked against pymavlink's own implementation over real loopback sockets."""

from __future__ import annotations

import hashlib
import socket
import time

import pytest
from pymavlink import mavutil

from fcdapf_mav.emulator.codec import FrameParser

KEY = bytes(range(100, 132))


def _frames_from(sock: socket.socket, wall_s: float) -> list:
    """Frames received on a raw socket for ``wall_s`` seconds."""
    sock.settimeout(0.1)
    parser = FrameParser()
    out = []
    end = time.monotonic() + wall_s
    while time.monotonic() < end:
        try:
            data, _ = sock.recvfrom(65535)
        except TimeoutError:
            continue
        out.extend(parser.feed(data))
    return out


def _drain(conn) -> None:
    """Read everything already received (the backlog), without waiting for more."""
    while conn.recv_match(blocking=False) is not None:
        pass


def _acks(conn, command: int, first_s: float = 10.0, more_s: float = 1.0) -> list:
    """COMMAND_ACKs of ``command``: waits up to ``first_s`` for the first, then ``more_s`` for
    any further one (a duplicate would be a replay that got through)."""
    out: list = []
    end = time.monotonic() + first_s
    while time.monotonic() < end:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.1)
        if m is not None and m.command == command:
            out.append(m)
            end = min(end, time.monotonic() + more_s)
    return out


def test_px4_keeps_its_first_partner(emulated_vehicles, client_factory) -> None:
    fleet = emulated_vehicles(n=1, speedup=5)
    gcs = client_factory(fleet.connection_strings[0])
    gcs.heartbeat()  # pymavlink's udpin learns where to send from what it receives
    gcs.mav.heartbeat_send(6, 8, 0, 0, 0)  # first datagram: the GCS's port is the partner
    host, port = fleet.emulator.vehicles[0].links[0].local_address()
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        stranger.bind(("127.0.0.1", 0))
        other = mavutil.mavlink.MAVLink(None, srcSystem=200, srcComponent=1)
        for _ in range(5):  # heartbeats and a command from another port
            stranger.sendto(other.heartbeat_encode(6, 8, 0, 0, 0).pack(other), (host, port))
        stranger.sendto(
            other.command_long_encode(1, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0).pack(other), (host, port)
        )
        assert _frames_from(stranger, 1.0) == []  # never answered directly
    finally:
        stranger.close()
    # the stranger's ack went to the partner, as PX4 sends everything to its partner
    acks = _acks(gcs.conn, 31000)
    assert [(a.result, a.target_system) for a in acks] == [(3, 200)]
    gcs.heartbeat()  # telemetry still flows to the first partner
    st = fleet.status(0)
    assert st.partners == (("127.0.0.1", int(fleet.connection_strings[0].rsplit(":", 1)[1])),)


def test_px4_partner_is_the_first_datagram_even_garbage(emulated_vehicles) -> None:
    """PX4 locks on the first datagram before parsing it (measured: a garbage datagram from
    another port silences the real client for good)."""
    fleet = emulated_vehicles(n=1, speedup=5)
    host, port = fleet.emulator.vehicles[0].links[0].local_address()
    first = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        first.bind(("127.0.0.1", 0))
        first.sendto(b"not mavlink", (host, port))
        frames = _frames_from(first, 1.0)
        assert frames and {f.sysid for f in frames} == {1}
        assert fleet.status(0).partners == (first.getsockname(),)
    finally:
        first.close()


def test_signing_pymavlink_and_emulator_verify_each_other(emulated_vehicles) -> None:
    fleet = emulated_vehicles(n=1, speedup=5, signing_key=KEY)
    conn = mavutil.mavlink_connection(fleet.connection_strings[0], source_system=255)
    # PX4's onboard set at speedup 5 is about 2000 frames a wall second: while the test looks
    # elsewhere (the stranger's socket) the default receive buffer fills, and the kernel drops
    # the next datagram, an ack included. A larger buffer and a drain before each command.
    conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    host, port = fleet.emulator.vehicles[0].links[0].local_address()
    try:
        conn.setup_signing(KEY, sign_outgoing=True, link_id=3)
        # before a signed frame arrives nobody is the partner: the vehicle sends to its default
        # remote, which is this client's port anyway
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        assert hb is not None and hb.get_signed()
        # unsigned heartbeats from a stranger are accepted (PX4) but do not pick the partner
        stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stranger.bind(("127.0.0.1", 0))
        other = mavutil.mavlink.MAVLink(None, srcSystem=200, srcComponent=1)
        for _ in range(3):
            stranger.sendto(other.heartbeat_encode(6, 8, 0, 0, 0).pack(other), (host, port))
        conn.mav.command_long_send(1, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0)  # signed: accepted
        acks = _acks(conn, 31000)
        assert [a.result for a in acks] == [3] and acks[0].get_signed()
        assert _frames_from(stranger, 0.5) == []
        stranger.close()
        # pymavlink verified every signed frame the emulator sent; none failed
        assert conn.mav.signing.goodsig_count > 10 and conn.mav.signing.badsig_count == 0
        st = fleet.status(0)
        assert st.partners == (("127.0.0.1", int(fleet.connection_strings[0].rsplit(":", 1)[1])),)
        sig = st.signing
        assert sig is not None and sig["good"] >= 1 and sig["unsigned_allowed"] == 3
        # a replay of a signed frame pymavlink produced: rejected and counted
        raw = conn.mav.command_long_encode(1, 1, 31001, 0, 0, 0, 0, 0, 0, 0, 0).pack(conn.mav)
        _drain(conn)
        conn.write(raw)
        conn.write(raw)
        got = _acks(conn, 31001)
        assert len(got) == 1, got
        # unsigned command: rejected and counted
        plain = mavutil.mavlink.MAVLink(None, srcSystem=254, srcComponent=1)
        conn.write(plain.command_long_encode(1, 1, 31002, 0, 0, 0, 0, 0, 0, 0, 0).pack(plain))
        assert _acks(conn, 31002, first_s=1.0) == []
        sig = fleet.status(0).signing
        assert sig["replayed"] == 1 and sig["unsigned_rejected"] == 1
    finally:
        conn.close()


def test_cli_prints_the_signing_counters_when_it_stops(tmp_path) -> None:
    import signal
    import subprocess
    import sys

    from fcdapf_mav.emulator.harness import free_udp_ports

    (port,) = free_udp_ports(1)
    cfg = tmp_path / "sitl.yaml"
    cfg.write_text(f"n_vehicles: 1\nlocal_port_base: 0\nremote_ports: [{port}]\nspeedup: 5\n")
    key_file = tmp_path / "key"
    key_file.write_text(KEY.hex() + "\n")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fcdapf_mav.emulator.cli",
            "--config",
            str(cfg),
            "--signing-key-file",
            str(key_file),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert f"udpin:127.0.0.1:{port}" in proc.stdout.readline()
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", port))
        s.settimeout(10)
        _, vehicle = s.recvfrom(65535)  # the vehicle is up and sending to us
        plain = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        for _ in range(2):
            s.sendto(
                plain.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(plain), vehicle
            )
        s.sendto(plain.heartbeat_encode(6, 8, 0, 0, 0).pack(plain), vehicle)
        # a signed command last: its ack says the vehicle has handled the three before it
        signed = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        signed.signing.secret_key = KEY
        signed.signing.sign_outgoing = True
        signed.signing.timestamp = int((time.time() - 1420070400) * 1e5)
        s.sendto(
            signed.command_long_encode(1, 1, 31003, 0, 0, 0, 0, 0, 0, 0, 0).pack(signed), vehicle
        )
        parser = FrameParser()
        deadline = time.monotonic() + 10.0
        acked = False
        while not acked and time.monotonic() < deadline:
            data, _ = s.recvfrom(65535)
            acked = any(f.msgid == 77 for f in parser.feed(data))  # COMMAND_ACK
        assert acked, "the signed command was never acknowledged"
        s.close()
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0
    line = next(x for x in out.splitlines() if x.startswith("vehicle 1: rx"))
    assert "signing: good 1, unsigned rejected 2, unsigned allowed 1" in line


def test_cli_takes_the_key_from_a_file_or_a_variable_never_argv(tmp_path, monkeypatch) -> None:
    from fcdapf_mav.emulator.cli import build_parser, config_from_args
    from fcdapf_mav.signing_keys import SigningKeyError

    parser = build_parser()
    monkeypatch.setenv("FCDAPF_TEST_KEY", "correct horse battery staple")
    cfg = config_from_args(parser.parse_args(["--signing-key-env", "FCDAPF_TEST_KEY"]))
    assert cfg.signing_key == hashlib.sha256(b"correct horse battery staple").digest()
    with pytest.raises(SigningKeyError, match="--signing-key-file FILE or --signing-key-env"):
        config_from_args(parser.parse_args(["--signing-key", KEY.hex()]))
    with pytest.raises(SigningKeyError, match="environment variable FCDAPF_NO_SUCH_KEY is not set"):
        config_from_args(parser.parse_args(["--signing-key-env", "FCDAPF_NO_SUCH_KEY"]))
    missing = tmp_path / "nope"
    with pytest.raises(SigningKeyError, match=f"cannot read signing key file {missing}"):
        config_from_args(parser.parse_args(["--signing-key-file", str(missing)]))
