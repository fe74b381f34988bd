"""MAVLink runs of a sweep: the real ground station against the real emulator over loopback UDP,
as a task on a local Dask cluster, beside its offline 12-state twin; resume; the spec key."""

from __future__ import annotations

import pytest

from fcdapf_mav.sweep.engine import run_sweep
from fcdapf_mav.sweep.errors import SweepSpecError
from fcdapf_mav.sweep.generator import generate_scenario
from fcdapf_mav.sweep.report import write_report
from fcdapf_mav.sweep.spec import spec_from_mapping
from fcdapf_mav.sweep.store import read_runs
from fcdapf_mav.sweep.task import run_one

TWIN_TOLERANCE = 0.10
"""|MAVLink - twin| / twin on first formed. The ground station plans at 20 Hz, its twin every
0.1 s: the planning rate alone moves the first-formed time by a few per cent (4 % on this
scenario, up to 10 % on the dev sweep's)."""
RATE_TWIN_TOLERANCE_S = 0.25
"""|MAVLink - the 12-state model at 20 Hz| on first formed (s): with the rate the same, what is
left is the stack (takeoff hover before the planning start, float32 on the wire, telemetry every
50 ms sampled by the formation detector): a few telemetry periods; measured 0.08 s here."""


def _spec(mapping: dict, **changes) -> object:
    """One easy scenario (3 vehicles, small map, no moving obstacle) with ``fcdapf_geo``, on
    point masses, the 12-state model and over MAVLink."""
    doc = {
        **mapping,
        "scenarios": 1,
        "algorithms": ["fcdapf_geo"],
        "fleet_model": {"scenarios": 1},
        "mavlink": {"scenarios": 1},
        **changes,
    }
    return spec_from_mapping(doc, source="tests/sweep/test_sweep_mavlink.py")


def test_a_mavlink_run_on_dask_matches_its_twin_and_is_not_redone(tiny_mapping, tmp_path) -> None:
    spec = _spec(tiny_mapping)
    out = run_sweep(spec, tmp_path, workers=1)
    assert (out.total, out.completed, out.errors, out.lost) == (3, 3, 0, 0)
    rows = {r["model"]: r for r in read_runs(tmp_path).to_pylist()}
    mav, twin = rows["mavlink"], rows["fleet_model"]
    assert mav["status"] == "ok", mav["error"]
    assert mav["run_id"] == "s000000/fcdapf_geo/mavlink"
    assert mav["formed"] and twin["formed"] and mav["rate_twin_formed"]
    assert mav["exit"] == "formed" and mav["failure_mode"] == "none" and mav["success"]
    assert mav["first_formed_s"] == pytest.approx(twin["first_formed_s"], rel=TWIN_TOLERANCE)
    assert abs(mav["first_formed_s"] - mav["rate_twin_first_formed_s"]) <= RATE_TWIN_TOLERANCE_S
    assert mav["ratio"] == pytest.approx(mav["settled_s"] / mav["bound_s"])
    assert mav["vehicle_collisions"] == mav["obstacle_collisions"] == 0
    # separations from the telemetry: the same flight, within the slots' own spacing
    assert mav["min_vehicle_separation_m"] == pytest.approx(
        twin["min_vehicle_separation_m"], abs=0.5
    )
    assert mav["min_obstacle_clearance_m"] > 1.0  # the safety radius, less the vehicle's
    assert len(mav["path_length_m"]) == mav["n_vehicles"] == twin["n_vehicles"]
    assert mav["escapes"] is None and mav["energy_total_j"] is None  # not in the log
    # the run's .tlog is kept (and only it), where the row says
    assert mav["run_dir"] == "mavlink/s000000/fcdapf_geo"
    run_dir = tmp_path / mav["run_dir"]
    assert sorted(p.name for p in run_dir.iterdir()) == ["mav.tlog"]
    tlog = run_dir / "mav.tlog"
    stamp = tlog.stat().st_mtime_ns
    assert tlog.stat().st_size > 10_000
    # resume: nothing left to do, the MAVLink run is not flown again
    flown: list[str] = []
    again = run_sweep(spec, tmp_path, workers=1, on_result=lambda r: flown.append(r["run_id"]))
    assert (again.completed, again.already_done, flown) == (0, 3, [])
    assert tlog.stat().st_mtime_ns == stamp
    # the report compares the pair
    doc = write_report(tmp_path, tmp_path / "docs" / "sweep.md")
    text = doc.read_text()
    assert "## Over MAVLink: the ground station against the emulator" in text
    assert "| `fcdapf_geo` | 1 | 1 | 0 | 0 | 0 | 100.0 % | 100.0 % | 0 |" in text
    assert "Pairs that disagree on formed or on a collision, or failed: 0." in text


def test_a_mavlink_run_that_cannot_start_is_an_error_row(tiny_mapping, tmp_path) -> None:
    """Its log folder cannot be made (the output path is a file): the row says why."""
    spec = _spec(tiny_mapping)
    gen = generate_scenario(spec.generator, spec.sim, spec.seed, 0)
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    row = run_one(gen, "fcdapf_geo", "mavlink", str(blocker))
    assert row["status"] == "error" and row["run_id"] == "s000000/fcdapf_geo/mavlink"
    assert "not-a-folder" in row["error"] and "formed" not in row


@pytest.mark.parametrize(
    ("mavlink", "fleet", "key", "expected"),
    [
        ({"scenarios": 2}, {"scenarios": 1}, "mavlink.scenarios", "at most 1"),
        (
            {"scenarios": 1, "algorithms": ["fcd"]},
            {"scenarios": 1, "algorithms": ["fcdapf_geo"]},
            "mavlink.algorithms[0]",
            "algorithms flown on the 12-state model ['fcdapf_geo']",
        ),
        ({"scenarios": 1, "logs": "none"}, {"scenarios": 1}, "mavlink.logs", "a known key"),
        ({"scenarios": 0.5}, {"scenarios": 1}, "mavlink.scenarios", "an integer"),
    ],
)
def test_the_mavlink_subset_must_have_12_state_twins(
    tiny_mapping, mavlink, fleet, key, expected
) -> None:
    with pytest.raises(SweepSpecError) as err:
        _spec(tiny_mapping, mavlink=mavlink, fleet_model=fleet, algorithms=["fcd", "fcdapf_geo"])
    assert err.value.key_path == key and expected in err.value.expected


def test_mavlink_runs_are_no_part_of_a_sweeps_identity(tiny_mapping) -> None:
    """A finished sweep folder can be given its MAVLink runs afterwards."""
    without = _spec(tiny_mapping, mavlink={"scenarios": 0})
    with_runs = _spec(tiny_mapping)
    assert without.identity() == with_runs.identity()
    assert [k.model for k in with_runs.run_keys()] == ["point_mass", "fleet_model", "mavlink"]
