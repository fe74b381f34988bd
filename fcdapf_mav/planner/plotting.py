"""Figures like the paper's Fig. 4-5 (potential maps) and Fig. 7-9 (trajectories), in paper cells.

Axes are the paper's: ``x`` (east) to the right, ``y`` (north) up, in map cells. Vehicles are drawn
in the colours of :mod:`fcdapf_mav.vehicle_colours` (a vehicle named green is green, as in the log
export's ``trajectory.png``). Uses matplotlib's object API with the Agg canvas (no pyplot state, no
display needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from fcdapf_mav.planner.metrics import RunMetrics
from fcdapf_mav.planner.obstacles import CircleObstacle
from fcdapf_mav.planner.scenario import Scenario
from fcdapf_mav.planner.sim import SimResult
from fcdapf_mav.vehicle_colours import vehicle_colours


def _draw_world(ax, sc: Scenario, moving_track: np.ndarray | None, t_s: np.ndarray | None) -> None:
    frame = sc.frame
    world = sc.world
    cells = frame.m_per_cell
    for o in world.static.obstacles:
        if isinstance(o, CircleObstacle):
            c = frame.from_ne(np.asarray(o.centre_ne_m))
            ax.add_patch(Circle(c, o.radius_m / cells, color="0.55", zorder=2))
            ax.add_patch(
                Circle(
                    c,
                    (o.radius_m + world.safety_radius_m) / cells,
                    fill=False,
                    ls="--",
                    lw=0.8,
                    color="0.4",
                    zorder=2,
                )
            )
        else:
            v = frame.from_ne(np.asarray(o.vertices_ne_m))
            ax.add_patch(Polygon(v, closed=True, color="0.55", zorder=2))
    occ = world.static_occupancy()
    size = world.grid.size_ne_m / cells
    ax.imshow(
        np.where(occ, 1.0, np.nan),
        origin="lower",
        extent=(0, size[1], 0, size[0]),
        cmap="Greys",
        vmin=0,
        vmax=4,
        alpha=0.6,
        zorder=1,
        interpolation="nearest",
    )
    if moving_track is not None and moving_track.shape[1] and t_s is not None:
        for j in range(moving_track.shape[1]):
            xy = frame.from_ne(moving_track[:, j])
            ax.plot(xy[:, 0], xy[:, 1], ls=":", color="k", lw=1.0, zorder=3)
            r = world.moving.radii_m[j] / cells
            marks = np.arange(0.0, t_s[-1] + 1e-9, 4.0)
            for tm in marks:
                k = int(np.searchsorted(t_s, tm))
                k = min(k, len(t_s) - 1)
                ax.add_patch(Circle(xy[k], r, fill=False, color="k", alpha=0.35, lw=0.8, zorder=3))
                ax.annotate(
                    f"{tm:.0f}s", xy[k], fontsize=5, ha="center", va="center", alpha=0.6, zorder=3
                )
    ax.set_xlim(0, size[1])
    ax.set_ylim(0, size[0])
    ax.set_aspect("equal")
    ax.set_xlabel("x (cells, east)")
    ax.set_ylabel("y (cells, north)")


def draw_run(ax, result: SimResult, metrics: RunMetrics | None = None) -> None:
    """Draw one run on ``ax``: map, obstacles, moving track, trajectories, starts, goals."""
    sc = result.scenario
    _draw_world(ax, sc, result.moving_ne_m, result.t_s)
    colours = vehicle_colours(sc.names)
    goals = sc.frame.from_ne(sc.goals_ne_m)
    for i, name in enumerate(sc.names):
        xy = sc.frame.from_ne(result.pos_ned_m[:, i, :2])
        ax.plot(xy[:, 0], xy[:, 1], color=colours[i], lw=1.6, zorder=4, label=name)
        ax.plot(*xy[0], "s", color=colours[i], mec="k", ms=5, zorder=5)
        ax.plot(*goals[i], "*", color=colours[i], mec="k", ms=10, zorder=5)
    title = result.algorithm
    if metrics is not None:
        if metrics.formed:
            title += f": formed {metrics.settled_s:.1f} s (x{metrics.ratio:.2f} bound)"
        else:
            title += f": not formed in {metrics.sim_time_s:.0f} s"
    ax.set_title(title, fontsize=8)


def figure_runs(
    runs: Sequence[tuple[SimResult, RunMetrics]], path: str | Path, suptitle: str = ""
) -> Path:
    """Save the runs side by side (e.g. FCD | FCDAPF | variant) as a PNG; returns the path."""
    cols = 2 if len(runs) == 4 else len(runs)
    rows = (len(runs) + cols - 1) // cols
    fig = Figure(figsize=(4.2 * cols, 4.4 * rows + 0.3), dpi=130)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()[: len(runs)]
    for ax, (res, met) in zip(axes, runs, strict=True):
        draw_run(ax, res, met)
    axes[0].legend(loc="upper right", fontsize=6)
    if suptitle:
        fig.suptitle(suptitle, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path


def figure_potentials(
    sc: Scenario,
    maps: Sequence[tuple[str, np.ndarray]],
    path: str | Path,
    cap: float,
    marks_ne_m: np.ndarray | None = None,
    vmax: float = 10.0,
) -> Path:
    """Save potential maps ``(n_north, n_east)`` side by side (Fig. 4 / Fig. 5 style).

    Colours saturate at ``vmax`` (the cap, 300, is far above the attraction range) and contour
    lines are drawn every 0.5; ``marks_ne_m (J, 2)`` are drawn as dots (e.g. the other vehicles).
    """
    fig = Figure(figsize=(4.4 * len(maps), 4.2), dpi=130)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(maps), squeeze=False)[0]
    size = sc.world.grid.size_ne_m / sc.frame.m_per_cell
    centres = sc.frame.from_ne(sc.world.grid.centres())
    for ax, (label, u) in zip(axes, maps, strict=True):
        shown = np.minimum(u, vmax)
        im = ax.imshow(
            shown,
            origin="lower",
            extent=(0, size[1], 0, size[0]),
            cmap="viridis",
            vmin=0.0,
            vmax=vmax,
        )
        ax.contour(
            centres[..., 0],
            centres[..., 1],
            np.where(u >= cap, np.nan, u),
            levels=np.arange(0.5, vmax, 0.5),
            colors="w",
            linewidths=0.4,
            alpha=0.7,
        )
        if marks_ne_m is not None and len(marks_ne_m):
            xy = sc.frame.from_ne(np.asarray(marks_ne_m))
            ax.plot(xy[:, 0], xy[:, 1], "o", color="r", ms=3)
        ax.set_title(label, fontsize=8)
        ax.set_xlabel("x (cells, east)")
        ax.set_ylabel("y (cells, north)")
        fig.colorbar(
            im, ax=ax, fraction=0.046, label=f"U (colour saturates at {vmax:g}; cap {cap:g})"
        )
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path
