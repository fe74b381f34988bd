"""The paper's experiments and the U trap, flown offline: formation, collisions, escapes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fcdapf_mav.planner.algorithms import VehicleStatus
from fcdapf_mav.planner.experiments import main
from fcdapf_mav.planner.metrics import compute_metrics, lower_bound
from fcdapf_mav.planner.scenario import load_scenario
from fcdapf_mav.planner.sim import simulate

PAPER = ("exp1_static", "exp2_static4", "exp3_moving")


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
    assert m.bound_s < m.time_to_formation_s < 3.5 * m.bound_s
    assert np.all(m.path_length_m >= m.shortest_path_m)
    np.testing.assert_allclose(res.pos_ned_m[-1, :, :2], sc.goals_ne_m, atol=1.0)
    assert m.overrides == 0  # the algorithm itself never proposed an unsafe setpoint


def test_experiment_runs_are_deterministic(missions_dir: Path, surface) -> None:
    sc = load_scenario(missions_dir / "exp3_moving.yaml")
    a = simulate(sc, "fcdapf", surface=surface)
    b = simulate(sc, "fcdapf", surface=surface)
    np.testing.assert_array_equal(a.pos_ned_m, b.pos_ned_m)
    assert compute_metrics(a).time_to_formation_s == compute_metrics(b).time_to_formation_s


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
    assert m_geo.time_to_formation_s < 1.5 * m_geo.bound_s
    assert m_geo.time_to_formation_s < 0.6 * m_apf.time_to_formation_s


def test_experiments_cli_writes_results_and_figures(tmp_path: Path, missions_dir: Path) -> None:
    code = main(
        [
            "--missions",
            str(missions_dir),
            "--docs",
            str(tmp_path),
            "--only",
            "exp1_static",
            "--algorithms",
            "fcd",
            "fcdapf",
            "--no-sensitivity",
        ]
    )
    assert code == 0
    text = (tmp_path / "results.md").read_text()
    assert "| `fcdapf` | yes |" in text
    assert "| `fcd` |" in text
    png = tmp_path / "figures" / "exp1_static.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "figures" / "potential_exp1.png").stat().st_size > 10_000
    assert main(["--missions", str(tmp_path), "--docs", str(tmp_path), "--only", "nope"]) == 2
