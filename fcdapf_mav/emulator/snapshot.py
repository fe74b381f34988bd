"""One vehicle's state as telemetry: the ``Snapshot`` the stream encoders read, and the battery.

Split from vehicle.py (the MAVLink state machine): everything here only reads the vehicle.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from fcdapf_mav.control.api import Behaviour
from fcdapf_mav.emulator import telemetry as tm
from fcdapf_mav.emulator.modes import ModeKind

if TYPE_CHECKING:
    from fcdapf_mav.emulator.vehicle import EmulatedVehicle

MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
LANDED_ON_GROUND = 1
LANDED_IN_AIR = 2
LANDED_TAKEOFF = 3
LANDED_LANDING = 4
NOMINAL_CELL_V = 3.7
"""Nominal LiPo cell voltage (V) for mAh <-> J."""


def fill_snapshot(v: EmulatedVehicle, s: tm.Snapshot) -> None:
    """Write vehicle ``v`` as it is now into ``s``, in MAVLink units and frames: every part of
    :data:`PARTS` (its motion, :func:`fill_kinematics`, first)."""
    for part in tm.SNAPSHOT_PARTS:
        PARTS[part](v, s)


def fill_kinematics(v: EmulatedVehicle, s: tm.Snapshot) -> None:
    """The fields of :data:`~fcdapf_mav.emulator.telemetry.KINEMATIC_FIELDS`: time, position
    (local and geodetic), velocity, attitude and rates, home altitude, local validity, GPS fix
    and throttle, as the compiled telemetry computes them (``wire_kernel.kinematics``: one
    definition for the compiled streams and the status streams that read motion).

    A vehicle whose physics failed (a non-finite state, counted in ``physics_errors``; the
    fleet no longer integrates it) keeps reporting the last state it had, at the current time.
    """
    (
        s.t_s, boot_ms, usec, unix_usec, s.north_m, s.east_m, s.down_m, s.vn_m_s, s.ve_m_s,
        s.vd_m_s, s.roll_rad, s.pitch_rad, s.yaw_rad, s.p_rad_s, s.q_rad_s, s.r_rad_s, lat_e7,
        lon_e7, s.alt_amsl_m, s.home_alt_m, local_valid, gps_fix, satellites, throttle,
    ) = v.wire.refresh(v.fleet.index, v.t_s).tolist()  # fmt: skip
    s.boot_ms, s.usec, s.unix_usec = int(boot_ms), int(usec), int(unix_usec)
    s.lat_e7, s.lon_e7, s.local_valid = int(lat_e7), int(lon_e7), local_valid != 0.0
    s.gps_fix, s.satellites, s.throttle_pct = int(gps_fix), int(satellites), int(throttle)


def fill_mode(v: EmulatedVehicle, s: tm.Snapshot) -> None:
    """HEARTBEAT's fields: autopilot, base and custom mode, system status."""
    s.autopilot = v.flavour.autopilot
    s.base_mode = v.flavour.base_mode(v)
    s.custom_mode = v.mode.custom_mode
    s.system_status = (
        MAV_STATE_CRITICAL if v.failsafe else (MAV_STATE_ACTIVE if v.armed else MAV_STATE_STANDBY)
    )


def fill_health(v: EmulatedVehicle, s: tm.Snapshot) -> None:
    """Sensor health (the estimator has converged after the boot time) and the link errors
    (frames dropped of those received)."""
    not_ready = tm.SENSORS_PRESENT & ~tm.SENSORS_NOT_READY
    s.sensors_health = tm.SENSORS_PRESENT if v.position_valid else not_ready
    dropped = v.dropped_total()
    received = max(1, v.counters.rx_frames + dropped)
    s.errors_comm = dropped
    s.drop_rate_comm = min(10000, int(10000 * dropped / received))


def fill_landed(v: EmulatedVehicle, s: tm.Snapshot) -> None:
    """EXTENDED_SYS_STATE's fields."""
    s.landed_state = landed_state(v)
    s.vtol_state = v.flavour.vtol_state


def fill_home(v: EmulatedVehicle, s: tm.Snapshot) -> None:
    """Home, geodetic and in the local frame."""
    s.home_lat_e7 = round(v.home.lat_deg * 1e7)
    s.home_lon_e7 = round(v.home.lon_deg * 1e7)
    s.home_ned_m = v.home_local_ned_m


def fill_target(v: EmulatedVehicle, s: tm.Snapshot) -> None:
    """The target the position controller is given (POSITION_TARGET_LOCAL_NED): the setpoint
    in OFFBOARD / GUIDED, else where the vehicle is (:func:`fill_kinematics` ran first)."""
    mask = v.flavour.target_type_mask(v)
    sp = v.setpoint
    if mask is None:
        s.target = None
    elif sp is not None and v.mode.kind == ModeKind.SETPOINT:
        s.target = (1, mask, sp.echo_values())
    else:  # the controller's own target: where it holds
        s.target = (1, mask, (s.north_m, s.east_m, s.down_m, *(0.0,) * 6, s.yaw_rad, 0.0))


def landed_state(v: EmulatedVehicle) -> int:
    """EXTENDED_SYS_STATE.landed_state: on ground, taking off, landing or in the air."""
    if v.landed:
        return LANDED_ON_GROUND
    beh = v.behaviour
    if beh == Behaviour.TAKEOFF and not v.behaviour_done:
        return LANDED_TAKEOFF
    if beh == Behaviour.LAND:
        return LANDED_LANDING
    return LANDED_IN_AIR


def battery_capacity_mah(v: EmulatedVehicle) -> float:
    """Battery capacity (mAh) from the flavour's parameter."""
    name = "BAT1_CAPACITY" if "BAT1_CAPACITY" in v.params else "BATT_CAPACITY"
    return v.params.get(name)


def battery_cells(v: EmulatedVehicle) -> int:
    """Cells in series (PX4 BAT1_N_CELLS; 4 for the ArduPilot flavour)."""
    return int(v.params.get("BAT1_N_CELLS")) if "BAT1_N_CELLS" in v.params else 4


def battery(v: EmulatedVehicle, s: tm.Snapshot) -> None:
    """Battery from the rotors' energy: electrical = mechanical / efficiency; linear V(SoC)."""
    eta = v.cfg.battery_efficiency
    cells = battery_cells(v)
    capacity_j = battery_capacity_mah(v) * 1e-3 * 3600.0 * NOMINAL_CELL_V * cells
    used_j = float(v.fleet.energy_j[0]) / eta
    power_w = float(v.fleet.power_w[0]) / eta
    soc = max(0.0, 1.0 - used_j / capacity_j)
    cfg = v.cfg
    empty, full = cfg.battery_cell_empty_v, cfg.battery_cell_full_v
    volts = cells * (empty + (full - empty) * soc)
    s.batt_voltage_v = volts
    s.batt_current_a = power_w / volts
    s.batt_remaining_pct = round(100.0 * soc)
    s.batt_consumed_mah = used_j / (NOMINAL_CELL_V * cells) / 3.6
    s.batt_energy_j = used_j
    s.batt_time_remaining_s = int(soc * capacity_j / power_w) if power_w > 1.0 else 0


PARTS: dict[str, Callable[[EmulatedVehicle, tm.Snapshot], None]] = {
    tm.PART_KIN: fill_kinematics,
    tm.PART_MODE: fill_mode,
    tm.PART_HEALTH: fill_health,
    tm.PART_BATTERY: battery,
    tm.PART_LANDED: fill_landed,
    tm.PART_HOME: fill_home,
    tm.PART_TARGET: fill_target,
}
"""How each part of a Snapshot (``telemetry.SNAPSHOT_PARTS``) is filled: a stream is encoded
from the parts it reads (``StreamDef.reads``), filled once per vehicle instant."""
if tuple(PARTS) != tm.SNAPSHOT_PARTS:  # pragma: no cover
    raise RuntimeError("snapshot.PARTS must fill telemetry.SNAPSHOT_PARTS, in that order")


__all__ = [
    "LANDED_IN_AIR",
    "LANDED_LANDING",
    "LANDED_ON_GROUND",
    "LANDED_TAKEOFF",
    "PARTS",
    "battery",
    "battery_capacity_mah",
    "battery_cells",
    "fill_health",
    "fill_home",
    "fill_kinematics",
    "fill_landed",
    "fill_mode",
    "fill_snapshot",
    "fill_target",
    "landed_state",
]
