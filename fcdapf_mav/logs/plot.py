"""Trajectory PNG over the map: tracks, starts, slots, static obstacles, moving-obstacle tracks.

Axes are east (x, right) and north (y, up) in metres of the map frame, so the picture looks like a
map. Vehicles are drawn in the colours of :mod:`fcdapf_mav.vehicle_colours` (a vehicle named green
is green, as in the planner's figures). Uses matplotlib's object API with the Agg canvas (no
pyplot state, no display needed).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from fcdapf_mav.logs.context import ExportContext
from fcdapf_mav.logs.tracks import FlightRecord, VehicleTrack
from fcdapf_mav.vehicle_colours import vehicle_colours

if TYPE_CHECKING:
    from matplotlib.figure import Figure

LEGEND_KEY = "o start, s end, x slot"


def plot_title(ctx: ExportContext, source: str = "") -> str:
    """The plot's title: the mission's name, else the log's (a bare log has no mission)."""
    return f"{ctx.mission_name or source or 'flight'}: trajectories ({LEGEND_KEY})"


def track_colours(rec: FlightRecord) -> dict[int, str]:
    """Plot colour per system id, vehicles in system-id order."""
    tracks = sorted(rec.vehicles.values(), key=lambda v: v.sysid)
    return dict(
        zip([t.sysid for t in tracks], vehicle_colours([t.name for t in tracks]), strict=True)
    )


def plot_trajectories(rec: FlightRecord, ctx: ExportContext, path: Path, title: str = "") -> Path:
    """Draw every vehicle's horizontal path to ``path`` (PNG) and return the path.

    ``title`` defaults to :func:`plot_title` of the mission.
    """
    fig = trajectory_figure(rec, ctx, title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def trajectory_figure(rec: FlightRecord, ctx: ExportContext, title: str = "") -> Figure:
    """The figure :func:`plot_trajectories` saves (one axes; vehicle tracks labelled by name)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon

    fig = Figure(figsize=(7, 7), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    colours = track_colours(rec)
    tracks: list[VehicleTrack] = sorted(rec.vehicles.values(), key=lambda v: v.sysid)
    for tr in tracks:
        c = colours[tr.sysid]
        if tr.t_s.size:
            ax.plot(tr.pos_ned_m[:, 1], tr.pos_ned_m[:, 0], "-", color=c, lw=1.4, label=tr.name)
            ax.plot(tr.pos_ned_m[0, 1], tr.pos_ned_m[0, 0], "o", color=c, ms=6)
            ax.plot(tr.pos_ned_m[-1, 1], tr.pos_ned_m[-1, 0], "s", color=c, ms=5)
        goal = ctx.goals_ne_m.get(tr.sysid)
        if goal is not None:
            ax.plot(goal[1], goal[0], "x", color=c, ms=10, mew=2)
            ax.add_patch(Circle((goal[1], goal[0]), ctx.tolerance_m, fill=False, color=c, ls=":"))
    for ob in ctx.obstacles:
        ax.add_patch(
            Polygon([(e, n) for n, e in ob.vertices_ne_m], closed=True, color="0.35", alpha=0.6)
        )
    for ob in rec.obstacles.values():
        ax.plot(
            ob.pos_ned_m[:, 1],
            ob.pos_ned_m[:, 0],
            "--",
            color="0.3",
            lw=1,
            label=f"traffic {ob.callsign or ob.icao}",
        )
    if ctx.map_ne_m is not None:
        n0, n1, e0, e1 = ctx.map_ne_m
        ax.plot([e0, e1, e1, e0, e0], [n0, n0, n1, n1, n0], "-", color="k", lw=0.8)
        ax.set_xlim(e0 - 0.02 * (e1 - e0), e1 + 0.02 * (e1 - e0))
        ax.set_ylim(n0 - 0.02 * (n1 - n0), n1 + 0.02 * (n1 - n0))
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title or plot_title(ctx))
    ax.grid(True, alpha=0.3)
    if rec.vehicles:
        ax.legend(loc="best", fontsize=8)
    return fig
