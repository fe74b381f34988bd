"""The ground-station mission file: the planner's scenario plus everything about flying it.

A mission is a YAML mapping (``docs/mission-format.md``)::

    name: v_formation_exp1
    scenario: exp1_static.yaml     # the planner's scenario (file, relative to this one, or inline)
    autopilot: auto                # auto | px4 | ardupilot  (auto = from the heartbeat)
    vehicles:                      # how to reach each scenario vehicle, matched by name
      - {name: green, sysid: 3, connection: udpin:127.0.0.1:14542, link: pymavlink}
    flight: {at_end: land, hold_s: 5}
    rates: {setpoint_hz: 20, plan_hz: 20, heartbeat_hz: 1, status_hz: 2}
    tolerances: {formation_m: 1.0}  # default: the scenario's metrics
    timeouts: {heartbeat_s: 10, armable_s: 60, ...}
    failsafe: {link_loss: land, vehicle_fault: land, refusal: land, planner_error: hold, ...}
    signing: {key_env: FCDAPF_KEY, link_id: 0}
    traffic: {connection: udpin:127.0.0.1:14600}
    gcs: {sysid: 255, compid: 190}
    home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488}   # map origin, optional
    emulator: {autopilot: px4}
    log: {dir: runs}

One path, three steps: the YAML is read within ``fileformat.limits``; its structure (scenario
included) is validated by the pydantic model :class:`~fcdapf_mav.gcs.mission_file.MissionFile`;
then the checks that relate values, each once: the scenario's own (``planner/scenario_build.py``,
errors pointing to ``scenario.<path>``), then here the vehicles (scenario names, roles, unique
system ids and endpoints, all external or none, MAVSDK only for PX4, the emulator's ids), the
planning rate against the scenario's planner period, the traffic endpoint, the ground station's
id, and every signing key readable. Every error is a :class:`MissionError` naming the key path,
the bad value and what was expected; nothing is contacted before the mission is valid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ValidationError

from fcdapf_mav.fileformat.limits import MAX_KEY_FILE_BYTES
from fcdapf_mav.fileformat.problems import FormatError, first_problem
from fcdapf_mav.fileformat.yaml_reader import read_yaml
from fcdapf_mav.gcs import scenario_adapter
from fcdapf_mav.gcs.links.base import LinkConfig
from fcdapf_mav.gcs.links.endpoint import Connection
from fcdapf_mav.gcs.mission_file import (
    EmulatorSection,
    Failsafe,
    FlightSection,
    GcsSection,
    LogSection,
    MissionFile,
    Rates,
    SigningSpec,
    Timeouts,
    VehicleSpec,
)
from fcdapf_mav.gcs.signing import Signing, SigningKeyError, load_key
from fcdapf_mav.geo import GeoPoint
from fcdapf_mav.planner.errors import ScenarioError
from fcdapf_mav.planner.scenario import Scenario, build_scenario, read_scenario_file
from fcdapf_mav.planner.scenario_file import MetricsSpec, ScenarioFile

if TYPE_CHECKING:
    from fcdapf_mav.logs.context import ExportContext

__all__ = [
    "Failsafe",
    "Mission",
    "MissionError",
    "Rates",
    "SigningSpec",
    "Timeouts",
    "VehicleSpec",
    "load_mission",
    "parse_mission",
]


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


def _default(section: type[BaseModel], key: str) -> Any:
    """The default of a section's key: the file model is the one place defaults are written."""
    return section.model_fields[key].default


_METRICS = MetricsSpec()


@dataclass(frozen=True)
class Mission:
    """A validated mission. ``scenario`` is the planner's validated scenario object."""

    name: str
    source: str
    scenario: Scenario
    vehicles: tuple[VehicleSpec, ...]
    autopilot: str = _default(MissionFile, "autopilot")
    at_end: str = _default(FlightSection, "at_end")
    hold_s: float = _default(FlightSection, "hold_s")
    rates: Rates = field(default_factory=Rates)
    tolerance_m: float = _METRICS.tolerance_m
    """Formation reached: every vehicle within this distance of its slot (m) ..."""
    settle_speed_m_s: float = _METRICS.settle_speed_m_s
    """... slower than this (m/s) ..."""
    dwell_s: float = _METRICS.dwell_s
    """... for this long (s). Defaults: the scenario's ``metrics`` (as the offline simulator)."""
    timeouts: Timeouts = field(default_factory=Timeouts)
    failsafe: Failsafe = field(default_factory=Failsafe)
    signing: SigningSpec | None = None
    """Signing of every link (a vehicle's own ``signing`` overrides it)."""
    traffic: Connection | None = None
    """An ADS-B receiver's link (ADSB_VEHICLE of moving obstacles), besides the vehicles'."""
    base_dir: Path | None = None
    """The mission file's folder (relative key files)."""
    gcs_sysid: int = _default(GcsSection, "sysid")
    gcs_compid: int = _default(GcsSection, "compid")
    emulator_autopilot: str = "px4"
    emulator_streams: str = "autopilot"
    """The built-in emulator's telemetry rates at boot: ``autopilot`` (the flavour's own, the
    ground station then sets ``rates.telemetry_hz``) or ``mission`` (``rates.telemetry_hz``
    already, as a PX4 whose ``mavlink`` instance is started in a configured mode: a hundred
    vehicles then never send the flavour's 400 messages a second each while they connect)."""
    home: GeoPoint | None = None
    """Geodetic position of the map origin (None: the emulator's default home)."""
    log_dir: Path = Path(_default(LogSection, "dir"))

    @property
    def uses_emulator(self) -> bool:
        """True if no vehicle names a connection: the built-in emulator flies the mission."""
        return all(v.connection is None for v in self.vehicles)

    def signing_of(self, i: int) -> Signing | None:
        """The key of vehicle ``i``'s link, read now (None = unsigned).

        Raises:
            MissionError: the key file or variable cannot be read (names which, never the key).
        """
        spec = self.vehicles[i].signing or self.signing
        if spec is None:
            return None
        key_path = f"vehicles[{i}].signing" if self.vehicles[i].signing else "signing"
        if spec.key_file is not None:
            path = Path(spec.key_file)
            path = path if path.is_absolute() or self.base_dir is None else self.base_dir / path
            if path.exists() and not (path.is_file() and path.stat().st_size <= MAX_KEY_FILE_BYTES):
                raise MissionError(
                    f"{key_path}.key_file",
                    spec.key_file,
                    f"a regular file of at most {MAX_KEY_FILE_BYTES} bytes (MAX_KEY_FILE_BYTES)",
                    self.source,
                )
        try:
            key, where = load_key(spec.key_file, spec.key_env, self.base_dir)
            return Signing(key, spec.link_id, where)
        except SigningKeyError as exc:
            if spec.key_env is not None:
                raise MissionError(
                    f"{key_path}.key_env",
                    spec.key_env,
                    f"a variable set in the environment ({exc})",
                    self.source,
                ) from None
            raise MissionError(
                f"{key_path}.key_file", spec.key_file, f"a readable key file ({exc})", self.source
            ) from None

    def link_config(self, i: int, connection: str, sysid: int | None) -> LinkConfig:
        """Link settings of vehicle ``i`` (``connection``/``sysid`` may come from the emulator)."""
        v = self.vehicles[i]
        return LinkConfig(
            signing=self.signing_of(i),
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

    def export_context(self) -> ExportContext:
        """What the log export needs (names, slots, map, obstacles, tolerances)."""
        return scenario_adapter.export_context(self)


# --------------------------------------------------------------------------- loading
def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission YAML file (opens no socket)."""
    p = Path(path)
    try:
        doc = read_yaml(p)
    except FormatError as exc:
        expected = exc.expected
        if exc.key_path == "<file>" and not p.is_file():
            expected = "an existing mission YAML file"
        raise MissionError(exc.key_path, exc.value, expected, str(p)) from None
    return parse_mission(doc, str(p), p.parent)


def parse_mission(doc: Any, source: str = "<mission>", base_dir: Path | None = None) -> Mission:
    """Validate a mission mapping; raises :class:`MissionError` at the first problem."""
    try:
        f = MissionFile.model_validate(doc)
    except ValidationError as exc:
        p = first_problem(exc, MissionFile)
        raise MissionError(p.key_path, p.value, p.expected, source) from None
    scenario_file, scenario = _scenario(f.scenario, source, base_dir)
    names = list(scenario.names)
    vehicles = _vehicles(f, scenario, source)
    mission = Mission(
        name=f.name or (Path(source).stem if source != "<mission>" else "mission"),
        source=source,
        scenario=scenario.with_planner_period(1.0 / f.rates.plan_hz),
        vehicles=vehicles,
        autopilot=f.autopilot,
        at_end=f.flight.at_end,
        hold_s=f.flight.hold_s,
        rates=f.rates,
        tolerance_m=_or(f.tolerances.formation_m, scenario.metrics.tolerance_m),
        settle_speed_m_s=_or(f.tolerances.settle_speed_m_s, scenario.metrics.settle_speed_m_s),
        dwell_s=_or(f.tolerances.dwell_s, scenario.metrics.dwell_s),
        timeouts=f.timeouts,
        failsafe=f.failsafe,
        signing=f.signing,
        traffic=None if f.traffic is None else f.traffic.connection,
        base_dir=base_dir,
        gcs_sysid=f.gcs.sysid,
        gcs_compid=f.gcs.compid,
        emulator_autopilot=_emulator_autopilot(f.emulator, f.autopilot),
        emulator_streams=f.emulator.streams,
        home=None if f.home is None else GeoPoint(f.home.lat_deg, f.home.lon_deg, f.home.alt_m),
        log_dir=Path(f.log.dir),
    )
    _check_links(f, mission, names)
    _check_plan_rate(f, scenario_file, source)
    for i in range(len(vehicles)):
        mission.signing_of(i)  # every key readable now, before any socket opens
    return mission


def _or(value: float | None, default: float) -> float:
    return default if value is None else value


def _emulator_autopilot(em: EmulatorSection, autopilot: str) -> str:
    if em.autopilot is not None:
        return em.autopilot
    return autopilot if autopilot != "auto" else "px4"


def _scenario(
    ref: str | ScenarioFile, source: str, base_dir: Path | None
) -> tuple[ScenarioFile, Scenario]:
    """The mission's scenario (inline, or a file relative to the mission) through the planner's
    one path; its errors point into the mission (``scenario.<path>``, or ``scenario (file):``)."""
    if isinstance(ref, ScenarioFile):
        try:
            return ref, build_scenario(ref, source)
        except ScenarioError as exc:
            raise MissionError(
                f"scenario.{exc.key_path}", exc.value, exc.expected, source
            ) from None
    path = Path(ref)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        model = read_scenario_file(path)
        return model, build_scenario(model, str(path))
    except ScenarioError as exc:
        if exc.key_path == "<file>":
            raise MissionError(
                "scenario",
                ref,
                f"the path of a planner scenario file, relative to the mission file, or an "
                f"inline scenario mapping ({exc.expected})",
                source,
            ) from None
        where = f"scenario ({exc.source}): {exc.key_path}"
        raise MissionError(where, exc.value, exc.expected, source) from None


def _vehicles(f: MissionFile, scenario: Scenario, source: str) -> tuple[VehicleSpec, ...]:
    """``vehicles[]`` matched to the scenario's vehicles by name, in scenario order."""
    names = list(scenario.names)
    specs: dict[str, VehicleSpec] = {}
    sysids: dict[int, str] = {}
    endpoints: dict[str, str] = {}
    for k, v in enumerate(f.vehicles):
        key = f"vehicles[{k}]"
        if v.name not in names:
            shown = ", ".join(names) if len(names) <= 10 else f"{len(names)} names"
            raise MissionError(
                f"{key}.name", v.name, f"the name of a scenario vehicle ({shown})", source
            )
        if v.name in specs:
            raise MissionError(f"{key}.name", v.name, "each vehicle named once", source)
        role = scenario.vehicles[names.index(v.name)].role
        if v.role is not None and v.role != role:
            raise MissionError(f"{key}.role", v.role, f"{role}, {v.name}'s scenario role", source)
        if v.connection is not None and v.connection.kind in ("udpin", "tcpin", "serial"):
            ep = v.connection.pymavlink.split(",")[0]
            if ep in endpoints:
                raise MissionError(
                    f"{key}.connection",
                    str(v.connection),
                    f"an endpoint not already used by {endpoints[ep]}",
                    source,
                )
            endpoints[ep] = v.name
        if v.sysid is not None:
            if v.sysid in sysids:
                raise MissionError(
                    f"{key}.sysid",
                    v.sysid,
                    f"a system id not already used by {sysids[v.sysid]} (1-254, unique)",
                    source,
                )
            sysids[v.sysid] = v.name
        specs[v.name] = v
    out = tuple(specs.get(n, VehicleSpec(n)) for n in names)
    missing = [s.name for s in out if s.connection is None]
    if missing and len(missing) < len(out):
        raise MissionError(
            "vehicles",
            [s.name for s in out],
            "either every vehicle with a connection (external vehicles) or none "
            f"(built-in emulator); no connection for {', '.join(missing[:10])}",
            source,
        )
    return out


def _check_links(f: MissionFile, m: Mission, names: list[str]) -> None:
    """Backends, the traffic endpoint, the ground station's id, the emulator's system ids."""
    src = m.source
    for v in m.vehicles:
        if v.link == "mavsdk" and m.autopilot == "ardupilot":
            raise MissionError(
                f"vehicles[{_index(f, v.name)}].link",
                "mavsdk",
                "pymavlink for ArduPilot (the MAVSDK backend flies PX4)",
                src,
            )
    if m.traffic is not None and m.traffic.kind in ("udpin", "tcpin", "serial"):
        for v in m.vehicles:
            if v.connection is not None and v.connection.pymavlink == m.traffic.pymavlink:
                raise MissionError(
                    "traffic.connection",
                    m.traffic.pymavlink,
                    f"an endpoint not used by vehicle {v.name}",
                    src,
                )
    for v in m.vehicles:
        if v.sysid == m.gcs_sysid:
            raise MissionError(
                "gcs.sysid", m.gcs_sysid, f"a system id different from vehicle {v.name}'s", src
            )
    if m.uses_emulator:
        for k, v in enumerate(m.vehicles):
            if v.sysid is not None and v.sysid != k + 1:
                raise MissionError(
                    f"vehicles[{_index(f, v.name)}].sysid",
                    v.sysid,
                    f"{k + 1} or none: the built-in emulator gives scenario vehicle {k} "
                    f"({v.name}) system id {k + 1}",
                    src,
                )


def _index(f: MissionFile, name: str) -> int:
    """Index of ``name`` in the file's ``vehicles[]`` (where the key path must point)."""
    return next(k for k, v in enumerate(f.vehicles) if v.name == name)


def _check_plan_rate(f: MissionFile, scenario_file: ScenarioFile, source: str) -> None:
    """The planner's period is the planning loop's: a scenario that sets its own
    ``planner_period_s`` must agree with ``rates.plan_hz``."""
    params = scenario_file.algorithm.params
    if "planner_period_s" not in params.model_fields_set:
        return
    explicit = float(params.planner_period_s)
    if not math.isclose(explicit, 1.0 / f.rates.plan_hz, rel_tol=1e-9):
        raise MissionError(
            "rates.plan_hz",
            f.rates.plan_hz,
            f"1 / scenario.algorithm.params.planner_period_s = {1.0 / explicit:g} Hz (the "
            "planner's period is the planning loop's; set one of them only)",
            source,
        )
