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
import select
import threading
import time
from typing import Any

import numpy as np

from fcdapf_mav.gcs.clock import Clock, TelemetryClock, wait_until, wall_wait_s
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
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.gcs.telemetry import LANDED_ON_GROUND, VehicleState, decode_into
from fcdapf_mav.logs.tlog import TlogWriter

logger = logging.getLogger(__name__)

MAV_RESULT_ACCEPTED = 0
PUSH_SLACK = 1.25
"""After a pushed setpoint the stream waits this many periods before re-sending on its own."""
MAV_RESULT_IN_PROGRESS = 5
TIME_STAMPED = ("LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT", "SYS_STATUS")


class PymavlinkLink:
    """:class:`~fcdapf_mav.gcs.links.base.VehicleLink` over pymavlink. See the module docstring."""

    def __init__(
        self,
        config: LinkConfig,
        clock: Clock,
        tlog: TlogWriter | None = None,
        guard: SetpointGuard | None = None,
    ) -> None:
        self.config = config
        self.clock = clock
        self.tlog = tlog
        self.guard = guard or SetpointGuard()
        self.dialect: Dialect | None = (
            None if config.dialect == "auto" else get_dialect(config.dialect)
        )
        self.frame_offset_ne_m = config.frame_offset_ne_m
        self._mav = codec.new_mavlink(config.gcs_sysid, config.gcs_compid)
        self._conn: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._halt = threading.Event()
        self._send_lock = threading.Lock()
        self._cmd_lock = threading.Lock()
        self._cond = threading.Condition()
        self._state = VehicleState(name=config.name, sysid=config.sysid or 0)
        self._sysid: int | None = config.sysid
        self._setpoint: Setpoint | None = None
        self._streaming = False
        self._sp_lock = threading.Lock()
        self._next_sp_s = -math.inf
        self._acks: dict[int, list[tuple[int, float]]] = {}
        self._params: dict[str, float] = {}
        self._traffic: dict[int, tuple[float, float, float, float]] = {}
        self._seq: dict[tuple[int, int], int] = {}
        self.setpoints_sent = 0
        self.setpoints_refused = 0
        self.last_refusal = ""
        self.setpoint_times_s: list[float] = []
        self.setpoint_wall_s: list[float] = []
        self.record_setpoint_times = False

    # ----------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Open the connection and start the link thread."""
        from pymavlink import mavutil

        if self._thread is not None:
            return
        dev = self.config.connection
        try:
            if "," in dev and not dev.startswith(("udp", "tcp")):
                path, baud = dev.split(",", 1)
                self._conn = mavutil.mavlink_connection(
                    path,
                    baud=int(baud),
                    source_system=self.config.gcs_sysid,
                    source_component=self.config.gcs_compid,
                )
            else:
                self._conn = mavutil.mavlink_connection(
                    dev,
                    source_system=self.config.gcs_sysid,
                    source_component=self.config.gcs_compid,
                )
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open {dev!r}: {exc}", self.config.name) from exc
        self._stop.clear()
        self._halt.clear()
        self._thread = threading.Thread(
            target=self._run, name=f"link-{self.config.name}", daemon=True
        )
        self._thread.start()
        logger.info("%s: link %s started", self.config.name, dev)

    def interrupt(self) -> None:
        """Make every wait of this link return at once (orderly stop); see clear_interrupt."""
        self._halt.set()
        with self._cond:
            self._cond.notify_all()

    def clear_interrupt(self) -> None:
        """Allow waits again (the failsafe sequence after an interrupt)."""
        if not self._stop.is_set():
            self._halt.clear()

    def stop(self) -> None:
        """Stop the thread, close the connection; idempotent."""
        self._stop.set()
        self._halt.set()
        t, self._thread = self._thread, None
        if t is not None:
            t.join(timeout=2.0)
        if self._conn is not None:
            try:
                self._conn.close()
            except OSError:
                pass
            self._conn = None

    # ----------------------------------------------------------------- thread
    def _run(self) -> None:
        period_hb = 1.0 / self.config.heartbeat_hz
        next_hb = self.clock.now_s()
        fd = self._conn.fd if getattr(self._conn, "fd", None) is not None else None
        while not self._stop.is_set():
            now = self.clock.now_s()
            try:
                if now >= next_hb:
                    self._send(codec.gcs_heartbeat(self._mav))
                    next_hb = max(next_hb + period_hb, now)
                    self._check_link(now)
                if self._streaming and now >= self._next_sp_s:
                    self._stream_setpoint(now, pushed=False)
                due = min(next_hb, self._next_sp_s) if self._streaming else next_hb
                wait = wall_wait_s(self.clock, due - self.clock.now_s(), cap_s=0.02)
                if fd is not None:
                    readable, _, _ = select.select([fd], [], [], wait)
                    if readable:
                        self._receive()
                else:
                    self._receive()
                    self._stop.wait(min(wait, 0.002))
            except OSError as exc:
                if self._stop.is_set():
                    break
                logger.warning("%s: link I/O error: %s", self.config.name, exc)
                self._stop.wait(0.05)
            except Exception:  # keep the link alive whatever one message does
                logger.exception("%s: link thread error", self.config.name)
                self._stop.wait(0.05)

    def _receive(self) -> None:
        conn = self._conn
        if conn is None:
            return
        data = conn.recv(65535)
        if not data:
            return
        if isinstance(data, str):
            data = data.encode("latin-1")
        msgs = self._mav.parse_buffer(data) or []
        now = self.clock.now_s()
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                continue
            if self.tlog is not None:
                self.tlog.write(msg.get_msgbuf(), now)
            self._handle(msg, now)

    def _handle(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        src = msg.get_srcSystem()
        if mtype == "ADSB_VEHICLE":
            self._traffic[msg.ICAO_address] = (
                now,
                msg.lat * 1e-7,
                msg.lon * 1e-7,
                msg.altitude * 1e-3,
            )
            return
        if self._sysid is None:
            if mtype == "HEARTBEAT" and msg.get_srcComponent() == 1 and msg.type != 6:
                self._sysid = src
            else:
                return
        if src != self._sysid:
            return
        key = (src, msg.get_srcComponent())
        seq = msg.get_seq()
        lost = 0
        if key in self._seq:
            gap = (seq - self._seq[key] - 1) % 256
            lost = gap if gap < 128 else 0
        self._seq[key] = seq
        if mtype in TIME_STAMPED and isinstance(self.clock, TelemetryClock):
            tb = getattr(msg, "time_boot_ms", None)
            if tb is not None:
                self.clock.observe(self.config.name, tb)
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

    def _check_link(self, now: float) -> None:
        s = self._state
        if s.heartbeats and s.link_ok and now - s.heartbeat_t_s > self.config.link_loss_s:
            with self._cond:
                self._state = self._state.with_(link_ok=False)
                self._cond.notify_all()
            logger.warning(
                "%s: link lost (no heartbeat for %.1f s)", self.config.name, now - s.heartbeat_t_s
            )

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

    def _stream_setpoint(self, now: float, pushed: bool) -> None:
        """Send the latest setpoint and re-arm the stream's deadline (see :meth:`set_setpoint`)."""
        with self._sp_lock:
            self._send_setpoint(now)
            period = 1.0 / self.config.setpoint_hz
            self._next_sp_s = now + period * (PUSH_SLACK if pushed else 1.0)

    def _send_setpoint(self, now: float) -> None:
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
    def state(self) -> VehicleState:
        """Latest snapshot."""
        return self._state

    def traffic(self) -> dict[int, tuple[float, float, float, float]]:
        """ADSB_VEHICLE traffic heard on this link."""
        return dict(self._traffic)

    def _wait(self, what: str, pred: Any, timeout_s: float) -> None:
        if not wait_until(self.clock, pred, timeout_s, self._cond, self._halt):
            if self._halt.is_set():
                raise LinkError(f"interrupted while waiting for {what}", self.config.name)
            raise VehicleTimeout(self.config.name, what, timeout_s, self._state.describe())

    def wait_heartbeat(self, timeout_s: float) -> VehicleState:
        """Wait for the first autopilot heartbeat (vehicle time)."""
        self._wait(
            "a heartbeat from the autopilot (component 1)",
            lambda: self._state.heartbeats > 0,
            timeout_s,
        )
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
        reason = [""]

        def ok() -> bool:
            reason[0] = d.armable_reason(self._state)
            return not reason[0]

        try:
            self._wait("the vehicle to become armable", ok, timeout_s)
        except VehicleTimeout as exc:
            raise VehicleTimeout(
                self.config.name,
                f"the vehicle to become armable ({reason[0]})",
                timeout_s,
                self._state.describe(),
            ) from exc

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

    def set_setpoint(self, sp: Setpoint) -> str:
        """Replace the streamed setpoint unless the guard refuses it (then keep the old one).

        While streaming, the new setpoint is also sent at once (no wait for the next stream slot,
        so the vehicle acts on a plan without up to one period of delay) and the stream's next
        deadline moves to ``PUSH_SLACK`` periods later: a planner pushing at the stream rate is
        never preceded by a duplicate, and if it stalls the link thread re-sends the latest
        setpoint on its own.
        """
        why = self.guard.check(sp.pos_ned_m)
        if why:
            self.setpoints_refused += 1
            self.last_refusal = why
            logger.warning("%s: setpoint refused: %s", self.config.name, why)
            return why
        self._setpoint = sp
        if self._streaming and self._conn is not None:
            self._stream_setpoint(self.clock.now_s(), pushed=True)
        return ""

    @property
    def streaming(self) -> bool:
        """True while the setpoint stream runs."""
        return self._streaming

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
