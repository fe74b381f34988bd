"""End to end with MAVSDK 4 (native binding), written as it would fly three PX4 SITL instances.

The flight code below (``fly``) is plain MAVSDK: discover, wait for health, arm, start offboard
with ``set_position_ned``, reach a point, stop offboard, land, wait for the auto-disarm. Only the
connection URLs come from the emulator.

Speedup: MAVSDK streams offboard setpoints at 20 Hz *wall* time, so at speedup K the vehicle sees
20 / K Hz; PX4's COM_OF_LOSS_T (1 s) needs > 1 Hz with margin, so this test runs at 4x.
"""

from __future__ import annotations

import asyncio
import contextlib
import math

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

SPEEDUP = 4.0
TARGETS = [(6.0, 0.0, -5.0), (0.0, 6.0, -4.0), (-5.0, -3.0, -6.0)]


async def wait_until(gen, predicate, timeout_s):
    """First item of the async generator ``gen`` satisfying ``predicate``."""
    async with contextlib.aclosing(gen) as stream:

        async def first():
            async for item in stream:
                if predicate(item):
                    return item
            raise AssertionError("stream ended")

        return await asyncio.wait_for(first(), timeout_s)


async def fly(system, target):
    """Arm, offboard to ``target`` (NED m), land, wait for disarm. Returns the reached point."""
    telemetry = TelemetryAsync(system)
    action = ActionAsync(system)
    offboard = OffboardAsync(system)
    await wait_until(
        telemetry.subscribe_health(),
        lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable,
        30,
    )
    await action.arm()
    await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
    await offboard.start()
    await offboard.set_position_ned(PositionNedYaw(*target, 0.0))
    reached = await wait_until(
        telemetry.subscribe_position_velocity_ned(),
        lambda pv: (
            math.dist((pv.position.north_m, pv.position.east_m, pv.position.down_m), target) < 0.5
        ),
        60,
    )
    await offboard.stop()
    await action.land()
    await wait_until(telemetry.subscribe_in_air(), lambda in_air: not in_air, 60)
    await wait_until(telemetry.subscribe_armed(), lambda armed: not armed, 30)
    return reached


async def mission(urls):
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        for url in urls:
            await mavsdk.add_any_connection(url)
        async with contextlib.aclosing(mavsdk.on_new_system()) as discovered:

            async def all_systems():
                while len(systems := await mavsdk.get_systems()) < len(urls):
                    await discovered.__anext__()
                return systems

            systems = await asyncio.wait_for(all_systems(), 20)
        assert len(systems) == len(urls)
        by_id = {await s.get_system_id(): s for s in systems}
        assert sorted(by_id) == [1, 2, 3]
        return await asyncio.gather(*(fly(by_id[i + 1], TARGETS[i]) for i in range(3)))


def test_mavsdk_three_vehicles_offboard_land(emulated_vehicles):
    fleet = emulated_vehicles(n=3, speedup=SPEEDUP)
    reached = asyncio.run(mission(fleet.mavsdk_urls))
    for pv, target in zip(reached, TARGETS, strict=True):
        p = pv.position
        assert math.dist((p.north_m, p.east_m, p.down_m), target) < 0.5
    for i in range(3):
        st = fleet.status(i)
        assert not st.armed and st.landed
        assert st.mode == "AUTO.LOITER"  # landed and disarmed, PX4 reads Hold again
        assert abs(st.pos_ned_m[2]) < 0.05
