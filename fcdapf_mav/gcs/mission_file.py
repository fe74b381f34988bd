"""The structure of a mission file: one pydantic model per section, the only description of it.

Keys, types, defaults, single-value ranges and the bounds of :mod:`fcdapf_mav.fileformat.limits`
are written here once. The sections the rest of the ground station uses as they are
(:class:`Rates`, :class:`Timeouts`, :class:`Failsafe`, :class:`SigningSpec`, :class:`VehicleSpec`)
are those very classes (pydantic dataclasses); the others are read into
:class:`~fcdapf_mav.gcs.mission.Mission` fields by ``gcs/mission.py``, which also checks what
relates several values (names, unique ids and endpoints, the planner period, keys readable, ...).
The planner's ``scenario`` is :class:`~fcdapf_mav.planner.scenario_file.ScenarioFile` or a file
name. ``missions/schema/mission.schema.json`` and ``scenario.schema.json`` are generated from
these models for editors::

    python -m fcdapf_mav.gcs.mission_file --write missions/schema
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import field
from pathlib import Path
from typing import Annotated, Any, Literal

import pydantic
from pydantic import (
    Discriminator,
    Field,
    PlainValidator,
    Strict,
    Tag,
    WithJsonSchema,
    field_validator,
    model_validator,
)
from pydantic.dataclasses import dataclass as section
from pydantic.json_schema import GenerateJsonSchema
from pydantic_core import PydanticCustomError

from fcdapf_mav.fileformat.fields import (
    SECTION_CONFIG,
    FileModel,
    Name,
    NonNegative,
    Number,
    PathText,
    Positive,
)
from fcdapf_mav.fileformat.limits import (
    MAX_NAME_CHARS,
    MAX_TELEMETRY_MESSAGES,
    MAX_TEXT_CHARS,
    MAX_VEHICLES,
)
from fcdapf_mav.gcs.links.base import BACKENDS, DEFAULT_TELEMETRY_HZ
from fcdapf_mav.gcs.links.codec import MAV_COMP_ID_MISSIONPLANNER, message_id
from fcdapf_mav.gcs.links.endpoint import (
    EXPECTED_FORMS,
    Connection,
    EndpointError,
    parse_connection,
)
from fcdapf_mav.geo import MAX_ALT_M, MIN_ALT_M
from fcdapf_mav.planner.scenario_file import ScenarioFile


def _connection(value: Any) -> Connection:
    """A connection string through the project's one parser (``links/endpoint.py``)."""
    if isinstance(value, Connection):
        return value
    if isinstance(value, str) and len(value) > MAX_TEXT_CHARS:
        raise PydanticCustomError(
            "connection", "{expected}", {"expected": f"at most {MAX_TEXT_CHARS} characters"}
        )
    try:
        return parse_connection(value)
    except EndpointError as exc:
        raise PydanticCustomError("connection", "{expected}", {"expected": exc.expected}) from None


ConnectionText = Annotated[
    Connection,
    PlainValidator(_connection),
    WithJsonSchema({"type": "string", "maxLength": MAX_TEXT_CHARS, "description": EXPECTED_FORMS}),
]
SysId = Annotated[int, Strict(), Field(ge=1, le=254)]
Byte = Annotated[int, Strict(), Field(ge=0, le=255)]


def _known_message(name: str) -> str:
    try:
        message_id(name)
    except ValueError:
        raise PydanticCustomError(
            "message_name",
            "{expected}",
            {"expected": "a MAVLink message name, e.g. LOCAL_POSITION_NED"},
        ) from None
    return name


MessageName = Annotated[
    str,
    PlainValidator(lambda v: _known_message(_text(v))),
    WithJsonSchema({"type": "string", "pattern": "^[A-Z0-9_]+$", "maxLength": MAX_NAME_CHARS}),
]


def _text(value: Any) -> str:
    if not isinstance(value, str) or len(value) > MAX_NAME_CHARS:
        raise PydanticCustomError(
            "message_name",
            "{expected}",
            {"expected": f"a string of at most {MAX_NAME_CHARS} characters"},
        )
    return value


# --------------------------------------------------------------------------- used as they are
@section(frozen=True, config=SECTION_CONFIG)
class SigningSpec:
    """Where a link's MAVLink 2 signing key is (never the key in the mission itself)."""

    key_file: Annotated[PathText | None, Field(description="relative to the mission")] = None
    key_env: Annotated[Name | None, Field(description="an environment variable")] = None
    link_id: Byte = 0

    @model_validator(mode="after")
    def _one_source(self) -> SigningSpec:
        if (self.key_file is None) == (self.key_env is None):
            raise PydanticCustomError(
                "signing_source",
                "{expected}",
                {
                    "expected": "exactly one of key_file (a file holding the key) or key_env "
                    "(an environment variable holding it)"
                },
            )
        return self


@section(frozen=True, config=SECTION_CONFIG)
class VehicleSpec:
    """One vehicle as the ground station reaches it (``vehicles[]``)."""

    name: Annotated[Name, Field(description="a scenario vehicle's name")]
    connection: ConnectionText | None = None
    """None = the built-in emulator provides the endpoint."""
    sysid: SysId | None = None
    link: Literal[tuple(BACKENDS)] = "pymavlink"  # type: ignore[valid-type]
    """Backend: 'pymavlink' or 'mavsdk'."""
    role: Literal["leader", "follower"] | None = None
    signing: SigningSpec | None = None
    """This vehicle's signing (overrides the mission's)."""


RATE_NOTE = "Hz; the stream's rate when the planner does not push; PX4 offboard needs over 2 Hz"


@section(frozen=True, config=SECTION_CONFIG)
class Rates:
    """Rates in vehicle time (Hz)."""

    setpoint_hz: Annotated[Number, Field(ge=20, le=200, description=RATE_NOTE)] = 20.0
    plan_hz: Annotated[
        Number, Field(ge=20, le=200, description="Hz; telemetry -> planner -> setpoints")
    ] = 20.0
    heartbeat_hz: Annotated[Number, Field(ge=0.2, le=10)] = 1.0
    status_hz: Annotated[Number, Field(ge=0.1, le=50)] = 2.0
    telemetry_hz: Annotated[
        dict[MessageName, Annotated[Number, Field(ge=0, le=500)]],
        Field(
            max_length=MAX_TELEMETRY_MESSAGES,
            description="SET_MESSAGE_INTERVAL per message, merged over the defaults",
        ),
    ] = field(default_factory=lambda: dict(DEFAULT_TELEMETRY_HZ))

    @field_validator("telemetry_hz")
    @classmethod
    def _over_defaults(cls, value: dict[str, float]) -> dict[str, float]:
        return {**DEFAULT_TELEMETRY_HZ, **value}


@section(frozen=True, config=SECTION_CONFIG)
class Timeouts:
    """Timeouts in vehicle seconds."""

    heartbeat_s: Positive = 10.0
    armable_s: Positive = 60.0
    command_ack_s: Positive = 1.0
    command_retries: Annotated[int, Strict(), Field(ge=1, le=100)] = 5
    mode_s: Positive = 3.0
    takeoff_s: Positive = 40.0
    formation_s: Positive = 300.0
    land_s: Positive = 60.0
    link_loss_s: Positive = 3.0


AllVehicles = Literal["land", "hold"]
PerVehicle = Literal["land", "hold", "continue"]


@section(frozen=True, config=SECTION_CONFIG)
class Failsafe:
    """What to do when something goes wrong (every choice ends with the vehicles safe).

    ``link_loss`` (a vehicle heard from nothing for ``timeouts.link_loss_s``) and
    ``vehicle_fault`` (a vehicle disarmed, out of OFFBOARD/GUIDED, landed or beyond the map while
    planning) are per-vehicle: the vehicle concerned is landed where it can still be reached, and
    the others ``land``, ``hold``, or ``continue`` the formation without it (the run then ends
    with exit 1 all the same). ``refusal``, ``planner_error`` and ``interrupt`` apply to all.
    """

    link_loss: PerVehicle = "land"
    vehicle_fault: PerVehicle = "land"
    refusal: AllVehicles = "land"
    planner_error: AllVehicles = "land"
    interrupt: AllVehicles = "land"
    beyond_map_m: NonNegative = 5.0
    """A vehicle this far (m) outside the map is a ``vehicle_fault``."""


# --------------------------------------------------------------------------- read into Mission
class HomeSection(FileModel):
    """``home``: geographic position of the map-frame origin (NED 0, 0)."""

    lat_deg: Annotated[Number, Field(gt=-90, lt=90, description="not a pole")]
    lon_deg: Annotated[Number, Field(ge=-180, le=180)]
    alt_m: Annotated[Number, Field(ge=MIN_ALT_M, le=MAX_ALT_M, description="m AMSL")] = 0.0


class FlightSection(FileModel):
    """``flight``: what happens once the formation is reached."""

    at_end: Literal["land", "hold"] = "land"
    hold_s: NonNegative = 5.0


class TolerancesSection(FileModel):
    """``tolerances``: formation reached (default: the scenario's ``metrics``)."""

    formation_m: Positive | None = None
    settle_speed_m_s: Positive | None = None
    dwell_s: NonNegative | None = None


class TrafficSection(FileModel):
    """``traffic``: an ADS-B receiver's link (ADSB_VEHICLE of the moving obstacles)."""

    connection: ConnectionText


class GcsSection(FileModel):
    """``gcs``: the ground station's own MAVLink ids."""

    sysid: Annotated[int, Strict(), Field(ge=1, le=255)] = 255
    compid: Byte = MAV_COMP_ID_MISSIONPLANNER


class EmulatorSection(FileModel):
    """``emulator``: flavour of the built-in emulator (default: ``autopilot``, else px4)."""

    autopilot: Literal["px4", "ardupilot"] | None = None
    streams: Literal["autopilot", "mission"] = Field(
        default="autopilot",
        description="the emulated vehicles' telemetry rates at boot: the flavour's own "
        "(autopilot) or rates.telemetry_hz (mission)",
    )


class LogSection(FileModel):
    """``log``: where runs are written."""

    dir: PathText = "runs"


def _scenario_kind(value: Any) -> str | None:
    if isinstance(value, str):
        return "file"
    if isinstance(value, dict | ScenarioFile):
        return "inline"
    return None


ScenarioRef = Annotated[
    Annotated[PathText, Tag("file")] | Annotated[ScenarioFile, Tag("inline")],
    Discriminator(
        _scenario_kind,
        custom_error_type="scenario_kind",
        custom_error_message="a scenario file name or mapping",
        custom_error_context={
            "expected": "the path of a planner scenario file (relative to the mission file) or "
            "an inline scenario mapping"
        },
    ),
]


class MissionFile(FileModel):
    """A mission file (docs/mission-format.md)."""

    name: Annotated[Name | None, Field(description="default: the file name")] = None
    scenario: ScenarioRef
    autopilot: Literal["auto", "px4", "ardupilot"] = "auto"
    home: HomeSection | None = None
    vehicles: Annotated[
        list[VehicleSpec],
        Field(max_length=MAX_VEHICLES, description="bounded by MAX_VEHICLES"),
    ] = Field(default_factory=list)
    flight: FlightSection = FlightSection()
    rates: Rates = Rates()
    tolerances: TolerancesSection = TolerancesSection()
    timeouts: Timeouts = Timeouts()
    failsafe: Failsafe = Failsafe()
    signing: SigningSpec | None = None
    traffic: TrafficSection | None = None
    gcs: GcsSection = GcsSection()
    emulator: EmulatorSection = EmulatorSection()
    log: LogSection = LogSection()


# --------------------------------------------------------------------------- schemas for editors
class _EditorSchema(GenerateJsonSchema):
    """JSON Schema 2020-12 without a title on every field."""

    def field_title_should_be_set(self, schema: Any) -> bool:
        return False


def _json_values(value: Any) -> Any:
    """``value`` with YAML's ``.inf`` (JSON has no such number) written as the string
    ``".inf"``: it only occurs in defaults, which editors show as documentation."""
    if isinstance(value, float) and not math.isfinite(value):
        return ".inf" if value > 0 else "-.inf"
    if isinstance(value, dict):
        return {k: _json_values(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_values(v) for v in value]
    return value


def schemas() -> dict[str, dict[str, Any]]:
    """``{file name: JSON Schema}`` of the mission and the scenario formats."""
    out = {}
    for name, model, title in (
        ("mission.schema.json", MissionFile, "fcdapf-gcs mission"),
        ("scenario.schema.json", ScenarioFile, "fcdapf planner scenario"),
    ):
        schema = _json_values(model.model_json_schema(schema_generator=_EditorSchema))
        out[name] = {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "$comment": f"written by pydantic {pydantic.VERSION}",
            "$id": f"https://fcdapf-mav/missions/schema/{name}",
            "title": title,
            "description": "Generated from the file models (fcdapf_mav/gcs/mission_file.py, "
            "fcdapf_mav/planner/scenario_file.py) by `python -m fcdapf_mav.gcs.mission_file "
            "--write missions/schema`; the loader also checks what relates several values "
            "(docs/mission-format.md).",
            **{k: v for k, v in schema.items() if k not in ("title", "description")},
        }
    return out


def schema_text(schema: dict[str, Any]) -> str:
    """The schema as written to disk (sorted keys, 2-space indent, final newline)."""
    return json.dumps(schema, indent=2, sort_keys=True, allow_nan=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``--write DIR``: write the schemas; ``--check DIR``: exit 1 if they differ from the files."""
    ap = argparse.ArgumentParser(prog="python -m fcdapf_mav.gcs.mission_file")
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, metavar="DIR")
    group.add_argument("--check", type=Path, metavar="DIR")
    args = ap.parse_args(argv)
    stale = []
    for name, schema in schemas().items():
        text = schema_text(schema)
        path = (args.write or args.check) / name
        if args.write:
            path.write_text(text, encoding="utf-8")
        elif not path.is_file() or path.read_text(encoding="utf-8") != text:
            stale.append(str(path))
    if stale:
        print(f"out of date (regenerate with --write): {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
