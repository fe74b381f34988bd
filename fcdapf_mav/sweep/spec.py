"""The sweep spec: which scenarios to draw, which algorithms to fly, on which vehicle model.

A spec is YAML; every key is optional except ``name`` (defaults below). Ranges are ``[lo, hi]``
(closed; a single number means ``[x, x]``); integer ranges draw integers.

.. code-block:: yaml

    name: paper-vs-geo
    seed: 1                       # scenario i comes from (seed, i) alone
    scenarios: 2000
    algorithms: [fcd, fcdapf, fcd_escape, fcdapf_geo]
    fleet_model:                  # the 12-state model + flight controller for a subset
      scenarios: 200              # scenario indices 0..199 ...
      algorithms: [fcd, fcdapf]   # ... with these algorithms (default: all of the above)
    mavlink:                      # flown by the ground station over MAVLink as well
      scenarios: 30               # scenario indices 0..29: at most fleet_model.scenarios ...
      algorithms: [fcdapf]        # ... of fleet_model.algorithms (default: all of those)
    generator:
      map_side_m: [60, 100]       # square map, 1 m cells (paper cells at 1 m/cell)
      safety_radius_m: 1.5
      vehicle_radius_m: 0.5
      static:
        density: [0.0, 0.2]       # target fraction of the map covered by raw obstacles
        radius_m: [2, 8]          # circle radius / half the longer side of a box
        max_count: 14
        box_fraction: 0.3         # share of boxes (rotated rectangles) among static obstacles
      moving:
        count: [0, 1]             # each crosses the map once, edge to edge, then holds
        speed_m_s: [1.0, 3.0]
        radius_m: [1.5, 3.0]
      formation:
        v_fraction: 0.75          # else explicit goals (the paper's experiments 1-2 style)
        followers_per_side: [1, 3]   # V, eqs 13-16, any heading
        vehicles: [2, 4]          # explicit
        spacing_m: [6, 12]
        half_angle_deg: [30, 60]
      start_separation_m: 4.0
      min_travel_m: 15.0          # every start at least this far from every goal
      max_attempts: 200
    sim:
      dt_s: 0.02
      t_max_s: 150                # upper limit of a run ...
      t_max_per_bound: 4.0        # ... and at most this many lower bounds ...
      t_max_margin_s: 20.0        # ... plus this margin (s)
      stall_stop_s: 10.0          # stop a run in which nothing moved for this long, unformed

``mavlink`` runs are flown by the real ground station (``gcs.runner.Runner``, event-driven
lockstep, pymavlink links over loopback UDP) against the built-in emulator (PX4 flavour), each
with its offline 12-state twin (the ``fleet_model`` run of the same scenario and algorithm): hence
a subset of the ``fleet_model`` runs (``sweep/mavlink.py``). Which runs are flown is no part of a
sweep's identity (counts and algorithms only add or omit runs), so a finished sweep folder can
be given its MAVLink runs afterwards.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from fcdapf_mav.fileformat.problems import FormatError
from fcdapf_mav.fileformat.yaml_reader import read_yaml
from fcdapf_mav.sweep.errors import SweepSpecError

MODELS = ("point_mass", "fleet_model", "mavlink")
"""How a run is flown: the offline simulator with kinematic point masses or the 12-state model;
the ground station over MAVLink against the emulator (the 12-state model behind PX4's
interface)."""


@dataclass(frozen=True)
class Range:
    """Closed interval ``[lo, hi]``."""

    lo: float
    hi: float


@dataclass(frozen=True)
class StaticGen:
    """Static obstacles."""

    density: Range = Range(0.0, 0.2)
    """Target fraction of the map area covered by the raw obstacles."""
    radius_m: Range = Range(2.0, 8.0)
    """Circle radius, or half the longer side of a box (m)."""
    max_count: int = 14
    box_fraction: float = 0.3


@dataclass(frozen=True)
class MovingGen:
    """Moving obstacles: discs crossing the map once at constant speed."""

    count: Range = Range(0, 1)
    speed_m_s: Range = Range(1.0, 3.0)
    radius_m: Range = Range(1.5, 3.0)


@dataclass(frozen=True)
class FormationGen:
    """Formations: a V (eqs 13-16) or explicit goals."""

    v_fraction: float = 0.75
    followers_per_side: Range = Range(1, 3)
    vehicles: Range = Range(2, 4)
    spacing_m: Range = Range(6.0, 12.0)
    half_angle_deg: Range = Range(30.0, 60.0)


@dataclass(frozen=True)
class GeneratorSpec:
    """How scenarios are drawn (module docstring)."""

    map_side_m: Range = Range(60, 100)
    safety_radius_m: float = 1.5
    vehicle_radius_m: float = 0.5
    static: StaticGen = field(default_factory=StaticGen)
    moving: MovingGen = field(default_factory=MovingGen)
    formation: FormationGen = field(default_factory=FormationGen)
    start_separation_m: float = 4.0
    min_travel_m: float = 15.0
    max_attempts: int = 200


@dataclass(frozen=True)
class SimPolicy:
    """Offline-simulator settings of every run."""

    dt_s: float = 0.02
    t_max_s: float = 150.0
    t_max_per_bound: float = 4.0
    t_max_margin_s: float = 20.0
    stall_stop_s: float = 10.0

    def t_max_for(self, bound_s: float) -> float:
        """Run length limit (s) of a scenario whose lower bound is ``bound_s``."""
        return min(self.t_max_s, self.t_max_per_bound * bound_s + self.t_max_margin_s)


@dataclass(frozen=True)
class FleetSubset:
    """Which runs are flown with the 12-state model as well."""

    scenarios: int = 0
    algorithms: tuple[str, ...] = ()


@dataclass(frozen=True)
class MavlinkSubset:
    """Which ``fleet_model`` runs are flown over MAVLink as well (module doc)."""

    scenarios: int = 0
    algorithms: tuple[str, ...] = ()
    """Empty: every algorithm flown on the 12-state model."""


@dataclass(frozen=True)
class RunKey:
    """One run: a scenario index, an algorithm, a vehicle model."""

    scenario_index: int
    algorithm: str
    model: str

    @property
    def run_id(self) -> str:
        """Stable id, unique within a sweep (the Parquet key)."""
        return f"s{self.scenario_index:06d}/{self.algorithm}/{self.model}"

    @property
    def mavlink_dir(self) -> str:
        """A MAVLink run's log folder, relative to the sweep's output folder."""
        return f"mavlink/s{self.scenario_index:06d}/{self.algorithm}"


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec (module docstring)."""

    name: str
    seed: int = 1
    scenarios: int = 10
    algorithms: tuple[str, ...] = ("fcd", "fcdapf", "fcd_escape", "fcdapf_geo")
    fleet_model: FleetSubset = field(default_factory=FleetSubset)
    mavlink: MavlinkSubset = field(default_factory=MavlinkSubset)
    generator: GeneratorSpec = field(default_factory=GeneratorSpec)
    sim: SimPolicy = field(default_factory=SimPolicy)
    source: str = field(default="<mapping>", compare=False)

    def run_keys(self) -> list[RunKey]:
        """Every run of the sweep, scenario-major."""
        keys = []
        fleet_algs = self.fleet_algorithms
        for i in range(self.scenarios):
            keys += [RunKey(i, a, "point_mass") for a in self.algorithms]
            if i < self.fleet_model.scenarios:
                keys += [RunKey(i, a, "fleet_model") for a in fleet_algs]
            if i < self.mavlink.scenarios:
                keys += [RunKey(i, a, "mavlink") for a in self.mavlink_algorithms]
        return keys

    @property
    def fleet_algorithms(self) -> tuple[str, ...]:
        """Algorithms flown on the 12-state model."""
        return self.fleet_model.algorithms or self.algorithms

    @property
    def mavlink_algorithms(self) -> tuple[str, ...]:
        """Algorithms flown over MAVLink."""
        return self.mavlink.algorithms or self.fleet_algorithms

    def to_mapping(self) -> dict[str, Any]:
        """The spec as plain data (ranges as ``[lo, hi]``), for provenance and comparisons."""
        d = asdict(self)
        d.pop("source")
        return json.loads(json.dumps(d, default=list), object_hook=_ranges_as_lists)

    def identity(self) -> dict[str, Any]:
        """What makes two specs the same sweep: everything but the counts (scenario ``i`` does
        not depend on how many are drawn), so a sweep can be extended in place."""
        d = self.to_mapping()
        d.pop("scenarios")
        d["fleet_model"].pop("scenarios")
        d.pop("mavlink")  # adds or omits runs only (module doc); folders from before it match
        return d


def _ranges_as_lists(d: dict[str, Any]) -> Any:
    return [d["lo"], d["hi"]] if set(d) == {"lo", "hi"} else d


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a spec file; raises :class:`SweepSpecError`."""
    path = Path(path)
    try:
        doc = read_yaml(path)
    except FormatError as exc:
        raise SweepSpecError(exc.key_path, exc.value, exc.expected, str(path)) from None
    return spec_from_mapping(doc, source=str(path))


def spec_from_mapping(doc: Any, source: str = "<mapping>") -> SweepSpec:
    """Validate a spec mapping (as loaded from YAML)."""
    from fcdapf_mav.planner.algorithms.registry import available_algorithms

    r = _Reader(source)
    top = r.mapping(doc, "<top>", {f.name for f in fields(SweepSpec)} - {"source"})
    if "name" not in top:
        raise r.fail("name", "<missing>", "a sweep name")
    name = top["name"]
    if not isinstance(name, str) or not name.strip():
        raise r.fail("name", name, "a non-empty string")
    known = available_algorithms()

    def algorithms(raw: Any, path: str) -> tuple[str, ...]:
        if not isinstance(raw, list) or not raw:
            raise r.fail(path, raw, f"a non-empty list of algorithm names from {list(known)}")
        for k, a in enumerate(raw):
            if a not in known:
                raise r.fail(f"{path}[{k}]", a, f"one of {list(known)}")
        if len(set(raw)) != len(raw):
            raise r.fail(path, raw, "each algorithm once")
        return tuple(raw)

    spec = SweepSpec(name=name, source=source)
    kw: dict[str, Any] = {}
    if "seed" in top:
        kw["seed"] = int(r.number(top["seed"], "seed", 0, 2**63 - 1, integer=True))
    if "scenarios" in top:
        kw["scenarios"] = int(r.number(top["scenarios"], "scenarios", 1, 10**7, integer=True))
    if "algorithms" in top:
        kw["algorithms"] = algorithms(top["algorithms"], "algorithms")
    if "fleet_model" in top:
        fm = r.mapping(top["fleet_model"], "fleet_model", {"scenarios", "algorithms"})
        n = int(r.number(fm.get("scenarios", 0), "fleet_model.scenarios", 0, 10**7, integer=True))
        algs: tuple[str, ...] = ()  # empty: every algorithm of the sweep
        if fm.get("algorithms"):
            algs = algorithms(fm["algorithms"], "fleet_model.algorithms")
        kw["fleet_model"] = FleetSubset(n, algs)
    if "mavlink" in top:
        kw["mavlink"] = _mavlink(r, top["mavlink"], algorithms)
    if "generator" in top:
        kw["generator"] = _generator(r, top["generator"])
    if "sim" in top:
        kw["sim"] = r.flat(top["sim"], "sim", SimPolicy(), positive=True)
    spec = SweepSpec(**{**asdict_shallow(spec), **kw})
    _check_mavlink_twins(r, spec)
    if spec.sim.dt_s > 0.1 or abs(0.1 / spec.sim.dt_s - round(0.1 / spec.sim.dt_s)) > 1e-9:
        raise r.fail("sim.dt_s", spec.sim.dt_s, "a divisor of the planner period 0.1 s")
    return spec


def _mavlink(r: _Reader, raw: Any, algorithms: Any) -> MavlinkSubset:
    ml = r.mapping(raw, "mavlink", {"scenarios", "algorithms"})
    n = int(r.number(ml.get("scenarios", 0), "mavlink.scenarios", 0, 10**7, integer=True))
    algs: tuple[str, ...] = ()  # empty: every algorithm of the 12-state subset
    if ml.get("algorithms"):
        algs = algorithms(ml["algorithms"], "mavlink.algorithms")
    return MavlinkSubset(n, algs)


def _check_mavlink_twins(r: _Reader, spec: SweepSpec) -> None:
    """Every MAVLink run has its offline 12-state twin: the subset lies within ``fleet_model``'s
    scenarios and algorithms (and within the sweep's scenarios)."""
    ml = spec.mavlink
    if not ml.scenarios:
        return
    limit = min(spec.fleet_model.scenarios, spec.scenarios)
    if ml.scenarios > limit:
        raise r.fail(
            "mavlink.scenarios",
            ml.scenarios,
            f"at most {limit} (fleet_model.scenarios = {spec.fleet_model.scenarios}, scenarios "
            f"= {spec.scenarios}): each MAVLink run needs its offline 12-state twin",
        )
    fleet = spec.fleet_algorithms
    for k, a in enumerate(ml.algorithms):
        if a not in fleet:
            raise r.fail(
                f"mavlink.algorithms[{k}]",
                a,
                f"one of the algorithms flown on the 12-state model {list(fleet)} (its twin)",
            )


def asdict_shallow(obj: Any) -> dict[str, Any]:
    """Fields of a dataclass as a dict, values not converted (unlike ``dataclasses.asdict``)."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


def _generator(r: _Reader, raw: Any) -> GeneratorSpec:
    g = GeneratorSpec()
    m = r.mapping(raw, "generator", {f.name for f in fields(GeneratorSpec)})
    kw: dict[str, Any] = {}
    for key in ("static", "moving", "formation"):
        if key in m:
            kw[key] = r.flat(m[key], f"generator.{key}", getattr(g, key))
    rest = {k: v for k, v in m.items() if k not in kw}
    g = r.flat(rest, "generator", replace_fields(g, kw))
    st, fm = g.static, g.formation
    if not 0.0 <= st.density.lo <= st.density.hi <= 0.6:
        raise r.fail("generator.static.density", [st.density.lo, st.density.hi], "within [0, 0.6]")
    for path, frac in (
        ("generator.static.box_fraction", st.box_fraction),
        ("generator.formation.v_fraction", fm.v_fraction),
    ):
        if not 0.0 <= frac <= 1.0:
            raise r.fail(path, frac, "a fraction in [0, 1]")
    if fm.followers_per_side.lo < 1 or fm.followers_per_side.hi > 10:
        raise r.fail("generator.formation.followers_per_side", fm.followers_per_side, "in [1, 10]")
    if fm.vehicles.lo < 1:
        raise r.fail("generator.formation.vehicles", fm.vehicles, ">= 1 vehicle")
    if g.map_side_m.lo < 20:
        raise r.fail("generator.map_side_m", g.map_side_m.lo, "at least 20 m")
    return g


def replace_fields(obj: Any, kw: dict[str, Any]) -> Any:
    """``dataclasses.replace`` that tolerates an empty ``kw``."""
    return type(obj)(**{**asdict_shallow(obj), **kw})


class _Reader:
    """Typed reads with key paths in the errors."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, value: object, expected: str) -> SweepSpecError:
        return SweepSpecError(path, value, expected, self.source)

    def mapping(self, raw: Any, path: str, allowed: set[str]) -> dict[str, Any]:
        if not isinstance(raw, dict):
            raise self.fail(path, raw, "a mapping")
        for key in raw:
            if key not in allowed:
                where = key if path == "<top>" else f"{path}.{key}"
                raise self.fail(where, raw[key], f"a known key (one of {sorted(allowed)})")
        return raw

    def number(
        self, raw: Any, path: str, lo: float, hi: float = math.inf, integer: bool = False
    ) -> float:
        ok = isinstance(raw, int | float) and not isinstance(raw, bool)
        if not ok or not math.isfinite(raw) or (integer and raw != int(raw)):
            raise self.fail(path, raw, "an integer" if integer else "a finite number")
        if not lo <= raw <= hi:
            raise self.fail(path, raw, f"a number in [{lo}, {hi}]")
        return float(raw)

    def flat(self, raw: Any, path: str, default: Any, positive: bool = False) -> Any:
        """Numbers, ranges and ints of a flat dataclass, typed after ``default``'s fields."""
        m = self.mapping(raw, path, {f.name for f in fields(default)})
        kw: dict[str, Any] = {}
        lo = 1e-12 if positive else 0.0
        for key, value in m.items():
            cur = getattr(default, key)
            p = f"{path}.{key}"
            if isinstance(cur, Range):
                integer = isinstance(cur.lo, int)
                pair = value if isinstance(value, list) else [value, value]
                if len(pair) != 2:
                    raise self.fail(p, value, "[lo, hi] or a single number")
                a, b = (self.number(x, p, 0.0, integer=integer) for x in pair)
                if a > b:
                    raise self.fail(p, value, "lo <= hi")
                kw[key] = Range(int(a), int(b)) if integer else Range(a, b)
            elif isinstance(cur, int):
                kw[key] = int(self.number(value, p, 1, integer=True))
            else:
                kw[key] = self.number(value, p, lo)
        return replace_fields(default, kw)
