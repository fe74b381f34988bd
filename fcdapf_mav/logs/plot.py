"""Trajectory PNG over the map: tracks, starts, slots, static obstacles, moving-obstacle tracks.

Axes are east (x, right) and north (y, up) in metres of the map frame, so the picture looks like a
map. Uses matplotlib's non-interactive Agg backend (no display needed).
"""

from __future__ import annotations

from pathlib import Path

from fcdapf_mav.logs.context import ExportContext
from fcdapf_mav.logs.tracks import FlightRecord


def plot_trajectories(rec: FlightRecord, ctx: ExportContext, path: Path, title: str = "") -> Path:
    """Draw every vehicle's horizontal path to ``path`` (PNG) and return the path."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    fig = Figure(figsize=(7, 7), dpi=110)
    ax = fig.add_subplot(1, 1, 1)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    for k, tr in enumerate(sorted(rec.vehicles.values(), key=lambda v: v.sysid)):
        c = colors[k % len(colors)]
        if tr.t_s.size:
            ax.plot(tr.pos_ned_m[:, 1], tr.pos_ned_m[:, 0], "-", color=c, lw=1.4, label=tr.name)
            ax.plot(tr.pos_ned_m[0, 1], tr.pos_ned_m[0, 0], "o", color=c, ms=6)
            ax.plot(tr.pos_ned_m[-1, 1], tr.pos_ned_m[-1, 0], "s", color=c, ms=5)
        goal = ctx.goals_ne_m.get(tr.sysid)
        if goal is not None:
            ax.plot(goal[1], goal[0], "x", color=c, ms=10, mew=2)
            ax.add_patch(Circle((goal[1], goal[0]), ctx.tolerance_m, fill=False, color=c, ls=":"))
    for ob in ctx.obstacles:
        ax.add_patch(Circle((ob.east_m, ob.north_m), ob.radius_m, color="0.35", alpha=0.6))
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
    ax.set_title(title or "trajectories (o start, s end, x slot)")
    ax.grid(True, alpha=0.3)
    if rec.vehicles:
        ax.legend(loc="best", fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
