"""Emulator configuration: one frozen, validated dataclass, loadable from YAML/JSON or the CLI.

Ports follow the SITL conventions of each flavour unless overridden:

* PX4: vehicle ``i`` sends from UDP ``local_port_base + i`` (default 14580 + i) to
  ``base_port + i`` (default 14540 + i) until a packet arrives; its sender is the partner for
  good (PX4's UDP partner rule). With
  ``gcs_link`` it also talks to 14550 from 18570 + i (PX4's GCS link).
* ArduPilot: instance ``i`` serves TCP ``base_port + 10 i`` (default 5760 + 10 i) and sends UDP
  to ``udp_out_base + 10 i`` (default 14550 + 10 i), as ``sim_vehicle.py`` sets it up.

Every address is loopback: the emulator refuses to bind or send anywhere else.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

from fcdapf_mav.control.params import ControlParams
from fcdapf_mav.emulator.errors import EmulatorConfigError
from fcdapf_mav.emulator.traffic import TrafficSpec
from fcdapf_mav.geo import GeoPoint
from fcdapf_mav.loopback import is_loopback
from fcdapf_mav.model.airframe import Airframe

Autopilot = Literal["px4", "ardupilot"]
ClockKind = Literal["wall", "manual"]
LocalOrigin = Literal["start", "home"]
MAX_START_M = 1.0e5
"""Largest accepted |start coordinate| (m) from ``home``."""

PX4_SITL_HOME = GeoPoint(47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (Zurich), also used for the ArduPilot flavour unless overridden."""


@dataclass(frozen=True)
class LinkSpec:
    """One MAVLink link of one vehicle (resolved from the config by ``EmulatorConfig.links``)."""

    kind: Literal["udp", "tcp_server"]
    local: tuple[str, int]
    """Address to bind (port 0: the OS picks)."""
    remote: tuple[str, int] | None = None
    """UDP: where to send until a packet arrives; None for a TCP server."""
    learn_partner: bool = True
    """UDP: the sender of the first datagram becomes the remote for good (PX4's telemetry
    partner); False keeps ``remote`` (ArduPilot's UDP output)."""
    name: str = "link"


@dataclass(frozen=True)
class EmulatorConfig:
    """Everything one emulator process needs. Units in the field docs; all times vehicle time."""

    n_vehicles: int = 1
    """Number of vehicles; vehicle ``i`` has MAVLink system id ``i + 1``, component 1."""
    autopilot: Autopilot = "px4"
    """Which autopilot's MAVLink behaviour to emulate."""
    speedup: float = 1.0
    """Vehicle time runs this many times faster than wall time (wall clock only)."""
    clock: ClockKind = "wall"
    """``wall``: free-running at ``speedup``; ``manual``: time moves only in
    ``Emulator.advance``."""
    home: GeoPoint = PX4_SITL_HOME
    """Geodetic origin of the shared local frame (the map origin); vehicle 0 starts here unless
    ``starts_ned_m`` says otherwise."""
    spacing_m: float = 2.0
    """Without ``starts_ned_m``: vehicle ``i`` starts ``i * spacing_m`` metres east of ``home``."""
    starts_ned_m: tuple[tuple[float, float, float], ...] | None = None
    """Per-vehicle start points (m NED from ``home``, down = 0: on the flat ground); each is that
    vehicle's home (RTL target, HOME_POSITION). ``(north, east)`` pairs are accepted."""
    start_yaw_rad: tuple[float, ...] | None = None
    """Per-vehicle initial heading (rad); None = 0 (north) for every vehicle."""
    local_origin: LocalOrigin = "start"
    """Origin of each vehicle's LOCAL_POSITION_NED (its EKF origin): ``start`` = its own start
    point, as separate PX4 / ArduPilot SITL instances do; ``home`` = ``home`` for every vehicle,
    so all vehicles report positions in one shared frame (the map frame)."""
    traffic: tuple[TrafficSpec, ...] = ()
    """Other aircraft in the world, published as ADSB_VEHICLE (see ``traffic.py``)."""
    traffic_hz: float = 4.0
    """ADSB_VEHICLE rate per target and link (Hz, vehicle time)."""
    traffic_range_m: float = math.inf
    """A vehicle reports a target only within this horizontal distance (m): its receiver range."""
    traffic_epoch_s: float = 0.0
    """Vehicle time at which traffic time starts (s); ``Emulator.set_traffic_epoch`` moves it."""
    refuse_arm: tuple[int, ...] = ()
    """Test hook: system ids whose (unforced) arm command is refused with the flavour's refusal
    (PX4 TEMPORARILY_REJECTED, ArduPilot FAILED), as when a pre-arm check fails at arming time
    while SYS_STATUS still reports healthy. Forced arming (param2 21196) still works."""
    refuse_arm_until_s: float = math.inf
    """With ``refuse_arm``: refuse only until this vehicle time (s), as PX4 SIH does while its
    heading estimate settles ("Preflight Fail: heading estimate not stable"); inf = always."""
    refuse_offboard: tuple[int, ...] = ()
    """Test hook: system ids that refuse to enter the setpoint mode (PX4 OFFBOARD, ArduPilot
    GUIDED) with the flavour's refusal, whatever the setpoint stream."""
    host: str = "127.0.0.1"
    """Loopback address to bind and send to."""
    base_port: int | None = None
    """PX4: first UDP port the vehicles send to (14540); ArduPilot: first TCP port (5760)."""
    local_port_base: int | None = None
    """PX4: first local UDP port (default base_port + 40, i.e. 14580); 0 lets the OS pick."""
    remote_ports: tuple[int, ...] | None = None
    """PX4: explicit per-vehicle UDP destination ports (overrides base_port)."""
    udp_out_base: int | None = 14550
    """ArduPilot: first UDP port the instances send to (14550 + 10 i); None: no UDP output."""
    gcs_link: bool = False
    """PX4: also open the GCS link (to 14550 from 18570 + i), as PX4 SITL does."""
    dt_s: float = 0.002
    """Physics and controller step (s): 500 Hz."""
    tick_s: float = 0.01
    """Scheduler tick (s): telemetry, failsafes and mode logic run at this period; a multiple
    of ``dt_s``."""
    boot_time_s: float = 2.0
    """Vehicle time until the estimator and GPS are 'ready': arming is refused before."""
    signing_key: bytes | None = None
    """32-byte MAVLink 2 signing key shared by all vehicles; None disables signing."""
    battery_efficiency: float = 0.75
    """Electrical-to-shaft efficiency: battery energy drawn = rotor energy / this."""
    battery_cell_full_v: float = 4.2
    """Cell voltage when full (V); the pack voltage falls linearly with charge."""
    battery_cell_empty_v: float = 3.5
    """Cell voltage when empty (V)."""
    params: dict[str, float] = field(default_factory=dict)
    """Parameter overrides applied to every vehicle at start (any name the vehicle lists)."""
    rates_hz: dict[str, float] = field(default_factory=dict)
    """Default telemetry rate overrides by message name (Hz; 0 disables)."""
    airframe: Airframe = field(default_factory=Airframe)
    """Physical parameters of every vehicle."""
    control_params: ControlParams = field(default_factory=ControlParams)
    """Initial controller parameters of every vehicle."""
    max_rx_per_poll: int = 64
    """Datagrams read per socket per scheduler pass: bounds the work a flood can cause."""
    max_lag_s: float = 0.5
    """If the wall clock gets ahead of the vehicle by more than this (vehicle s), the emulator
    stops catching up (counted in ``lag_resets``) instead of stalling I/O."""

    def __post_init__(self) -> None:
        _check_int("n_vehicles", self.n_vehicles, 1, 250)
        if self.autopilot not in ("px4", "ardupilot"):
            raise EmulatorConfigError("autopilot", self.autopilot, "'px4' or 'ardupilot'")
        if self.clock not in ("wall", "manual"):
            raise EmulatorConfigError("clock", self.clock, "'wall' or 'manual'")
        _check_float("speedup", self.speedup, 1e-3, 1e6)
        _check_float("spacing_m", self.spacing_m, 0.0, 1000.0)
        _check_float("dt_s", self.dt_s, 1e-4, 0.02)
        _check_float("tick_s", self.tick_s, self.dt_s, 0.1)
        ratio = self.tick_s / self.dt_s
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise EmulatorConfigError(
                "tick_s", self.tick_s, f"an integer multiple of dt_s = {self.dt_s}"
            )
        _check_float("boot_time_s", self.boot_time_s, 0.0, 600.0)
        _check_float("battery_efficiency", self.battery_efficiency, 0.05, 1.0)
        _check_float("battery_cell_empty_v", self.battery_cell_empty_v, 1.0, 5.0)
        _check_float(
            "battery_cell_full_v", self.battery_cell_full_v, self.battery_cell_empty_v, 5.0
        )
        _check_float("max_lag_s", self.max_lag_s, 0.01, 60.0)
        _check_int("max_rx_per_poll", self.max_rx_per_poll, 1, 100000)
        if not isinstance(self.home, GeoPoint):
            raise EmulatorConfigError("home", self.home, "a GeoPoint(lat_deg, lon_deg, alt_m)")
        if not is_loopback(self.host):
            raise EmulatorConfigError("host", self.host, "a loopback address (127.0.0.0/8, ::1)")
        for name in ("base_port", "local_port_base", "udp_out_base"):
            value = getattr(self, name)
            if value is not None:
                _check_int(name, value, 0, 65535)
        if self.remote_ports is not None:
            if len(self.remote_ports) != self.n_vehicles:
                raise EmulatorConfigError(
                    "remote_ports", self.remote_ports, f"{self.n_vehicles} ports, one per vehicle"
                )
            for p in self.remote_ports:
                _check_int("remote_ports[]", p, 1, 65535)
        if self.signing_key is not None and (
            not isinstance(self.signing_key, bytes) or len(self.signing_key) != 32
        ):
            raise EmulatorConfigError("signing_key", self.signing_key, "32 bytes (64 hex digits)")
        for name, value in self.rates_hz.items():
            _check_float(f"rates_hz[{name}]", value, 0.0, 1000.0)
        for name, value in self.params.items():
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise EmulatorConfigError(f"params[{name}]", value, "a finite number")
        self._check_starts()
        if self.local_origin not in ("start", "home"):
            raise EmulatorConfigError("local_origin", self.local_origin, "'start' or 'home'")
        for k, t in enumerate(self.traffic):
            if not isinstance(t, TrafficSpec):
                raise EmulatorConfigError(f"traffic[{k}]", t, "a TrafficSpec")
        icaos = [t.icao for t in self.traffic]
        if len(set(icaos)) != len(icaos):
            raise EmulatorConfigError("traffic[].icao", icaos, "distinct ICAO addresses")
        _check_float("traffic_hz", self.traffic_hz, 0.01, 100.0)
        rng = self.traffic_range_m
        if isinstance(rng, bool) or not (isinstance(rng, (int, float)) and rng > 0):
            raise EmulatorConfigError("traffic_range_m", self.traffic_range_m, "a number > 0")
        _check_float("traffic_epoch_s", self.traffic_epoch_s, 0.0, 1e9)
        until = self.refuse_arm_until_s
        if isinstance(until, bool) or not (isinstance(until, (int, float)) and until >= 0):
            raise EmulatorConfigError("refuse_arm_until_s", until, "a vehicle time >= 0 s (or inf)")
        for name in ("refuse_arm", "refuse_offboard"):
            for sysid in getattr(self, name):
                _check_int(f"{name}[]", sysid, 1, self.n_vehicles)

    def _check_starts(self) -> None:
        if self.starts_ned_m is not None:
            if len(self.starts_ned_m) != self.n_vehicles:
                raise EmulatorConfigError(
                    "starts_ned_m", self.starts_ned_m, f"{self.n_vehicles} points, one per vehicle"
                )
            starts = []
            for k, p in enumerate(self.starts_ned_m):
                try:
                    vals = tuple(float(c) for c in p)
                except (TypeError, ValueError):
                    vals = ()
                if len(vals) == 2:
                    vals = (*vals, 0.0)
                if len(vals) != 3 or not all(math.isfinite(c) for c in vals):
                    raise EmulatorConfigError(
                        f"starts_ned_m[{k}]", p, "(north_m, east_m[, down_m]) finite numbers"
                    )
                if abs(vals[0]) > MAX_START_M or abs(vals[1]) > MAX_START_M:
                    raise EmulatorConfigError(
                        f"starts_ned_m[{k}]", p, f"|north|, |east| <= {MAX_START_M:g} m"
                    )
                if vals[2] != 0.0:
                    raise EmulatorConfigError(
                        f"starts_ned_m[{k}]", p, "down_m = 0 (vehicles start on the flat ground)"
                    )
                starts.append(vals)
            object.__setattr__(self, "starts_ned_m", tuple(starts))
        if self.start_yaw_rad is not None:
            if len(self.start_yaw_rad) != self.n_vehicles:
                raise EmulatorConfigError(
                    "start_yaw_rad", self.start_yaw_rad, f"{self.n_vehicles} headings (rad)"
                )
            for k, y in enumerate(self.start_yaw_rad):
                _check_float(f"start_yaw_rad[{k}]", y, -1e3, 1e3)
            object.__setattr__(self, "start_yaw_rad", tuple(float(y) for y in self.start_yaw_rad))

    def start_ned_m(self, i: int) -> tuple[float, float, float]:
        """Start point of vehicle ``i`` (m NED from ``home``)."""
        if self.starts_ned_m is not None:
            return self.starts_ned_m[i]
        return (0.0, i * self.spacing_m, 0.0)

    def start_yaw(self, i: int) -> float:
        """Initial heading of vehicle ``i`` (rad)."""
        return 0.0 if self.start_yaw_rad is None else self.start_yaw_rad[i]

    # --- derived ----------------------------------------------------------------------------------
    @property
    def steps_per_tick(self) -> int:
        """Physics steps per scheduler tick."""
        return round(self.tick_s / self.dt_s)

    def links(self, i: int) -> list[LinkSpec]:
        """The links of vehicle ``i`` (0-based), ports resolved."""
        h = self.host
        if self.autopilot == "px4":
            base = 14540 if self.base_port is None else self.base_port
            remote = self.remote_ports[i] if self.remote_ports is not None else base + i
            local_base = base + 40 if self.local_port_base is None else self.local_port_base
            local = 0 if local_base == 0 else local_base + i
            out = [LinkSpec("udp", (h, local), (h, remote), True, "offboard")]
            if self.gcs_link:
                out.append(LinkSpec("udp", (h, 18570 + i), (h, 14550), True, "gcs"))
            return out
        base = 5760 if self.base_port is None else self.base_port
        tcp_port = 0 if base == 0 else base + 10 * i
        out = [LinkSpec("tcp_server", (h, tcp_port), None, False, "serial0")]
        if self.udp_out_base is not None:
            out.append(LinkSpec("udp", (h, 0), (h, self.udp_out_base + 10 * i), False, "udp_out"))
        return out

    # --- construction -----------------------------------------------------------------------------
    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str = "config") -> EmulatorConfig:
        """Build from a plain mapping (a parsed config file); unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise EmulatorConfigError(f"{where} key(s)", unknown, f"some of {sorted(known)}")
        kwargs = dict(data)
        if "home" in kwargs and not isinstance(kwargs["home"], GeoPoint):
            kwargs["home"] = parse_home(kwargs["home"])
        if isinstance(kwargs.get("signing_key"), str):
            kwargs["signing_key"] = parse_key(kwargs["signing_key"])
        for key in ("remote_ports", "start_yaw_rad", "refuse_arm", "refuse_offboard"):
            if isinstance(kwargs.get(key), list):
                kwargs[key] = tuple(kwargs[key])
        if isinstance(kwargs.get("starts_ned_m"), list):
            kwargs["starts_ned_m"] = tuple(
                tuple(p) if isinstance(p, list) else p for p in kwargs["starts_ned_m"]
            )
        if isinstance(kwargs.get("traffic"), list):
            kwargs["traffic"] = tuple(
                TrafficSpec.from_mapping(t, f"{where}.traffic[{k}]") if isinstance(t, dict) else t
                for k, t in enumerate(kwargs["traffic"])
            )
        if isinstance(kwargs.get("airframe"), dict):
            kwargs["airframe"] = Airframe.from_mapping(kwargs["airframe"], f"{where}.airframe")
        if isinstance(kwargs.get("control_params"), dict):
            kwargs["control_params"] = ControlParams(**kwargs["control_params"])
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise EmulatorConfigError(where, data, str(exc)) from exc

    @classmethod
    def load(cls, path: str | Path) -> EmulatorConfig:
        """Read a YAML (``.yaml``/``.yml``) or JSON config file."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise EmulatorConfigError("config file", str(p), f"a readable file ({exc})") from exc
        if p.suffix.lower() in (".yaml", ".yml"):
            import yaml

            try:
                data = yaml.safe_load(text) or {}
            except yaml.YAMLError as exc:
                raise EmulatorConfigError("config file", str(p), f"valid YAML ({exc})") from exc
        else:
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise EmulatorConfigError("config file", str(p), f"valid JSON ({exc})") from exc
        if not isinstance(data, dict):
            raise EmulatorConfigError("config file", str(p), "a mapping at the top level")
        return cls.from_mapping(data, where=str(p))

    def with_changes(self, **changes: Any) -> EmulatorConfig:
        """A validated copy with ``changes``."""
        return replace(self, **changes)


def parse_home(value: Any) -> GeoPoint:
    """A home from ``"LAT,LON,ALT"`` or a 3-sequence / mapping; ``EmulatorConfigError`` if bad."""
    try:
        if isinstance(value, str):
            parts = [float(v) for v in value.split(",")]
        elif isinstance(value, dict):
            parts = [float(value["lat_deg"]), float(value["lon_deg"]), float(value["alt_m"])]
        else:
            parts = [float(v) for v in value]
        if len(parts) != 3:
            raise ValueError("need three numbers")
        return GeoPoint(*parts)
    except (ValueError, TypeError, KeyError) as exc:
        raise EmulatorConfigError(
            "home", value, f"LAT,LON,ALT in degrees and metres AMSL ({exc})"
        ) from exc


def parse_key(value: str) -> bytes:
    """A 32-byte signing key from 64 hex digits."""
    try:
        key = bytes.fromhex(value)
    except ValueError as exc:
        raise EmulatorConfigError("signing_key", value, "64 hex digits") from exc
    if len(key) != 32:
        raise EmulatorConfigError("signing_key", value, "64 hex digits (32 bytes)")
    return key


def _check_int(name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise EmulatorConfigError(name, value, f"an integer in [{lo}, {hi}]")


def _check_float(name: str, value: Any, lo: float, hi: float) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or not lo <= value <= hi
    ):
        raise EmulatorConfigError(name, value, f"a number in [{lo:g}, {hi:g}]")


__all__ = [
    "PX4_SITL_HOME",
    "EmulatorConfig",
    "LinkSpec",
    "is_loopback",
    "parse_home",
    "parse_key",
]
