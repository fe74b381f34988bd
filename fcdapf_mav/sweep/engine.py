"""Run a sweep on Dask (``dask.distributed``): a local cluster by default, or any scheduler.

The tasks: one ``generate_scenario`` task per scenario still needed, and one ``run_one`` task per
(scenario, algorithm, model) run not yet on disk, depending on its scenario's task. They are
submitted as a sliding window, ``WINDOW_PER_WORKER`` runs in flight per worker, scenario by
scenario: the scheduler and the client hold a few dozen tasks however long the sweep (all 8,800
of a 2,000-scenario sweep at once cost the client most of a core and a gigabyte a minute). The
client collects rows as they finish and writes them in Parquet parts (``store``) every
``flush_every`` rows or ``flush_interval_s``, whichever comes first, and at the end.

* **Resume**: runs whose id is already in the folder are not submitted, so a stopped sweep picks
  up where it left off; extending ``scenarios`` in the spec adds runs to the same folder.
* **A worker that dies** (killed, out of memory) loses only what it was computing: the scheduler
  reruns that task on another worker (``distributed`` retries a task up to
  ``distributed.scheduler.allowed-failures`` worker deaths), and results already gathered are
  safe in the client. A run that keeps killing workers is reported as ``lost`` and not written,
  so the next resume retries it.
* **MAVLink runs** (model ``mavlink``, ``sweep/mavlink.py``) are tasks like the others: each
  flies the ground station and the emulator inside its worker process, on its own loopback
  ports, and writes its log folder under ``out_dir/mavlink/``.
* **Stop** (``stop`` event set, e.g. by Ctrl-C in the CLI): the runs in flight are cancelled, the
  buffered rows are written, the cluster is closed.

Only loopback addresses are used by the local cluster (``127.0.0.1``).
"""

from __future__ import annotations

import collections
import hashlib
import itertools
import json
import logging
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fcdapf_mav.sweep.errors import OutputDirError
from fcdapf_mav.sweep.generator import generate_scenario
from fcdapf_mav.sweep.spec import RunKey, SweepSpec
from fcdapf_mav.sweep.store import ResultStore
from fcdapf_mav.sweep.task import run_one

logger = logging.getLogger(__name__)

WINDOW_PER_WORKER = 4
"""Runs in flight per worker: enough that no worker waits for the client, few enough that the
scheduler's and the client's bookkeeping stays small."""


@dataclass(frozen=True)
class SweepOutcome:
    """What one call of :func:`run_sweep` did."""

    total: int
    """Runs in the spec."""
    already_done: int
    """Runs found on disk at the start (skipped)."""
    completed: int
    """Runs finished and written by this call (status ok or error)."""
    errors: int
    """Of ``completed``, runs whose simulation raised (``status = "error"`` rows)."""
    lost: int
    """Runs whose task was lost with its workers (not written: a resume retries them)."""
    stopped: bool
    """The sweep was stopped before every run finished."""
    wall_time_s: float
    workers: int
    """Workers of the cluster at the start."""

    @property
    def runs_per_s(self) -> float:
        """Throughput of this call (runs / wall second)."""
        return self.completed / self.wall_time_s if self.wall_time_s > 0 else 0.0


def _client(workers: int | None, scheduler: str | None) -> tuple[Any, Any]:
    """``(client, cluster or None)``; the caller closes both."""
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="30s"), None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=":0",  # the scheduler's HTTP routes: a free port, on loopback too
        silence_logs=logging.WARNING,
    )
    return Client(cluster), cluster


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    stop: threading.Event | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    flush_every: int = 100,
    flush_interval_s: float = 10.0,
    mavlink_logs: str = "tlog",
) -> SweepOutcome:
    """Run every run of ``spec`` not yet in ``out_dir`` (module doc).

    Args:
        spec: the sweep.
        out_dir: output folder (created; a folder of another spec is refused).
        workers: local-cluster worker processes (default: every core). Ignored with ``scheduler``.
        scheduler: address of a running Dask scheduler (``tcp://HOST:PORT``).
        progress: draw a progress bar (rate, ETA) on stderr.
        stop: set it to stop the sweep; the rows already gathered are written.
        on_result: called in the client with every finished row.
        flush_every: write a Parquet part after this many rows ...
        flush_interval_s: ... or after this long (s).
        mavlink_logs: what each MAVLink run keeps in ``out_dir/mavlink/SCENARIO/ALGORITHM``:
            ``tlog`` | ``all`` | ``none`` (``sweep/mavlink.py``). The workers write there, so
            with ``scheduler`` ``out_dir`` must be where they see it too (a shared folder), or
            ``none``.
    """
    from distributed import wait
    from tqdm import tqdm

    from fcdapf_mav.sweep.mavlink import LOGS

    if mavlink_logs not in LOGS:
        raise OutputDirError(f"mavlink_logs = {mavlink_logs!r}: expected one of {list(LOGS)}")
    t0 = time.perf_counter()
    out_path = str(Path(out_dir).resolve())
    store = ResultStore(Path(out_dir), spec).open()
    keys = spec.run_keys()
    done = store.done_run_ids()
    todo = [k for k in keys if k.run_id not in done]
    already = len(keys) - len(todo)
    if not todo:
        return SweepOutcome(len(keys), already, 0, 0, 0, False, time.perf_counter() - t0, 0)
    stop = stop or threading.Event()
    client, cluster = _client(workers, scheduler)
    n_workers = len(client.scheduler_info()["workers"])
    completed = errors = lost = 0
    bar = tqdm(
        total=len(keys),
        initial=already,
        desc=spec.name,
        unit="run",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        # keys unique to this sweep and folder: a shared scheduler never mixes two sweeps' tasks
        ident = json.dumps([spec.identity(), str(Path(out_dir).resolve())], sort_keys=True)
        tag = hashlib.sha256(ident.encode()).hexdigest()[:12]
        todo.sort(key=lambda k: k.scenario_index)  # scenario-major: one scenario task at a time
        left = collections.Counter(k.scenario_index for k in todo)
        gens: dict[int, Any] = {}
        queue = iter(todo)
        window = max(1, WINDOW_PER_WORKER * n_workers)
        runs: dict[Any, RunKey] = {}

        def submit_more() -> None:
            for k in itertools.islice(queue, window - len(runs)):
                i = k.scenario_index
                if i not in gens:
                    gens[i] = client.submit(
                        generate_scenario,
                        spec.generator,
                        spec.sim,
                        spec.seed,
                        i,
                        key=f"gen-{tag}-{i}",
                    )
                extra = (out_path, mavlink_logs) if k.model == "mavlink" else ()
                fut = client.submit(
                    run_one, gens[i], k.algorithm, k.model, *extra, key=f"run-{tag}-{k.run_id}"
                )
                runs[fut] = k
                left[i] -= 1
                if not left[i]:
                    del gens[i]  # its runs hold the scenario's future; released with the last

        submit_more()
        last_flush = time.monotonic()
        while runs:
            if stop.is_set():
                logger.info("stop requested: cancelling %d runs in flight", len(runs))
                client.cancel(list(runs))
                break
            try:
                finished, _ = wait(list(runs), timeout=0.5, return_when="FIRST_COMPLETED")
            except TimeoutError:
                finished = set()
            for fut in finished:
                k = runs.pop(fut)
                row = _row_of(fut, k)
                if row is None:
                    lost += 1
                else:
                    store.add(row)
                    completed += 1
                    errors += row["status"] != "ok"
                    if on_result is not None:
                        on_result(row)
                fut.release()
                bar.update(1)
                bar.set_postfix(errors=errors, lost=lost, refresh=False)
            submit_more()
            now = time.monotonic()
            if store.buffered >= flush_every or (
                store.buffered and now - last_flush >= flush_interval_s
            ):
                store.flush()
                last_flush = now
    finally:
        store.flush()
        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return SweepOutcome(
        total=len(keys),
        already_done=already,
        completed=completed,
        errors=errors,
        lost=lost,
        stopped=bool(runs),
        wall_time_s=time.perf_counter() - t0,
        workers=n_workers,
    )


def _row_of(fut: Any, key: RunKey) -> dict[str, Any] | None:
    """The row of a finished future; an error row if its scenario could not be generated;
    ``None`` if its task was lost with the workers that ran it."""
    from distributed import KilledWorker

    if fut.status == "finished":
        return fut.result()
    exc = fut.exception()
    if isinstance(exc, KilledWorker):
        logger.warning("%s lost: %s", key.run_id, exc)
        return None
    logger.warning("%s failed: %s", key.run_id, exc)
    return {
        "run_id": key.run_id,
        "scenario_id": f"s{key.scenario_index:06d}",
        "scenario_index": key.scenario_index,
        "algorithm": key.algorithm,
        "model": key.model,
        "status": "error",
        "error": f"{type(exc).__name__}: {exc}"[:2000],
    }
