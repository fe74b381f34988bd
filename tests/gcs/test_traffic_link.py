"""The ADS-B receiver link and the simulated receiver (``fcdapf-gcs traffic``), over loopback."""

from __future__ import annotations

import socket
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.gcs.clock import ScaledClock
from fcdapf_mav.gcs.links.endpoint import parse_connection
from fcdapf_mav.gcs.mission import MissionError, load_mission, parse_mission
from fcdapf_mav.gcs.traffic import TrafficTracker
from fcdapf_mav.gcs.traffic_link import TrafficLink
from fcdapf_mav.gcs.traffic_source import TrafficSource, source_for
from fcdapf_mav.logs.context import PLANNING_START_TEXT

from .conftest import MISSIONS

EXP3 = MISSIONS / "v_formation_exp3_ardupilot_sitl.yaml"
SPEEDUP = 20.0


def wait_for(pred, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    ev = threading.Event()
    while not pred():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}")
        ev.wait(0.005)


def free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_the_simulated_receiver_waits_for_planning_then_flies_the_obstacle():
    mission = load_mission(EXP3)
    port = free_port()
    link = TrafficLink(f"udpin:127.0.0.1:{port}", ScaledClock(SPEEDUP))
    link.start()
    source = source_for(mission, SPEEDUP)
    source.address = ("127.0.0.1", port)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = mavlink2.MAVLink(None, 77, 1)
    try:
        source.start()
        wait_for(lambda: bool(link.traffic()), 10.0, "a first ADS-B report")
        (icao,) = link.traffic()
        tracker = TrafficTracker(mission.home)
        tracker.update(link.traffic())
        start = tracker.positions(0.0)[icao]
        # waiting at its first waypoint (50, 90) cells = north 90, east 50 m, until planning
        assert start[:2] == pytest.approx((90.0, 50.0), abs=0.2)
        assert not source.started.is_set()
        # a stranger's report (another port) is never taken as traffic
        fake = mav.adsb_vehicle_encode(icao, 0, 0, 1, 0, 0, 0, 0, b"EVIL", 14, 0, 3, 0)
        stranger.sendto(fake.pack(mav), ("127.0.0.1", port))
        link.send_text(PLANNING_START_TEXT)
        wait_for(source.started.is_set, 5.0, "the source to start on the planning STATUSTEXT")
        lat0 = link.traffic()[icao][1]
        # 2.5 m/s south: 5 m (4.5e-5 deg of latitude) within 2 s of vehicle time
        wait_for(lambda: link.traffic()[icao][1] < lat0 - 4.5e-5, 20.0, "the obstacle to move")
        assert link.rx_counters().foreign_datagrams >= 1
    finally:
        source.stop()
        link.stop()
        stranger.close()


def test_traffic_connection_is_validated():
    doc = {
        **__import__("yaml").safe_load(EXP3.read_text()),
        "traffic": {"connection": "udpin:127.0.0.1:14550"},
    }
    with pytest.raises(MissionError, match=r"traffic\.connection.*not used by vehicle green"):
        parse_mission(doc, str(EXP3), MISSIONS)
    assert load_mission(EXP3).traffic == parse_connection("udpin:127.0.0.1:14600")
    with pytest.raises(ValueError, match="no traffic"):
        source_for(load_mission(MISSIONS / "v_formation_px4_sitl.yaml"), 1.0)
    with pytest.raises(ValueError, match="> 0"):
        TrafficSource([], None, "127.0.0.1", 1, speedup=0.0)
