"""A small sweep end to end on a real local Dask cluster: results, stop and resume, a worker
killed mid-sweep, and the same runs computed without Dask."""

from __future__ import annotations

import json
import os
import signal
import threading

import numpy as np
import pyarrow.parquet as pq
import pytest
from distributed import Client, LocalCluster

from fcdapf_mav.sweep.engine import run_sweep
from fcdapf_mav.sweep.generator import generate_scenario
from fcdapf_mav.sweep.store import PROVENANCE_KEY, ResultStore, read_runs
from fcdapf_mav.sweep.task import run_one

VOLATILE = {"wall_time_s"}
"""Columns that depend on the machine, not on the run."""


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes on loopback, shared by the tests (``run_sweep(scheduler=...)``)."""
    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=":0",
    ) as c:
        yield c


def _ids(out_dir) -> list[str]:
    return read_runs(out_dir).column("run_id").to_pylist()


def test_sweep_end_to_end(cluster, tiny_spec, tmp_path) -> None:
    out = run_sweep(tiny_spec, tmp_path, scheduler=cluster.scheduler_address)
    keys = [k.run_id for k in tiny_spec.run_keys()]
    assert (out.total, out.completed, out.already_done, out.lost, out.stopped) == (
        len(keys),
        len(keys),
        0,
        0,
        False,
    )
    table = read_runs(tmp_path)
    assert sorted(table.column("run_id").to_pylist()) == sorted(keys)
    rows = {r["run_id"]: r for r in table.to_pylist()}
    for r in rows.values():
        assert r["status"] == "ok", r["error"]
        assert r["bound_s"] > 0
        if r["formed"]:
            assert r["ratio"] == pytest.approx(r["settled_s"] / r["bound_s"])
            assert r["first_formed_s"] <= r["settled_s"]
        assert r["success"] == (
            r["formed"] and r["vehicle_collisions"] + r["obstacle_collisions"] == 0
        )
        assert (r["energy_total_j"] is not None) == (r["model"] == "fleet_model")
        assert r["failure_mode"] in {"none", "trapped", "collision", "timeout"}
        assert r["formed"] or r["failure_mode"] != "none"
        assert len(r["path_length_m"]) == len(r["shortest_path_m"]) == r["n_vehicles"]
        if r["formed"]:  # it flew at least its lower bound, less the 1 m tolerance
            assert np.all(np.asarray(r["path_length_m"]) >= np.asarray(r["shortest_path_m"]) - 1.0)
    # provenance travels with every part
    part = ResultStore(tmp_path, tiny_spec).parts()[0]
    prov = json.loads(pq.read_schema(part).metadata[PROVENANCE_KEY])
    assert prov["spec"]["name"] == "tiny" and prov["seed"] == tiny_spec.seed
    assert prov["version"] and prov["git_revision"]
    # the distributed rows are the rows of the same runs computed here, without Dask
    for key in tiny_spec.run_keys()[:3]:
        gen = generate_scenario(
            tiny_spec.generator, tiny_spec.sim, tiny_spec.seed, key.scenario_index
        )
        local = run_one(gen, key.algorithm, key.model)
        remote = rows[key.run_id]
        for col, value in local.items():
            if col in VOLATILE:
                continue
            if isinstance(value, float):
                assert remote[col] == pytest.approx(value, rel=1e-12), col
            else:
                assert remote[col] == value, col
    # nothing left to do: a second call submits nothing
    again = run_sweep(tiny_spec, tmp_path, scheduler=cluster.scheduler_address)
    assert (again.completed, again.already_done) == (0, len(keys))


def test_stop_then_resume_redoes_nothing(cluster, tiny_spec, tmp_path) -> None:
    stop = threading.Event()
    seen: list[str] = []

    def on_result(row: dict) -> None:
        seen.append(row["run_id"])
        if len(seen) == 2:
            stop.set()

    first = run_sweep(
        tiny_spec, tmp_path, scheduler=cluster.scheduler_address, stop=stop, on_result=on_result
    )
    assert first.stopped
    on_disk = _ids(tmp_path)
    assert sorted(on_disk) == sorted(seen) and 2 <= len(on_disk) < first.total
    done_now: list[str] = []
    second = run_sweep(
        tiny_spec,
        tmp_path,
        scheduler=cluster.scheduler_address,
        on_result=lambda r: done_now.append(r["run_id"]),
    )
    assert not second.stopped and second.already_done == len(on_disk)
    assert set(done_now).isdisjoint(on_disk)  # nothing finished before was run again
    final = _ids(tmp_path)
    assert sorted(final) == sorted(k.run_id for k in tiny_spec.run_keys())  # each run once


def test_a_killed_worker_loses_only_its_run_in_flight(cluster, tiny_spec, tmp_path) -> None:
    client = Client(cluster.scheduler_address)
    try:
        pids = client.run(os.getpid)  # {worker address: pid}
    finally:
        client.close()
    victim = max(pids.values())
    killed: list[int] = []

    def on_result(row: dict) -> None:
        if not killed:
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)

    out = run_sweep(tiny_spec, tmp_path, scheduler=cluster.scheduler_address, on_result=on_result)
    assert killed
    assert (out.completed, out.lost, out.errors) == (out.total, 0, 0)
    ids = _ids(tmp_path)
    assert sorted(ids) == sorted(k.run_id for k in tiny_spec.run_keys())
    assert len(ids) == len(set(ids))
    # the cluster heals: the nanny restarted the worker
    client = Client(cluster.scheduler_address)
    try:
        client.wait_for_workers(2, timeout=60)
        assert victim not in client.run(os.getpid).values()
    finally:
        client.close()


def test_a_window_of_one_run_per_worker_still_runs_everything(
    cluster, tiny_spec, tmp_path, monkeypatch
) -> None:
    """The sliding window refills as runs finish, across scenarios (2 runs in flight here)."""
    from fcdapf_mav.sweep import engine

    monkeypatch.setattr(engine, "WINDOW_PER_WORKER", 1)
    seen: list[str] = []
    out = run_sweep(
        tiny_spec,
        tmp_path,
        scheduler=cluster.scheduler_address,
        on_result=lambda row: seen.append(row["run_id"]),
    )
    keys = sorted(k.run_id for k in tiny_spec.run_keys())
    assert (out.completed, out.lost, out.stopped) == (len(keys), 0, False)
    assert sorted(seen) == sorted(_ids(tmp_path)) == keys
    assert {r["status"] for r in read_runs(tmp_path).to_pylist()} == {"ok"}
