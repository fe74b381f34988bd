"""A fault plan as data: static per-link fault rules and a list of timed events (YAML or JSON).

    clock: wall                 # default clock of the events: wall | vehicle
    seed: 7                     # optional; --seed overrides
    links:
      all:                      # every link (applied first), then links by name
        to_gcs: {drop: 0.1}
        to_vehicle: {drop: 0.1}
      "14541":
        to_gcs: [{drop: 1.0, messages: [HEARTBEAT]}]
    events:
      - {at_s: 20, link: "14540", cut: {for_s: 3}}
      - {at_s: 30, inject: {kind: mixed, count: 10000, rate_hz: 5000, source_ports: 1000}}
      - {at_s: 40, link: all, faults: {to_gcs: [], to_vehicle: {delay_ms: 50}}}
      - {at_s: 45, restore: true}
      - {at_s: 12.5, clock: vehicle, link: "14541", cut: true}

``wall`` time is seconds since the relay started; ``vehicle`` time is the link's vehicle's
``time_boot_ms`` / 1000 read from its passing telemetry (so a plan means the same under any
speed-up). An event on ``all`` links in vehicle time fires on each link when that link's vehicle
reaches it. A ``cut`` without ``for_s`` lasts until a ``restore``; its ``for_s`` counts on the
event's clock. A ``faults`` event replaces the rules of the directions it names.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fcdapf_mav.fileformat.problems import FormatError
from fcdapf_mav.fileformat.yaml_reader import read_yaml
from fcdapf_mav.relay.errors import RelayConfigError
from fcdapf_mav.relay.faults import BOTH, DIRECTIONS, Faults, check_direction, rules_from
from fcdapf_mav.relay.hostile import InjectSpec

CLOCKS = ("wall", "vehicle")
ACTIONS = ("cut", "restore", "faults", "inject")
ALL = "all"
MAX_TIME_S = 1.0e7

DirectionRules = dict[str, tuple[Faults, ...]]


@dataclass(frozen=True)
class PlanEvent:
    """One timed action on one link (or ``all``)."""

    at_s: float
    """When, in seconds on ``clock``."""
    action: str
    """``cut``, ``restore``, ``faults`` or ``inject``."""
    link: str = ALL
    clock: str = "wall"
    direction: str = BOTH
    """``cut`` / ``restore``: which direction(s)."""
    for_s: float | None = None
    """``cut``: duration on ``clock`` (None: until a restore)."""
    faults: DirectionRules = field(default_factory=dict)
    """``faults``: new rules per direction (directions not named keep theirs)."""
    inject: InjectSpec | None = None


@dataclass(frozen=True)
class FaultPlan:
    """Static rules per link name (or ``all``) and timed events."""

    links: dict[str, DirectionRules] = field(default_factory=dict)
    events: tuple[PlanEvent, ...] = ()
    clock: str = "wall"
    seed: int | None = None

    def check_links(self, names: Iterable[str]) -> None:
        """Every link the plan names exists; else an error naming the key path."""
        known = set(names)
        for name in self.links:
            if name != ALL and name not in known:
                raise RelayConfigError(
                    f"plan.links.{name}", name, f"'all' or a link name {sorted(known)}"
                )
        for k, ev in enumerate(self.events):
            if ev.link != ALL and ev.link not in known:
                raise RelayConfigError(
                    f"plan.events[{k}].link", ev.link, f"'all' or a link name {sorted(known)}"
                )

    def static_rules(self, link: str, direction: str) -> tuple[Faults, ...]:
        """The plan's static rules for one link and direction (``all`` first)."""
        return self.links.get(ALL, {}).get(direction, ()) + self.links.get(link, {}).get(
            direction, ()
        )


def load_plan(path: str | Path) -> FaultPlan:
    """Read (bounded: ``fileformat.yaml_reader``) and validate a plan file (YAML, of which JSON
    is a subset)."""
    p = Path(path)
    try:
        data = read_yaml(p)
    except FormatError as exc:
        raise RelayConfigError(f"plan {p}: {exc.key_path}", exc.value, exc.expected) from None
    return plan_from_data(data if data is not None else {})


def plan_from_data(data: object) -> FaultPlan:
    """A plan from parsed YAML/JSON; errors carry the key path (``plan.events[2].cut.for_s``)."""
    if not isinstance(data, Mapping):
        raise RelayConfigError("plan", data, "a mapping with links and/or events")
    _only_keys("plan", data, ("links", "events", "clock", "seed"))
    clock = data.get("clock", "wall")
    if clock not in CLOCKS:
        raise RelayConfigError("plan.clock", clock, "'wall' or 'vehicle'")
    seed = data.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise RelayConfigError("plan.seed", seed, "an integer")
    links_data = data.get("links") or {}
    if not isinstance(links_data, Mapping):
        raise RelayConfigError("plan.links", links_data, "a mapping: link name or 'all' → rules")
    links = {str(name): _direction_rules(f"plan.links.{name}", v) for name, v in links_data.items()}
    events_data = data.get("events") or []
    if not isinstance(events_data, list):
        raise RelayConfigError("plan.events", events_data, "a list of events")
    events = tuple(_event(f"plan.events[{k}]", e, clock) for k, e in enumerate(events_data))
    return FaultPlan(links=links, events=events, clock=clock, seed=seed)


def _direction_rules(where: str, data: object) -> DirectionRules:
    if not isinstance(data, Mapping):
        raise RelayConfigError(where, data, "a mapping with to_gcs and/or to_vehicle")
    _only_keys(where, data, DIRECTIONS)
    return {d: rules_from(f"{where}.{d}", data[d]) for d in DIRECTIONS if d in data}


def _event(where: str, data: object, default_clock: str) -> PlanEvent:
    if not isinstance(data, Mapping):
        raise RelayConfigError(where, data, "a mapping with at_s and one action")
    _only_keys(where, data, ("at_s", "link", "clock", *ACTIONS))
    at_s = data.get("at_s")
    _check_time(f"{where}.at_s", at_s)
    actions = [a for a in ACTIONS if a in data]
    if len(actions) != 1:
        raise RelayConfigError(where, sorted(data), f"exactly one action of {list(ACTIONS)}")
    action = actions[0]
    clock = data.get("clock", default_clock)
    if clock not in CLOCKS:
        raise RelayConfigError(f"{where}.clock", clock, "'wall' or 'vehicle'")
    link = data.get("link", ALL)
    if isinstance(link, bool) or not isinstance(link, (str, int)):
        raise RelayConfigError(f"{where}.link", link, "a link name or 'all'")
    kw: dict[str, Any] = {"at_s": float(at_s), "action": action, "link": str(link), "clock": clock}
    body = data[action]
    aw = f"{where}.{action}"
    if action in ("cut", "restore"):
        if body is True or body is None:
            body = {}
        if not isinstance(body, Mapping):
            raise RelayConfigError(aw, body, "true or a mapping (direction, for_s)")
        _only_keys(aw, body, ("direction", "for_s") if action == "cut" else ("direction",))
        kw["direction"] = check_direction(f"{aw}.direction", body.get("direction", BOTH), True)
        if body.get("for_s") is not None:
            _check_time(f"{aw}.for_s", body["for_s"])
            kw["for_s"] = float(body["for_s"])
    elif action == "faults":
        kw["faults"] = _direction_rules(aw, body)
    else:
        kw["inject"] = InjectSpec.from_mapping(aw, body)
    return PlanEvent(**kw)


def _only_keys(where: str, data: Mapping, allowed: Iterable[str]) -> None:
    allowed = tuple(allowed)
    for key in data:
        if key not in allowed:
            raise RelayConfigError(f"{where}.{key}", data[key], f"one of the keys {list(allowed)}")


def _check_time(where: str, value: object) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or not 0 <= value <= MAX_TIME_S
    ):
        raise RelayConfigError(where, value, "a time in seconds >= 0")
