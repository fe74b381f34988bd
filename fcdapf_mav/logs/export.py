"""Rebuild a run's CSVs, ``summary.json`` and trajectory PNG from a ``.tlog`` alone."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fcdapf_mav.logs.context import ExportContext
from fcdapf_mav.logs.csvout import write_vehicle_csv
from fcdapf_mav.logs.plot import plot_title, plot_trajectories
from fcdapf_mav.logs.summary import summarize
from fcdapf_mav.logs.tlog import TlogError, read_tlog
from fcdapf_mav.logs.tracks import FlightRecord, extract

logger = logging.getLogger(__name__)

TLOG_NAME = "mav.tlog"
SUMMARY_NAME = "summary.json"
PLOT_NAME = "trajectory.png"


@dataclass(frozen=True)
class ExportResult:
    """Files written by :func:`export_tlog` and the summary they hold."""

    out_dir: Path
    csv_paths: dict[str, Path]
    summary_path: Path
    plot_path: Path | None
    summary: dict


def resolve_tlog(path: str | Path) -> Path:
    """The ``.tlog`` of a run folder (``mav.tlog``, else its only ``*.tlog``) or the file itself."""
    p = Path(path)
    if p.is_dir():
        if (p / TLOG_NAME).is_file():
            return p / TLOG_NAME
        found = sorted(p.glob("*.tlog"))
        if len(found) == 1:
            return found[0]
        raise TlogError(
            f"{p} holds {len(found)} .tlog files; expected {TLOG_NAME} or exactly one *.tlog"
        )
    if not p.is_file():
        raise TlogError(f"no such run folder or tlog: {p}")
    return p


def csv_name(vehicle_name: str) -> str:
    """File name of a vehicle's CSV in the run folder."""
    return f"vehicle_{vehicle_name}.csv"


def write_outputs(
    rec: FlightRecord,
    ctx: ExportContext,
    out_dir: Path,
    source: str,
    plot: bool = True,
    run: dict[str, Any] | None = None,
) -> ExportResult:
    """Write CSVs, summary and plot of an extracted record into ``out_dir``; ``run`` (what the
    ground station measured of the run's clock, absent from a .tlog) becomes the summary's
    ``run`` section."""
    out_dir.mkdir(parents=True, exist_ok=True)
    csvs = {
        tr.name: write_vehicle_csv(tr, out_dir / csv_name(tr.name), rec.start_unix_s)
        for tr in rec.vehicles.values()
    }
    summary = summarize(rec, ctx, source=source)
    if run is not None:
        summary["run"] = run
    summary["files"] = {"csv": {k: v.name for k, v in csvs.items()}, "plot": None}
    plot_path = None
    if plot:
        plot_path = plot_trajectories(rec, ctx, out_dir / PLOT_NAME, plot_title(ctx, source))
        summary["files"]["plot"] = plot_path.name
    spath = out_dir / SUMMARY_NAME
    spath.write_text(json.dumps(summary, indent=2, allow_nan=False, default=_json_default) + "\n")
    return ExportResult(out_dir, csvs, spath, plot_path, summary)


def _json_default(x: object) -> object:
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def export_tlog(
    path: str | Path,
    out_dir: str | Path | None = None,
    ctx: ExportContext | None = None,
    plot: bool = True,
) -> ExportResult:
    """Read a ``.tlog`` (or a run folder holding one) and write CSVs, summary and PNG.

    Args:
        path: a ``.tlog`` or a run folder.
        out_dir: where to write; default the tlog's folder.
        ctx: mission knowledge (names, slots, map); default none (bare SITL log).
        plot: also draw ``trajectory.png``.
    """
    tlog = resolve_tlog(path)
    ctx = ctx or ExportContext()
    rec = extract(read_tlog(tlog), ctx)
    out = Path(out_dir) if out_dir is not None else tlog.parent
    logger.info("exporting %s (%d vehicles) to %s", tlog, len(rec.vehicles), out)
    return write_outputs(rec, ctx, out, source=tlog.name, plot=plot)
