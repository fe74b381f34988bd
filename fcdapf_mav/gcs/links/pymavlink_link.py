"""The pymavlink backend: a vehicle's connection, heartbeat and setpoint stream over pymavlink.

pymavlink encodes and decodes (our own MAVLink 2 instances, signing included); the transport and
the receive path are the link's own (:mod:`.wire`, :mod:`.receiver`), so every accepted packet in
either direction is also written to the ``.tlog`` and strangers never reach the vehicle state.
The link's hub (:mod:`.hub`, one thread for the links of one clock) receives, folds telemetry into
the state, answers waiters, sends the 1 Hz GCS heartbeat and streams the latest setpoint at
``setpoint_hz``: planning work in another thread can delay it by at most a GIL switch, never
stall it. Commands are sent
from the caller's thread under a lock and retried until acknowledged.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any

import numpy as np

from fcdapf_mav.gcs.clock import Clock, wait_until
from fcdapf_mav.gcs.dialects import Dialect, dialect_for, get_dialect
from fcdapf_mav.gcs.dialects.base import ModeRequest
from fcdapf_mav.gcs.errors import (
    CommandRefused,
    CommandTimeout,
    LinkError,
    ModeNotEntered,
)
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint
from fcdapf_mav.gcs.links.flight_waits import HEARTBEAT_EVIDENCE_S, FlightWaits
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.gcs.telemetry import VehicleState, decode_changes
from fcdapf_mav.logs.tlog import TlogWriter

logger = logging.getLogger(__name__)

MAV_RESULT_ACCEPTED = codec.MAV_RESULT_ACCEPTED
MAV_RESULT_IN_PROGRESS = codec.MAV_RESULT_IN_PROGRESS


class PymavlinkLink(FlightWaits):
    """:class:`~fcdapf_mav.gcs.links.base.VehicleLink` over pymavlink. See the module docstring."""

    def __init__(
        self,
        config: LinkConfig,
        clock: Clock,
        tlog: TlogWriter | None = None,
        guard: SetpointGuard | None = None,
    ) -> None:
        super().__init__(config, clock, tlog, guard)
        self.dialect: Dialect | None = (
            None if config.dialect == "auto" else get_dialect(config.dialect)
        )
        self._cmd_lock = threading.Lock()
        self._acks: dict[int, list[tuple[int, float]]] = {}
        self._params: dict[str, float] = {}
        self.requested: dict[str, str] = {}
        """Message name -> how it was asked for (for the messages of a timeout)."""

    # ----------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Open the connection and join the link hub of its clock."""
        if self.serving:
            return
        dev = self.config.connection
        self.open()
        self._start_service(f"link-{self.config.name}")
        logger.info("%s: link %s started", self.config.name, dev)

    def stop(self) -> None:
        """Leave the hub, close the connection; idempotent."""
        self._stop_service()
        self._close_transport()

    # ----------------------------------------------------------------- served by the hub
    def _send_heartbeat(self) -> None:
        self._send(codec.gcs_heartbeat(self._mav))

    def _handle(self, msg: Any, now: float) -> None:
        lost = self._tap(msg, now)
        if lost is None:
            return
        mtype = msg.get_type()
        src = msg.get_srcSystem()
        if (
            mtype == "HEARTBEAT"
            and self.dialect is None
            and msg.get_srcComponent() == codec.MAV_COMP_ID_AUTOPILOT1
        ):
            # the dialect first: waiters on the state read it as soon as the state changes
            self.dialect = dialect_for(msg.autopilot)
        with self._cond:
            s = self._state
            if mtype == "COMMAND_ACK" and msg.target_system in (0, self.config.gcs_sysid):
                self._acks.setdefault(msg.command, []).append((msg.result, now))
            elif mtype == "PARAM_VALUE":
                self._params[codec.param_name(msg)] = float(msg.param_value)
            changes = decode_changes(s, msg, now, self.frame_offset_ne_m) or {}
            # one copy of the state per message, its changes and the link's counters together
            self._state = s.with_(**changes, sysid=src, packets=s.packets + 1, lost=s.lost + lost)
            self._cond.notify_all()

    def _emit_setpoint(self, now: float) -> None:
        sp = self._setpoint
        if sp is None or self._sysid is None:
            return
        # the map-frame setpoint in the vehicle's local frame, in floats (the same float64
        # arithmetic as with arrays, without three of them per setpoint)
        n, e, d = (float(v) for v in sp.pos_ned_m)
        local = (n - float(self.frame_offset_ne_m[0]), e - float(self.frame_offset_ne_m[1]), d)
        self._send(
            codec.position_target(
                self._mav, self._sysid, int(now * 1000), local, sp.vel_ned_m_s, sp.yaw_rad
            ),
            now,
        )
        self.setpoints_sent += 1
        if self.record_setpoint_times:
            self.setpoint_times_s.append(now)
            self.setpoint_wall_s.append(time.monotonic())

    # ----------------------------------------------------------------- state and waits
    def wait_heartbeat(self, timeout_s: float) -> VehicleState:
        """Wait for the first autopilot heartbeat (vehicle time); check the autopilot kind.

        Raises:
            VehicleTimeout: no heartbeat (the message says what did arrive, if anything).
            LinkError: the mission names one autopilot and the vehicle is another.
        """
        self._wait_first_heartbeat(timeout_s)
        s = self._state
        if self.config.dialect != "auto":
            expected = get_dialect(self.config.dialect)
            if s.autopilot != expected.autopilot:
                seen = dialect_for(s.autopilot) if s.autopilot in (3, 12) else None
                raise LinkError(
                    f"the mission says autopilot: {expected.name}, but system {s.sysid} on "
                    f"{self.config.connection} reports HEARTBEAT autopilot {s.autopilot} "
                    f"({seen.name if seen else 'unknown'}); fix the mission's autopilot or "
                    "the connection",
                    self.config.name,
                )
        return s

    def _dialect(self) -> Dialect:
        if self.dialect is None:
            raise LinkError(
                "autopilot dialect unknown before the first heartbeat", self.config.name
            )
        return self.dialect

    def wait_armable(self, timeout_s: float) -> None:
        """Wait until the dialect's pre-arm conditions hold."""
        d = self._dialect()

        def reason() -> str:
            why = d.armable_reason(self._state)
            missing = self.missing_messages(d.armable_messages) if why else ""
            return f"{why}; {missing}" if missing else why

        self._wait_armable(reason, timeout_s)

    # ----------------------------------------------------------------- commands
    def command(
        self,
        command: int,
        params: tuple[float, ...],
        what: str = "",
        timeout_s: float | None = None,
        retries: int | None = None,
    ) -> int:
        """Send COMMAND_LONG until acknowledged; return MAV_RESULT_ACCEPTED or raise.

        Raises:
            CommandRefused: with the vehicle's MAV_RESULT for any other result.
            CommandTimeout: no acknowledgement after ``command_retries`` attempts.
        """
        if self._sysid is None:
            raise LinkError("no vehicle heard yet; cannot address a command", self.config.name)
        timeout = self.config.command_timeout_s if timeout_s is None else timeout_s
        attempts = max(1, self.config.command_retries if retries is None else retries)
        with self._cmd_lock:
            # acks are cleared once, not per attempt: on a slow link the answer to attempt k
            # may come after attempt k+1 went out, and it answers the command all the same
            with self._cond:
                self._acks.pop(command, None)
            for attempt in range(attempts):
                self._send(codec.command_long(self._mav, self._sysid, command, params, attempt))
                deadline = self.clock.now_s() + timeout
                while True:
                    got = wait_until(
                        self.clock,
                        lambda: bool(self._acks.get(command)),
                        max(deadline - self.clock.now_s(), 0.0),
                        self._cond,
                        self._halt,
                    )
                    if not got:
                        break
                    with self._cond:
                        result, _ = self._acks[command].pop(0)
                    if result == MAV_RESULT_IN_PROGRESS:
                        deadline = self.clock.now_s() + timeout
                        continue
                    if result == MAV_RESULT_ACCEPTED:
                        return result
                    raise CommandRefused(self.config.name, command, result, tuple(params), what)
                if self._halt.is_set():
                    raise LinkError("interrupted during a command", self.config.name)
                logger.info(
                    "%s: command %d not acknowledged (attempt %d/%d)",
                    self.config.name,
                    command,
                    attempt + 1,
                    attempts,
                )
        raise CommandTimeout(self.config.name, command, attempts, timeout, self.link_hint())

    def set_param(self, name: str, value: float) -> None:
        """PARAM_SET and wait for the PARAM_VALUE echo; retried like commands."""
        if self._sysid is None:
            raise LinkError("no vehicle heard yet", self.config.name)
        with self._cond:
            self._params.pop(name, None)  # once: a late echo answers a later attempt too
        for _attempt in range(max(1, self.config.command_retries)):
            self._send(codec.param_set(self._mav, self._sysid, name, value))
            if wait_until(
                self.clock,
                lambda: name in self._params,
                self.config.command_timeout_s,
                self._cond,
                self._halt,
            ):
                got = self._params[name]
                if math.isclose(got, value, rel_tol=1e-5, abs_tol=1e-5):
                    return
                raise CommandRefused(
                    self.config.name,
                    0,
                    4,
                    (value,),
                    f"PARAM_SET {name}={value:g} (vehicle kept {got:g})",
                )
        raise CommandTimeout(
            self.config.name,
            0,
            self.config.command_retries,
            self.config.command_timeout_s,
            self.link_hint() or f"PARAM_SET {name} was never echoed with PARAM_VALUE",
            what=f"PARAM_SET {name}",
        )

    def request_telemetry(self) -> None:
        """Ask for every message the ground station reads, at its rate.

        SET_MESSAGE_INTERVAL per message (``telemetry_hz`` plus what the dialect needs, e.g.
        ArduPilot's EKF_STATUS_REPORT); a message it could not set (refused, unsupported, or the
        vehicle does not answer it at all) is asked for with REQUEST_DATA_STREAM for its stream
        group instead (``stream_fallback``), as ArduPilot before 4.0 needs. How each message was
        asked for is kept in :attr:`requested` for the messages of a later timeout.
        """
        d = self._dialect()
        wanted = {**d.extra_telemetry_hz, **self.config.telemetry_hz}
        unset: dict[str, float] = {}
        answered = True
        for name, hz in wanted.items():
            interval_us = -1.0 if hz <= 0 else 1e6 / hz
            if not answered:
                self.requested[name] = "SET_MESSAGE_INTERVAL not tried (the vehicle answered none)"
                unset[name] = hz
                continue
            try:
                self.command(
                    codec.MAV_CMD_SET_MESSAGE_INTERVAL,
                    (float(codec.message_id(name)), interval_us),
                    f"{name} at {hz:g} Hz",
                )
                self.requested[name] = f"SET_MESSAGE_INTERVAL {hz:g} Hz accepted"
            except CommandRefused as exc:
                self.requested[name] = f"SET_MESSAGE_INTERVAL refused ({exc.result_name})"
                unset[name] = hz
            except CommandTimeout:
                # no answer at all: this vehicle does not do SET_MESSAGE_INTERVAL
                self.requested[name] = "SET_MESSAGE_INTERVAL not answered"
                unset[name] = hz
                answered = False
        wanted_on = {n: hz for n, hz in unset.items() if hz > 0}
        if wanted_on and self.config.stream_fallback:
            self._request_data_streams(d, wanted_on)
        elif wanted_on:
            logger.warning(
                "%s: no rate set for %s (stream_fallback off)", self.config.name, sorted(wanted_on)
            )

    def _request_data_streams(self, d: Dialect, wanted: dict[str, float]) -> None:
        """REQUEST_DATA_STREAM per stream group holding a message of ``wanted`` (fastest rate
        of its messages); it has no acknowledgement, so arrival is judged later."""
        groups: dict[int, float] = {}
        for name, hz in wanted.items():
            group = d.data_stream_of.get(name)
            how = self.requested.get(name, "")
            if group is None:
                self.requested[name] = f"{how}; in no REQUEST_DATA_STREAM group"
                continue
            groups[group] = max(groups.get(group, 0.0), hz)
            self.requested[name] = f"{how}; REQUEST_DATA_STREAM group {group} at {hz:g} Hz"
        for group, hz in sorted(groups.items()):
            self._send(codec.request_data_stream(self._mav, self._sysid or 0, group, hz))
        logger.info(
            "%s: REQUEST_DATA_STREAM for %s (SET_MESSAGE_INTERVAL did not set them)",
            self.config.name,
            sorted(wanted),
        )

    def missing_messages(self, names: tuple[str, ...]) -> str:
        """'' if every message of ``names`` arrived, else which never did and how each was asked
        for."""
        missing = [n for n in names if n not in self.seen]
        return "; ".join(
            f"{n} never arrived ({self.requested.get(n, 'not asked for')})" for n in missing
        )

    def set_mode(self, mode: ModeRequest, timeout_s: float) -> None:
        """DO_SET_MODE and verify from the heartbeat's custom_mode."""
        base = mode.base_mode | (128 if self._state.armed else 0)
        self.command(
            codec.MAV_CMD_DO_SET_MODE,
            (float(base), mode.custom_main, mode.custom_sub),
            f"switch to {mode.name}",
        )
        self._wait_mode(mode.name, mode.expect_custom_mode, timeout_s)

    def arm(self) -> None:
        """Arm (ArduPilot: GUIDED first); wait until the heartbeat shows armed."""
        d = self._dialect()
        if d.guided_before_arming and self._state.custom_mode != d.offboard.expect_custom_mode:
            self.set_mode(d.offboard, HEARTBEAT_EVIDENCE_S)
        self.command(codec.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0), "arm")
        self._wait("armed in the heartbeat", lambda: self._state.armed, HEARTBEAT_EVIDENCE_S)

    def takeoff(self, alt_m: float, timeout_s: float) -> None:
        """NAV_TAKEOFF to ``alt_m`` above home; wait until within 10 % (or 0.5 m) of it."""
        d = self._dialect()
        if d.takeoff_altitude_param:
            self.set_param(d.takeoff_altitude_param, alt_m)
        self.command(
            codec.MAV_CMD_NAV_TAKEOFF,
            d.takeoff_params(alt_m, self._state),
            f"take off to {alt_m:g} m",
        )
        self._wait_altitude(alt_m, timeout_s)

    def start_offboard(self, hold_ned_m: np.ndarray, timeout_s: float = 3.0) -> None:
        """Stream a hold setpoint for 1 s (proof of life), then enter OFFBOARD/GUIDED."""
        d = self._dialect()
        why = self.set_setpoint(Setpoint(np.asarray(hold_ned_m, dtype=np.float64)))
        if why:
            raise ModeNotEntered(self.config.name, d.offboard.name, f"hold refused: {why}", 0)
        self._streaming = True
        self._wait_stream_proof()
        self.set_mode(d.offboard, timeout_s)

    def stop_stream(self) -> None:
        """Stop sending setpoints."""
        self._streaming = False

    def hold(self) -> None:
        """Hold position: PX4 AUTO.LOITER, ArduPilot BRAKE; the stream stops after the switch."""
        d = self._dialect()
        s = self._state
        if s.has_position:
            self.set_setpoint(Setpoint(s.pos_ned_m.copy()))
        self.set_mode(d.hold, HEARTBEAT_EVIDENCE_S)
        self._streaming = False

    def land(self, timeout_s: float) -> None:
        """NAV_LAND, wait on the ground and disarmed (disarm explicitly if it does not)."""
        self.command(
            codec.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, math.nan), "land"
        )
        self._streaming = False
        self._wait_landed_then_disarmed("landed (EXTENDED_SYS_STATE on ground)", timeout_s)

    def disarm(self) -> None:
        """Disarm (refused by the vehicle while flying)."""
        self.command(codec.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, 0.0), "disarm")

    def send_text(self, text: str) -> None:
        """STATUSTEXT to the vehicle (logged too)."""
        self._send(codec.status_text(self._mav, text))
