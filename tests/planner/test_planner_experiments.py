"""The paper's experiments and the U trap, flown offline: formation, collisions, escapes."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from fcdapf_mav.planner.algorithms import VehicleStatus
from fcdapf_mav.planner.experiments import EXPERIMENTS, README_BEGIN, README_END, main
from fcdapf_mav.planner.metrics import compute_metrics, lower_bound
from fcdapf_mav.planner.results_page import COMMAND
from fcdapf_mav.planner.scenario import load_scenario
from fcdapf_mav.planner.sim import simulate

PAPER = ("exp1_static", "exp2_static4", "exp3_moving")
ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results.md"
README = ROOT / "README.md"


@pytest.mark.parametrize("mission", PAPER)
@pytest.mark.parametrize("algorithm", ["fcdapf", "fcdapf_geo"])
def test_experiment_reaches_formation_without_collision(
    missions_dir: Path, surface, mission: str, algorithm: str
) -> None:
    sc = load_scenario(missions_dir / f"{mission}.yaml")
    res = simulate(sc, algorithm, surface=surface)
    m = compute_metrics(res)
    assert res.exit == "formed"
    assert m.formed
    assert m.vehicle_collisions == 0
    assert m.obstacle_collisions == 0
    assert m.safety_violations == 0  # never inside the 1.5 m safety radius of any obstacle
    assert m.min_vehicle_separation_m > 2.0
    # the bound is for flight at the cruise speed; the position loop adds to the feed-forward, so
    # a vehicle can beat it by a few per cent (planner/metrics.py)
    assert 0.97 * m.bound_s < m.settled_s < 3.5 * m.bound_s
    assert np.all(m.path_length_m >= m.shortest_path_m)
    np.testing.assert_allclose(res.pos_ned_m[-1, :, :2], sc.goals_ne_m, atol=1.0)
    assert m.overrides == 0  # the algorithm itself never proposed an unsafe setpoint


def test_experiment_runs_are_deterministic(missions_dir: Path, surface) -> None:
    sc = load_scenario(missions_dir / "exp3_moving.yaml")
    a = simulate(sc, "fcdapf", surface=surface)
    b = simulate(sc, "fcdapf", surface=surface)
    np.testing.assert_array_equal(a.pos_ned_m, b.pos_ned_m)
    assert compute_metrics(a).settled_s == compute_metrics(b).settled_s


def test_u_trap_fcd_stuck_fcdapf_escapes_geo_never_trapped(missions_dir: Path, surface) -> None:
    sc = load_scenario(missions_dir / "trap_u.yaml")
    bound = lower_bound(sc)
    goal = sc.goals_ne_m[0]

    fcd = simulate(sc, "fcd", surface=surface, t_max_s=60.0)
    m_fcd = compute_metrics(fcd, bound)
    assert not m_fcd.formed
    assert fcd.status[-1, 0] == VehicleStatus.LOCAL_MINIMUM
    end = fcd.pos_ned_m[-1, 0, :2]
    assert np.linalg.norm(end - goal) > 25.0  # parked at the bottom of the cup
    assert 40.0 < sc.frame.from_ne(end)[1] < 60.0  # ... inside it (paper y between 40 and 60)

    apf = simulate(sc, "fcdapf", surface=surface)
    m_apf = compute_metrics(apf, bound)
    assert m_apf.formed and m_apf.obstacle_collisions == 0
    assert apf.escapes is not None and apf.escapes[0] >= 1
    assert np.any(apf.status[:, 0] == VehicleStatus.ESCAPING)

    geo = simulate(sc, "fcdapf_geo", surface=surface)
    m_geo = compute_metrics(geo, bound)
    assert m_geo.formed and m_geo.obstacle_collisions == 0
    assert not np.any(geo.status[:, 0] == VehicleStatus.LOCAL_MINIMUM)
    assert m_geo.path_length_m[0] < 1.1 * m_geo.shortest_path_m[0]
    assert m_geo.settled_s < 1.5 * m_geo.bound_s
    assert m_geo.settled_s < 0.6 * m_apf.settled_s


def _section(page: str, title: str) -> str:
    """The text of ``## title`` up to the next second-level heading."""
    start = page.index(f"\n## {title}\n")
    end = page.find("\n## ", start + 1)
    return page[start : end if end >= 0 else len(page)]


def _subsection(section: str, heading: str) -> str:
    """The text of ``### heading`` up to the next third-level heading."""
    part = section[section.index(f"### {heading}\n") :]
    end = part.find("\n### ", 1)
    return part if end < 0 else part[:end]


def _rows(part: str) -> dict[str, dict[str, str]]:
    """The table of a subsection: ``{algorithm: {column: cell}}``."""
    lines = [ln for ln in part.splitlines() if ln.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = {}
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0].strip("`")] = dict(zip(header, cells, strict=True))
    return rows


def test_results_page_regenerates_identically(tmp_path: Path, missions_dir: Path) -> None:
    """The committed page is what the code writes: one mission, both models, every algorithm
    (its section depends on that mission's runs only), byte for byte; a stale page fails here."""
    out = tmp_path / "results.md"
    code = main(["--missions", str(missions_dir), "--write", str(out), "--only", "exp1_static"])
    assert code == 0
    fresh = out.read_text(encoding="utf-8")
    committed = RESULTS.read_text(encoding="utf-8")
    assert _section(fresh, "exp1_static") == _section(committed, "exp1_static"), (
        f"docs/results.md is stale: regenerate it with `{COMMAND}`"
    )
    assert "**Partial page** (missions exp1_static)" in fresh
    # the same environment draws the same figure, byte for byte
    if _section(fresh, "Environment") == _section(committed, "Environment"):
        for name in ("exp1_static.png", "potential_exp1.png"):
            assert (tmp_path / "figures" / name).read_bytes() == (
                RESULTS.parent / "figures" / name
            ).read_bytes(), f"docs/figures/{name} is stale: regenerate with `{COMMAND}`"
    # the text says what the tables say
    sec = _section(fresh, "exp1_static")
    safety_m = load_scenario(missions_dir / "exp1_static.yaml").world.safety_radius_m
    for heading in ("Point masses", "12-state model + flight controller"):
        part = _subsection(sec, heading)
        rows = _rows(part)
        assert set(rows) == {"fcd", "fcdapf", "fcd_escape", "fcdapf_geo"}
        for alg, row in rows.items():
            assert (f"`{alg}` did not form" in part) == (row["formed"] == "no"), (heading, alg)
            close = int(row["coll"]) > 0 or float(row["min obs (m)"]) < safety_m
            assert (f"`{alg}` flew" in part) == close, (heading, alg)
    assert main(["--missions", str(tmp_path), "--write", str(out), "--only", "nope"]) == 2


def test_committed_page_and_readme_summary() -> None:
    page = RESULTS.read_text(encoding="utf-8")
    assert COMMAND in page and "Partial page" not in page
    assert not re.search(r"(/work|/tmp|/home|/Users|[A-Z]:\\\\)", page), "a machine path"
    for name in (*EXPERIMENTS, "In short", "Setup", "What the numbers say", "Environment"):
        assert f"\n## {name}" in page
    for model in ("With point masses", "With the 12-state model"):
        assert f"### {model}" in page
    readme = README.read_text(encoding="utf-8")
    block = readme[readme.index(README_BEGIN) + len(README_BEGIN) : readme.index(README_END)]
    short = _section(page, "In short").split("\n", 3)[3].strip()
    assert block.strip() == short, f"README summary is stale: regenerate with `{COMMAND}`"
