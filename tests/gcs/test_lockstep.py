"""Lockstep is deterministic: the same mission flown twice is the same flight, bit for bit.

Two runs of experiment 1 on the event-driven lockstep driver (``gcs.lockstep``), one as fast as
the work, one paced at ``PACED_SPEEDUP`` x the wall clock at most (``fcdapf-gcs --speedup K``),
over real loopback UDP through the pymavlink links: every message each side sent, in the order each
vehicle's stream has it, with its vehicle time and payload, is identical, and so are the CSVs
exported from the ``.tlog`` and the run's figures. The only field allowed to differ is the one
that is wall time by design: SYSTEM_TIME's Unix time (the emulator reports the computer's
clock, as PX4 does), and the CSV's ``t_unix_s`` column (the run's start on the wall clock).
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from fcdapf_mav.logs.tlog import read_tlog

from .conftest import Flight, fly, load, mission_doc

PACED_SPEEDUP = 10.0
"""The paced run's speed-up: below what the unpaced flight reaches on a quiet machine."""

WALL_CLOCK_MESSAGES = {"SYSTEM_TIME"}
"""Messages whose payload is the computer's Unix time."""
STAMP_SLACK_US = 2
"""A ``.tlog`` stamps Unix microseconds (run start on the wall clock + vehicle time), rounded:
the same vehicle instant reads 1 us apart in two runs. Ticks are 10,000 us apart."""


def _streams(flight: Flight) -> dict[tuple[int, int | None], list[tuple[int, str, bytes]]]:
    """Per (source system, target system): (vehicle time in us, type, payload) of every
    message in the run's ``.tlog``, in file order."""
    run_dir = flight.result.run_dir
    epoch = flight.runner.tlog.start_epoch_s
    out: dict[tuple[int, int | None], list[tuple[int, str, bytes]]] = {}
    for rec in read_tlog(run_dir / "mav.tlog"):
        m = rec.msg
        if m.get_type() in WALL_CLOCK_MESSAGES:
            continue
        key = (m.get_srcSystem(), getattr(m, "target_system", None))
        t_us = round((rec.t_unix_s - epoch) * 1e6)
        out.setdefault(key, []).append((t_us, m.get_type(), bytes(m.get_payload())))
    return out


def _csv_without_wall_time(path: Path) -> list[list[str]]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    drop = rows[0].index("t_unix_s")
    return [r[:drop] + r[drop + 1 :] for r in rows]


@pytest.mark.timeout(180)
def test_lockstep_flies_the_same_flight_bit_for_bit(flights, tmp_path: Path) -> None:
    first = flights.get("v_formation.yaml", "fcdapf", lockstep=True)
    mission = load(mission_doc("v_formation.yaml", "fcdapf"), tmp_path)
    second = fly(mission, PACED_SPEEDUP, lockstep=True, pace=True)
    assert first.runner.driver is not None and second.runner.driver is not None
    # the pace held vehicle time back at least while the vehicles only waited (boot, take-off),
    # and the run never ran ahead of it
    assert second.runner.driver.pace is not None and second.runner.driver.pace.waits > 0
    assert second.result.span.achieved_speedup <= PACED_SPEEDUP * 1.02
    assert first.result.ok and second.result.ok, (first.result.reason, second.result.reason)
    assert first.runner.driver.stalls == 0 and second.runner.driver.stalls == 0

    a, b = _streams(first), _streams(second)
    assert set(a) == set(b)
    for key in a:
        assert len(a[key]) == len(b[key]), key
        for i, (x, y) in enumerate(zip(a[key], b[key], strict=True)):
            same = abs(x[0] - y[0]) <= STAMP_SLACK_US and x[1:] == y[1:]
            assert same, f"stream {key}: message {i} differs: {x[:2]} vs {y[:2]}"
    # telemetry, commands and setpoints of every vehicle are in there
    for sysid in (1, 2, 3):
        kinds = {t for _, t, _ in a[(sysid, None)]} | {t for _, t, _ in a[(255, sysid)]}
        assert {"LOCAL_POSITION_NED", "SET_POSITION_TARGET_LOCAL_NED", "COMMAND_LONG"} <= kinds

    for v in first.mission.vehicles:
        name = f"vehicle_{v.name}.csv"
        rows = _csv_without_wall_time(first.result.run_dir / name)
        assert len(rows) > 1000, name
        assert rows == _csv_without_wall_time(second.result.run_dir / name), name
    assert first.result.first_formed_s == second.result.first_formed_s
    assert first.result.min_separation_m == second.result.min_separation_m
    assert first.result.plan_ticks == second.result.plan_ticks
    assert first.runner.driver.advances == second.runner.driver.advances
    # the last party to wait drives: every planning tick's advance ran in the runner's own
    # thread, none handed over to the driver's
    assert first.runner.driver.advances_by.get("runner", 0) >= first.result.plan_ticks
