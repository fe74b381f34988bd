"""The MAVSDK backend: a :class:`~fcdapf_mav.gcs.links.base.VehicleLink` on ``mavsdk`` 4 (PX4).

MAVSDK runs the vehicle protocol through its plugins: discovery, commands and their retries
(``action``), the offboard setpoint stream (``offboard``), telemetry decoding (``telemetry``),
and the two messages it has no plugin call for, STATUSTEXT and the GCS heartbeat
(``mavlink_direct``). The vehicle state comes from the telemetry plugin: position and velocity
NED, global position, armed, flight mode, landed state, battery, health and GPS.

The transport is ours. MAVSDK gets a ``raw://`` connection, and the link's hub moves the bytes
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

Threads: the link's hub (:mod:`.hub`) receives (tap first, then MAVSDK), re-sends the latest
setpoint through the offboard plugin when none went out for a stream period (``setpoint_hz``; 1.25
periods after one the planner pushed, which goes out at once), and sends a GCS heartbeat at
``heartbeat_hz``, all in vehicle time. MAVSDK's own 20 Hz setpoint re-send and 1 Hz heartbeat
run on wall time, so at speedup K they reach the vehicle at 20/K and 1/K Hz; the link's
vehicle-time stream covers the gap. MAVSDK calls its telemetry callbacks and hands us its
outgoing bytes on its own threads. The callbacks only replace the immutable
:class:`VehicleState` under a condition variable. Blocking calls (arm, takeoff, ...) run on the
caller's thread. ctypes releases the GIL, so one vehicle's command never holds up another link.
Each link has its own ``Mavsdk`` instance: one vehicle's MAVSDK threads, queues and timeouts are
independent of the others'.

One idea a module, each layer a subclass of the one below: :mod:`.flight_waits` (what both
backends wait for after a command, shared with the pymavlink link), :mod:`.mavsdk_tap` (the raw
bytes between MAVSDK and the transport, and what the link learns from them),
:mod:`.mavsdk_telemetry` (the vehicle state from MAVSDK's telemetry callbacks, telemetry rates),
:mod:`.mavsdk_errors` (a failed MAVSDK call as a typed error, and when to try again) and this
module (MAVSDK's lifecycle, discovery, the commands and the offboard stream).

Remaining wall-time limits: MAVSDK waits 0.5 s (wall) per command attempt and 3 s for the OFFBOARD
heartbeat after ``offboard.start()``, and it declares a system lost after 3 s without a heartbeat.
Under a speedup these windows only get longer in vehicle time. The limit is CPU: the link's hub
handles K times the packet rate and calls the offboard plugin ``setpoint_hz * K`` times per wall
second. See docs/ground-station.md, "MAVSDK backend".
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk import logging as mavsdk_logging
from mavsdk.plugins.action import Action, ActionError
from mavsdk.plugins.mavlink_direct import MavlinkDirect
from mavsdk.plugins.offboard import Offboard, OffboardError, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.telemetry import Telemetry

from fcdapf_mav.gcs.clock import Clock, wall_wait_s
from fcdapf_mav.gcs.dialects import get_dialect
from fcdapf_mav.gcs.errors import (
    CommandRefused,
    GcsError,
    LinkError,
    ModeNotEntered,
)
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint
from fcdapf_mav.gcs.links.endpoint import parse_connection
from fcdapf_mav.gcs.links.flight_waits import HEARTBEAT_EVIDENCE_S
from fcdapf_mav.gcs.links.mavsdk_errors import (
    MAVSDK_COMMAND_TIMEOUT_WALL_S,
    refusal,
    retry_allowed,
)
from fcdapf_mav.gcs.links.mavsdk_telemetry import MavsdkTelemetry
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.gcs.telemetry import VehicleState
from fcdapf_mav.logs.mavmodes import MAV_AUTOPILOT_ARDUPILOTMEGA
from fcdapf_mav.logs.tlog import TlogWriter

logger = logging.getLogger(__name__)

STATUSTEXT_MAX_CHARS = 50
EXPECTED_MAVSDK_WARNING = "No raw connection available"
"""MAVSDK warns when the raw-bytes subscription precedes the ``raw://`` connection: it must, or
MAVSDK's first heartbeat would go nowhere ("Sending message failed")."""


# --------------------------------------------------------------------------- edge conversions
def pymavlink_form(connection: str) -> str:
    """The pymavlink connection string of ``connection``, given in either form.

    Raises:
        ValueError: a string that names no endpoint (names it and the forms that work).
    """
    return parse_connection(connection).pymavlink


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
class MavsdkLink(MavsdkTelemetry):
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
        self._plugins: list[Any] = []
        self._action: Any = None
        self._offboard: Any = None
        self._stream_errors = 0

    # ----------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Open the transport, create MAVSDK on ``raw://`` and join the link hub of its clock."""
        if self.serving:
            return
        _route_mavsdk_logs()
        dev = self.transport
        self.open()
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        cfg.system_id = self.config.gcs_sysid
        cfg.component_id = self.config.gcs_compid
        try:
            self._sdk = Mavsdk(cfg)
            self._sdk.subscribe_raw_bytes_to_be_sent(self._on_bytes_out)
            self._sdk.add_any_connection_with_handle("raw://")
        except Exception as exc:
            self.stop()
            raise LinkError(f"MAVSDK could not start: {exc}", self.config.name) from exc
        self._start_service(f"mavsdk-{self.config.name}")
        logger.info("%s: MAVSDK link on %s started", self.config.name, dev)

    def stop(self) -> None:
        """Stop the stream, leave the hub, release every MAVSDK subscription, plugin and the
        instance, close the transport; idempotent, and each step runs even if one fails."""
        self._streaming = False
        try:
            self._stop_service()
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
                self._close_transport()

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
        marks = self._wire_marks(command)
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
                sent, acks = self._wire_since(command, marks)
                budget = max(1, self.config.command_retries)
                if retry_allowed(name, acks, max(len(sent), calls), budget):
                    logger.info("%s: %s: MAVSDK %s, trying again", self.config.name, what, name)
                    if self._halt.wait(wall_wait_s(self.clock, 0.1, cap_s=0.1)):
                        raise LinkError(f"interrupted during {what}", self.config.name) from exc
                    continue
                per_attempt = MAVSDK_COMMAND_TIMEOUT_WALL_S * self.clock.speedup
                raise refusal(
                    self.config.name, command, what, name, sent, acks, per_attempt
                ) from exc

    def arm(self) -> None:
        """Arm through MAVSDK; wait until its telemetry shows armed."""
        action = self._require(self._action)
        self._call("arm", codec.MAV_CMD_COMPONENT_ARM_DISARM, action.arm)
        self._wait("armed (MAVSDK telemetry)", lambda: self._state.armed, HEARTBEAT_EVIDENCE_S)

    def disarm(self) -> None:
        """Disarm (refused by the vehicle while flying)."""
        action = self._require(self._action)
        self._call("disarm", codec.MAV_CMD_COMPONENT_ARM_DISARM, action.disarm)

    def takeoff(self, alt_m: float, timeout_s: float) -> None:
        """MIS_TAKEOFF_ALT = ``alt_m``, then NAV_TAKEOFF; wait until within 10 % (or 0.5 m)."""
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
        self._wait_altitude(alt_m, timeout_s)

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
        self._wait_stream_proof()
        # MAVSDK drops its setpoint when a non-OFFBOARD heartbeat arrives (NO_SETPOINT_SET at
        # start): set it again right before each attempt
        self._call(
            f"switch to {mode.name}",
            codec.MAV_CMD_DO_SET_MODE,
            offboard.start,
            prepare=self._push_setpoint,
        )
        self._wait_mode(mode.name, mode.expect_custom_mode, timeout_s)

    def _emit_setpoint(self, now: float) -> None:
        self._push_setpoint()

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
        self._wait_mode(mode.name, mode.expect_custom_mode, HEARTBEAT_EVIDENCE_S)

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
        self._wait_landed_then_disarmed("landed (MAVSDK landed state on ground)", timeout_s)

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
