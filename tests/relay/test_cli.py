"""``fcdapf-relay``: bad arguments exit 2 with one line; a real run forwards, applies the plan,
writes the event log and prints the counters on SIGINT."""

from __future__ import annotations

import json
import select
import signal
import subprocess
import sys

import pytest

from fcdapf_mav.relay.cli import main

from .helpers import Frames, Peer, debug_values, parse


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        ([], "the following arguments are required: --link"),
        (["--link", "14540"], "--link = '14540': expected [NAME=]VEHICLE_PORT:GCS_PORT"),
        (["--link", "10.1.2.3:14540:15540"], "expected a loopback address"),
        (["--link", "14540:15540", "--drop", "1.5"], "1.5 is not in [0, 1]"),
        (["--link", "14540:15540", "--seed", "x"], "'x' is not an integer"),
        (["--link", "14540:15540", "--plan", "/nonexistent.yaml"], "an existing regular file"),
        (["--link", "14540:15540", "--link", "14540:15541"], "a name no other link has"),
        (["--link", "14540:15540", "--bogus"], "unrecognized arguments: --bogus"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv, expected, capsys):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fcdapf-relay: error: ")
    assert expected in lines[0]


def test_bad_plan_names_the_key(tmp_path, capsys):
    plan = tmp_path / "p.yaml"
    plan.write_text("events:\n  - {at_s: 2, link: '14540', cut: {for_s: -1}}\n")
    assert main(["--link", "14540:15540", "--plan", str(plan)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "fcdapf-relay: error: plan.events[0].cut.for_s = -1: expected a time in seconds >= 0"
    )


def _read_line(proc: subprocess.Popen, timeout_s: float) -> str:
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    assert ready, "fcdapf-relay printed nothing"
    return proc.stdout.readline()


def test_run_forwards_applies_plan_and_prints_counters(tmp_path):
    gcs, vehicle = Peer(), Peer()
    listen = Peer()
    port = listen.port
    listen.close()  # a free port for the relay to bind
    plan = tmp_path / "plan.yaml"
    plan.write_text("links:\n  v:\n    to_gcs: {drop: 1.0, messages: [HEARTBEAT]}\n")
    events = tmp_path / "ev.jsonl"
    argv = ["--link", f"v={port}:{gcs.port}", "--plan", str(plan), "--events", str(events)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "fcdapf_mav.relay.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = _read_line(proc, 30.0)
        assert line.startswith(f"link v: vehicle → 127.0.0.1:{port} → relay 127.0.0.1:")
        assert line.rstrip().endswith(f"gcs 127.0.0.1:{gcs.port}")
        f = Frames(1)
        vehicle.send(f.heartbeat() + f.debug(7), ("127.0.0.1", port))
        data, _ = gcs.recv(10.0)
        assert [m.get_type() for m in parse(data)] == ["DEBUG"]  # the heartbeat was dropped
        assert debug_values([data]) == [7]
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        gcs.close()
        vehicle.close()
    assert proc.returncode == 0, err
    table = out.splitlines()
    assert table[0].split()[:4] == ["link", "direction", "rx_datagrams", "tx_datagrams"]
    row = table[1].split()
    assert row[:5] == ["v", "to_gcs", "1", "1", "1"]  # rx 1, tx 1, dropped 1 (the heartbeat)
    records = [json.loads(x) for x in events.read_text().splitlines()]
    assert [r["event"] for r in records if r["event"] == "drop"] == ["drop"]
    assert records[-1]["event"] == "relay_stop"


def test_duration_ends_the_run_and_prints_counters(capsys):
    gcs = Peer()
    try:
        assert main(["--link", f"0:{gcs.port}", "--duration", "0.2", "--drop", "0.5"]) == 0
    finally:
        gcs.close()
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("link link0: vehicle → 127.0.0.1:")
    assert [line.split()[:2] for line in out[2:4]] == [["link0", "to_gcs"], ["link0", "to_vehicle"]]
