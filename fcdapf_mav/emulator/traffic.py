"""Other traffic in the emulator's world, published as ADSB_VEHICLE like an ADS-B receiver does.

A :class:`TrafficSpec` is a target flying straight waypoint legs at constant speed and height, on
the emulator's shared local frame (NED metres about ``EmulatorConfig.home``). Its time runs from the
*traffic epoch* (``EmulatorConfig.traffic_epoch_s``, movable at run time with
``Emulator.set_traffic_epoch``): before ``epoch + start_time_s`` it waits at its first waypoint;
after the last waypoint it holds there, or flies back to the first one and starts again (``loop``).

Every vehicle's links send ADSB_VEHICLE (246) for each target within ``traffic_range_m`` of the
vehicle (horizontal), at ``traffic_hz`` vehicle time, from the vehicle's own system id: what PX4
forwards from a transponder. ADSB_VEHICLE carries no size: a target is a point on the wire.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from fcdapf_mav.emulator.errors import EmulatorConfigError
from fcdapf_mav.geo import GeoPoint, ned_to_geodetic

ADSB_FLAGS_VALID_COORDS = 0x01
ADSB_FLAGS_VALID_ALTITUDE = 0x02
ADSB_FLAGS_VALID_HEADING = 0x04
ADSB_FLAGS_VALID_VELOCITY = 0x08
ADSB_FLAGS_VALID_CALLSIGN = 0x10
ADSB_FLAGS_SIMULATED = 0x40
ADSB_ALTITUDE_TYPE_GEOMETRIC = 1
ADSB_EMITTER_TYPE_UAV = 14
MAX_COORD_M = 1.0e5
"""Largest accepted |waypoint coordinate| (m): the local projection is meant for a few km."""


@dataclass(frozen=True)
class TrafficSpec:
    """One target: waypoints ``((north_m, east_m), ...)`` in the shared local frame, speed (m/s),
    constant ``down_m`` (NED, negative = above home), ICAO address (24 bit) and callsign."""

    icao: int
    waypoints_ne_m: tuple[tuple[float, float], ...]
    speed_m_s: float
    down_m: float = 0.0
    start_time_s: float = 0.0
    """Seconds after the traffic epoch at which it leaves its first waypoint."""
    loop: bool = False
    callsign: str = ""
    """Up to 8 characters; '' = ``FCD`` + the low 5 hex digits of the ICAO address."""

    def __post_init__(self) -> None:
        if isinstance(self.icao, bool) or not isinstance(self.icao, int):
            raise EmulatorConfigError("traffic[].icao", self.icao, "an int in [0, 0xFFFFFF]")
        if not 0 <= self.icao <= 0xFFFFFF:
            raise EmulatorConfigError("traffic[].icao", self.icao, "an int in [0, 0xFFFFFF]")
        wps = tuple((float(p[0]), float(p[1])) for p in self.waypoints_ne_m)
        if not wps or any(not (math.isfinite(c) and abs(c) <= MAX_COORD_M) for p in wps for c in p):
            raise EmulatorConfigError(
                "traffic[].waypoints_ne_m",
                self.waypoints_ne_m,
                f"at least one (north_m, east_m) pair, finite, |value| <= {MAX_COORD_M:g} m",
            )
        object.__setattr__(self, "waypoints_ne_m", wps)
        for name, lo in (("speed_m_s", 0.0), ("down_m", -1.0e4), ("start_time_s", -1.0e6)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise EmulatorConfigError(f"traffic[].{name}", value, "a finite number")
            if not math.isfinite(value) or value < lo or (name == "speed_m_s" and value <= 0):
                raise EmulatorConfigError(f"traffic[].{name}", value, f"a finite number > {lo:g}")
        if len(self.callsign) > 8 or not self.callsign.isascii():
            raise EmulatorConfigError("traffic[].callsign", self.callsign, "<= 8 ASCII characters")

    @classmethod
    def from_mapping(cls, data: dict, where: str = "traffic[]") -> TrafficSpec:
        """From a config-file mapping (keys = field names)."""
        try:
            return cls(**{**data, "waypoints_ne_m": tuple(map(tuple, data["waypoints_ne_m"]))})
        except (TypeError, KeyError) as exc:
            raise EmulatorConfigError(where, data, f"TrafficSpec fields ({exc})") from exc

    def _legs(self) -> tuple[list[tuple[float, float]], list[float]]:
        w = list(self.waypoints_ne_m)
        if self.loop and len(w) > 1:
            w.append(w[0])
        cum = [0.0]
        for a, b in itertools.pairwise(w):
            cum.append(cum[-1] + math.hypot(b[0] - a[0], b[1] - a[1]))
        return w, cum

    def state_at(self, t_s: float) -> tuple[float, float, float, float]:
        """``(north_m, east_m, vn_m_s, ve_m_s)`` at ``t_s`` seconds after the traffic epoch."""
        w, cum = self._legs()
        total = cum[-1]
        if total <= 0.0:
            return w[0][0], w[0][1], 0.0, 0.0
        s = self.speed_m_s * max(t_s - self.start_time_s, 0.0)
        moving = t_s >= self.start_time_s
        if self.loop:
            s = s % total
        elif s >= total:
            return w[-1][0], w[-1][1], 0.0, 0.0
        k = 0
        while k < len(cum) - 2 and s >= cum[k + 1]:
            k += 1
        a, b = w[k], w[k + 1]
        seg = cum[k + 1] - cum[k]
        f = 0.0 if seg <= 0.0 else (s - cum[k]) / seg
        n = a[0] + f * (b[0] - a[0])
        e = a[1] + f * (b[1] - a[1])
        if not moving or seg <= 0.0:
            return n, e, 0.0, 0.0
        return n, e, self.speed_m_s * (b[0] - a[0]) / seg, self.speed_m_s * (b[1] - a[1]) / seg

    def adsb_values(self, t_s: float, origin: GeoPoint) -> list:
        """ADSB_VEHICLE field values (declaration order) at ``t_s`` after the epoch; positions
        converted about ``origin`` (the shared local frame's geodetic origin)."""
        n, e, vn, ve = self.state_at(t_s)
        lat, lon, alt = ned_to_geodetic(n, e, self.down_m, origin)
        speed = math.hypot(vn, ve)
        heading = round(math.degrees(math.atan2(ve, vn)) * 100.0) % 36000 if speed > 0 else 0
        callsign = (self.callsign or f"FCD{self.icao & 0xFFFFF:05X}").encode()
        return [
            self.icao,
            round(lat * 1e7),
            round(lon * 1e7),
            ADSB_ALTITUDE_TYPE_GEOMETRIC,
            round(alt * 1000.0),
            heading,
            min(65535, round(speed * 100.0)),
            0,
            callsign,
            ADSB_EMITTER_TYPE_UAV,
            0,
            ADSB_FLAGS_VALID_COORDS
            | ADSB_FLAGS_VALID_ALTITUDE
            | ADSB_FLAGS_VALID_HEADING
            | ADSB_FLAGS_VALID_VELOCITY
            | ADSB_FLAGS_VALID_CALLSIGN
            | ADSB_FLAGS_SIMULATED,
            0,
        ]


__all__ = ["TrafficSpec"]
