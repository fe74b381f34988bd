"""The planner's figures draw each vehicle in the colour of its name, as the log export does."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fcdapf_mav.planner.metrics import compute_metrics
from fcdapf_mav.planner.plotting import draw_run, figure_runs
from fcdapf_mav.planner.scenario import load_scenario
from fcdapf_mav.planner.sim import simulate


def test_tracks_are_drawn_in_the_colour_of_the_vehicle_name(
    missions_dir: Path, surface, tmp_path: Path
) -> None:
    sc = load_scenario(missions_dir / "exp1_static.yaml")
    assert sc.names == ("yellow", "blue", "green")
    res = simulate(sc, "fcdapf_geo", surface=surface)
    met = compute_metrics(res)
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw_run(ax, res, met)
    tracks = {ln.get_label(): ln.get_color() for ln in ax.get_lines() if ln.get_label() in sc.names}
    assert tracks == {"yellow": "gold", "blue": "tab:blue", "green": "tab:green"}
    assert ax.get_title().startswith("fcdapf_geo: formed")
    png = figure_runs([(res, met)], tmp_path / "run.png", sc.name)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
