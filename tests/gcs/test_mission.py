"""Mission values reach the ground station; connection strings.

Every shipped file and every broken case run through the loader in ``tests/test_mission_format.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from fcdapf_mav.gcs.links.endpoint import EndpointError, parse_connection
from fcdapf_mav.gcs.mission import load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.mark.parametrize("name", ["v_formation_px4_sitl.yaml", "v_formation_ardupilot_sitl.yaml"])
def test_sitl_missions_name_external_vehicles(name: str) -> None:
    m = load_mission(MISSIONS / name)
    assert not m.uses_emulator and m.home is not None
    assert [v.sysid for v in m.vehicles] == [1, 2, 3]
    assert all(v.connection is not None and v.connection.kind == "udpin" for v in m.vehicles)


def test_connection_strings():
    assert parse_connection("udpin:127.0.0.1:14540").mavsdk == "udpin://127.0.0.1:14540"
    assert parse_connection("udp:127.0.0.1:14540").pymavlink == "udpin:127.0.0.1:14540"
    assert parse_connection("tcp:127.0.0.1:5760").mavsdk == "tcpout://127.0.0.1:5760"
    c = parse_connection("/dev/ttyUSB0,57600")
    assert (c.kind, c.device, c.baud, c.pymavlink) == (
        "serial",
        "/dev/ttyUSB0",
        57600,
        "/dev/ttyUSB0,57600",
    )
    assert parse_connection("/dev/ttyACM0").baud == 57600
    assert parse_connection("udpin://:14540").pymavlink == "udpin:0.0.0.0:14540"
    assert parse_connection("serial:///dev/ttyUSB0:921600").pymavlink == "/dev/ttyUSB0,921600"
    for bad in ("udpin:127.0.0.1", "udpin:300.0.0.1:5", "serial:/dev/x", "", 5, "tcp:h:70000"):
        with pytest.raises(EndpointError, match="expected"):
            parse_connection(bad)  # type: ignore[arg-type]


def test_mission_values_reach_the_links():
    m = load_mission(MISSIONS / "v_formation.yaml")
    cfg = m.link_config(1, "udpout:127.0.0.1:1", 2)
    assert (cfg.name, cfg.sysid, cfg.gcs_sysid, cfg.setpoint_hz) == ("yellow", 2, 255, 20.0)
    assert m.tolerance_m == m.scenario.metrics.tolerance_m
    ctx = m.export_context()
    assert ctx.goals_ne_m[1] == pytest.approx((50.0, 50.0))  # green's goal (50, 50) cells
