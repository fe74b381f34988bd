"""The emulator's world: per-vehicle start points in one shared frame, traffic published as
ADSB_VEHICLE, and the test hooks that make a vehicle refuse arming or offboard."""

from __future__ import annotations

import math

import pytest

from fcdapf_mav.emulator import EmulatorConfig, EmulatorConfigError, GeoPoint
from fcdapf_mav.emulator.traffic import TrafficSpec
from fcdapf_mav.geo import geodetic_to_ned, ned_to_geodetic

ACCEPTED, TEMP_REJECTED, FAILED = 0, 1, 4
HOME = GeoPoint(47.397742, 8.545594, 488.0)
STARTS = ((25.0, 95.0, 0.0), (10.0, 10.0, 0.0), (95.0, 10.0, 0.0))


def _booted(emulated_vehicles, **config):
    fleet = emulated_vehicles(n=3, clock="manual", home=HOME, **config)
    fleet.emulator.advance(2.5)
    return fleet, fleet.emulator


@pytest.mark.parametrize("origin", ["home", "start"])
def test_vehicles_start_where_told(emulated_vehicles, client_factory, origin):
    fleet, emu = _booted(
        emulated_vehicles,
        starts_ned_m=STARTS,
        start_yaw_rad=(0.0, math.pi / 2, -math.pi / 2),
        local_origin=origin,
    )
    for i, start in enumerate(STARTS):
        c = client_factory(fleet.connection_strings[i], target=i + 1)
        emu.advance(0.1)
        lp = c.local_position()
        gp = c.recv("GLOBAL_POSITION_INT")
        c.mav.command_long_send(i + 1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
        emu.advance(0.05)
        hp = c.recv("HOME_POSITION")
        att = c.recv("ATTITUDE")
        local = (lp.x, lp.y, lp.z)
        expect_local = start if origin == "home" else (0.0, 0.0, 0.0)
        assert local == pytest.approx(expect_local, abs=1e-3)
        assert (hp.x, hp.y, hp.z) == pytest.approx(expect_local, abs=1e-3)
        # the geodetic position is the start point about the map origin whatever the frame
        n, e, _ = geodetic_to_ned(gp.lat * 1e-7, gp.lon * 1e-7, gp.alt * 1e-3, HOME)
        assert (n, e) == pytest.approx(start[:2], abs=0.02)
        hn, he, _ = geodetic_to_ned(hp.latitude * 1e-7, hp.longitude * 1e-7, 488.0, HOME)
        assert (hn, he) == pytest.approx(start[:2], abs=0.02)
        assert att.yaw == pytest.approx((0.0, math.pi / 2, -math.pi / 2)[i], abs=1e-3)
        assert emu.vehicle_status(i).pos_ned_m == pytest.approx(expect_local, abs=1e-6)


def test_takeoff_in_the_shared_frame_climbs_over_the_start(emulated_vehicles, client_factory):
    fleet, emu = _booted(emulated_vehicles, starts_ned_m=STARTS, local_origin="home")
    c = client_factory(fleet.connection_strings[2], target=3)
    emu.advance(1.0)
    c.heartbeat()
    assert c.command(400, 1) == ACCEPTED
    assert c.command(22, math.nan, 0, 0, math.nan, math.nan, math.nan, math.nan) == ACCEPTED
    emu.advance(6.0)
    st = emu.vehicle_status(2)
    assert st.pos_ned_m[0] == pytest.approx(95.0, abs=0.05)
    assert st.pos_ned_m[1] == pytest.approx(10.0, abs=0.05)
    assert st.pos_ned_m[2] < -2.0


def test_traffic_is_published_as_adsb_by_every_vehicle(emulated_vehicles, client_factory):
    spec = TrafficSpec(0xFCD000, ((90.0, 50.0), (10.0, 50.0)), 2.5, down_m=-10.0)
    fleet, emu = _booted(
        emulated_vehicles, starts_ned_m=STARTS, local_origin="home", traffic=(spec,), traffic_hz=4
    )
    epoch = emu.set_traffic_epoch()
    clients = [client_factory(s, target=i + 1) for i, s in enumerate(fleet.connection_strings)]
    reports: list[list] = [[] for _ in clients]
    for _ in range(40):  # 4 s of vehicle time in 100 ms steps
        emu.advance(0.1)
        for i, c in enumerate(clients):
            while (m := c.conn.recv_match(type="ADSB_VEHICLE", blocking=False)) is not None:
                reports[i].append((emu.time_s, m))
    for i, rec in enumerate(reports):
        assert 15 <= len(rec) <= 17, f"vehicle {i + 1}: {len(rec)} reports in 4 s at 4 Hz"
        for _, m in rec:
            assert m.get_srcSystem() == i + 1 and m.ICAO_address == 0xFCD000
            assert m.flags & 0x0F == 0x0F  # coords, altitude, heading, velocity valid
    # the last report: where the target is after (t - epoch) s at 2.5 m/s, heading south
    t_last, m = reports[0][-1]
    n, e, d = geodetic_to_ned(m.lat * 1e-7, m.lon * 1e-7, m.altitude * 1e-3, HOME)
    age = (t_last - epoch) % 0.25
    travelled = 2.5 * (t_last - age - epoch)
    assert n == pytest.approx(90.0 - travelled, abs=0.3)
    assert e == pytest.approx(50.0, abs=0.02) and d == pytest.approx(-10.0, abs=0.01)
    assert m.heading == 18000 and m.hor_velocity == 250


def test_traffic_waits_for_its_epoch_and_respects_receiver_range(emulated_vehicles, client_factory):
    spec = TrafficSpec(0xFCD001, ((20.0, 90.0), (20.0, 0.0)), 5.0, start_time_s=1.0)
    fleet, emu = _booted(
        emulated_vehicles,
        starts_ned_m=STARTS,
        local_origin="home",
        traffic=(spec,),
        traffic_range_m=30.0,
        traffic_epoch_s=1e6,  # far in the future: the target waits at its first waypoint
    )
    near = client_factory(fleet.connection_strings[0], target=1)  # 5 m from the target
    far = client_factory(fleet.connection_strings[2], target=3)  # 110 m away
    emu.advance(1.0)
    m = near.recv("ADSB_VEHICLE", timeout=1.0)
    n, e, _ = geodetic_to_ned(m.lat * 1e-7, m.lon * 1e-7, m.altitude * 1e-3, HOME)
    assert (n, e) == pytest.approx((20.0, 90.0), abs=0.02) and m.hor_velocity == 0
    assert far.conn.recv_match(type="ADSB_VEHICLE", blocking=False) is None
    emu.set_traffic_epoch(emu.time_s)
    emu.advance(3.0)  # 1 s wait, then 2 s at 5 m/s
    near.drain()
    emu.advance(0.25)
    m = near.recv("ADSB_VEHICLE", timeout=1.0)
    _, e, _ = geodetic_to_ned(m.lat * 1e-7, m.lon * 1e-7, m.altitude * 1e-3, HOME)
    assert e == pytest.approx(90.0 - 5.0 * 2.25, abs=1.3)


def test_traffic_spec_motion_matches_its_definition():
    spec = TrafficSpec(1, ((0.0, 0.0), (0.0, 10.0), (10.0, 10.0)), 2.0, start_time_s=1.0)
    assert spec.state_at(0.5) == (0.0, 0.0, 0.0, 0.0)
    assert spec.state_at(3.0) == pytest.approx((0.0, 4.0, 0.0, 2.0))
    assert spec.state_at(8.0) == pytest.approx((4.0, 10.0, 2.0, 0.0))
    assert spec.state_at(100.0) == (10.0, 10.0, 0.0, 0.0)
    loop = TrafficSpec(2, ((0.0, 0.0), (0.0, 10.0)), 2.0, loop=True)
    assert loop.state_at(7.0) == pytest.approx((0.0, 6.0, 0.0, -2.0))  # on the way back
    lat, lon, _ = ned_to_geodetic(0.0, 4.0, 0.0, HOME)
    v = spec.adsb_values(3.0, HOME)
    assert v[:3] == [1, round(lat * 1e7), round(lon * 1e7)] and v[5] == 9000


@pytest.mark.parametrize(("autopilot", "refusal"), [("px4", TEMP_REJECTED), ("ardupilot", FAILED)])
def test_refuse_arm_hook(emulated_vehicles, client_factory, autopilot, refusal):
    fleet = emulated_vehicles(n=2, clock="manual", autopilot=autopilot, refuse_arm=(2,))
    emu = fleet.emulator
    ok = client_factory(fleet.connection_strings[0], target=1)
    bad = client_factory(fleet.connection_strings[1], target=2)
    emu.advance(2.5)
    for c in (ok, bad):
        if autopilot == "ardupilot":
            c.request_streams()
            emu.advance(0.2)
        c.wait_ready()  # SYS_STATUS says healthy: the refusal comes at arming time
        if autopilot == "ardupilot":
            assert c.command(176, 1, 4) == ACCEPTED  # GUIDED
    assert bad.command(400, 1) == refusal
    assert not emu.vehicle_status(1).armed
    assert ok.command(400, 1) == ACCEPTED
    assert bad.command(400, 1, 21196) == ACCEPTED  # forced arming skips the checks
    assert emu.vehicle_status(1).armed


def test_refuse_offboard_hook(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, clock="manual", refuse_offboard=(1,))
    emu = fleet.emulator
    c = client_factory(fleet.connection_strings[0])
    emu.advance(2.5)
    c.heartbeat()
    for _ in range(10):
        c.position_target(0.0, 0.0, -3.0)
        emu.advance(0.05)
    assert c.set_mode_px4(6) == TEMP_REJECTED
    assert c.set_mode_px4(4, 3) == ACCEPTED  # Hold is still fine
    assert emu.vehicle_status(0).mode == "AUTO.LOITER"


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"starts_ned_m": ((0.0, 0.0, 0.0),)}, "starts_ned_m"),
        ({"starts_ned_m": ((0.0, 0.0, -1.0), (1.0, 1.0, 0.0))}, "starts_ned_m[0]"),
        ({"starts_ned_m": ((0.0, math.nan), (1.0, 1.0))}, "starts_ned_m[0]"),
        ({"start_yaw_rad": (0.0,)}, "start_yaw_rad"),
        ({"local_origin": "map"}, "local_origin"),
        ({"refuse_arm": (3,)}, "refuse_arm[]"),
        ({"refuse_offboard": (0,)}, "refuse_offboard[]"),
        ({"traffic_hz": 0.0}, "traffic_hz"),
        ({"traffic_range_m": -1.0}, "traffic_range_m"),
        ({"traffic": (TrafficSpec(5, ((0, 0),), 1.0), TrafficSpec(5, ((1, 1),), 1.0))}, "traffic"),
    ],
)
def test_world_config_errors_name_the_field(changes, key):
    with pytest.raises(EmulatorConfigError) as err:
        EmulatorConfig(n_vehicles=2, **changes)
    assert key in str(err.value)


def test_traffic_spec_errors_and_config_file_form():
    with pytest.raises(EmulatorConfigError, match="icao"):
        TrafficSpec(0x1000000, ((0.0, 0.0),), 1.0)
    with pytest.raises(EmulatorConfigError, match="speed_m_s"):
        TrafficSpec(1, ((0.0, 0.0),), 0.0)
    with pytest.raises(EmulatorConfigError, match="waypoints_ne_m"):
        TrafficSpec(1, (), 1.0)
    cfg = EmulatorConfig.from_mapping(
        {
            "n_vehicles": 2,
            "starts_ned_m": [[1, 2], [3, 4, 0]],
            "local_origin": "home",
            "refuse_arm": [2],
            "traffic": [{"icao": 7, "waypoints_ne_m": [[0, 0], [5, 5]], "speed_m_s": 1.5}],
        }
    )
    assert cfg.starts_ned_m == ((1.0, 2.0, 0.0), (3.0, 4.0, 0.0))
    assert cfg.refuse_arm == (2,) and cfg.traffic[0].waypoints_ne_m == ((0.0, 0.0), (5.0, 5.0))


def test_ardupilot_reports_its_ekf(emulated_vehicles, client_factory):
    fleet = emulated_vehicles(n=1, clock="manual", autopilot="ardupilot")
    c = client_factory(fleet.connection_strings[0])
    fleet.emulator.advance(0.1)
    c.heartbeat()
    c.mav.command_long_send(1, 1, 511, 0, 193, 500_000, 0, 0, 0, 0, 0)  # ask, as Copter needs
    fleet.emulator.advance(0.9)
    assert c.recv("EKF_STATUS_REPORT").flags == 0x400  # still booting
    fleet.emulator.advance(2.0)
    c.drain()
    fleet.emulator.advance(0.6)
    assert c.recv("EKF_STATUS_REPORT").flags & 0x33 == 0x33  # attitude, velocity, position
