"""Transparent forwarding over real loopback sockets: both ways, vehicle-address learning,
several links, byte-identical datagrams, learning the vehicle's system id and time."""

from __future__ import annotations

import socket

import pytest

from fcdapf_mav.relay import (
    LinkConfig,
    Relay,
    RelayConfig,
    RelayConfigError,
    RelayIOError,
    RelayStateError,
)

from .helpers import Frames, parse


def test_both_ways_and_vehicle_address_learning(relay_factory, peers):
    gcs, vehicle, vehicle_moved = peers(), peers(), peers()
    relay = relay_factory([gcs.port])
    f = Frames(sysid=1)
    packed = f.heartbeat() + f.attitude(1500) + f.sys_status()
    vehicle.send(packed, relay.listen_address("v0"))
    data, src = gcs.recv()
    assert data == packed  # PX4-style packed datagram, unchanged
    assert src == relay.gcs_side_address("v0")  # from the relay's own socket
    assert relay.vehicle_address("v0") == vehicle.address
    assert relay.vehicle_sysid("v0") == 1
    assert relay.vehicle_time_s("v0") == 1.5

    g = Frames(sysid=255, compid=190)
    gcs.send(g.heartbeat(), src)
    back, back_src = vehicle.recv()
    assert [m.get_type() for m in parse(back)] == ["HEARTBEAT"]
    assert back_src == relay.listen_address("v0")  # the vehicle hears the port it sends to

    # The vehicle's source port changes (a restart): replies follow the last one seen.
    vehicle_moved.send(f.heartbeat(), relay.listen_address("v0"))
    gcs.recv()
    assert relay.vehicle_address("v0") == vehicle_moved.address
    gcs.send(b"\xfdnot-a-frame", src)
    assert vehicle_moved.recv()[0] == b"\xfdnot-a-frame"  # anything is forwarded, junk too
    c = relay.counters()["v0"]
    assert (c.to_gcs.rx_datagrams, c.to_gcs.tx_datagrams) == (2, 2)
    assert (c.to_vehicle.rx_datagrams, c.to_vehicle.tx_datagrams) == (2, 2)
    assert c.to_gcs.messages == {"HEARTBEAT": 2, "ATTITUDE": 1, "SYS_STATUS": 1}
    assert c.to_vehicle.rx_truncated == 1
    assert [e["address"] for e in relay.events("vehicle_address")] == [
        f"127.0.0.1:{vehicle.port}",
        f"127.0.0.1:{vehicle_moved.port}",
    ]


def test_gcs_datagrams_before_the_vehicle_spoke_have_no_destination(relay_factory, peers):
    gcs = peers()
    relay = relay_factory([gcs.port])
    side = relay.gcs_side_address("v0")
    gcs.send(Frames(255).heartbeat(), side)
    assert relay.wait_for(lambda r: r.counters()["v0"].to_vehicle.no_destination == 1, 3.0)
    assert relay.counters()["v0"].to_vehicle.tx_datagrams == 0


def test_links_are_independent(relay_factory, peers):
    g0, g1, v0, v1 = peers(), peers(), peers(), peers()
    relay = relay_factory([g0.port, g1.port])
    v0.send(Frames(1).heartbeat(), relay.listen_address(0))
    v1.send(Frames(2).heartbeat(), relay.listen_address(1))
    assert parse(g0.recv()[0])[0].get_srcSystem() == 1
    assert parse(g1.recv()[0])[0].get_srcSystem() == 2
    assert (relay.vehicle_sysid("v0"), relay.vehicle_sysid("v1")) == (1, 2)
    assert g0.drain() == [] and g1.drain() == []


def test_time_only_from_crc_valid_frames_of_the_vehicle(relay_factory, peers):
    gcs, vehicle = peers(), peers()
    relay = relay_factory([gcs.port])
    to = relay.listen_address(0)
    vehicle.send(Frames(1).heartbeat() + Frames(1).attitude(2000), to)
    gcs.recv()
    bad = bytearray(Frames(1).attitude(9000))
    bad[-1] ^= 0xFF  # CRC broken
    vehicle.send(bytes(bad) + Frames(7).attitude(8000), to)  # + another system's time
    gcs.recv()
    assert relay.vehicle_time_s(0) == 2.0


def test_lifecycle_errors_and_port_in_use(peers):
    gcs = peers()
    cfg = RelayConfig(links=(LinkConfig(listen=("127.0.0.1", 0), gcs=("127.0.0.1", gcs.port)),))
    relay = Relay(cfg)
    assert relay.gcs_side_address(0) is None  # the constructor opened nothing
    with pytest.raises(RelayStateError, match="not started"):
        relay.cut(0)
    with relay:
        port = relay.listen_port(0)
        with pytest.raises(RelayStateError, match="already started"):
            relay.start()
        taken = Relay(RelayConfig(links=(LinkConfig(listen=port, gcs=gcs.port),)))
        with pytest.raises(RelayIOError, match="port in use"):
            taken.start()
        with pytest.raises(RelayConfigError, match=r"link = 'nope': expected an index 0\.\.0 or"):
            relay.cut("nope")
        with pytest.raises(RelayConfigError, match="link = 3"):
            relay.inject(3, "random", 1)
    assert not relay.running
    relay.stop()  # idempotent
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))  # released on stop
    s.close()
