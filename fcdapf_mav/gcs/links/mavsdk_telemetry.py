"""MAVSDK's telemetry under the MAVSDK backend: the vehicle state, from its plugin's callbacks.

Position and velocity NED, global position, armed, flight mode, landed state, battery,
health, GPS and status text each arrive on a MAVSDK thread; each callback folds its report into
fields of the immutable :class:`~fcdapf_mav.gcs.telemetry.VehicleState` and replaces the state
under the link's condition variable, nothing more. The folds put MAVSDK's reports in the
pymavlink backend's terms (PX4 ``custom_mode`` from the flight-mode enum, SYS_STATUS bits from
``Health``), so that the runner reads both backends alike. Telemetry rates go out through
``set_rate_*`` where MAVSDK has one, else as MAV_CMD_SET_MESSAGE_INTERVAL via ``mavlink_direct``.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from mavsdk.plugins.mavlink_direct import MavlinkDirectError, MavlinkMessage
from mavsdk.plugins.telemetry import TelemetryError
from pymavlink import mavutil

from fcdapf_mav.gcs.errors import CommandRefused, GcsError, LinkError
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.mavsdk_tap import MavsdkTap
from fcdapf_mav.gcs.telemetry import GPS_FIX_TYPE_3D_FIX, SENSOR_GPS, SENSOR_PREARM_CHECK
from fcdapf_mav.logs.mavmodes import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    px4_custom_mode,
)

logger = logging.getLogger(__name__)

MAV_RESULT_ACCEPTED = codec.MAV_RESULT_ACCEPTED

_AUTO = mavutil.PX4_CUSTOM_MAIN_MODE_AUTO
FLIGHT_MODE_CUSTOM_MODE = {
    "READY": px4_custom_mode(_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_READY),
    "TAKEOFF": px4_custom_mode(_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_TAKEOFF),
    "HOLD": px4_custom_mode(_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_LOITER),
    "MISSION": px4_custom_mode(_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_MISSION),
    "RETURN_TO_LAUNCH": px4_custom_mode(_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_RTL),
    "LAND": px4_custom_mode(_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_LAND),
    "FOLLOW_ME": px4_custom_mode(_AUTO, mavutil.PX4_CUSTOM_SUB_MODE_AUTO_FOLLOW_TARGET),
    "MANUAL": px4_custom_mode(mavutil.PX4_CUSTOM_MAIN_MODE_MANUAL),
    "ALTCTL": px4_custom_mode(mavutil.PX4_CUSTOM_MAIN_MODE_ALTCTL),
    "POSCTL": px4_custom_mode(mavutil.PX4_CUSTOM_MAIN_MODE_POSCTL),
    "ACRO": px4_custom_mode(mavutil.PX4_CUSTOM_MAIN_MODE_ACRO),
    "OFFBOARD": px4_custom_mode(mavutil.PX4_CUSTOM_MAIN_MODE_OFFBOARD),
    "STABILIZED": px4_custom_mode(mavutil.PX4_CUSTOM_MAIN_MODE_STABILIZED),
    "RATTITUDE": px4_custom_mode(mavutil.PX4_CUSTOM_MAIN_MODE_RATTITUDE),
}
"""MAVSDK ``FlightMode`` name -> PX4 HEARTBEAT custom_mode; UNKNOWN maps to 0."""

TELEMETRY_RATE_SETTERS = {
    "LOCAL_POSITION_NED": "set_rate_position_velocity_ned",
    "ATTITUDE": "set_rate_attitude_euler",
    "GLOBAL_POSITION_INT": "set_rate_position",
    "SYS_STATUS": "set_rate_health",
    "EXTENDED_SYS_STATE": "set_rate_landed_state",
    "GPS_RAW_INT": "set_rate_gps_info",
    "BATTERY_STATUS": "set_rate_battery",
}
"""Message the ground station wants -> the telemetry call that sets its rate (MAVSDK sends
MAV_CMD_SET_MESSAGE_INTERVAL for that very message id)."""


class MavsdkTelemetry(MavsdkTap):
    """The tap plus MAVSDK's telemetry plugin (``_telemetry``, on the discovered ``_system``,
    both set by the link). See the module docstring."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """The arguments of :class:`~fcdapf_mav.gcs.links.transport.LinkThread` (typed on
        :class:`~fcdapf_mav.gcs.links.mavsdk_link.MavsdkLink`, the class that is built)."""
        super().__init__(*args, **kwargs)
        self._system: Any = None
        self._telemetry: Any = None
        self._subs: list[tuple[Callable[[Any], None], Any]] = []
        self._health: Any = None
        self._mode_reports = 0

    def _require(self, plugin: Any) -> Any:
        if plugin is None:
            raise LinkError(
                "no vehicle discovered yet (call wait_heartbeat first)", self.config.name
            )
        return plugin

    def _subscribe(self) -> None:
        """Every telemetry stream the state needs; handles kept for :meth:`stop`."""
        tel, system = self._telemetry, self._system

        def sub(name: str, fold: Callable[[Any], dict[str, Any]]) -> None:
            def callback(data: Any, _user: Any) -> None:
                try:
                    self._update(**fold(data))
                except Exception:  # a ctypes callback must not raise
                    logger.exception("%s: telemetry %s", self.config.name, name)

            handle = getattr(tel, f"subscribe_{name}")(callback)
            self._subs.append((getattr(tel, f"unsubscribe_{name}"), handle))

        sub("position_velocity_ned", self._fold_local)
        sub("position", self._fold_global)
        sub("armed", self._fold_armed)
        sub("flight_mode", self._fold_flight_mode)
        sub("landed_state", self._fold_landed_state)
        sub("battery", self._fold_battery)
        sub("health", self._fold_health)
        sub("gps_info", self._fold_gps_info)
        sub("status_text", lambda st: {"last_text": st.text})

        def on_connected(connected: bool, _user: Any) -> None:
            # link loss is decided on the link's own evidence (any frame, vehicle time);
            # MAVSDK's 3 s of wall time without a heartbeat is only worth a log line
            if not connected:
                logger.info("%s: MAVSDK reports the vehicle disconnected", self.config.name)

        handle = system.subscribe_is_connected(on_connected)
        self._subs.append((system.unsubscribe_is_connected, handle))

    def _fold_local(self, pv: Any) -> dict[str, Any]:
        p, v = pv.position, pv.velocity
        off = self.frame_offset_ne_m
        out = {
            "pos_ned_m": np.array([p.north_m + off[0], p.east_m + off[1], p.down_m]),
            "vel_ned_m_s": np.array([v.north_m_s, v.east_m_s, v.down_m_s]),
            "local_t_s": self.clock.now_s(),
        }
        # MAVSDK's report has no timestamp: the tap saw the same float32 values with theirs
        boot_ms = self._boot_ms_of.get((p.north_m, p.east_m, p.down_m))
        if boot_ms is not None:
            out["local_boot_ms"] = boot_ms
        return out

    def _fold_global(self, p: Any) -> dict[str, Any]:
        return {
            "lat_deg": p.latitude_deg,
            "lon_deg": p.longitude_deg,
            "alt_amsl_m": p.absolute_altitude_m,
            "rel_alt_m": p.relative_altitude_m,
            "global_t_s": self.clock.now_s(),
        }

    @staticmethod
    def _fold_armed(armed: bool) -> dict[str, Any]:
        flags = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        return {"base_mode": flags | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)}

    def _fold_flight_mode(self, mode: Any) -> dict[str, Any]:
        self._mode_reports += 1
        return {"custom_mode": FLIGHT_MODE_CUSTOM_MODE.get(mode.name, 0)}

    @staticmethod
    def _fold_landed_state(landed: Any) -> dict[str, Any]:
        return {"landed_state": int(landed)}

    @staticmethod
    def _fold_gps_info(g: Any) -> dict[str, Any]:
        return {"gps_fix_type": int(g.fix_type)}

    @staticmethod
    def _fold_battery(b: Any) -> dict[str, Any]:
        pct = b.remaining_percent
        return {"battery_remaining_pct": round(pct) if math.isfinite(pct) else -1}

    def _fold_health(self, h: Any) -> dict[str, Any]:
        # SYS_STATUS bits rebuilt from MAVSDK's Health, so describe() and prearm_ok() read alike
        # for both backends
        self._health = h
        bits = SENSOR_PREARM_CHECK | SENSOR_GPS
        ok = (SENSOR_PREARM_CHECK if h.is_armable else 0) | (
            SENSOR_GPS if h.is_global_position_ok else 0
        )
        return {
            "sensors_present": bits,
            "sensors_enabled": bits,
            "sensors_health": ok,
            "sys_status_seen": True,
        }

    def _armable_reason(self) -> str:
        h, s = self._health, self._state
        if h is None:
            return "no MAVSDK health report yet (SYS_STATUS)"
        flags = ("is_local_position_ok", "is_global_position_ok", "is_home_position_ok")
        missing = [f for f in (*flags, "is_armable") if not getattr(h, f)]
        if missing:
            return "MAVSDK health: " + ", ".join(f"{f} False" for f in missing)
        if not s.has_position:
            return "no local position from MAVSDK (position_velocity_ned)"
        if s.gps_fix_type < GPS_FIX_TYPE_3D_FIX:
            return f"GPS fix type {s.gps_fix_type} < {GPS_FIX_TYPE_3D_FIX} (3D fix)"
        return ""

    def request_telemetry(self) -> None:
        """Telemetry rates: MAVSDK's ``set_rate_*`` for the messages it has one for, else (and to
        stop a stream, 0 Hz) MAV_CMD_SET_MESSAGE_INTERVAL through mavlink_direct. Refusals are
        logged only: the stream keeps its default rate."""
        tel = self._require(self._telemetry)
        for name, hz in self.config.telemetry_hz.items():
            setter = TELEMETRY_RATE_SETTERS.get(name)
            try:
                if setter is not None and hz > 0:
                    getattr(tel, setter)(float(hz))
                else:
                    self._set_message_interval(name, hz)
            except (TelemetryError, MavlinkDirectError, GcsError) as exc:
                logger.warning(
                    "%s: %s at %g Hz: %s (telemetry keeps its default rate)",
                    self.config.name,
                    name,
                    hz,
                    exc,
                )

    def _set_message_interval(self, name: str, hz: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL for ``name`` (``hz`` <= 0 stops it) via mavlink_direct."""
        direct = self._require(self._direct)
        params = (float(codec.message_id(name)), -1.0 if hz <= 0 else 1e6 / hz)
        fields: dict[str, Any] = {
            "target_system": self._sysid,
            "target_component": codec.MAV_COMP_ID_AUTOPILOT1,
            "command": codec.MAV_CMD_SET_MESSAGE_INTERVAL,
            "confirmation": 0,
        }
        fields.update({f"param{k + 1}": (params + (0.0,) * 5)[k] for k in range(7)})
        msg = MavlinkMessage(
            "COMMAND_LONG",
            self.config.gcs_sysid,
            self.config.gcs_compid,
            self._sysid or 0,
            1,
            json.dumps(fields),
        )
        ack = json.loads(direct.send_command(msg).fields_json or "{}")
        result = int(ack.get("result", MAV_RESULT_ACCEPTED))
        if result != MAV_RESULT_ACCEPTED:
            raise CommandRefused(
                self.config.name,
                codec.MAV_CMD_SET_MESSAGE_INTERVAL,
                result,
                params,
                f"{name} at {hz:g} Hz",
            )


__all__ = ["FLIGHT_MODE_CUSTOM_MODE", "TELEMETRY_RATE_SETTERS", "MavsdkTelemetry"]
