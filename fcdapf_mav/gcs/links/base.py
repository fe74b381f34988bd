"""The :class:`VehicleLink` contract shared by the pymavlink and MAVSDK backends."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from fcdapf_mav.gcs.clock import Clock
from fcdapf_mav.gcs.safety import SetpointGuard
from fcdapf_mav.gcs.signing import Signing
from fcdapf_mav.gcs.telemetry import VehicleState
from fcdapf_mav.logs.tlog import TlogWriter

DEFAULT_TELEMETRY_HZ = {
    "ATTITUDE": 20.0,
    "HIGHRES_IMU": 0.0,
    "ATTITUDE_QUATERNION": 0.0,
    "GLOBAL_POSITION_INT": 10.0,
    "ODOMETRY": 0.0,
    "LOCAL_POSITION_NED": 50.0,
    "SYS_STATUS": 2.0,
    "EXTENDED_SYS_STATE": 5.0,
    "GPS_RAW_INT": 2.0,
    "BATTERY_STATUS": 1.0,
    "ALTITUDE": 0.0,
    "VFR_HUD": 0.0,
}
"""Telemetry the ground station asks for with SET_MESSAGE_INTERVAL, in this order (Hz; 0 = stop
the stream). Position at 50 Hz so the 20 Hz planner never sees one older than 20 ms. PX4's
onboard link streams about 410 messages per second of vehicle time, half of them ATTITUDE
(100 Hz), HIGHRES_IMU, ATTITUDE_QUATERNION (50 Hz each), GLOBAL_POSITION_INT (50 Hz) and
ODOMETRY (30 Hz), which the ground station reads slower or not at all: those go first, which
brings the link to about 150 messages per second. Three PX4 vehicles at speed factor 5 otherwise
send 6000 a second, and the ground station's receive threads, sharing two cores with the
simulators, fall behind and lose acknowledgements. The rates are per MAVLink link (PX4 instance,
ArduPilot serial port): the vehicle's other links keep theirs."""


@dataclass(frozen=True)
class Setpoint:
    """A position setpoint in the map frame: NED (m), optional velocity feed-forward (m/s), yaw.

    Sent as SET_POSITION_TARGET_LOCAL_NED, frame LOCAL_NED, after subtracting the vehicle's
    local-frame offset. ``yaw_rad`` NaN = keep yaw.
    """

    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray | None = None
    yaw_rad: float = math.nan


@dataclass(frozen=True)
class LinkConfig:
    """How to reach one vehicle and how to talk to it (times in vehicle seconds)."""

    name: str
    connection: str
    """pymavlink form: ``udpin:H:P``, ``udpout:H:P``, ``tcp:H:P``, ``/dev/X[,baud]``."""
    sysid: int | None = None
    """Expected MAVLink system id (None = the first autopilot heard)."""
    dialect: str = "auto"
    """'auto' (from the heartbeat), 'px4' or 'ardupilot'."""
    gcs_sysid: int = 255
    gcs_compid: int = mavlink2.MAV_COMP_ID_MISSIONPLANNER
    heartbeat_hz: float = 1.0
    setpoint_hz: float = 20.0
    link_loss_s: float = 3.0
    command_timeout_s: float = 1.0
    command_retries: int = 5
    telemetry_hz: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_TELEMETRY_HZ))
    frame_offset_ne_m: tuple[float, float] = (0.0, 0.0)
    """Map-frame position of the vehicle's local-frame origin (m)."""
    signing: Signing | None = None
    """MAVLink 2 signing of this link (None = unsigned)."""
    stream_fallback: bool = True
    """Ask with REQUEST_DATA_STREAM for messages SET_MESSAGE_INTERVAL could not set (ArduPilot
    before 4.0 and other older autopilots)."""


class VehicleLink(Protocol):
    """One vehicle. Constructors open nothing; :meth:`start` does. Every wait is vehicle time.

    Thread model: the backend owns its connection and a thread (pymavlink) or task (MAVSDK);
    :meth:`state` and :meth:`set_setpoint` are safe from any thread; the blocking sequence
    methods (``wait_*``, ``arm``, ``takeoff``, ...) are called by one caller per link.
    """

    config: LinkConfig

    clock: Clock
    """This vehicle's time (its link's schedule, waits and link-loss check)."""

    def open(self) -> None:
        """Bind or connect the transport; send nothing (idempotent)."""

    def start(self) -> None:
        """Open the connection (if :meth:`open` was not called), start heartbeats and
        reception."""

    def stop(self) -> None:
        """Stop streaming and reception, close the connection; idempotent."""

    def state(self) -> VehicleState:
        """Latest snapshot (thread-safe)."""

    def wait_heartbeat(self, timeout_s: float) -> VehicleState:
        """Wait for the vehicle's first heartbeat; fixes sysid and dialect."""

    def wait_armable(self, timeout_s: float) -> None:
        """Wait until the vehicle reports it can arm (position, GPS, pre-arm, EKF)."""

    def request_telemetry(self) -> None:
        """Ask for the telemetry the ground station needs at its rates."""

    def arm(self) -> None:
        """Arm; raises CommandRefused with the vehicle's MAV_RESULT on refusal."""

    def takeoff(self, alt_m: float, timeout_s: float) -> None:
        """Climb to ``alt_m`` above home and wait until there."""

    def start_offboard(self, hold_ned_m: np.ndarray, timeout_s: float) -> None:
        """Stream ``hold_ned_m`` setpoints, then enter OFFBOARD / GUIDED and verify the mode."""

    def set_setpoint(self, sp: Setpoint) -> str:
        """Replace the streamed setpoint; returns '' or why it was refused (kept the old one)."""

    def hold(self) -> None:
        """Stop following setpoints and hover (PX4 Hold / ArduPilot BRAKE)."""

    def land(self, timeout_s: float) -> None:
        """Land and wait until landed and disarmed."""

    def land_now(self) -> None:
        """Send one land command without waiting for anything (last-resort failsafe)."""

    def disarm(self) -> None:
        """Disarm (refused by the vehicle while flying)."""

    def send_text(self, text: str) -> None:
        """Send a STATUSTEXT to the vehicle (run markers for the log)."""

    def traffic(self) -> dict[int, tuple[float, float, float, float]]:
        """Other traffic heard (ADSB_VEHICLE): ICAO -> (t_s, lat deg, lon deg, alt m AMSL)."""


LinkFactory = Callable[[LinkConfig, Clock, TlogWriter | None, SetpointGuard], VehicleLink]
BACKENDS: dict[str, str] = {
    "pymavlink": "fcdapf_mav.gcs.links.pymavlink_link:PymavlinkLink",
    "mavsdk": "fcdapf_mav.gcs.links.mavsdk_link:MavsdkLink",
}
"""Backend name -> ``module:class``, imported only when used."""


def make_link(
    backend: str, cfg: LinkConfig, clock: Clock, tlog: TlogWriter | None, guard: SetpointGuard
) -> VehicleLink:
    """Instantiate the backend named in the mission (opens nothing)."""
    import importlib

    try:
        target = BACKENDS[backend]
    except KeyError:
        raise ValueError(
            f"unknown link backend {backend!r}; expected one of {sorted(BACKENDS)}"
        ) from None
    mod, cls = target.split(":")
    return getattr(importlib.import_module(mod), cls)(cfg, clock, tlog, guard)
