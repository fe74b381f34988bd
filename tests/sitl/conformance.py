"""Running one autopilot's conformance sequences against the emulator or real SITL, and the
checks both halves share.

The emulator half needs no SITL: it runs the sequences against ``fcdapf-sitl`` and compares
with the real autopilot's recorded observations (``recorded/<autopilot>.json``). The real half
(marker ``sitl``) runs the same sequences against real SITL and compares live with the emulator
and with the record; ``FCDAPF_SITL_RECORD=1`` rewrites the record from the live run instead.
Keys listed in docs/emulator.md's table of deliberate differences are checked against their
documented values; every other key must be equal. :class:`ConformanceSuite` holds these tests
once; each autopilot's test module subclasses it with that autopilot's facts.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import pytest

from .emulator_process import emulator_process
from .mavclient import VehicleClient
from .observe import Observations, compare, deliberate_differences, load_recorded, save_recorded

RECORD_ENV = "FCDAPF_SITL_RECORD"
Run = Callable[[VehicleClient], Observations]


@dataclass(frozen=True)
class Session:
    """One boot: how to start it (emulator config / real-SITL env) and what to run on it."""

    name: str
    run: Run
    emulator_config: dict[str, Any] = field(default_factory=dict)
    real_env: dict[str, str] = field(default_factory=dict)


def merge(autopilot: str, parts: Sequence[Observations]) -> Observations:
    """One record from the records of several boots."""
    out = Observations(autopilot)
    for part in parts:
        for key, value in part.items():
            out.put(key, value)
        out.sequences += part.sequences
        out.wall_s.update(part.wall_s)
    return out


def run_on_emulator(
    autopilot: str, sessions: Sequence[Session], workdir: Path, base: dict[str, Any]
) -> Observations:
    """Every session against its own ``fcdapf-sitl`` process."""
    parts = []
    for s in sessions:
        cfg = {**base, **s.emulator_config}
        params = {**base.get("params", {}), **s.emulator_config.get("params", {})}
        if params:
            cfg["params"] = params
        with emulator_process(autopilot, workdir, **cfg) as (conn, _proc):
            c = VehicleClient(conn)
            try:
                parts.append(s.run(c))
            finally:
                c.close()
    return merge(autopilot, parts)


def run_on_real(
    autopilot: str,
    sessions: Sequence[Session],
    real_sitl: Callable[..., Any],
    home: tuple[float, float, float],
    speedup: float,
) -> tuple[Observations, list[Any]]:
    """Every session against a fresh boot of real SITL; also returns the booted sets."""
    parts, fleets = [], []
    for s in sessions:
        fleet = real_sitl(autopilot, [home], speedup, env=s.real_env)
        fleets.append(fleet)
        c = VehicleClient(fleet.connection_strings[0])
        try:
            parts.append(s.run(c))
            fleet.measured_ratio = fleet.speed_ratio(c.conn)
        finally:
            c.close()
            fleet.stop()
    return merge(autopilot, parts), fleets


def check_emulator(autopilot: str, emulator: Observations) -> str:
    """Emulator vs the recorded real facts; returns the report, raises on any difference."""
    recorded = load_recorded(autopilot)
    result = compare(autopilot, recorded, emulator, side="emulator")
    assert result.ok(), f"{autopilot}: emulator vs recorded real SITL\n{result.report()}"
    return result.report()


def check_real(autopilot: str, real: Observations, emulator: Observations) -> str:
    """Live real SITL vs the live emulator, and vs its own record (or rewrite the record)."""
    if os.environ.get(RECORD_ENV) == "1":
        path = save_recorded(real)
        assert load_recorded(autopilot) == dict(real), f"{path} not written as observed"
    recorded = load_recorded(autopilot)
    stale = {
        k: (recorded.get(k), real.get(k))
        for k in set(recorded) | set(real)
        if recorded.get(k) != real.get(k)
    }
    assert not stale, (
        f"real {autopilot} SITL no longer matches tests/sitl/recorded/{autopilot}.json "
        f"(rerun with {RECORD_ENV}=1 once the change is understood): {stale}"
    )
    result = compare(autopilot, real, emulator, side="real")
    assert result.ok(), f"{autopilot}: real SITL vs emulator\n{result.report()}"
    return result.report()


def describe_real_run(label: str, real: Observations, fleets: Sequence[Any], speedup: float) -> str:
    """One line on how real SITL ran (boot wall time, achieved ratio, wall time per sequence):
    the numbers to look at first when a real run is slow or flaky."""
    boots = [round(f.boot_wall_s, 2) for f in fleets]
    ratios = [round(f.measured_ratio or 0.0, 2) for f in fleets]
    walls = {k: round(v, 1) for k, v in real.wall_s.items()}
    return (
        f"real {label} SITL: boot {boots} s, ratio {ratios} at {speedup} "
        f"; sequences (wall s): {walls}"
    )


def check_deliberate_record(autopilot: str) -> None:
    """The real values docs/emulator.md gives for each deliberate difference are the recorded
    ones, and every such key is in the record: the table cannot drift from what SITL does."""
    recorded = load_recorded(autopilot)
    table = {k: e for (ap, k), e in deliberate_differences().items() if ap == autopilot}
    wrong = {k: (e.real, recorded.get(k)) for k, e in table.items() if recorded.get(k) != e.real}
    assert not wrong, f"docs/emulator.md real values differ from recorded/{autopilot}.json: {wrong}"
    missing = deliberate_keys_are_observed(autopilot)
    assert not missing, f"deliberate-difference keys not in recorded/{autopilot}.json: {missing}"


def check_counts(autopilot: str, emulator: Observations, sequences: int) -> str:
    """Sequences run and cases compared (union of emulator and record keys); every case the
    emulator shows was also seen on real SITL. Returns the counts as a line."""
    recorded = load_recorded(autopilot)
    cases = set(emulator) | set(recorded)
    assert len(emulator.sequences) == sequences, (
        f"{autopilot}: {len(emulator.sequences)} sequences run, expected {sequences}"
    )
    unseen = set(emulator) - set(recorded)
    assert not unseen, f"{autopilot}: cases never seen on real SITL: {sorted(unseen)}"
    return f"{autopilot}: {len(emulator.sequences)} sequences, {len(cases)} cases"


def deliberate_keys_are_observed(autopilot: str) -> list[str]:
    """Deliberate-difference keys of ``autopilot`` that the record does not contain."""
    recorded = load_recorded(autopilot)
    table = deliberate_differences()
    return [
        key
        for (ap, key), entry in table.items()
        if ap == autopilot and key not in recorded and entry.real is not None
    ]


class ConformanceSuite:
    """The conformance tests of one autopilot, written once. A test module subclasses it as
    ``Test<Autopilot>`` and sets the class attributes; pytest collects the inherited tests and
    runs each half's sessions once per class."""

    autopilot: ClassVar[str]
    label: ClassVar[str]
    """The autopilot's name as people write it (``PX4``), for the real-run summary."""
    home: ClassVar[tuple[float, float, float]]
    real_speedup: ClassVar[float]
    """What real SITL is asked for (ArduPilot ``--speedup``, PX4 ``--speed-factor``)."""
    emulator: ClassVar[dict[str, Any]]
    """The emulator config every session starts from (``fcdapf-sitl --config``)."""
    sessions: ClassVar[tuple[Session, ...]]
    sequences: ClassVar[int]
    """How many sequences the sessions run (a sequence lost or added shows here)."""

    @pytest.fixture(scope="class")
    @classmethod
    def emulator_obs(cls, tmp_path_factory: pytest.TempPathFactory) -> Observations:
        workdir = tmp_path_factory.mktemp(f"emu-{cls.autopilot}")
        return run_on_emulator(cls.autopilot, cls.sessions, workdir, cls.emulator)

    @pytest.fixture(scope="class")
    @classmethod
    def real_obs(cls, real_sitl: Callable[..., Any]) -> Observations:
        obs, fleets = run_on_real(
            cls.autopilot, cls.sessions, real_sitl, cls.home, cls.real_speedup
        )
        print(describe_real_run(cls.label, obs, fleets, cls.real_speedup))
        return obs

    def test_emulator_matches_the_real_record(self, emulator_obs: Observations) -> None:
        print(check_emulator(self.autopilot, emulator_obs))

    def test_deliberate_differences_match_the_record(self) -> None:
        check_deliberate_record(self.autopilot)

    @pytest.mark.sitl
    def test_real_matches_emulator_and_record(
        self, real_obs: Observations, emulator_obs: Observations
    ) -> None:
        print(check_real(self.autopilot, real_obs, emulator_obs))

    def test_sequences_and_cases_are_counted(self, emulator_obs: Observations) -> None:
        """The numbers the issue asks for: sequences run and cases compared (union of keys)."""
        print(check_counts(self.autopilot, emulator_obs, self.sequences))


__all__ = [
    "RECORD_ENV",
    "ConformanceSuite",
    "Session",
    "check_counts",
    "check_deliberate_record",
    "check_emulator",
    "check_real",
    "deliberate_keys_are_observed",
    "describe_real_run",
    "merge",
    "run_on_emulator",
    "run_on_real",
]
