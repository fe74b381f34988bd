"""The pymavlink backend: one thread per vehicle owns its connection, heartbeat and stream.

pymavlink is used for the transport (``mavutil.mavlink_connection``: UDP in/out, TCP, serial) and
for encoding/parsing with our own MAVLink 2 instance, so every raw packet in either direction is
also written to the ``.tlog``. The link thread receives, folds telemetry into the state, answers
waiters, sends the 1 Hz GCS heartbeat and streams the latest setpoint at ``setpoint_hz``: planning
work in another thread can delay it by at most a GIL switch, never stall it. Commands are sent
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
    VehicleTimeout,
)
from fcdapf_mav.gcs.links import codec
from fcdapf_mav.gcs.links.base import LinkConfig, Setpoint
from fcdapf_mav.gcs.links.transport import LinkThread
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.gcs.telemetry import LANDED_ON_GROUND, VehicleState, decode_into
from fcdapf_mav.logs.tlog import TlogWriter

logger = logging.getLogger(__name__)

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5


class PymavlinkLink(LinkThread):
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
        self._mav = codec.new_mavlink(config.gcs_sysid, config.gcs_compid)
        self._rx = self._mav
        self._cmd_lock = threading.Lock()
        self._acks: dict[int, list[tuple[int, float]]] = {}
        self._params: dict[str, float] = {}

    # ----------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Open the connection and start the link thread."""
        if self._thread is not None:
            return
        dev = self.config.connection
        self._conn = self._open(
            dev, source_system=self.config.gcs_sysid, source_component=self.config.gcs_compid
        )
        self._start_thread(f"link-{self.config.name}")
        logger.info("%s: link %s started", self.config.name, dev)

    def stop(self) -> None:
        """Stop the thread, close the connection; idempotent."""
        self._stop_thread()
        if self._conn is not None:
            try:
                self._conn.close()
            except OSError:
                pass
            self._conn = None

    # ----------------------------------------------------------------- thread
    def _send_heartbeat(self) -> None:
        self._send(codec.gcs_heartbeat(self._mav))

    def _handle(self, msg: Any, now: float) -> None:
        lost = self._tap(msg, now)
        if lost is None:
            return
        mtype = msg.get_type()
        src = msg.get_srcSystem()
        with self._cond:
            s = self._state
            if mtype == "COMMAND_ACK" and msg.target_system in (0, self.config.gcs_sysid):
                self._acks.setdefault(msg.command, []).append((msg.result, now))
            elif mtype == "PARAM_VALUE":
                self._params[codec.param_name(msg)] = float(msg.param_value)
            new = decode_into(s, msg, now, self.frame_offset_ne_m)
            if new is None:
                new = s
            # the dialect first: waiters on the state read it as soon as the state changes
            if mtype == "HEARTBEAT" and self.dialect is None and msg.get_srcComponent() == 1:
                self.dialect = dialect_for(msg.autopilot)
            self._state = new.with_(sysid=src, packets=s.packets + 1, lost=s.lost + lost)
            self._cond.notify_all()

    def _send(self, msg: Any, t_s: float | None = None) -> None:
        """Pack, send and log ``msg`` (logged at vehicle time ``t_s``, default now)."""
        conn = self._conn
        if conn is None:
            return
        with self._send_lock:
            buf = msg.pack(self._mav)
            # logged first: the reply may be received (and logged) before write() returns
            if self.tlog is not None:
                self.tlog.write(buf, self.clock.now_s() if t_s is None else t_s)
            conn.write(buf)

    def _emit_setpoint(self, now: float) -> None:
        sp = self._setpoint
        if sp is None or self._sysid is None:
            return
        off = np.array([self.frame_offset_ne_m[0], self.frame_offset_ne_m[1], 0.0])
        local = np.asarray(sp.pos_ned_m, dtype=np.float64) - off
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
        """Wait for the first autopilot heartbeat (vehicle time)."""
        self._wait_first_heartbeat(timeout_s)
        return self._state

    def _dialect(self) -> Dialect:
        if self.dialect is None:
            raise LinkError(
                "autopilot dialect unknown before the first heartbeat", self.config.name
            )
        return self.dialect

    def wait_armable(self, timeout_s: float) -> None:
        """Wait until the dialect's pre-arm conditions hold."""
        d = self._dialect()
        self._wait_armable(lambda: d.armable_reason(self._state), timeout_s)

    # ----------------------------------------------------------------- commands
    def command(
        self,
        command: int,
        params: tuple[float, ...],
        what: str = "",
        timeout_s: float | None = None,
    ) -> int:
        """Send COMMAND_LONG until acknowledged; return MAV_RESULT_ACCEPTED or raise.

        Raises:
            CommandRefused: with the vehicle's MAV_RESULT for any other result.
            CommandTimeout: no acknowledgement after ``command_retries`` attempts.
        """
        if self._sysid is None:
            raise LinkError("no vehicle heard yet; cannot address a command", self.config.name)
        timeout = self.config.command_timeout_s if timeout_s is None else timeout_s
        attempts = max(1, self.config.command_retries)
        with self._cmd_lock:
            for attempt in range(attempts):
                with self._cond:
                    self._acks.pop(command, None)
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
        raise CommandTimeout(self.config.name, command, attempts, timeout)

    def set_param(self, name: str, value: float) -> None:
        """PARAM_SET and wait for the PARAM_VALUE echo; retried like commands."""
        if self._sysid is None:
            raise LinkError("no vehicle heard yet", self.config.name)
        for _attempt in range(max(1, self.config.command_retries)):
            with self._cond:
                self._params.pop(name, None)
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
            self.config.name, 0, self.config.command_retries, self.config.command_timeout_s
        )

    def request_telemetry(self) -> None:
        """SET_MESSAGE_INTERVAL for each message of ``telemetry_hz``; refusals are logged only."""
        for name, hz in self.config.telemetry_hz.items():
            interval_us = -1.0 if hz <= 0 else 1e6 / hz
            try:
                self.command(
                    codec.MAV_CMD_SET_MESSAGE_INTERVAL,
                    (float(codec.message_id(name)), interval_us),
                    f"{name} at {hz:g} Hz",
                )
            except (CommandRefused, CommandTimeout) as exc:
                logger.warning("%s: %s (telemetry keeps its default rate)", self.config.name, exc)

    def set_mode(self, mode: ModeRequest, timeout_s: float) -> None:
        """DO_SET_MODE and verify from the heartbeat's custom_mode."""
        base = mode.base_mode | (128 if self._state.armed else 0)
        self.command(
            codec.MAV_CMD_DO_SET_MODE,
            (float(base), mode.custom_main, mode.custom_sub),
            f"switch to {mode.name}",
        )
        try:
            self._wait(
                f"mode {mode.name}",
                lambda: self._state.custom_mode == mode.expect_custom_mode,
                timeout_s,
            )
        except VehicleTimeout as exc:
            raise ModeNotEntered(self.config.name, mode.name, self._state.mode, timeout_s) from exc

    def arm(self) -> None:
        """Arm (ArduPilot: GUIDED first); wait until the heartbeat shows armed."""
        d = self._dialect()
        if d.guided_before_arming and self._state.custom_mode != d.offboard.expect_custom_mode:
            self.set_mode(d.offboard, 3.0)
        self.command(codec.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0), "arm")
        self._wait("armed in the heartbeat", lambda: self._state.armed, 3.0)

    def takeoff(self, alt_m: float, timeout_s: float) -> None:
        """NAV_TAKEOFF to ``alt_m`` above home; wait until within 5 % (or 0.3 m) of it."""
        d = self._dialect()
        if d.takeoff_altitude_param:
            self.set_param(d.takeoff_altitude_param, alt_m)
        self.command(
            codec.MAV_CMD_NAV_TAKEOFF,
            d.takeoff_params(alt_m, self._state),
            f"take off to {alt_m:g} m",
        )
        tol = max(0.3, 0.05 * alt_m)
        self._wait(
            f"altitude {alt_m:g} m", lambda: -self._state.pos_ned_m[2] >= alt_m - tol, timeout_s
        )

    def start_offboard(self, hold_ned_m: np.ndarray, timeout_s: float = 3.0) -> None:
        """Stream a hold setpoint for 1 s (proof of life), then enter OFFBOARD/GUIDED."""
        d = self._dialect()
        why = self.set_setpoint(Setpoint(np.asarray(hold_ned_m, dtype=np.float64)))
        if why:
            raise ModeNotEntered(self.config.name, d.offboard.name, f"hold refused: {why}", 0)
        self._streaming = True
        t0 = self.clock.now_s()
        n0 = self.setpoints_sent
        self._wait(
            "1 s of setpoint stream",
            lambda: self.clock.now_s() - t0 >= 1.0 and self.setpoints_sent - n0 >= 5,
            5.0,
        )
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
        self.set_mode(d.hold, 3.0)
        self._streaming = False

    def land(self, timeout_s: float) -> None:
        """NAV_LAND, wait on the ground and disarmed (disarm explicitly if it does not)."""
        self.command(
            codec.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, math.nan), "land"
        )
        self._streaming = False
        self._wait(
            "landed (EXTENDED_SYS_STATE on ground)",
            lambda: self._state.landed_state == LANDED_ON_GROUND or not self._state.armed,
            timeout_s,
        )
        if not wait_until(self.clock, lambda: not self._state.armed, 4.0, self._cond, self._halt):
            self.command(codec.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, 0.0), "disarm")
            self._wait("disarmed", lambda: not self._state.armed, 3.0)

    def disarm(self) -> None:
        """Disarm (refused by the vehicle while flying)."""
        self.command(codec.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, 0.0), "disarm")

    def send_text(self, text: str) -> None:
        """STATUSTEXT to the vehicle (logged too)."""
        self._send(codec.status_text(self._mav, text))
