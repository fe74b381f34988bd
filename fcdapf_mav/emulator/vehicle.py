"""One emulated vehicle: its MAVLink state machine on top of its row of the emulator's ``Fleet``.

What both autopilots do alike lives here: target filtering, signing, commands and their acks,
arming rules, parameters, telemetry, timesync, the minimal mission protocol. Where PX4 and
ArduPilot differ the vehicle asks its ``Flavour`` (px4.py, ardupilot.py).

The scheduler (emulator.py) owns time and calls, per tick: ``pre_step(t)`` of every vehicle
(mode logic, failsafes), one ``Fleet.step`` for all of them (physics, :mod:`.fleet_slot`), then
``post_step(t)`` of every vehicle (telemetry). Incoming frames are handled as soon
as they are read, at the current vehicle time, so acks never wait for a tick.

The endpoint's two halves live beside it: what each received message does (:mod:`.inbound`) and
the framing and one-off messages it sends (:mod:`.outbound`, the vehicle's base class).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fcdapf_mav.control.api import Behaviour
from fcdapf_mav.control.errors import BehaviourError, NonFiniteStateError, SetpointError
from fcdapf_mav.emulator import telemetry as tm
from fcdapf_mav.emulator.codec import Frame, SigningState
from fcdapf_mav.emulator.config import EmulatorConfig
from fcdapf_mav.emulator.errors import EmulatorConfigError
from fcdapf_mav.emulator.flavour import MAV_RESULT_ACCEPTED, Flavour
from fcdapf_mav.emulator.fleet_slot import FleetSlot
from fcdapf_mav.emulator.inbound import handle_frame
from fcdapf_mav.emulator.link import Link
from fcdapf_mav.emulator.modes import FlightMode, ModeKind
from fcdapf_mav.emulator.outbound import Outbound
from fcdapf_mav.emulator.params import ParamSetError, ParamTable
from fcdapf_mav.emulator.setpoints import Setpoint
from fcdapf_mav.emulator.snapshot import PARTS
from fcdapf_mav.geo import GeoPoint, ned_to_geodetic
from fcdapf_mav.state import PSI, X

if TYPE_CHECKING:
    from fcdapf_mav.control.fleet import Fleet
    from fcdapf_mav.emulator.wire_kernel import KinematicWire

log = logging.getLogger(__name__)

COMP_ID = 1
MAV_TYPE_QUADROTOR = 2

PARAMS_PER_TICK = 20
"""PARAM_VALUEs of a PARAM_REQUEST_LIST sent per scheduler tick (keeps the tick bounded)."""


@dataclass(slots=True)
class VehicleCounters:
    """Per-vehicle message accounting (cumulative)."""

    rx_frames: int = 0
    rx_not_for_us: int = 0
    rx_unhandled: int = 0
    rx_malformed: int = 0
    rx_signing_rejected: int = 0
    commands: int = 0
    commands_unsupported: int = 0
    setpoints: int = 0
    setpoints_rejected: int = 0
    setpoints_ignored: int = 0
    params_rejected: int = 0
    failsafes: int = 0
    physics_errors: int = 0
    tx_frames: int = 0


class EmulatedVehicle(Outbound):
    """A MAVLink autopilot around one simulated quadrotor."""

    def __init__(
        self,
        index: int,
        config: EmulatorConfig,
        flavour: Flavour,
        links: list[Link],
        start_unix_s: float,
        fleet: Fleet,
        wire: KinematicWire,
    ) -> None:
        self.index = index
        self.sysid = index + 1
        self.compid = COMP_ID
        self.cfg = config
        self.flavour = flavour
        self.links = links
        self.start_unix_s = start_unix_s
        start = config.start_ned_m(index)
        lat, lon, alt = ned_to_geodetic(*start, config.home)
        self.home = GeoPoint(lat, lon, alt)
        """This vehicle's home: its start point (RTL target, HOME_POSITION)."""
        shared = config.local_origin == "home"
        self.origin = config.home if shared else self.home
        """Origin of this vehicle's local frame (its EKF origin): LOCAL_POSITION_NED is relative
        to it."""
        self.home_local_ned_m = start if shared else (0.0, 0.0, 0.0)
        """Home in the local frame (m NED)."""
        self.fleet = FleetSlot(fleet, index)
        """This vehicle's row of the emulator's shared fleet (stepped by the emulator)."""
        self.fleet.reset(0, self.home_local_ned_m, config.start_yaw(index))
        overrides = {**flavour.param_defaults, **config.params}
        specs = flavour.param_specs(self.sysid)
        known = {s.name for s in specs} | set(self.fleet.param_names())
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise EmulatorConfigError("params", unknown, f"names among {sorted(known)}")
        try:
            self.params = ParamTable(
                specs,
                self.fleet.param_names(),
                self.fleet.get_param,
                self.fleet.set_param,
                flavour.bytewise_params,
                overrides,
            )
        except ParamSetError as exc:
            raise EmulatorConfigError(f"params[{exc.name}]", exc.value, exc.expected) from exc
        self.wire = wire
        """The emulator's compiled kinematic telemetry (this vehicle's constants, its links'
        schedules and sequence numbers)."""
        wire.add_vehicle(
            index,
            self.origin,
            start_unix_s,
            self.home.alt_m,
            config.boot_time_s,
            flavour.local_position_before_ready,
            4.0 * config.airframe.omega_max**2,  # all four rotors at full speed: throttle 100 %
        )
        self.counters = VehicleCounters()
        self._wire_rows: list[int] = []
        self.streams: dict[int, tm.StreamTable] = {}
        self._status_due_s = -math.inf
        """No status stream of any link nor queued parameter is due before this (vehicle s):
        most ticks :meth:`post_step` has nothing to do."""
        for link in links:
            row = wire.add_link(link, index, self.sysid, self.compid, self.counters)
            self._wire_rows.append(row)
            self.streams[id(link)] = tm.StreamTable(
                flavour.name,
                dict(config.rates_hz),
                wire.interval[row],
                wire.next_due[row],
                on_change=self._rates_changed,
            )
        self.signing: SigningState | None = None
        if config.signing_key is not None:
            self.set_signing(SigningState(config.signing_key, flavour.allow_unsigned))
        self.t_s = 0.0
        self.mode: FlightMode = flavour.boot_mode
        self.failsafe = False
        self.setpoint: Setpoint | None = None
        self.setpoint_t = -math.inf
        self.setpoint_frame = 1
        self.target_stopped = False
        """ArduPilot: the velocity target timed out and was replaced by a stop."""
        self.takeoff_alt_m = math.nan
        self.arm_t = -math.inf
        self.has_flown = False
        self.landed_since: float | None = None
        self.gcs_heartbeat_t: float | None = None
        self.gcs_lost = False
        self._param_queue: deque[tuple[Link, int]] = deque()
        self._snap = tm.Snapshot()
        self._snap_t = -1.0
        self._snap_parts: set[str] = set()
        """The parts of ``_snap`` filled at ``_snap_t``."""

    def set_signing(self, state: SigningState | None) -> None:
        """Install (or, with None, remove) the signing state; while it is on, only a verified
        sender can become a UDP link's telemetry partner."""
        self.signing = state
        for row in self._wire_rows:
            self.wire.set_signing(row, state)
        for link in self.links:
            if hasattr(link, "partner_needs_signature"):
                link.partner_needs_signature = state is not None

    # --- state views ----------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        """Whether the motors are armed."""
        return bool(self.fleet.armed[0])

    @property
    def landed(self) -> bool:
        """The controller's landed detector."""
        return bool(self.fleet.landed[0])

    @property
    def behaviour(self) -> Behaviour:
        """The controller behaviour running now."""
        return Behaviour(int(self.fleet.behaviour[0]))

    @property
    def behaviour_done(self) -> bool:
        """TAKEOFF at altitude, LAND/RTL landed."""
        return bool(self.fleet.behaviour_done[0])

    @property
    def position_valid(self) -> bool:
        """The 'estimator' has converged (after ``boot_time_s``)."""
        return self.t_s >= self.cfg.boot_time_s

    def pos_ned(self) -> tuple[float, float, float]:
        """Local NED position (m) relative to this vehicle's local origin."""
        x = self.fleet.state[0]
        return float(x[X]), float(x[X + 1]), float(x[X + 2])

    def shared_ne_m(self) -> tuple[float, float]:
        """Horizontal position (m) in the shared frame about ``config.home`` (traffic range)."""
        x = self.fleet.state[0]
        if self.cfg.local_origin == "home":
            return float(x[X]), float(x[X + 1])
        n0, e0, _ = self.cfg.start_ned_m(self.index)
        return n0 + float(x[X]), e0 + float(x[X + 1])

    def heading_rad(self) -> float:
        """Yaw (rad)."""
        return float(self.fleet.state[0, PSI])

    def height_m(self) -> float:
        """Height above home (m): flat ground, so above the local origin too."""
        return -float(self.fleet.state[0, X + 2])

    # --- controller actions ---------------------------------------------------------------------
    def set_behaviour(self, behaviour: Behaviour, **kwargs: float) -> None:
        """Start a controller behaviour; a refused request is logged, never raised."""
        try:
            self.fleet.set_behaviour(0, behaviour, **kwargs)
        except BehaviourError as exc:
            log.warning("vehicle %d: %s", self.sysid, exc)

    def start_kind(self, kind: ModeKind) -> None:
        """Run the controller behaviour of a mode kind (called on mode entry and on arming)."""
        armed, in_air = self.armed, not self.landed
        if not armed:
            return
        if kind == ModeKind.TAKEOFF:
            alt = self.takeoff_alt_m
            if not math.isfinite(alt):
                alt = self.params.get("MIS_TAKEOFF_ALT")
            self.set_behaviour(Behaviour.TAKEOFF, alt_m=max(0.1, alt))
        elif kind == ModeKind.SETPOINT:
            if self.setpoint is not None:
                self.set_behaviour(Behaviour.SETPOINT)
            elif in_air:
                self.set_behaviour(Behaviour.HOLD)
        elif not in_air:
            self.set_behaviour(Behaviour.IDLE)
        elif kind == ModeKind.HOLD:
            self.set_behaviour(Behaviour.HOLD)
        elif kind == ModeKind.LAND:
            self.set_behaviour(Behaviour.LAND)
        elif kind == ModeKind.RTL:
            self.set_behaviour(Behaviour.RTL)

    def apply_setpoint(self, sp: Setpoint, frame: int) -> bool:
        """Record ``sp`` (proof of life) and hand it to the controller; False if it refused."""
        try:
            self.fleet.set_setpoint(
                0,
                sp.flags,
                None if sp.pos_ned is None else np.asarray(sp.pos_ned),
                None if sp.vel_ned is None else np.asarray(sp.vel_ned),
                None if sp.acc_ned is None else np.asarray(sp.acc_ned),
                sp.yaw_rad,
                sp.yaw_rate_rad_s,
            )
        except SetpointError as exc:
            log.debug("vehicle %d: setpoint refused: %s", self.sysid, exc)
            self.counters.setpoints_rejected += 1
            return False
        self.setpoint = sp
        self.setpoint_t = self.t_s
        self.setpoint_frame = frame
        self.target_stopped = False
        self.counters.setpoints += 1
        return True

    def enter_mode(self, mode: FlightMode, failsafe: bool = False) -> None:
        """Switch to ``mode`` (already checked) and start its behaviour."""
        if mode != self.mode:
            log.info("vehicle %d: mode %s -> %s", self.sysid, self.mode.name, mode.name)
        self.mode = mode
        self.failsafe = failsafe
        self.flavour.on_mode_entered(self, mode)

    def request_mode(self, mode: FlightMode | None) -> int:
        """A client's mode request: the COMMAND_ACK result (the flavour decides)."""
        if (
            mode is not None
            and mode.kind == ModeKind.SETPOINT
            and self.sysid in self.cfg.refuse_offboard
        ):
            log.info("vehicle %d: %s refused (config refuse_offboard)", self.sysid, mode.name)
            return self.flavour.refuse_result
        result, switch = self.flavour.mode_request(self, mode)
        if switch and mode is not None:
            self.enter_mode(mode)
        return result

    def arm(self, force: bool = False) -> int:
        """Arm if the checks pass (``force`` skips them): the COMMAND_ACK result."""
        if self.armed:
            return MAV_RESULT_ACCEPTED
        refused = not force and (
            not self.position_valid
            or not self.flavour.can_arm(self)
            or (self.sysid in self.cfg.refuse_arm and self.t_s < self.cfg.refuse_arm_until_s)
        )
        if refused:
            log.info("vehicle %d: arming refused in %s", self.sysid, self.mode.name)
            text = self.flavour.arm_refusal_text(self)
            if text is not None:
                self.notice(text)
            return self.flavour.refuse_result
        self.fleet.arm(0)
        self.arm_t = self.t_s
        self.has_flown = False
        self.landed_since = None
        self.gcs_lost = False
        log.info("vehicle %d: armed in %s", self.sysid, self.mode.name)
        self.flavour.on_mode_entered(self, self.mode)
        return MAV_RESULT_ACCEPTED

    def disarm(self, force: bool = False, reason: str = "command") -> int:
        """Disarm (refused in the air unless ``force``): the COMMAND_ACK result."""
        if not self.armed:
            return MAV_RESULT_ACCEPTED
        if not force and not self.landed:
            return self.flavour.refuse_result
        self.fleet.disarm(0)
        self.failsafe = False
        self.landed_since = None
        log.info("vehicle %d: disarmed (%s)", self.sysid, reason)
        return MAV_RESULT_ACCEPTED

    def failsafe_action(self, kind: ModeKind | None, what: str) -> None:
        """Enter a failsafe: switch to the mode of ``kind``, or disarm when ``kind`` is None."""
        self.counters.failsafes += 1
        log.warning("vehicle %d: failsafe (%s)", self.sysid, what)
        if kind is None:
            self.disarm(force=True, reason=what)
            return
        self.enter_mode(self.flavour.mode_for(kind), failsafe=True)

    def offboard_signal_ok(self) -> bool:
        """A setpoint arrived within COM_OF_LOSS_T (PX4's offboard availability check)."""
        return self.setpoint is not None and (
            self.t_s - self.setpoint_t <= self.params.get("COM_OF_LOSS_T")
        )

    # --- scheduler hooks ------------------------------------------------------------------------
    def pre_step(self, t_s: float) -> None:
        """Mode logic and failsafes at tick start ``t_s``."""
        self.t_s = t_s
        if self.armed:
            if self.landed:
                if self.landed_since is None:
                    self.landed_since = t_s
            else:
                self.landed_since = None
                self.has_flown = True
        self.flavour.tick(self, t_s)

    def physics_failed(self, exc: NonFiniteStateError) -> None:
        """The shared fleet's step found this vehicle's state non-finite: counted, not raised
        (the kernel leaves it where it was and steps the others)."""
        self.counters.physics_errors += 1
        if self.counters.physics_errors == 1:
            log.error("vehicle %d: %s", self.sysid, exc)

    def post_step(self, t_s: float) -> None:
        """Send what is due at ``t_s``: queued parameters and the status streams (the emulator
        sends every vehicle's kinematic streams after this, in one compiled call)."""
        self.t_s = t_s
        if t_s + 1e-9 < self._status_due_s:
            return
        for _ in range(min(PARAMS_PER_TICK, len(self._param_queue))):
            link, idx = self._param_queue.popleft()
            self.send_param(link, self.params.names[idx])
        next_s = -math.inf if self._param_queue else math.inf
        for link in self.links:
            table = self.streams[id(link)]
            for s in table.due(t_s):
                values = s.defn.encode(self.snapshot(s.defn.reads))
                if values is not None:
                    self._emit(link, s.packer, values)
            next_s = min(next_s, table.next_due_s)
        self._status_due_s = next_s

    def _rates_changed(self) -> None:
        self._status_due_s = -math.inf  # look again on the next tick

    # --- telemetry ------------------------------------------------------------------------------
    def snapshot(self, parts: tuple[str, ...] = tm.SNAPSHOT_PARTS) -> tm.Snapshot:
        """This vehicle now, in MAVLink units: at least ``parts`` of it (``SNAPSHOT_PARTS``, in
        that order), each filled at most once per vehicle time."""
        if self._snap_t != self.t_s:
            self._snap_t = self.t_s
            self._snap_parts.clear()
        filled = self._snap_parts
        for part in parts:
            if part not in filled:
                PARTS[part](self, self._snap)
                filled.add(part)
        return self._snap

    def dropped_total(self) -> int:
        """Frames this vehicle threw away: link-level parse drops plus its own rejections."""
        c = self.counters
        links = sum(link.parse.total_dropped() for link in self.links)
        return links + c.rx_malformed + c.rx_signing_rejected

    # --- parameters ----------------------------------------------------------------------------
    def queue_param_list(self, link: Link) -> None:
        """Queue every PARAM_VALUE for ``link`` (PARAM_REQUEST_LIST; a repeated request restarts
        that link's list), sent ``PARAMS_PER_TICK`` a tick by :meth:`post_step`."""
        self._param_queue = deque(item for item in self._param_queue if item[0] is not link)
        self._param_queue.extend((link, i) for i in range(len(self.params)))
        self._status_due_s = -math.inf

    # --- receiving ------------------------------------------------------------------------------
    def handle(self, frame: Frame, link: Link) -> None:
        """Process one CRC-valid frame read on ``link`` (never raises on hostile content): see
        :mod:`.inbound`."""
        handle_frame(self, frame, link)


__all__ = ["COMP_ID", "EmulatedVehicle", "VehicleCounters"]
