"""End to end: the built-in emulator behind the relay, a pymavlink ground station in front.

Heartbeats and command acks pass both ways through the relay; a cut silences the vehicle's
offboard link (no setpoint reaches it, no telemetry leaves) while the relay keeps reading the
vehicle's clock; a plan scheduled in vehicle time fires at the vehicle's time under speed-up 10.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil

from fcdapf_mav.emulator import emulated_vehicles
from fcdapf_mav.emulator.harness import free_udp_ports
from fcdapf_mav.relay import LinkConfig, Relay, RelayConfig, plan_from_data

REQUEST_MESSAGE, AUTOPILOT_VERSION = 512, 148


def _port_of(connection_string: str) -> int:
    return int(connection_string.rsplit(":", 1)[1])


def _recv(conn: Any, mtype: str, timeout_s: float = 10.0, cond=None) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type=mtype, blocking=True, timeout=0.2)
        if m is not None and m.get_srcSystem() == 1 and (cond is None or cond(m)):
            return m
    raise AssertionError(f"no {mtype} from system 1 within {timeout_s} s")


def _stream_until(conn: Any, done: Callable[[], bool], timeout_s: float = 10.0) -> None:
    """Send setpoints at 50 Hz (as a ground station does) until ``done()``; fail on timeout."""
    pace = threading.Event()
    deadline = time.monotonic() + timeout_s
    while not done():
        assert time.monotonic() < deadline, "condition not reached while streaming setpoints"
        conn.mav.set_position_target_local_ned_send(
            0, 1, 1, 1, 0x09F8, 0, 0, -2, 0, 0, 0, 0, 0, 0, 0, 0
        )
        pace.wait(0.02)  # the stream's own rate, not a wait for a state


def _drain(conn: Any) -> int:
    n = 0
    while conn.recv_match(blocking=False) is not None:
        n += 1
    return n


def test_heartbeats_acks_and_a_cut_through_the_relay():
    with emulated_vehicles(n=1, speedup=10) as sim:
        gcs_port = free_udp_ports(1)[0]
        link = LinkConfig(listen=_port_of(sim.connection_strings[0]), gcs=gcs_port, name="v1")
        with Relay(RelayConfig(links=(link,))) as relay:
            conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
            try:
                hb = _recv(conn, "HEARTBEAT")
                assert (hb.autopilot, hb.type) == (12, 2)
                conn.mav.command_long_send(
                    1, 1, REQUEST_MESSAGE, 0, AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
                )
                ack = _recv(conn, "COMMAND_ACK", cond=lambda m: m.command == REQUEST_MESSAGE)
                assert ack.result == 0
                assert relay.vehicle_sysid("v1") == 1
                assert relay.vehicle_time_s("v1") > 0

                # Setpoints reach the vehicle through the relay.
                t0 = sim.status(0).last_setpoint_t_s
                _stream_until(conn, lambda: sim.status(0).last_setpoint_t_s > t0)

                relay.cut("v1")
                cut0 = relay.counters()["v1"].to_vehicle.cut
                _stream_until(conn, lambda: relay.counters()["v1"].to_vehicle.cut >= cut0 + 5)
                before = sim.status(0)
                vt_before = relay.vehicle_time_s("v1")
                _drain(conn)

                def quiet_long_enough() -> bool:
                    c = relay.counters()["v1"]
                    return c.to_vehicle.cut >= cut0 + 30 and c.to_gcs.cut >= 200

                _stream_until(conn, quiet_long_enough)
                after = sim.status(0)
                assert after.last_setpoint_t_s == before.last_setpoint_t_s  # nothing arrived
                assert after.counters["rx_frames"] == before.counters["rx_frames"]
                assert after.t_s > before.t_s  # while the vehicle ran on
                assert _drain(conn) == 0  # and the ground station heard nothing
                assert relay.vehicle_time_s("v1") > vt_before  # the relay still reads its clock

                relay.restore("v1")
                _stream_until(conn, lambda: sim.status(0).last_setpoint_t_s > after.t_s)
                _recv(conn, "HEARTBEAT")
            finally:
                conn.close()


def test_plan_in_vehicle_time_under_speedup():
    plan = plan_from_data({"events": [{"at_s": 3.0, "clock": "vehicle", "cut": {"for_s": 1.0}}]})
    with emulated_vehicles(n=1, speedup=10) as sim:
        gcs_port = free_udp_ports(1)[0]
        link = LinkConfig(listen=_port_of(sim.connection_strings[0]), gcs=gcs_port, name="v1")
        with Relay(RelayConfig(links=(link,), plan=plan)) as relay:
            assert relay.wait_for(lambda r: len(r.events("cut_end")) == 2, 20.0)
            starts, ends = relay.events("cut_start"), relay.events("cut_end")
    # ATTITUDE comes at 100 Hz of vehicle time: the cut starts and ends within 0.1 s of plan.
    for e in starts:
        assert 3.0 <= e["t_vehicle_s"] < 3.1 and e["clock"] == "vehicle"
    for e in ends:
        assert 4.0 <= e["t_vehicle_s"] < 4.1 and e["reason"] == "expired"
    assert {e["direction"]: e["dropped"] > 0 for e in ends} == {"to_gcs": True, "to_vehicle": False}
