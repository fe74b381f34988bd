"""Protocol transcripts of the pymavlink link against a scripted vehicle on real loopback UDP.

A scripted peer (``conftest.ScriptedVehicle``), not the emulator, because these transcripts need
answers the emulator does not give on demand: acks that get lost, a chosen MAV_RESULT for any
command. Everything the emulator can produce is tested against it (test_experiments.py,
test_flight_record.py, test_stops.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fcdapf_mav.gcs.clock import ScaledClock
from fcdapf_mav.gcs.errors import CommandRefused, CommandTimeout
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint
from fcdapf_mav.gcs.links.pymavlink_link import PymavlinkLink
from fcdapf_mav.gcs.safety import Geofence, SetpointGuard
from fcdapf_mav.logs import TlogWriter, read_tlog
from fcdapf_mav.planner.obstacles import CircleObstacle, ObstacleSet

from .conftest import PX4_OFFBOARD, Script


def _link(vehicle, tmp_path: Path | None = None, **kw) -> PymavlinkLink:
    cfg = LinkConfig(
        name="v1",
        connection=vehicle.connection,
        command_timeout_s=0.3,
        command_retries=3,
        telemetry_hz={"LOCAL_POSITION_NED": 30.0},
        **kw,
    )
    tlog = TlogWriter(tmp_path / "mav.tlog").open() if tmp_path else None
    obstacles = ObstacleSet.of([CircleObstacle((20.0, 20.0), 3.0)])
    guard = SetpointGuard(Geofence(-50, 50, -50, 50), 1.0, obstacles.signed_distance)
    return PymavlinkLink(cfg, ScaledClock(1.0), tlog, guard)


def test_full_sequence_and_tlog(scripted, tmp_path: Path):
    v = scripted(sysid=7).start()
    link = _link(v, tmp_path)
    link.start()
    try:
        s = link.wait_heartbeat(2.0)
        assert s.sysid == 7 and link.dialect is not None and link.dialect.name == "px4"
        link.request_telemetry()
        link.wait_armable(2.0)
        link.arm()
        assert link.state().armed
        link.takeoff(10.0, 2.0)
        link.start_offboard(np.array([0.0, 0.0, -10.0]), 2.0)
        assert link.state().custom_mode == PX4_OFFBOARD
        assert link.set_setpoint(Setpoint(np.array([30.0, 0.0, -10.0]))) == ""
        assert "outside the geofence" in link.set_setpoint(Setpoint(np.array([80.0, 0, -10])))
        assert "inside known obstacle" in link.set_setpoint(Setpoint(np.array([21.0, 21.0, -10])))
        n = link.setpoints_sent
        link.wait_heartbeat(0.1)
        link._wait("stream", lambda: link.setpoints_sent >= n + 10, 2.0)
        link.land(3.0)
        assert not link.state().armed
    finally:
        link.stop()
        link.tlog.close()
    got = [m for m in v.received if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert got and all(m.target_system == 7 and m.coordinate_frame == 1 for m in got)
    assert max(m.x for m in got) == pytest.approx(30.0)  # refused setpoints never left
    assert v.gcs_heartbeats >= 1
    hb = [m for m in v.received if m.get_type() == "HEARTBEAT"]
    assert all(m.get_srcSystem() == 255 and m.type == 6 for m in hb)
    interval = [m for m in v.received if m.get_type() == "COMMAND_LONG" and m.command == 511]
    assert interval and interval[0].param1 == 32 and interval[0].param2 == pytest.approx(1e6 / 30)
    # the tlog has both directions
    recs = list(read_tlog(tmp_path / "mav.tlog"))
    srcs = {(r.msg.get_srcSystem(), r.msg.get_type()) for r in recs}
    assert (7, "HEARTBEAT") in srcs and (255, "SET_POSITION_TARGET_LOCAL_NED") in srcs
    sent = [r for r in recs if r.msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert len(sent) == link.setpoints_sent


def test_refusal_carries_the_vehicle_result_code(scripted):
    v = scripted(script=Script(results={400: 1})).start()
    link = _link(v)
    link.start()
    try:
        link.wait_heartbeat(2.0)
        with pytest.raises(CommandRefused) as exc:
            link.arm()
        assert exc.value.result == 1 and exc.value.command == 400
        assert "v1: arm refused" in str(exc.value)
        assert "MAV_RESULT_TEMPORARILY_REJECTED (1)" in str(exc.value)
    finally:
        link.stop()


def test_lost_acks_are_retried_then_time_out(scripted):
    v = scripted(script=Script(drop_acks={400: 2, 21: 99})).start()
    link = _link(v)
    link.start()
    try:
        link.wait_heartbeat(2.0)
        link.arm()  # two acks lost, third attempt acknowledged
        arms = [m for m in v.received if m.get_type() == "COMMAND_LONG" and m.command == 400]
        assert [m.confirmation for m in arms] == [0, 1, 2]
        with pytest.raises(CommandTimeout, match="not acknowledged after 3 attempts"):
            link.command(21, ())
    finally:
        link.stop()


def test_offboard_refused(scripted):
    v = scripted(script=Script(offboard_allowed=False)).start()
    link = _link(v)
    link.start()
    try:
        link.wait_heartbeat(2.0)
        link.arm()
        link.takeoff(10.0, 2.0)
        with pytest.raises(CommandRefused, match="switch to OFFBOARD refused"):
            link.start_offboard(np.array([0.0, 0.0, -10.0]), 1.0)
    finally:
        link.stop()


def test_a_sent_packet_is_logged_before_it_goes_out(tmp_path: Path):
    """A reply can arrive (and be logged by the link thread) as soon as the packet is written:
    the .tlog must already hold the packet then, or an ack precedes its command in the log
    (seen with the emulator's ArduPilot flavour over TCP)."""
    cfg = LinkConfig(name="v1", connection="udpout:127.0.0.1:9")
    with TlogWriter(tmp_path / "mav.tlog") as tlog:
        link = PymavlinkLink(cfg, ScaledClock(1.0), tlog)
        logged_at_write: list[int] = []

        class Conn:
            def write(self, buf: bytes) -> None:
                logged_at_write.append(tlog.records_written)

        link._transport = Conn()  # type: ignore[assignment]
        link.send_text("hello")
    assert logged_at_write == [1]
    recs = list(read_tlog(tmp_path / "mav.tlog"))
    assert [r.msg.get_type() for r in recs] == ["STATUSTEXT"]
