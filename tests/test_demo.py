"""The README's main-job demo runs and reports the figures it prints."""

from __future__ import annotations

from pathlib import Path

from fcdapf_mav import demo


def test_demo_step_settles_and_writes_a_plot(tmp_path: Path, capsys) -> None:
    assert demo.main(["--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "settling_time_s" in out
    assert (tmp_path / "step_response.png").stat().st_size > 10_000
    figs = demo.figures(demo.fly())
    assert figs["settling_time_s"] < 8.0
    assert figs["overshoot_pct"] < 10.0
    assert figs["final_error_m"] < 0.5
