"""Faults of the ground-station process and its inputs: SIGKILL, a port in use, signing, files.

The CLI runs as users run it (``fcdapf-gcs`` in a subprocess or ``main()``), against the
built-in emulator started apart on loopback.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from pymavlink import mavutil

from fcdapf_mav.emulator import GeoPoint
from fcdapf_mav.gcs.cli import EXIT_INVALID
from fcdapf_mav.gcs.cli import main as gcs_main
from fcdapf_mav.gcs.clock import ScaledClock
from fcdapf_mav.gcs.links.base import LinkConfig
from fcdapf_mav.gcs.links.pymavlink_link import PymavlinkLink
from fcdapf_mav.gcs.mission import MissionError, parse_mission
from fcdapf_mav.gcs.runner import Runner
from fcdapf_mav.logs.tlog import read_tlog

from .conftest import MISSIONS, free_udp_ports, mission_behind_relay, wait_for

KEY_HEX = "7f" * 32
SIGNED_FLIGHT_SPEEDUP = 4.0
"""A whole signed flight's speed-up (the refusals that end in seconds run at 10x)."""


def external_mission(fleet_ports: list[int], tmp_path: Path, **changes: Any) -> Path:
    """A mission file whose vehicles are at ``fleet_ports`` (``udpin``), written to tmp."""
    doc = yaml.safe_load((MISSIONS / "v_formation.yaml").read_text())
    doc.update(changes)
    doc["log"] = {"dir": str(tmp_path / "runs")}
    names = [v["name"] for v in doc["scenario"]["vehicles"]]
    doc["vehicles"] = [
        {"name": n, "sysid": k + 1, "connection": f"udpin:127.0.0.1:{fleet_ports[k]}"}
        for k, n in enumerate(names)
    ]
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def start_fleet(emulated_vehicles: Any, tmp_path: Path, speedup: float, **config: Any) -> Any:
    emu_mission, _ = mission_behind_relay([1, 2, 3], tmp_path)
    h = emu_mission.home
    return emulated_vehicles(
        n=3,
        speedup=speedup,
        home=GeoPoint(h.lat_deg, h.lon_deg, h.alt_m),
        starts_ned_m=tuple((float(n), float(e), 0.0) for n, e in emu_mission.scenario.starts_ne_m),
        local_origin="home",
        **config,
    )


def ports_of(fleet: Any) -> list[int]:
    return [int(c.rsplit(":", 1)[1]) for c in fleet.connection_strings]


def test_sigkill_of_the_ground_station_lands_every_vehicle(emulated_vehicles, tmp_path):
    """Killed mid-planning, no chance to clean up: every vehicle's own offboard-loss failsafe
    brings it down, and the .tlog written so far reads and exports."""
    fleet = start_fleet(emulated_vehicles, tmp_path, speedup=10.0)
    path = external_mission(ports_of(fleet), tmp_path)
    run_dir = tmp_path / "run"
    gcs = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fcdapf_mav.gcs.cli",
            "--mission",
            str(path),
            "--speedup",
            "10",
            "--run-dir",
            str(run_dir),
            "-q",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(
            lambda: all(fleet.status(i).mode == "OFFBOARD" for i in range(3)),
            90.0,
            "every vehicle in OFFBOARD",
        )
        os.kill(gcs.pid, signal.SIGKILL)
        gcs.wait(10)
    finally:
        if gcs.poll() is None:
            gcs.kill()
    wait_for(
        lambda: all(fleet.status(i).landed and not fleet.status(i).armed for i in range(3)),
        60.0,
        "every vehicle landed and disarmed by its own failsafe",
    )
    assert all(fleet.status(i).counters["failsafes"] >= 1 for i in range(3))
    records = list(read_tlog(run_dir / "mav.tlog"))
    assert {r.msg.get_srcSystem() for r in records} >= {1, 2, 3, 255}
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from fcdapf_mav.gcs.cli import log_main; sys.exit(log_main())",
            "export",
            str(run_dir / "mav.tlog"),
            "--mission",
            str(path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert (run_dir / "summary.json").is_file()


def test_a_port_held_by_another_program_is_refused_with_exit_2(tmp_path, capsys):
    """MAVProxy or a second fcdapf-gcs already listening there (pymavlink binds with
    SO_REUSEADDR): the ground station must not share the port, and says so."""
    port = free_udp_ports(3)
    holder = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port[1]}")
    try:
        path = external_mission(port, tmp_path)
        rc = gcs_main(["--mission", str(path), "-q"])
    finally:
        holder.close()
    assert rc == EXIT_INVALID
    err = capsys.readouterr().err
    assert f"udpin:127.0.0.1:{port[1]} is in use by another program" in err, err


def test_a_second_ground_station_on_the_same_ports_is_refused(tmp_path, capsys):
    port = free_udp_ports(3)
    path = external_mission(port, tmp_path)
    cfg = LinkConfig(name="green", connection=f"udpin:127.0.0.1:{port[0]}", sysid=1)
    held = PymavlinkLink(cfg, ScaledClock(1.0))
    held.open()  # what the first ground station's links do before anything else
    try:
        assert gcs_main(["--mission", str(path), "-q"]) == EXIT_INVALID
    finally:
        held.stop()
    assert "in use by another program" in capsys.readouterr().err


def test_signing_on_the_vehicle_but_not_in_the_mission_says_so(emulated_vehicles, tmp_path):
    fleet = start_fleet(
        emulated_vehicles, tmp_path, speedup=10.0, signing_key=bytes.fromhex(KEY_HEX)
    )
    _, mission = mission_behind_relay(ports_of(fleet), tmp_path)
    res = Runner(mission, speedup=10.0).run()
    assert not res.ok
    assert "MAVLink 2 signing" in res.reason and "no key" in res.reason, res.reason
    assert sum(fleet.status(i).counters["rx_signing_rejected"] for i in range(3)) > 0


def test_signed_links_fly(emulated_vehicles, tmp_path, monkeypatch):
    """A whole flight on signed links, at a speed-up two cores keep with margin (the emulator
    and the ground station share this process: at 10x a 0.1 s pause of it is PX4's 1 s
    offboard loss)."""
    fleet = start_fleet(
        emulated_vehicles,
        tmp_path,
        speedup=SIGNED_FLIGHT_SPEEDUP,
        signing_key=bytes.fromhex(KEY_HEX),
    )
    monkeypatch.setenv("FCDAPF_TEST_KEY", KEY_HEX)
    _, mission = mission_behind_relay(
        ports_of(fleet), tmp_path, signing={"key_env": "FCDAPF_TEST_KEY"}
    )
    runner = Runner(mission, speedup=SIGNED_FLIGHT_SPEEDUP)
    res = runner.run()
    assert res.ok, res.reason
    for link in runner.links:
        c = link.rx_counters()
        assert c.frames > 100 and c.unsigned_rejected == 0 and c.bad_signature == 0, c
    signed = [r for r in read_tlog(res.run_dir / "mav.tlog") if r.msg.get_srcSystem() == 255]
    # MAVLink 2 incompat flag 0x01: every frame the ground station sent carries a signature
    assert signed and all(r.msg.get_msgbuf()[2] & 0x01 for r in signed)


def test_a_wrong_signing_key_is_named(emulated_vehicles, tmp_path, monkeypatch):
    fleet = start_fleet(
        emulated_vehicles, tmp_path, speedup=10.0, signing_key=bytes.fromhex(KEY_HEX)
    )
    monkeypatch.setenv("FCDAPF_TEST_KEY", "another passphrase")
    _, mission = mission_behind_relay(
        ports_of(fleet),
        tmp_path,
        signing={"key_env": "FCDAPF_TEST_KEY"},
        timeouts={"heartbeat_s": 3},
    )
    res = Runner(mission, speedup=10.0).run()
    assert not res.ok
    assert "failed the signature check" in res.reason, res.reason
    assert "FCDAPF_TEST_KEY" in res.reason and "another passphrase" not in res.reason


def test_a_missing_key_is_a_mission_error_naming_it(tmp_path, monkeypatch):
    monkeypatch.delenv("FCDAPF_NO_SUCH_KEY", raising=False)
    path = external_mission([1, 2, 3], tmp_path, signing={"key_env": "FCDAPF_NO_SUCH_KEY"})
    rc = gcs_main(["--mission", str(path), "--check"])
    assert rc == EXIT_INVALID
    with pytest.raises(
        MissionError, match=r"signing\.key_env = 'FCDAPF_NO_SUCH_KEY': expected a variable set"
    ):
        parse_mission(yaml.safe_load(path.read_text()), str(path), path.parent)
    key_file = tmp_path / "key"
    key_file.write_text("my passphrase\n")
    ok = external_mission([1, 2, 3], tmp_path, signing={"key_file": str(key_file), "link_id": 2})
    m = parse_mission(yaml.safe_load(ok.read_text()), str(ok), ok.parent)
    s = m.signing_of(0)
    assert s is not None and s.link_id == 2 and len(s.key) == 32 and "my passphrase" not in repr(s)


# --------------------------------------------------------------------------- fuzzed missions
_BASE = yaml.safe_load((MISSIONS / "v_formation_px4_sitl.yaml").read_text())
_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**40), 2**40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=30),
    st.lists(st.integers(-5, 300), max_size=4),
    st.dictionaries(st.text(max_size=8), st.integers(), max_size=3),
)


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, (*prefix, i))
    return out


_ALL_PATHS = _paths(_BASE)


def _mutate(doc: Any, path: tuple, value: Any, delete: bool) -> Any:
    import copy

    d = copy.deepcopy(doc)
    node = d
    for k in path[:-1]:
        node = node[k]
    if delete and isinstance(node, dict):
        node.pop(path[-1], None)
    else:
        node[path[-1]] = value
    return d


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@example(edits=[(("scenario", "obstacles", "static", 0, "centre_cells", 0), -9, False)])
@given(
    edits=st.lists(
        st.tuples(st.sampled_from(_ALL_PATHS), _JUNK, st.booleans()), min_size=1, max_size=3
    )
)
def test_fuzzed_missions_never_crash_the_loader(edits):
    doc = _BASE
    for path, value, delete in edits:
        try:
            doc = _mutate(doc, path, value, delete)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier edit removed the parent
    try:
        parse_mission(doc, "fuzz.yaml", MISSIONS)
    except MissionError as exc:
        assert exc.key_path and exc.expected, exc


def test_a_port_where_nothing_answers_is_named_in_one_sentence(tmp_path, capsys):
    port = free_udp_ports(3)
    path = external_mission(port, tmp_path, timeouts={"heartbeat_s": 1.0})
    assert gcs_main(["--mission", str(path), "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("fcdapf-gcs: ")
    # all three time out within a millisecond: the message names whichever was first
    assert any(f"HEARTBEAT from the autopilot on udpin:127.0.0.1:{p}" in err for p in port), err
    assert "nothing arrived at all: is the vehicle running and sending to this endpoint?" in err


def test_a_px4_vehicle_in_an_ardupilot_mission_is_named(emulated_vehicles, tmp_path, capsys):
    fleet = start_fleet(emulated_vehicles, tmp_path, speedup=10.0)
    path = external_mission(ports_of(fleet), tmp_path, autopilot="ardupilot")
    assert gcs_main(["--mission", str(path), "-q", "--speedup", "10"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "the mission says autopilot: ardupilot, but system" in err, err
    assert "reports HEARTBEAT autopilot 12 (px4)" in err, err
