"""The emulator steps all its vehicles in one shared fleet: each vehicle its own row, its own
parameters, and one vehicle's numerical failure stays its own."""

from __future__ import annotations

import numpy as np
import pytest

from fcdapf_mav.control.api import Behaviour
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.emulator import emulated_vehicles
from fcdapf_mav.emulator.fleet_slot import FleetSlot


def _fly(emu) -> None:
    def go(e) -> None:
        for v in e.vehicles:
            v.arm(force=True)
            v.set_behaviour(Behaviour.TAKEOFF, alt_m=2.5)

    emu.call(go)


def test_one_fleet_one_row_per_vehicle_with_its_own_parameters():
    with emulated_vehicles(n=3, clock="manual", params={"MPC_XY_VEL_MAX": 7.0}) as fleet:
        emu = fleet.emulator
        assert isinstance(emu.fleet, Fleet) and emu.fleet.n == 3
        assert [v.fleet.index for v in emu.vehicles] == [0, 1, 2]
        emu.advance(2.5)  # boot
        # a parameter set on one vehicle is that vehicle's only
        emu.call(lambda e: e.vehicles[1].params.set("MPC_XY_VEL_MAX", 6.0))
        values = [emu.fleet.get_param("MPC_XY_VEL_MAX", vehicle=i) for i in range(3)]
        assert values == [7.0, 6.0, 7.0]
        _fly(emu)
        emu.advance(3.0)
        for i, v in enumerate(emu.vehicles):
            np.testing.assert_array_equal(v.fleet.state[0], emu.fleet.state[i])
            assert fleet.status(i).armed and -fleet.status(i).pos_ned_m[2] > 1.0


def test_a_non_finite_vehicle_is_counted_and_the_others_fly_on():
    with emulated_vehicles(n=3, clock="manual") as fleet:
        emu = fleet.emulator
        emu.advance(2.5)
        _fly(emu)
        emu.advance(1.0)

        def poison(e) -> None:
            e.fleet._x[1, 0] = np.nan  # what a diverged integration leaves

        emu.call(poison)
        z_before = [fleet.status(i).pos_ned_m[2] for i in (0, 2)]
        emu.advance(1.0)
        counters = [v.counters.physics_errors for v in emu.vehicles]
        assert counters[1] > 0 and counters[0] == counters[2] == 0
        # its telemetry goes on with the last good state (the scheduler did not crash)
        snap = emu.call(lambda e: e.vehicles[1].snapshot())
        assert np.isfinite([snap.north_m, snap.east_m, snap.down_m]).all()
        assert snap.t_s == pytest.approx(emu.time_s)
        z_after = [fleet.status(i).pos_ned_m[2] for i in (0, 2)]
        assert all(a < b for a, b in zip(z_after, z_before, strict=True))  # still climbing


def test_a_slot_is_its_vehicle_only():
    f = Fleet(2)
    s = FleetSlot(f, 1)
    with pytest.raises(IndexError, match="vehicle 0 only"):
        s.arm(1)
    with pytest.raises(IndexError, match="vehicle 2 of a fleet of 2"):
        FleetSlot(f, 2)
    s.arm(0)
    assert list(f.armed) == [False, True]
