"""Sweep results on disk: Parquet parts with provenance, written atomically, read for resume.

Layout of an output folder::

    DIR/sweep.json              manifest: spec, seed, provenance (written once, checked on resume)
    DIR/runs/part-000001.parquet one file per flush; a run id appears in exactly one part
    DIR/runs/part-000002.parquet ...

Each part is written to a hidden temporary name and renamed, so a sweep killed at any instant
leaves only whole parts (readers ignore names starting with ``.``). Every part carries the same
provenance as Parquet key-value metadata (``fcdapf.provenance``: package version, git revision,
spec, seed), so a part copied elsewhere still says where it came from. Resume = the run ids of
the parts already there.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from fcdapf_mav.sweep.errors import OutputDirError
from fcdapf_mav.sweep.spec import SweepSpec

logger = logging.getLogger(__name__)

MANIFEST_FORMAT = "fcdapf-sweep 1"
PROVENANCE_KEY = b"fcdapf.provenance"

_f64, _i64, _str, _bool = pa.float64(), pa.int64(), pa.string(), pa.bool_()
SCHEMA = pa.schema(
    [
        ("run_id", _str),
        ("scenario_id", _str),
        ("scenario_index", _i64),
        ("algorithm", _str),
        ("model", _str),
        ("status", _str),
        ("error", _str),
        ("exit", _str),
        ("formed", _bool),
        ("success", _bool),
        ("failure_mode", _str),
        ("trapped_vehicles", _i64),
        ("first_formed_s", _f64),
        ("settled_s", _f64),
        ("held_fraction", _f64),
        ("bound_s", _f64),
        ("ratio", _f64),
        ("ratio_first", _f64),
        ("path_length_m", pa.list_(_f64)),
        ("shortest_path_m", pa.list_(_f64)),
        ("path_length_total_m", _f64),
        ("path_ratio", _f64),
        ("min_vehicle_separation_m", _f64),
        ("min_obstacle_clearance_m", _f64),
        ("vehicle_collisions", _i64),
        ("obstacle_collisions", _i64),
        ("safety_violations", _i64),
        ("escapes", _i64),
        ("overrides", _i64),
        ("delta_v_total_m_s", _f64),
        ("energy_total_j", _f64),
        ("sim_time_s", _f64),
        ("wall_time_s", _f64),
        ("map_side_m", _f64),
        ("n_vehicles", _i64),
        ("n_static", _i64),
        ("n_moving", _i64),
        ("density", _f64),
        ("formation", _str),
        ("followers_left", _i64),
        ("followers_right", _i64),
        ("heading_deg", _f64),
        ("run_dir", _str),
        ("rate_twin_formed", _bool),
        ("rate_twin_first_formed_s", _f64),
        ("rate_twin_collisions", _i64),
    ]
)
"""Columns of the runs table (``task.run_one`` rows); units in the names. The last four are
``mavlink`` rows' only (null elsewhere, and in parts written before them): the run's log folder
relative to the sweep folder, and the offline 12-state model flown at the ground station's
planning rate (``sweep/mavlink.py``)."""


def git_revision(path: Path | None = None) -> str:
    """``git describe``-like revision of the package source (``+dirty`` if modified), or
    ``"unknown"`` outside a checkout."""
    cwd = path or Path(__file__).resolve().parent
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10
        )
        if rev.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=10,
        )
        return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(spec: SweepSpec) -> dict[str, Any]:
    """What produced the results: package version, git revision, spec, seed, environment."""
    try:
        version = metadata.version("fcdapf-mav")
    except metadata.PackageNotFoundError:
        version = "unknown"
    return {
        "package": "fcdapf-mav",
        "version": version,
        "git_revision": git_revision(),
        "spec": spec.to_mapping(),
        "spec_source": spec.source,
        "seed": spec.seed,
        "python": platform.python_version(),
        "numpy": metadata.version("numpy"),
        "created_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }


class ResultStore:
    """The output folder of one sweep (module docstring)."""

    def __init__(self, out_dir: Path, spec: SweepSpec) -> None:
        self.out_dir = Path(out_dir)
        self.runs_dir = self.out_dir / "runs"
        self.spec = spec
        self.provenance = provenance(spec)
        self._buffer: list[dict[str, Any]] = []

    def open(self) -> ResultStore:
        """Create the folder, or check that the one there holds the same sweep."""
        manifest = self.out_dir / "sweep.json"
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError) as exc:
                raise OutputDirError(f"{manifest}: unreadable sweep manifest ({exc})") from None
            if old.get("identity") != self.spec.identity():
                raise OutputDirError(
                    f"{self.out_dir} holds sweep {old.get('spec', {}).get('name')!r} of a "
                    f"different spec (generator, algorithms, seed or sim differ); resume it with "
                    f"its own spec or write to a new --out folder"
                )
            if old.get("spec") != self.spec.to_mapping():
                old["spec"] = self.spec.to_mapping()  # counts changed: the sweep was extended
                _write_text_atomic(manifest, json.dumps(old, indent=2))
        else:
            self.runs_dir.mkdir(parents=True, exist_ok=True)
            doc = {
                "format": MANIFEST_FORMAT,
                "spec": self.spec.to_mapping(),
                "identity": self.spec.identity(),
                "provenance": self.provenance,
            }
            _write_text_atomic(manifest, json.dumps(doc, indent=2))
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        return self

    def parts(self) -> list[Path]:
        """The finished part files, in write order."""
        return sorted(self.runs_dir.glob("part-*.parquet"))

    def done_run_ids(self) -> set[str]:
        """Run ids already on disk (every status: an error row is a finished run too)."""
        done: set[str] = set()
        for p in self.parts():
            done.update(pq.read_table(p, columns=["run_id"]).column(0).to_pylist())
        return done

    def add(self, row: dict[str, Any]) -> None:
        """Buffer one row (flushed by :meth:`flush`)."""
        self._buffer.append(row)

    @property
    def buffered(self) -> int:
        """Rows not yet on disk."""
        return len(self._buffer)

    def flush(self) -> Path | None:
        """Write the buffered rows as one new part; returns its path (``None`` if empty)."""
        if not self._buffer:
            return None
        table = pa.Table.from_pylist(self._buffer, schema=SCHEMA)
        meta = {PROVENANCE_KEY: json.dumps(self.provenance).encode()}
        table = table.replace_schema_metadata(meta)
        existing = self.parts()
        n = int(existing[-1].stem.split("-")[1]) + 1 if existing else 1
        path = self.runs_dir / f"part-{n:06d}.parquet"
        tmp = self.runs_dir / f".{path.name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        logger.debug("wrote %d rows to %s", len(self._buffer), path)
        self._buffer = []
        return path


def read_runs(out_dir: str | Path) -> pa.Table:
    """Every run of a sweep folder as one table (schema :data:`SCHEMA`)."""
    runs = Path(out_dir) / "runs"
    parts = sorted(runs.glob("part-*.parquet"))
    if not parts:
        raise OutputDirError(f"{out_dir}: no results (expected {runs}/part-*.parquet)")
    return pa.concat_tables([pq.read_table(p, schema=SCHEMA) for p in parts])


def read_manifest(out_dir: str | Path) -> dict[str, Any]:
    """The sweep's ``sweep.json``."""
    path = Path(out_dir) / "sweep.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise OutputDirError(f"{path}: not a sweep folder ({exc})") from None


def _write_text_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
