"""``fcdapf-sweep`` as a user runs it: a default local cluster, Ctrl-C, resume, report."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from fcdapf_mav.sweep.cli import main
from fcdapf_mav.sweep.store import read_runs

CLI = [sys.executable, "-m", "fcdapf_mav.sweep.cli"]


def _wait_for(predicate, timeout_s: float, what: str) -> None:
    """Poll a state another process produces (a file), failing after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    pause = threading.Event()
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} not seen within {timeout_s} s")
        pause.wait(0.05)


def test_ctrl_c_keeps_the_results_and_the_same_command_resumes(
    tmp_path: Path, tiny_mapping: dict
) -> None:
    tiny = tiny_mapping
    spec = tmp_path / "tiny.yaml"
    spec.write_text(yaml.safe_dump(tiny))
    out = tmp_path / "out"
    cmd = [*CLI, "run", str(spec), "--out", str(out), "--workers", "1", "--flush-every", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: any((out / "runs").glob("part-*.parquet")), 240, "a first Parquet part")
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    total = len(tiny["algorithms"]) * tiny["scenarios"] + 1
    if proc.returncode == 0:  # every run had finished before the signal arrived
        pytest.fail(f"the sweep finished before Ctrl-C; make it longer:\n{stdout}")
    assert proc.returncode == 130, stderr
    assert "stopping (results so far are kept)" in stderr
    before = read_runs(out).column("run_id").to_pylist()
    assert 1 <= len(before) < total
    # progress bar on stderr: rate and ETA
    assert "run/s" in stderr or "s/run" in stderr
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"{total}/{total} runs on disk ({total - len(before)} now" in again.stdout
    ids = read_runs(out).column("run_id").to_pylist()
    assert len(ids) == len(set(ids)) == total
    # the report is generated from the Parquet alone
    doc = tmp_path / "docs" / "sweep.md"
    assert main(["report", str(out), "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert f"{total} runs finished" in text
    for section in ("## Point masses", "## 12-state model", "## The paper's claims"):
        assert section in text
    for png in ("sweep_ecdf_point_mass", "sweep_failures_density", "sweep_failures_n_vehicles"):
        path = doc.parent / "figures" / f"{png}.png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"figures/{png}.png" in text
    # regenerating gives the same page
    assert main(["report", str(out), "--doc", str(doc)]) == 0
    assert doc.read_text() == text
    assert pq.read_table(sorted((out / "runs").glob("part-*.parquet"))[0]).num_rows >= 1


def test_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture, tiny_mapping: dict
) -> None:
    tiny = tiny_mapping
    spec = tmp_path / "bad.yaml"
    spec.write_text(yaml.safe_dump({**tiny, "algorithms": ["fcd", "nope"]}))
    assert main(["run", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "algorithms[1] = nope: expected one of" in err and err.count("\n") == 1
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "not a sweep folder" in capsys.readouterr().err
    # the file itself: missing, not YAML, an alias bomb (the bounded reader of every format)
    broken = tmp_path / "broken.yaml"
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcdefg", "bcdefgh", strict=True)
    )
    for text, expected in [
        (None, "expected an existing regular file"),
        ("name: [\n", "line 2 = expected the node content"),
        (bomb, "values with aliases expanded"),
    ]:
        if text is not None:
            broken.write_text(text)
        assert main(["run", str(broken), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert expected in err and err.count("\n") == 1, err
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(tiny))
    assert main(["scenario", str(good), "0"]) == 0
    printed = capsys.readouterr().out
    assert yaml.safe_load(printed)["name"] == "s000000"
