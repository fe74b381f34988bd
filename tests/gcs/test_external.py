"""External vehicles: the mission names connection strings, as for PX4 SITL instances.

The emulator is started apart (as ``fcdapf-sitl`` would be) with each vehicle at the scenario's
start point and its LOCAL_POSITION_NED relative to that start (``local_origin="start"``: every
PX4 SITL instance has its own EKF origin). The ground station must align every local frame to the
map from GLOBAL_POSITION_INT, follow the vehicles' ``time_boot_ms`` as its clock, and fly the
formation in the map frame.
"""

from __future__ import annotations

import pytest

from fcdapf_mav.emulator import GeoPoint
from fcdapf_mav.gcs.runner import Runner

from .conftest import SPEEDUP, load, mission_doc


def test_external_vehicles_with_their_own_origins_fly_in_the_map_frame(emulated_vehicles, tmp_path):
    doc = mission_doc("v_formation.yaml", "fcdapf")
    probe = load(doc, tmp_path)
    starts = [(float(n), float(e), 0.0) for n, e in probe.scenario.starts_ne_m]
    h = probe.home
    fleet = emulated_vehicles(
        n=3,
        speedup=SPEEDUP,
        home=GeoPoint(h.lat_deg, h.lon_deg, h.alt_m),
        starts_ned_m=tuple(starts),
        local_origin="start",
    )
    doc["vehicles"] = [
        {"name": v["name"], "sysid": k + 1, "connection": fleet.connection_strings[k]}
        for k, v in enumerate(doc["scenario"]["vehicles"])
    ]
    mission = load(doc, tmp_path)
    assert not mission.uses_emulator
    runner = Runner(mission, speedup=SPEEDUP)
    res = runner.run()
    assert res.ok, res.reason
    for k, link in enumerate(runner.links):
        # the offset of the vehicle's EKF origin in the map frame = its start point
        assert link.frame_offset_ne_m == pytest.approx(starts[k][:2], abs=0.05)
        st = fleet.status(k)
        assert not st.armed and st.landed
    summary = res.export.summary
    assert summary["formation"]["first_formed_s"] == pytest.approx(res.first_formed_s, abs=0.3)
    for k, v in enumerate(mission.vehicles):
        vs = summary["vehicles"][v.name]
        # the export aligned the frames the same way, from the .tlog alone
        assert vs["frame_offset_ne_m"] == pytest.approx(starts[k][:2], abs=0.05)
        assert vs["final_distance_to_goal_m"] < 1.0
    assert res.min_separation_m >= 2.0
