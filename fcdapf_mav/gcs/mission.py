"""The ground-station mission file: the planner's scenario plus everything about flying it.

A mission is a YAML mapping (see ``docs/mission-format.md`` and
``missions/schema/mission.schema.json``)::

    name: v_formation_exp1
    scenario: exp1_static.yaml     # the planner's scenario (file, relative to this one, or inline)
    autopilot: auto                # auto | px4 | ardupilot  (auto = from the heartbeat)
    vehicles:                      # how to reach each scenario vehicle, matched by name
      - {name: green, sysid: 3, connection: udpin:127.0.0.1:14542, link: pymavlink}
    flight: {at_end: land, hold_s: 5}
    rates: {setpoint_hz: 20, plan_hz: 20, heartbeat_hz: 1, status_hz: 2}
    tolerances: {formation_m: 1.0}  # default: the scenario's metrics
    timeouts: {heartbeat_s: 10, armable_s: 60, ...}
    failsafe: {link_loss: land, refusal: land, planner_error: hold, interrupt: land}
    gcs: {sysid: 255, compid: 190}
    home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488}   # map origin, optional
    emulator: {autopilot: px4}
    log: {dir: runs}

Map, obstacles (static and moving), formation, algorithm, constants, fuzzy settings and flight
altitude belong to the scenario and are validated by ``fcdapf_mav.planner.scenario``: this module
does not repeat that logic; it re-raises the planner's ``ScenarioError`` as :class:`MissionError`
with the key path inside this file. Everything is validated before any socket is opened.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fcdapf_mav.gcs.links.base import BACKENDS, DEFAULT_TELEMETRY_HZ, LinkConfig


class MissionError(ValueError):
    """A mission file is invalid: ``key_path``, the bad ``value`` and what was ``expected``."""

    def __init__(self, key_path: str, value: Any, expected: str, source: str = "<mission>") -> None:
        self.key_path = key_path
        self.value = value
        self.expected = expected
        self.source = source
        text = repr(value)
        if len(text) > 100:
            text = text[:97] + "..."
        super().__init__(f"{source}: {key_path} = {text}: expected {expected}")


_MISSING = object()

# --------------------------------------------------------------------------- connection strings
_HOST = r"(?:\d{1,3}(?:\.\d{1,3}){3}|localhost|[A-Za-z0-9][A-Za-z0-9.-]*)"
_NET_RE = re.compile(rf"^(udpin|udpout|udp|tcp|tcpin):({_HOST}):(\d{{1,5}})$")
_SERIAL_RE = re.compile(r"^(/dev/[^,\s]+|COM\d+)(?:,(\d+))?$")
STANDARD_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1500000)


@dataclass(frozen=True)
class Connection:
    """A parsed pymavlink connection string."""

    kind: str
    """udpin, udpout, tcp, tcpin or serial."""
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 57600

    @property
    def pymavlink(self) -> str:
        """The string for ``mavutil.mavlink_connection``."""
        if self.kind == "serial":
            return f"{self.device},{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"

    @property
    def mavsdk(self) -> str:
        """The same endpoint as a MAVSDK connection URL."""
        if self.kind == "serial":
            return f"serial://{self.device}:{self.baud}"
        scheme = {"udpin": "udpin", "udpout": "udpout", "tcp": "tcpout", "tcpin": "tcpin"}
        return f"{scheme[self.kind]}://{self.host}:{self.port}"


def parse_connection(
    text: str, key_path: str = "connection", source: str = "<mission>"
) -> Connection:
    """Parse ``udpin:H:P``, ``udpout:H:P``, ``tcp:H:P``, ``tcpin:H:P`` or ``/dev/X[,baud]``."""
    expected = (
        "a pymavlink connection string: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
        "tcpin:HOST:PORT or a serial device /dev/NAME[,BAUD]"
    )
    if not isinstance(text, str):
        raise MissionError(key_path, text, expected, source)
    m = _NET_RE.match(text.strip())
    if m:
        kind, host, port = m.group(1), m.group(2), int(m.group(3))
        if kind == "udp":
            kind = "udpin"
        if not 1 <= port <= 65535:
            raise MissionError(key_path, text, "a port between 1 and 65535", source)
        if re.fullmatch(r"\d+(\.\d+){3}", host) and any(int(x) > 255 for x in host.split(".")):
            raise MissionError(key_path, text, "an IPv4 address with parts 0-255", source)
        return Connection(kind, host, port)
    m = _SERIAL_RE.match(text.strip())
    if m:
        baud = int(m.group(2)) if m.group(2) else 57600
        if baud not in STANDARD_BAUDS:
            raise MissionError(key_path, text, f"a baud rate in {STANDARD_BAUDS}", source)
        return Connection("serial", device=m.group(1), baud=baud)
    raise MissionError(key_path, text, expected, source)


# --------------------------------------------------------------------------- typed readers
class _Reader:
    """Reads keys of one mapping, naming the full key path in every error."""

    def __init__(self, data: Any, path: str, source: str, allowed: tuple[str, ...]) -> None:
        if not isinstance(data, Mapping):
            raise MissionError(path or "<root>", data, "a mapping", source)
        self.data, self.path, self.source = data, path, source
        for key in data:
            if key not in allowed:
                raise MissionError(
                    self.key(str(key)), data[key], f"one of the keys {', '.join(allowed)}", source
                )

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def err(self, k: str, value: Any, expected: str) -> MissionError:
        return MissionError(self.key(k), value, expected, self.source)

    def raw(self, k: str, default: Any = _MISSING) -> Any:
        if k in self.data:
            return self.data[k]
        if default is _MISSING:
            raise MissionError(self.key(k), "<missing>", "this key to be present", self.source)
        return default

    def number(
        self,
        k: str,
        default: Any = _MISSING,
        lo: float = -math.inf,
        hi: float = math.inf,
        lo_open: bool = False,
    ) -> float:
        v = self.raw(k, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.err(k, v, "a finite number")
        if v < lo or v > hi or (lo_open and v == lo):
            rng = f"{'>' if lo_open else '>='} {lo:g}" if hi == math.inf else f"in [{lo:g}, {hi:g}]"
            raise self.err(k, v, f"a number {rng}")
        return float(v)

    def integer(self, k: str, default: Any = _MISSING, lo: int = -(2**31), hi: int = 2**31) -> int:
        v = self.raw(k, default)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise self.err(k, v, f"an integer in [{lo}, {hi}]")
        return int(v)

    def choice(self, k: str, options: tuple[str, ...], default: Any = _MISSING) -> str:
        v = self.raw(k, default)
        if v not in options:
            raise self.err(k, v, f"one of {', '.join(options)}")
        return str(v)

    def string(self, k: str, default: Any = _MISSING) -> str:
        v = self.raw(k, default)
        if not isinstance(v, str) or not v.strip():
            raise self.err(k, v, "a non-empty string")
        return v

    def sub(self, k: str, allowed: tuple[str, ...]) -> _Reader:
        return _Reader(self.raw(k, {}), self.key(k), self.source, allowed)


# --------------------------------------------------------------------------- mission parts
@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle as the ground station reaches it."""

    name: str
    connection: Connection | None
    """None = the built-in emulator provides the endpoint."""
    sysid: int | None
    link: str
    """Backend: 'pymavlink' or 'mavsdk'."""
    role: str | None = None


@dataclass(frozen=True)
class Rates:
    """Rates in vehicle time (Hz)."""

    setpoint_hz: float = 20.0
    plan_hz: float = 20.0
    heartbeat_hz: float = 1.0
    status_hz: float = 2.0
    telemetry_hz: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_TELEMETRY_HZ))


@dataclass(frozen=True)
class Timeouts:
    """Timeouts in vehicle seconds."""

    heartbeat_s: float = 10.0
    armable_s: float = 60.0
    command_ack_s: float = 1.0
    command_retries: int = 5
    mode_s: float = 3.0
    takeoff_s: float = 40.0
    formation_s: float = 300.0
    land_s: float = 60.0
    link_loss_s: float = 3.0


@dataclass(frozen=True)
class Failsafe:
    """What to do when something goes wrong (every choice ends with the vehicles safe)."""

    link_loss: str = "land"
    refusal: str = "land"
    planner_error: str = "land"
    interrupt: str = "land"


@dataclass(frozen=True)
class Mission:
    """A validated mission. ``scenario`` is the planner's validated scenario object."""

    name: str
    source: str
    scenario: Any
    vehicles: tuple[VehicleSpec, ...]
    autopilot: str = "auto"
    at_end: str = "land"
    hold_s: float = 5.0
    rates: Rates = field(default_factory=Rates)
    tolerance_m: float = 1.0
    """Formation reached: every vehicle within this distance of its slot (m) ..."""
    settle_speed_m_s: float = 0.3
    """... slower than this (m/s) ..."""
    dwell_s: float = 1.0
    """... for this long (s). Defaults: the scenario's ``metrics`` (as the offline simulator)."""
    timeouts: Timeouts = field(default_factory=Timeouts)
    failsafe: Failsafe = field(default_factory=Failsafe)
    gcs_sysid: int = 255
    gcs_compid: int = 190
    emulator_autopilot: str = "px4"
    home: Any = None
    log_dir: Path = Path("runs")

    @property
    def uses_emulator(self) -> bool:
        """True if no vehicle names a connection: the built-in emulator flies the mission."""
        return all(v.connection is None for v in self.vehicles)

    def link_config(self, i: int, connection: str, sysid: int | None) -> LinkConfig:
        """Link settings of vehicle ``i`` (``connection``/``sysid`` may come from the emulator)."""
        v = self.vehicles[i]
        return LinkConfig(
            name=v.name,
            connection=connection,
            sysid=sysid,
            dialect=self.autopilot,
            gcs_sysid=self.gcs_sysid,
            gcs_compid=self.gcs_compid,
            heartbeat_hz=self.rates.heartbeat_hz,
            setpoint_hz=self.rates.setpoint_hz,
            link_loss_s=self.timeouts.link_loss_s,
            command_timeout_s=self.timeouts.command_ack_s,
            command_retries=self.timeouts.command_retries,
            telemetry_hz=dict(self.rates.telemetry_hz),
        )

    def export_context(self) -> Any:
        """What the log export needs (names, slots, map, obstacles, tolerances)."""
        from fcdapf_mav.gcs import scenario_adapter

        return scenario_adapter.export_context(self)


def _read_vehicles(r: _Reader, names: list[str]) -> tuple[VehicleSpec, ...]:
    raw = r.raw("vehicles", [])
    if not isinstance(raw, list):
        raise r.err("vehicles", raw, "a list of {name, connection, sysid, link}")
    specs: dict[str, VehicleSpec] = {}
    sysids: dict[int, str] = {}
    endpoints: dict[str, str] = {}
    for k, item in enumerate(raw):
        vr = _Reader(
            item, f"vehicles[{k}]", r.source, ("name", "role", "connection", "sysid", "link")
        )
        name = vr.string("name")
        if name not in names:
            raise vr.err("name", name, f"the name of a scenario vehicle ({', '.join(names)})")
        if name in specs:
            raise vr.err("name", name, "each vehicle named once")
        conn = None
        if vr.raw("connection", None) is not None:
            conn = parse_connection(vr.raw("connection"), vr.key("connection"), r.source)
            if conn.kind in ("udpin", "tcpin", "serial"):
                ep = conn.pymavlink.split(",")[0]
                if ep in endpoints:
                    raise vr.err(
                        "connection",
                        vr.raw("connection"),
                        f"an endpoint not already used by {endpoints[ep]}",
                    )
                endpoints[ep] = name
        sysid = None if vr.raw("sysid", None) is None else vr.integer("sysid", lo=1, hi=254)
        if sysid is not None:
            if sysid in sysids:
                raise vr.err(
                    "sysid",
                    sysid,
                    f"a system id not already used by {sysids[sysid]} (1-254, unique)",
                )
            sysids[sysid] = name
        link = vr.choice("link", tuple(BACKENDS), "pymavlink")
        role = None if vr.raw("role", None) is None else vr.choice("role", ("leader", "follower"))
        specs[name] = VehicleSpec(name, conn, sysid, link, role)
    out = []
    for n in names:
        out.append(specs.get(n, VehicleSpec(n, None, None, "pymavlink")))
    if any(s.connection is None for s in out) and any(s.connection is not None for s in out):
        missing = [s.name for s in out if s.connection is None]
        raise r.err(
            "vehicles",
            [s.name for s in out],
            "either every vehicle with a connection (external vehicles) or none "
            f"(built-in emulator); no connection for {', '.join(missing)}",
        )
    return tuple(out)


TOP_KEYS = (
    "name",
    "scenario",
    "autopilot",
    "home",
    "vehicles",
    "flight",
    "rates",
    "tolerances",
    "timeouts",
    "failsafe",
    "gcs",
    "emulator",
    "log",
)
FAILSAFE_CHOICES = ("land", "hold")


def parse_mission(doc: Any, source: str = "<mission>", base_dir: Path | None = None) -> Mission:
    """Validate a mission mapping; raises :class:`MissionError` at the first problem."""
    from fcdapf_mav.gcs import scenario_adapter

    r = _Reader(doc, "", source, TOP_KEYS)
    name = r.string("name", Path(source).stem if source != "<mission>" else "mission")
    scenario = scenario_adapter.load(r.raw("scenario"), "scenario", source, base_dir)
    names = scenario_adapter.vehicle_names(scenario)
    vehicles = _read_vehicles(r, names)
    autopilot = r.choice("autopilot", ("auto", "px4", "ardupilot"), "auto")
    for v in vehicles:
        if v.link == "mavsdk" and autopilot == "ardupilot":
            raise MissionError(
                f"vehicles[{names.index(v.name)}].link",
                "mavsdk",
                "pymavlink for ArduPilot (the MAVSDK backend flies PX4)",
                source,
            )
    fl = r.sub("flight", ("at_end", "hold_s"))
    at_end = fl.choice("at_end", ("land", "hold"), "land")
    hold_s = fl.number("hold_s", 5.0, lo=0.0)
    rr = r.sub("rates", ("setpoint_hz", "plan_hz", "heartbeat_hz", "status_hz", "telemetry_hz"))
    tel_raw = rr.raw("telemetry_hz", None)
    tel = dict(DEFAULT_TELEMETRY_HZ)
    if tel_raw is not None:
        tr = _Reader(
            tel_raw,
            rr.key("telemetry_hz"),
            source,
            tuple(tel_raw) if isinstance(tel_raw, Mapping) else (),
        )
        from fcdapf_mav.gcs.links.codec import message_id

        for msg_name in tel_raw:
            try:
                message_id(str(msg_name))
            except ValueError:
                raise tr.err(
                    str(msg_name),
                    tel_raw[msg_name],
                    "a MAVLink message name, e.g. LOCAL_POSITION_NED",
                ) from None
            tel[str(msg_name)] = tr.number(str(msg_name), lo=0.0, hi=500.0)
    rates = Rates(
        setpoint_hz=rr.number("setpoint_hz", 20.0, lo=2.0, hi=200.0),
        plan_hz=rr.number("plan_hz", 20.0, lo=1.0, hi=200.0),
        heartbeat_hz=rr.number("heartbeat_hz", 1.0, lo=0.2, hi=10.0),
        status_hz=rr.number("status_hz", 2.0, lo=0.1, hi=50.0),
        telemetry_hz=tel,
    )
    if rates.setpoint_hz < 20.0:
        raise rr.err(
            "setpoint_hz",
            rates.setpoint_hz,
            ">= 20 Hz (PX4 offboard proof of life needs > 2 Hz; MAVSDK streams 20 Hz)",
        )
    if rates.plan_hz < 20.0:
        raise rr.err(
            "plan_hz",
            rates.plan_hz,
            ">= 20 Hz (telemetry -> planner -> setpoints at 20 Hz or more)",
        )
    explicit = scenario_adapter.explicit_planner_period_s(r.raw("scenario"), base_dir)
    if explicit is not None and not math.isclose(explicit, 1.0 / rates.plan_hz, rel_tol=1e-9):
        raise rr.err(
            "plan_hz",
            rates.plan_hz,
            f"1 / scenario.algorithm.params.planner_period_s = {1.0 / explicit:g} Hz (the "
            "planner's period is the planning loop's; set one of them only)",
        )
    scenario = scenario_adapter.with_planner_period(scenario, 1.0 / rates.plan_hz)
    tol = r.sub("tolerances", ("formation_m", "settle_speed_m_s", "dwell_s"))
    met = scenario.metrics
    tolerance_m = tol.number("formation_m", met.tolerance_m, lo=0.0, lo_open=True)
    settle = tol.number("settle_speed_m_s", met.settle_speed_m_s, lo=0.0, lo_open=True)
    dwell = tol.number("dwell_s", met.dwell_s, lo=0.0)
    to = r.sub("timeouts", tuple(Timeouts.__dataclass_fields__))
    d = Timeouts()
    timeouts = Timeouts(
        **{
            k: (
                to.integer(k, getattr(d, k), lo=1, hi=100)
                if k == "command_retries"
                else to.number(k, getattr(d, k), lo=0.0, lo_open=True)
            )
            for k in Timeouts.__dataclass_fields__
        }
    )
    fs = r.sub("failsafe", tuple(Failsafe.__dataclass_fields__))
    failsafe = Failsafe(
        **{
            k: fs.choice(k, FAILSAFE_CHOICES, getattr(Failsafe(), k))
            for k in Failsafe.__dataclass_fields__
        }
    )
    g = r.sub("gcs", ("sysid", "compid"))
    gcs_sysid = g.integer("sysid", 255, lo=1, hi=255)
    gcs_compid = g.integer("compid", 190, lo=0, hi=255)
    for v in vehicles:
        if v.sysid == gcs_sysid:
            raise MissionError(
                "gcs.sysid", gcs_sysid, f"a system id different from vehicle {v.name}'s", source
            )
    if all(v.connection is None for v in vehicles):
        for k, v in enumerate(vehicles):
            if v.sysid is not None and v.sysid != k + 1:
                raise MissionError(
                    f"vehicles[{k}].sysid",
                    v.sysid,
                    f"{k + 1} or none: the built-in emulator gives scenario vehicle {k} "
                    f"({v.name}) system id {k + 1}",
                    source,
                )
    em = r.sub("emulator", ("autopilot",))
    emulator_autopilot = em.choice(
        "autopilot", ("px4", "ardupilot"), autopilot if autopilot != "auto" else "px4"
    )
    home = None
    if r.raw("home", None) is not None:
        hr = r.sub("home", ("lat_deg", "lon_deg", "alt_m"))
        from fcdapf_mav.geo import MAX_ALT_M, MIN_ALT_M, GeoPoint

        lat_deg = hr.number("lat_deg", lo=-90, hi=90)
        if abs(lat_deg) == 90:
            raise hr.err("lat_deg", lat_deg, "a latitude in (-90, 90) (not a pole)")
        home = GeoPoint(
            lat_deg,
            hr.number("lon_deg", lo=-180, hi=180),
            hr.number("alt_m", 0.0, lo=MIN_ALT_M, hi=MAX_ALT_M),
        )
    lg = r.sub("log", ("dir",))
    log_dir = Path(lg.string("dir", "runs"))
    return Mission(
        name=name,
        source=source,
        scenario=scenario,
        vehicles=vehicles,
        autopilot=autopilot,
        at_end=at_end,
        hold_s=hold_s,
        rates=rates,
        tolerance_m=tolerance_m,
        settle_speed_m_s=settle,
        dwell_s=dwell,
        timeouts=timeouts,
        failsafe=failsafe,
        gcs_sysid=gcs_sysid,
        gcs_compid=gcs_compid,
        emulator_autopilot=emulator_autopilot,
        home=home,
        log_dir=log_dir,
    )


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission YAML file (opens no socket)."""
    p = Path(path)
    if not p.is_file():
        raise MissionError("<file>", str(p), "an existing mission YAML file", str(p))
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "<file>"
        raise MissionError(where, str(getattr(exc, "problem", exc)), "valid YAML", str(p)) from None
    return parse_mission(doc, str(p), p.parent)
