"""What the emulator reports: a consistent copy of one vehicle (:class:`VehicleStatus`) and the
counters of the scheduler, every link and every vehicle (:class:`EmulatorStats`).

Built under the scheduler lock by :meth:`~fcdapf_mav.emulator.emulator.Emulator.vehicle_status`
and :meth:`~fcdapf_mav.emulator.emulator.Emulator.stats`; plain values, safe to keep.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

from fcdapf_mav.emulator.link import Link, TcpServerLink

if TYPE_CHECKING:
    from fcdapf_mav.emulator.vehicle import EmulatedVehicle


@dataclass(frozen=True)
class VehicleStatus:
    """A consistent copy of one vehicle's state (read under the scheduler lock)."""

    sysid: int
    t_s: float
    mode: str
    custom_mode: int
    armed: bool
    landed: bool
    failsafe: bool
    behaviour: str
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    yaw_rad: float
    battery_pct: int
    last_setpoint_t_s: float
    """Vehicle time of the last accepted setpoint (-inf: none yet)."""
    counters: dict[str, int]
    signing: dict[str, int] | None = None
    """Incoming-signature outcomes (good, bad_signature, unsigned_rejected, unsigned_allowed,
    replayed); None while signing is off."""
    partners: tuple[tuple[str, int] | None, ...] = ()
    """Where each UDP link sends (its telemetry partner once learnt); None for TCP links."""


@dataclass
class EmulatorStats:
    """Scheduler, link and vehicle counters (cumulative since ``start``)."""

    vehicle_time_s: float
    wall_time_s: float
    ticks: int
    passes: int
    lag_resets: int
    links: list[dict[str, Any]] = field(default_factory=list)
    vehicles: list[dict[str, Any]] = field(default_factory=list)

    @property
    def speed_ratio(self) -> float:
        """Vehicle time over wall time since start."""
        return self.vehicle_time_s / self.wall_time_s if self.wall_time_s > 0 else 0.0

    def dropped(self) -> int:
        """Everything dropped on input: bad frames, unknown/unhandled, signing rejects."""
        total = 0
        for link in self.links:
            p = link["parse"]
            total += p["bad_crc"] + p["bad_header"] + p["unknown_msgid"] + p["truncated"]
        for v in self.vehicles:
            c = v["counters"]
            total += c["rx_malformed"] + c["rx_signing_rejected"] + c["rx_unhandled"]
        return total


def vehicle_status(v: EmulatedVehicle) -> VehicleStatus:
    """A copy of ``v``'s state now (call under the scheduler lock)."""
    x = v.fleet.state[0]
    snap = v.snapshot()
    return VehicleStatus(
        sysid=v.sysid,
        t_s=v.t_s,
        mode=v.mode.name,
        custom_mode=v.mode.custom_mode,
        armed=v.armed,
        landed=v.landed,
        failsafe=v.failsafe,
        behaviour=v.behaviour.name,
        pos_ned_m=(float(x[0]), float(x[1]), float(x[2])),
        vel_ned_m_s=(float(x[6]), float(x[7]), float(x[8])),
        yaw_rad=float(x[5]),
        battery_pct=snap.batt_remaining_pct,
        last_setpoint_t_s=v.setpoint_t,
        counters=asdict(v.counters),
        signing=None if v.signing is None else asdict(v.signing.counters),
        partners=tuple(link.partner for link in v.links),
    )


def link_stats(link: Link, v: EmulatedVehicle) -> dict[str, Any]:
    """The counters of ``link`` (of vehicle ``v``), one entry of :attr:`EmulatorStats.links`."""
    entry: dict[str, Any] = {
        "vehicle": v.sysid,
        "name": link.name,
        "local": link.local_address(),
        **asdict(link.counters),
        "parse": asdict(link.parse),
    }
    if isinstance(link, TcpServerLink):
        entry["clients"] = link.n_clients
    else:
        entry["partner"] = link.partner
        entry["partner_locked"] = getattr(link, "partner_locked", False)
    return entry


def vehicle_stats(v: EmulatedVehicle) -> dict[str, Any]:
    """The counters of vehicle ``v``, one entry of :attr:`EmulatorStats.vehicles`."""
    return {
        "sysid": v.sysid,
        "counters": asdict(v.counters),
        "signing": None if v.signing is None else asdict(v.signing.counters),
    }


__all__ = ["EmulatorStats", "VehicleStatus", "link_stats", "vehicle_stats", "vehicle_status"]
