"""The MAVSDK backend: a :class:`~fcdapf_mav.gcs.links.base.VehicleLink` on ``mavsdk`` 4 (PX4).

MAVSDK runs the vehicle protocol through its plugins: discovery, commands and their retries
(``action``), the offboard setpoint stream (``offboard``), telemetry decoding (``telemetry``),
and the two messages it has no plugin call for, STATUSTEXT and the GCS heartbeat
(``mavlink_direct``). The vehicle state comes from the telemetry plugin: position and velocity
NED, attitude, armed, flight mode, landed state, battery, health and GPS.

The transport is ours. MAVSDK gets a ``raw://`` connection, and a thread per link moves the bytes
between it and a pymavlink transport (``udpin:``, ``udpout:``, ``tcp:``, serial: the same
endpoints as the pymavlink backend; MAVSDK URLs such as ``udpin://H:P`` are accepted too). That
tap is the only way to see everything MAVSDK sends and receives. MAVSDK's forwarding mirrors only
broadcast traffic, never its commands, their acks or its setpoints. The tap gives:

* the run's ``.tlog``: every packet in both directions;
* the vehicle's own MAV_RESULT in every refusal. MAVSDK's ActionResult / OffboardResult fold
  DENIED and TEMPORARILY_REJECTED into COMMAND_DENIED, so the link reads the COMMAND_ACK itself;
* link loss, link quality and the :class:`~fcdapf_mav.gcs.clock.TelemetryClock` in vehicle time.
  The tap records heartbeat times, sequence gaps, ``time_boot_ms`` and ADSB_VEHICLE traffic, and
  nothing else of the vehicle state. MAVSDK's position report has no timestamp, so its
  ``time_boot_ms`` (the runner's lockstep handshake) is the tap's for the same float32 values.

Threads: the link thread receives (tap first, then MAVSDK), re-sends the latest setpoint
through the offboard plugin when none went out for a stream period (``setpoint_hz``; 1.25
periods after one the planner pushed, which goes out at once), and sends a GCS heartbeat at
``heartbeat_hz``, all in vehicle time. MAVSDK's own 20 Hz setpoint re-send and 1 Hz heartbeat
run on wall time, so at speedup K they reach the vehicle at 20/K and 1/K Hz; the link's
vehicle-time stream covers the gap. MAVSDK calls its telemetry callbacks and hands us its
outgoing bytes on its own threads. The callbacks only replace the immutable
:class:`VehicleState` under a condition variable. Blocking calls (arm, takeoff, ...) run on the
caller's thread. ctypes releases the GIL, so one vehicle's command never holds up another link.
Each link has its own ``Mavsdk`` instance: one vehicle's MAVSDK threads, queues and timeouts are
independent of the others'.

Remaining wall-time limits: MAVSDK waits 0.5 s (wall) per command attempt and 3 s for the OFFBOARD
heartbeat after ``offboard.start()``, and it declares a system lost after 3 s without a heartbeat.
Under a speedup these windows only get longer in vehicle time. The limit is CPU: the link thread
handles K times the packet rate and calls the offboard plugin ``setpoint_hz * K`` times per wall
second. See docs/ground-station.md, "MAVSDK backend".
"""

from __future__ import annotations

import json
import logging
import math
import re
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk import logging as mavsdk_logging
from mavsdk.plugins.action import Action, ActionError
from mavsdk.plugins.mavlink_direct import MavlinkDirect, MavlinkDirectError, MavlinkMessage
from mavsdk.plugins.offboard import Offboard, OffboardError, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.telemetry import Telemetry, TelemetryError

from fcdapf_mav.gcs.clock import Clock, wait_until, wall_wait_s
from fcdapf_mav.gcs.dialects import get_dialect
from fcdapf_mav.gcs.dialects.px4 import px4_custom_mode
from fcdapf_mav.gcs.errors import (
    CommandRefused,
    CommandTimeout,
    GcsError,
    LinkError,
    ModeNotEntered,
    VehicleTimeout,
)
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint
from fcdapf_mav.gcs.links.transport import PUSH_SLACK, LinkThread
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.gcs.telemetry import (
    LANDED_ON_GROUND,
    SENSOR_GPS,
    SENSOR_PREARM_CHECK,
    VehicleState,
)
from fcdapf_mav.logs.mavmodes import (
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_TYPE_GCS,
)
from fcdapf_mav.logs.tlog import TlogWriter

logger = logging.getLogger(__name__)

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
MAVSDK_COMMAND_TIMEOUT_WALL_S = 0.5
"""MAVSDK's wait for a COMMAND_ACK per attempt (wall seconds)."""
STATUSTEXT_MAX_CHARS = 50
RECENT_SAMPLES = 64
"""LOCAL_POSITION_NED samples remembered to date MAVSDK's (undated) position reports."""

FLIGHT_MODE_CUSTOM_MODE = {
    "READY": px4_custom_mode(4, 1),
    "TAKEOFF": px4_custom_mode(4, 2),
    "HOLD": px4_custom_mode(4, 3),
    "MISSION": px4_custom_mode(4, 4),
    "RETURN_TO_LAUNCH": px4_custom_mode(4, 5),
    "LAND": px4_custom_mode(4, 6),
    "FOLLOW_ME": px4_custom_mode(4, 8),
    "MANUAL": px4_custom_mode(1),
    "ALTCTL": px4_custom_mode(2),
    "POSCTL": px4_custom_mode(3),
    "ACRO": px4_custom_mode(5),
    "OFFBOARD": px4_custom_mode(6),
    "STABILIZED": px4_custom_mode(7),
    "RATTITUDE": px4_custom_mode(8),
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

LOCAL_REFUSAL_RESULT = {
    "COMMAND_DENIED": 2,
    "COMMAND_DENIED_LANDED_STATE_UNKNOWN": 1,
    "COMMAND_DENIED_NOT_LANDED": 1,
    "UNSUPPORTED": 3,
    "NO_SETPOINT_SET": 1,
}
"""MAV_RESULT reported when MAVSDK refuses without any COMMAND_ACK; anything else -> FAILED (4)."""

RETRIABLE = frozenset({"TIMEOUT", "BUSY", "NO_SETPOINT_SET"})
"""MAVSDK results after which the call is repeated (within ``command_retries``)."""

EXPECTED_MAVSDK_WARNING = "No raw connection available"
"""MAVSDK warns when the raw-bytes subscription precedes the ``raw://`` connection: it must, or
MAVSDK's first heartbeat would go nowhere ("Sending message failed")."""

_URL_RE = re.compile(r"^(udpin|udpout|udp|tcpin|tcpout|tcp|serial)://(.*)$")


# --------------------------------------------------------------------------- edge conversions
def pymavlink_form(connection: str) -> str:
    """The pymavlink connection string of ``connection``, given in either form.

    ``udpin://H:P`` -> ``udpin:H:P``, ``udpout://H:P`` -> ``udpout:H:P``, ``tcpout://H:P`` ->
    ``tcp:H:P``, ``tcpin://H:P`` -> ``tcpin:H:P``, ``serial:///dev/X:BAUD`` -> ``/dev/X,BAUD``;
    a pymavlink string comes back unchanged.

    Raises:
        ValueError: a MAVSDK URL this backend cannot open (names the URL and the forms it takes).
    """
    m = _URL_RE.match(connection.strip())
    if m is None:
        return connection.strip()
    scheme, rest = m.groups()
    if scheme == "serial":
        dev, sep, baud = rest.rpartition(":")
        if not sep or not baud.isdigit():
            raise ValueError(f"MAVSDK serial URL {connection!r}: expected serial:///dev/NAME:BAUD")
        return f"{dev},{baud}"
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"MAVSDK URL {connection!r}: expected {scheme}://HOST:PORT")
    if not host:
        host = "0.0.0.0" if scheme in ("udpin", "udp", "tcpin") else "127.0.0.1"
    kind = {"udp": "udpin", "tcpout": "tcp"}.get(scheme, scheme)
    return f"{kind}:{host}:{port}"


def refusal(
    vehicle: str,
    command: int,
    what: str,
    result_name: str,
    sent: list[tuple[float, ...]],
    acks: list[int],
    per_attempt_s: float,
) -> GcsError:
    """The typed error of a failed MAVSDK call, from what went over the wire during it.

    Args:
        command: the MAV_CMD the call sends; ``result_name``: MAVSDK's Action/OffboardResult.
        sent: params of every COMMAND_LONG/INT with that id sent during the call (wire order);
        acks: MAV_RESULT of every COMMAND_ACK for it received during the call.
        per_attempt_s: MAVSDK's ack timeout per attempt, in vehicle seconds.

    Returns:
        :class:`CommandRefused` with the vehicle's MAV_RESULT if it answered; else
        :class:`LinkError` (no connection), :class:`CommandTimeout` (sent, never answered), or
        :class:`CommandRefused` with the closest MAV_RESULT when MAVSDK refused by itself.
    """
    params = sent[-1] if sent else ()
    final = [r for r in acks if r != MAV_RESULT_IN_PROGRESS]
    if final and final[-1] != MAV_RESULT_ACCEPTED:
        return CommandRefused(vehicle, command, final[-1], params, f"{what} (MAVSDK {result_name})")
    if result_name in ("NO_SYSTEM", "CONNECTION_ERROR"):
        return LinkError(
            f"{what}: MAVSDK reports {result_name}; is the vehicle connected?", vehicle
        )
    if result_name == "TIMEOUT" or (sent and not final):
        return CommandTimeout(vehicle, command, max(len(sent), 1), per_attempt_s)
    code = LOCAL_REFUSAL_RESULT.get(result_name, 4)
    return CommandRefused(
        vehicle, command, code, params, f"{what} (MAVSDK {result_name}, no COMMAND_ACK sent)"
    )


def _route_mavsdk_logs() -> None:
    """Send MAVSDK's console log to :mod:`logging` (once per process; it is a global hook)."""
    global _logs_routed
    if _logs_routed:
        return
    _logs_routed = True
    mlog = logging.getLogger(f"{__name__}.mavsdk")
    levels = {
        mavsdk_logging.LogLevel.DEBUG: logging.DEBUG,
        mavsdk_logging.LogLevel.INFO: logging.DEBUG,
        mavsdk_logging.LogLevel.WARN: logging.WARNING,
        mavsdk_logging.LogLevel.ERROR: logging.ERROR,
    }

    def on_log(level: Any, message: str, file: str | None, line: int) -> bool:
        lvl = levels.get(level, logging.INFO)
        if message.startswith(EXPECTED_MAVSDK_WARNING):
            lvl = logging.DEBUG
        mlog.log(lvl, "%s (%s:%d)", message, file or "?", line)
        return True

    mavsdk_logging.log_subscribe(on_log)


_logs_routed = False


# --------------------------------------------------------------------------- the link
class MavsdkLink(LinkThread):
    """:class:`~fcdapf_mav.gcs.links.base.VehicleLink` over MAVSDK. See the module docstring.

    PX4 only: ``config.dialect`` must be 'auto' or 'px4', and an ArduPilot heartbeat is refused in
    :meth:`wait_heartbeat`. ``command_timeout_s`` does not apply (MAVSDK's own 0.5 s wall per
    attempt does); ``command_retries`` bounds the attempts counted on the wire.
    """

    def __init__(
        self,
        config: LinkConfig,
        clock: Clock,
        tlog: TlogWriter | None = None,
        guard: SetpointGuard | None = None,
    ) -> None:
        if config.dialect not in ("auto", "px4"):
            raise ValueError(
                f"{config.name}: the MAVSDK backend flies PX4 only, got dialect "
                f"{config.dialect!r}; use link: pymavlink for ArduPilot"
            )
        super().__init__(config, clock, tlog, guard)
        self.dialect = get_dialect("px4")
        self.transport = pymavlink_form(config.connection)
        self._sdk: Any = None
        self._system: Any = None
        self._plugins: list[Any] = []
        self._telemetry: Any = None
        self._action: Any = None
        self._offboard: Any = None
        self._direct: Any = None
        self._subs: list[tuple[Callable[[Any], None], Any]] = []
        self._rx = codec.new_mavlink(0, 0)
        self._tx = codec.new_mavlink(0, 0)
        self._health: Any = None
        self._mode_reports = 0
        self._boot_ms_of: dict[tuple[float, float, float], int] = {}
        self._sent_cmds: dict[int, list[tuple[float, ...]]] = {}
        self._acks: dict[int, list[int]] = {}
        self._stream_errors = 0
        # setpoints_sent counts SET_POSITION_TARGET_LOCAL_NED on the wire (ours and MAVSDK's)

    # ----------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Open the transport, create MAVSDK on ``raw://`` and start the link thread."""
        if self._thread is not None:
            return
        _route_mavsdk_logs()
        dev = self.transport
        conn = self._open(dev)
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        cfg.system_id = self.config.gcs_sysid
        cfg.component_id = self.config.gcs_compid
        self._conn = conn
        try:
            self._sdk = Mavsdk(cfg)
            self._sdk.subscribe_raw_bytes_to_be_sent(self._on_bytes_out)
            self._sdk.add_any_connection_with_handle("raw://")
        except Exception as exc:
            self.stop()
            raise LinkError(f"MAVSDK could not start: {exc}", self.config.name) from exc
        self._start_thread(f"mavsdk-{self.config.name}")
        logger.info("%s: MAVSDK link on %s started", self.config.name, dev)

    def stop(self) -> None:
        """Stop the stream and the thread, release every MAVSDK subscription, plugin and the
        instance, close the transport; idempotent, and each step runs even if one fails."""
        self._streaming = False
        try:
            self._stop_thread()
        finally:
            try:
                subs, self._subs = self._subs, []
                for unsubscribe, handle in subs:
                    try:
                        unsubscribe(handle)
                    except Exception:
                        logger.exception("%s: MAVSDK unsubscribe", self.config.name)
                plugins, self._plugins = self._plugins, []
                for plugin in plugins:
                    try:
                        plugin.destroy()
                    except Exception:
                        logger.exception("%s: MAVSDK plugin destroy", self.config.name)
                self._telemetry = self._action = self._offboard = self._direct = None
                system, self._system = self._system, None
                if system is not None:
                    system.destroy()
                sdk, self._sdk = self._sdk, None
                if sdk is not None:
                    sdk.destroy()
            finally:
                with self._send_lock:
                    conn, self._conn = self._conn, None
                if conn is not None:
                    try:
                        conn.close()
                    except OSError:
                        pass

    # ----------------------------------------------------------------- link thread
    def _receive(self) -> bytes | None:
        # the tap first (LinkThread._receive): when MAVSDK returns a command's result, its
        # COMMAND_ACK is recorded
        sdk = self._sdk
        if sdk is None:
            return None
        data = super()._receive()
        if data:
            sdk.pass_received_raw_bytes(data)
        return data

    def _on_bytes_out(self, data: bytes) -> None:
        """MAVSDK's outgoing bytes (its sender thread): to the transport, the tap and the log."""
        try:
            with self._send_lock:
                conn = self._conn
                if conn is None:
                    return
                # log before the write: a vehicle in this process may answer (and its reply be
                # logged) before conn.write returns, and the .tlog must keep the causal order
                now = self.clock.now_s()
                sent = [m for m in self._tx.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
                if self.tlog is not None:
                    for msg in sent:
                        self.tlog.write(msg.get_msgbuf(), now)
                conn.write(data)
                for msg in sent:
                    self._tap_out(msg, now)
        except OSError as exc:
            logger.debug("%s: send failed: %s", self.config.name, exc)
        except Exception:  # a ctypes callback must not raise
            logger.exception("%s: outgoing bytes", self.config.name)

    def _handle(self, msg: Any, now: float) -> None:
        """Link facts from one received message: heartbeat, sequence, acks, traffic, time."""
        lost = self._tap(msg, now)
        if lost is None:
            return
        mtype = msg.get_type()
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        is_autopilot_hb = mtype == "HEARTBEAT" and comp == 1 and msg.type != MAV_TYPE_GCS
        if mtype == "LOCAL_POSITION_NED":
            recent = self._boot_ms_of
            recent[(msg.x, msg.y, msg.z)] = int(msg.time_boot_ms)
            if len(recent) > RECENT_SAMPLES:
                del recent[next(iter(recent))]
        with self._cond:
            s = self._state
            changes: dict[str, Any] = {
                "sysid": src,
                "packets": s.packets + 1,
                "lost": s.lost + lost,
            }
            if mtype == "COMMAND_ACK" and msg.target_system in (0, self.config.gcs_sysid):
                self._acks.setdefault(msg.command, []).append(int(msg.result))
            elif is_autopilot_hb:
                changes.update(
                    autopilot=msg.autopilot,
                    mav_type=msg.type,
                    system_status=msg.system_status,
                    heartbeat_t_s=now,
                    heartbeats=s.heartbeats + 1,
                    link_ok=True,
                )
            self._state = s.with_(**changes)
            self._cond.notify_all()

    def _tap_out(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "COMMAND_LONG":
            p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            with self._cond:
                self._sent_cmds.setdefault(msg.command, []).append(p)
        elif mtype == "COMMAND_INT":
            p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
            with self._cond:
                self._sent_cmds.setdefault(msg.command, []).append(p)
        elif mtype == "SET_POSITION_TARGET_LOCAL_NED":
            self.setpoints_sent += 1
            if self.record_setpoint_times:
                self.setpoint_times_s.append(now)
                self.setpoint_wall_s.append(time.monotonic())

    def _send_heartbeat(self) -> None:
        """GCS HEARTBEAT at ``heartbeat_hz`` of vehicle time, in MAVSDK's sequence."""
        direct = self._direct
        if direct is None:
            return
        fields = {
            "type": MAV_TYPE_GCS,
            "autopilot": MAV_AUTOPILOT_INVALID,
            "base_mode": 0,
            "custom_mode": 0,
            "system_status": MAV_STATE_ACTIVE,
            "mavlink_version": 3,
        }
        self._send_direct(direct, "HEARTBEAT", fields, 0)

    def _send_direct(self, direct: Any, name: str, fields: dict[str, Any], target: int) -> None:
        msg = MavlinkMessage(
            name, self.config.gcs_sysid, self.config.gcs_compid, target, 0, json.dumps(fields)
        )
        try:
            direct.send_message(msg)
        except MavlinkDirectError as exc:
            logger.warning("%s: %s not sent: %s", self.config.name, name, exc)

    # ----------------------------------------------------------------- MAVSDK telemetry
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
        sub("attitude_euler", self._fold_attitude)
        sub("position", self._fold_global)
        sub("armed", self._fold_armed)
        sub("flight_mode", self._fold_flight_mode)
        sub("landed_state", self._fold_landed_state)
        sub("battery", self._fold_battery)
        sub("health", self._fold_health)
        sub("gps_info", self._fold_gps_info)
        sub("status_text", lambda st: {"last_text": st.text})

        def on_connected(connected: bool, _user: Any) -> None:
            if not connected:
                self._update(link_ok=False)
                logger.warning("%s: MAVSDK reports the vehicle disconnected", self.config.name)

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

    @staticmethod
    def _fold_attitude(e: Any) -> dict[str, Any]:
        return {"att_rad": np.radians([e.roll_deg, e.pitch_deg, e.yaw_deg])}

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

    # ----------------------------------------------------------------- state and waits
    def wait_heartbeat(self, timeout_s: float) -> VehicleState:
        """Wait for the autopilot's heartbeat and for MAVSDK to discover it (vehicle time)."""
        t0 = self.clock.now_s()
        self._wait_first_heartbeat(timeout_s)
        if self._state.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
            raise LinkError(
                "the vehicle is ArduPilot; the MAVSDK backend flies PX4 only: set "
                "link: pymavlink for this vehicle",
                self.config.name,
            )
        if self._system is None:
            left = max(timeout_s - (self.clock.now_s() - t0), 2.0)
            self._wait(f"MAVSDK to discover system {self._sysid}", self._discover, left)
            self._attach()
            # the plugin reports the mode from the next heartbeat on
            left = max(timeout_s - (self.clock.now_s() - t0), 2.0)
            self._wait("MAVSDK's first flight mode report", lambda: self._mode_reports > 0, left)
        return self._state

    def _discover(self) -> bool:
        """Take MAVSDK's System for our sysid if it has its autopilot yet; release the others."""
        sdk = self._sdk
        if sdk is None or self._system is not None:
            return self._system is not None
        for system in sdk.get_systems():
            if self._system is None and (
                system.get_system_id() == self._sysid and system.has_autopilot()
            ):
                self._system = system
            else:
                system.destroy()
        return self._system is not None

    def _attach(self) -> None:
        system = self._system
        self._telemetry = Telemetry(system)
        self._action = Action(system)
        self._offboard = Offboard(system)
        self._direct = MavlinkDirect(system)
        self._plugins = [self._telemetry, self._action, self._offboard, self._direct]
        self._subscribe()
        logger.info("%s: MAVSDK attached to system %d", self.config.name, self._sysid)

    def _require(self, plugin: Any) -> Any:
        if plugin is None:
            raise LinkError(
                "no vehicle discovered yet (call wait_heartbeat first)", self.config.name
            )
        return plugin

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
        if s.gps_fix_type < 3:
            return f"GPS fix type {s.gps_fix_type} < 3 (3D fix)"
        return ""

    def wait_armable(self, timeout_s: float) -> None:
        """Wait until MAVSDK's health says armable, with local, global and home position."""
        self._require(self._telemetry)
        self._wait_armable(self._armable_reason, timeout_s)

    # ----------------------------------------------------------------- commands
    def _call(
        self,
        what: str,
        command: int,
        fn: Callable[[], Any],
        prepare: Callable[[], None] | None = None,
    ) -> None:
        """Run the MAVSDK call ``fn`` (which sends ``command``); raise the typed error on failure.

        TIMEOUT, BUSY and NO_SETPOINT_SET are tried again (``prepare`` first) while fewer than
        ``command_retries`` attempts went out.
        """
        with self._cond:
            n_sent = len(self._sent_cmds.get(command, []))
            n_acks = len(self._acks.get(command, []))
        calls = 0
        while True:
            calls += 1
            if prepare is not None:
                prepare()
            try:
                fn()
                return
            except (ActionError, OffboardError) as exc:
                name = exc.result.name
                with self._cond:
                    sent = self._sent_cmds.get(command, [])[n_sent:]
                    acks = self._acks.get(command, [])[n_acks:]
                refused = any(r not in (MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS) for r in acks)
                budget = max(1, self.config.command_retries)
                if name in RETRIABLE and not refused and max(len(sent), calls) < budget:
                    logger.info("%s: %s: MAVSDK %s, trying again", self.config.name, what, name)
                    if self._halt.wait(wall_wait_s(self.clock, 0.1, cap_s=0.1)):
                        raise LinkError(f"interrupted during {what}", self.config.name) from exc
                    continue
                per_attempt = MAVSDK_COMMAND_TIMEOUT_WALL_S * self.clock.speedup
                raise refusal(
                    self.config.name, command, what, name, sent, acks, per_attempt
                ) from exc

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
            "target_component": 1,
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

    def arm(self) -> None:
        """Arm through MAVSDK; wait until its telemetry shows armed."""
        action = self._require(self._action)
        self._call("arm", codec.MAV_CMD_COMPONENT_ARM_DISARM, action.arm)
        self._wait("armed (MAVSDK telemetry)", lambda: self._state.armed, 3.0)

    def disarm(self) -> None:
        """Disarm (refused by the vehicle while flying)."""
        action = self._require(self._action)
        self._call("disarm", codec.MAV_CMD_COMPONENT_ARM_DISARM, action.disarm)

    def takeoff(self, alt_m: float, timeout_s: float) -> None:
        """MIS_TAKEOFF_ALT = ``alt_m``, then NAV_TAKEOFF; wait until within 5 % (or 0.3 m)."""
        action = self._require(self._action)
        try:
            action.set_takeoff_altitude(float(alt_m))
        except ActionError as exc:
            raise CommandRefused(
                self.config.name,
                0,
                4,
                (alt_m,),
                f"PARAM_SET MIS_TAKEOFF_ALT={alt_m:g} (MAVSDK {exc.result.name})",
            ) from exc
        self._call(f"take off to {alt_m:g} m", codec.MAV_CMD_NAV_TAKEOFF, action.takeoff)
        tol = max(0.3, 0.05 * alt_m)
        self._wait(
            f"altitude {alt_m:g} m", lambda: -self._state.pos_ned_m[2] >= alt_m - tol, timeout_s
        )

    def start_offboard(self, hold_ned_m: np.ndarray, timeout_s: float = 3.0) -> None:
        """PX4's offboard contract: stream ``hold_ned_m`` for 1 s (proof of life, > 2 Hz), then
        ``offboard.start()`` and verify OFFBOARD from MAVSDK's flight mode (vehicle time)."""
        offboard = self._require(self._offboard)
        mode = self.dialect.offboard
        why = self.set_setpoint(Setpoint(np.asarray(hold_ned_m, dtype=np.float64)))
        if why:
            raise ModeNotEntered(self.config.name, mode.name, f"hold refused: {why}", 0)
        self._streaming = True
        self._stream_setpoint(self.clock.now_s(), pushed=False)
        t0 = self.clock.now_s()
        n0 = self.setpoints_sent
        self._wait(
            "1 s of setpoint stream",
            lambda: self.clock.now_s() - t0 >= 1.0 and self.setpoints_sent - n0 >= 5,
            5.0,
        )
        # MAVSDK drops its setpoint when a non-OFFBOARD heartbeat arrives (NO_SETPOINT_SET at
        # start): set it again right before each attempt
        self._call(
            f"switch to {mode.name}",
            codec.MAV_CMD_DO_SET_MODE,
            offboard.start,
            prepare=self._push_setpoint,
        )
        self._wait_mode(mode.name, mode.expect_custom_mode, timeout_s)

    def _wait_mode(self, name: str, custom_mode: int, timeout_s: float) -> None:
        try:
            self._wait(f"mode {name}", lambda: self._state.custom_mode == custom_mode, timeout_s)
        except VehicleTimeout as exc:
            raise ModeNotEntered(self.config.name, name, self._state.mode, timeout_s) from exc

    def _emit_setpoint(self, now: float) -> None:
        self._push_setpoint()

    def _next_deadline(self, now: float, period: float, pushed: bool) -> float:
        """A pushed setpoint: ``PUSH_SLACK`` periods later (see :meth:`set_setpoint`). A re-send
        keeps the phase: the clock may be read late (the emulator's 10 ms ticks)."""
        if pushed:
            return now + PUSH_SLACK * period
        nxt = self._next_sp_s + period
        return nxt if nxt > now else now + period

    def _push_setpoint(self) -> None:
        """Hand the latest setpoint to MAVSDK (which sends it now and re-sends it at 20 Hz wall).

        Map frame -> the vehicle's local frame; yaw in degrees, NaN kept (PX4: no yaw target).
        """
        sp, offboard = self._setpoint, self._offboard
        if sp is None or offboard is None:
            return
        n, e, d = (float(v) for v in sp.pos_ned_m)
        n -= self.frame_offset_ne_m[0]
        e -= self.frame_offset_ne_m[1]
        yaw_deg = math.degrees(sp.yaw_rad)
        pos = PositionNedYaw(n, e, d, yaw_deg)
        try:
            if sp.vel_ned_m_s is None:
                offboard.set_position_ned(pos)
            else:
                vn, ve, vd = (float(v) for v in sp.vel_ned_m_s)
                offboard.set_position_velocity_ned(pos, VelocityNedYaw(vn, ve, vd, yaw_deg))
        except OffboardError as exc:
            self._stream_errors += 1
            if self._stream_errors in (1, 10, 100) or self._stream_errors % 1000 == 0:
                logger.warning(
                    "%s: setpoint not sent (%d so far): %s",
                    self.config.name,
                    self._stream_errors,
                    exc,
                )

    def hold(self) -> None:
        """PX4 Hold (AUTO.LOITER) via ``offboard.stop()`` or ``action.hold()``; stream stops."""
        action = self._require(self._action)
        offboard = self._require(self._offboard)
        s = self._state
        if s.has_position:
            self.set_setpoint(Setpoint(s.pos_ned_m.copy()))
        was = self._streaming
        self._streaming = False
        mode = self.dialect.hold
        try:
            fn = offboard.stop if offboard.is_active() else action.hold
            self._call(f"switch to {mode.name}", codec.MAV_CMD_DO_SET_MODE, fn)
        except GcsError:
            self._streaming = was
            raise
        self._wait_mode(mode.name, mode.expect_custom_mode, 3.0)

    def land(self, timeout_s: float) -> None:
        """Land, wait on the ground and disarmed (disarm explicitly if PX4 does not)."""
        action = self._require(self._action)
        was = self._streaming
        self._streaming = False
        try:
            self._call("land", codec.MAV_CMD_NAV_LAND, action.land)
        except GcsError:
            self._streaming = was
            raise
        self._wait(
            "landed (MAVSDK landed state on ground)",
            lambda: self._state.landed_state == LANDED_ON_GROUND or not self._state.armed,
            timeout_s,
        )
        if not wait_until(self.clock, lambda: not self._state.armed, 4.0, self._cond, self._halt):
            self.disarm()
            self._wait("disarmed", lambda: not self._state.armed, 3.0)

    def send_text(self, text: str) -> None:
        """STATUSTEXT (INFO) through mavlink_direct, at most 50 characters."""
        direct = self._direct
        if direct is None:
            logger.warning("%s: STATUSTEXT %r not sent: no vehicle yet", self.config.name, text)
            return
        fields = {
            "severity": codec.MAV_SEVERITY_INFO,
            "text": text[:STATUSTEXT_MAX_CHARS],
            "id": 0,
            "chunk_seq": 0,
        }
        self._send_direct(direct, "STATUSTEXT", fields, self._sysid or 0)
