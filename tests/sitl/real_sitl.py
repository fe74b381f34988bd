"""Real ArduPilot Copter SITL and PX4 SITL (SIH) for the test suite: boot, measure, stop.

The simulators come from outside the project: ``FCDAPF_SITL_DIR`` names a folder holding
``start_px4.sh``, ``start_ardupilot.sh``, ``stop_px4.sh`` and ``stop_ardupilot.sh`` (the shared
reference builds; ``.ci/run`` points it at ``../shared/sitl``). The tests only *run* those scripts.

Real SITL uses fixed ports, so only one set may run per machine: whoever starts one holds an
exclusive ``fcntl.flock`` on ``LOCK_PATH`` for as long as it runs (CI and engineers working on the
same machine serialise on it), uses a state dir of its own, and stops what it started.

``booted(...)`` is the one place that does all of that; ``conftest.py`` wraps it as the
module-scoped ``real_sitl`` fixture.
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import logging
import os
import subprocess
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

log = logging.getLogger(__name__)

SITL_DIR_ENV = "FCDAPF_SITL_DIR"
"""Environment variable naming the folder with the start/stop scripts."""
LOCK_PATH = Path("/tmp/fcdapf-real-sitl.lock")
"""Everyone who runs real SITL on this machine holds an exclusive flock on this file."""
LOCK_WAIT_S = 240.0
"""Longest wait (wall s) for another run to release the lock before the test fails."""
Autopilot = Literal["px4", "ardupilot"]
SCRIPTS: dict[str, tuple[str, str]] = {
    "px4": ("start_px4.sh", "stop_px4.sh"),
    "ardupilot": ("start_ardupilot.sh", "stop_ardupilot.sh"),
}
SKIP_REASON = (
    "real SITL not available: set FCDAPF_SITL_DIR to the folder with start_px4.sh / "
    "start_ardupilot.sh (.ci/run sets it to ../shared/sitl when present)"
)
PX4_BASE_PORT = 14540
"""PX4 instance i sends its offboard/API link to UDP 14540 + i."""
ARDUPILOT_BASE_PORT = 14550
"""ArduPilot raw SITL instance i (SERIAL0 as UDP client) sends to UDP 14550 + 10 i."""


class SitlError(RuntimeError):
    """Real SITL could not be booted, stopped or measured; the message says what and why."""


def sitl_dir() -> tuple[Path | None, str]:
    """The SITL folder from ``FCDAPF_SITL_DIR``, or None and the reason it is unusable."""
    raw = os.environ.get(SITL_DIR_ENV, "")
    if not raw:
        return None, SKIP_REASON
    path = Path(raw).expanduser().resolve()
    missing = [s for pair in SCRIPTS.values() for s in pair if not (path / s).is_file()]
    if missing:
        return None, f"{SKIP_REASON}; {SITL_DIR_ENV}={raw} lacks {', '.join(missing)}"
    return path, ""


def homes_arg(homes: Sequence[tuple[float, float, float]]) -> str:
    """``--home`` of the start scripts: ``lat,lon,alt;...`` (deg, deg, m AMSL)."""
    out = []
    for k, h in enumerate(homes):
        if len(h) != 3:
            raise ValueError(f"homes[{k}] = {h!r}: expected (lat_deg, lon_deg, alt_m)")
        lat, lon, alt = (float(c) for c in h)
        if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0 and -500.0 < alt < 10000.0):
            raise ValueError(f"homes[{k}] = {h!r}: expected lat in (-90, 90), lon in [-180, 180]")
        out.append(f"{lat:.7f},{lon:.7f},{alt:.2f}")
    return ";".join(out)


def mission_homes(mission_path: str | Path) -> list[tuple[float, float, float]]:
    """Where instance i must boot: the mission's start of its vehicle with sysid i + 1, as
    (lat_deg, lon_deg, alt_m). Uses the product's mission loader and geodetic conversion."""
    from fcdapf_mav.gcs.mission import load_mission
    from fcdapf_mav.geo import ned_to_geo

    mission = load_mission(mission_path)
    if mission.home is None:
        raise ValueError(f"{mission_path}: expected a `home` (lat/lon/alt) to place real vehicles")
    by_sysid = {
        v.sysid if v.sysid is not None else k + 1: k for k, v in enumerate(mission.vehicles)
    }
    out = []
    for sysid in range(1, len(mission.vehicles) + 1):
        if sysid not in by_sysid:
            raise ValueError(f"{mission_path}: no vehicle with sysid {sysid} (expected 1..N)")
        north, east = (float(c) for c in mission.scenario.starts_ne_m[by_sysid[sysid]])
        lat, lon, alt = ned_to_geo(mission.home, [north, east, 0.0])
        out.append((float(lat), float(lon), float(alt)))
    return out


@dataclass(frozen=True)
class _Proc:
    """One recorded simulator process: pid and kernel start time (pid reuse cannot fool us)."""

    pid: int
    start: str

    def alive(self) -> bool:
        try:
            stat = Path(f"/proc/{self.pid}/stat").read_text()
        except OSError:
            return False
        fields = stat.rsplit(")", 1)[1].split()
        return fields[0] != "Z" and fields[19] == self.start


def _recorded(pidfile: Path) -> list[_Proc]:
    """Wrapper and simulator of every instance in a start script's pid file."""
    out = []
    if not pidfile.is_file():
        return out
    for line in pidfile.read_text().splitlines():
        parts = line.split()
        if len(parts) >= 5:
            for pid, start in ((parts[1], parts[2]), (parts[3], parts[4])):
                if pid.isdigit() and int(pid) > 1 and start != "0":
                    out.append(_Proc(int(pid), start))
    return out


@dataclass
class RealSitl:
    """N running real instances of one autopilot (what the ``real_sitl`` factory returns)."""

    autopilot: Autopilot
    connection_strings: tuple[str, ...]
    """pymavlink connection strings: ``udpin:127.0.0.1:14540+i`` (PX4),
    ``udpin:127.0.0.1:14550+10i`` (ArduPilot raw SITL)."""
    sysids: tuple[int, ...]
    """System id of instance i: i + 1."""
    homes: tuple[tuple[float, float, float], ...]
    """Boot position of instance i (lat_deg, lon_deg, alt_m AMSL)."""
    speedup: float
    """Speed-up asked (ArduPilot ``--speedup``, PX4 ``--speed-factor``); PX4 achieves less."""
    state_dir: Path
    boot_wall_s: float
    """Wall time the start script took (process start to every first HEARTBEAT)."""
    started_monotonic: float
    """``time.monotonic()`` when the start script was launched (for boot-to-armable times)."""
    _stop_script: Path = field(repr=False)
    _procs: list[_Proc] = field(default_factory=list, repr=False)
    stopped: bool = False
    measured_ratio: float | None = None
    """Achieved vehicle/wall ratio, once a test has measured it (``speed_ratio``)."""

    def __len__(self) -> int:
        return len(self.sysids)

    def log_path(self, i: int) -> Path:
        """Console log of instance ``i``."""
        return self.state_dir / "logs" / f"{self.autopilot}_{i}.log"

    def log_tail(self, i: int, lines: int = 40) -> str:
        """The last ``lines`` lines of instance ``i``'s console log ('' if none)."""
        try:
            text = self.log_path(i).read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def speed_ratio(self, conn: Any, i: int = 0, wall_s: float = 2.0) -> float:
        """Achieved vehicle/wall time ratio of instance ``i`` over ``wall_s`` wall seconds, from
        ``time_boot_ms`` of what ``conn`` (a pymavlink connection to it) receives. ArduPilot
        streams nothing with ``time_boot_ms`` unasked: this then asks for SYSTEM_TIME at 10 Hz
        (vehicle time) on ``conn``, a side effect the caller must accept."""
        return measure_speed_ratio(conn, self.sysids[i], wall_s, ask=self.autopilot == "ardupilot")

    def stop(self) -> None:
        """Stop every process the start recorded and check that they are gone (idempotent)."""
        if self.stopped:
            return
        self.stopped = True
        _stop(self._stop_script, self.state_dir, self._procs)


def measure_speed_ratio(conn: Any, sysid: int, wall_s: float = 2.0, ask: bool = False) -> float:
    """Vehicle seconds per wall second seen on ``conn`` from ``sysid`` (``time_boot_ms`` of any
    message that carries it); with ``ask``, SYSTEM_TIME is requested at 10 Hz first."""
    if ask:
        conn.mav.command_long_send(sysid, 1, 511, 0, 2, 100_000, 0, 0, 0, 0, 0)
    first: tuple[float, int] | None = None
    last: tuple[float, int] | None = None
    deadline = time.monotonic() + wall_s + 3.0
    while time.monotonic() < deadline:
        m = conn.recv_match(blocking=True, timeout=0.2)
        if m is None or m.get_srcSystem() != sysid or not hasattr(m, "time_boot_ms"):
            continue
        now = time.monotonic()
        sample = (now, int(m.time_boot_ms))
        if first is None:
            first = sample
        elif sample[1] > first[1]:
            last = sample
            if now - first[0] >= wall_s:
                break
    if first is None or last is None or last[0] <= first[0]:
        raise SitlError(f"speed ratio of system {sysid}: no time_boot_ms received in {wall_s} s")
    return (last[1] - first[1]) / 1000.0 / (last[0] - first[0])


@contextlib.contextmanager
def machine_lock(wait_s: float = LOCK_WAIT_S) -> Iterator[None]:
    """Hold the exclusive real-SITL lock of this machine (fails after ``wait_s``)."""
    fd = os.open(LOCK_PATH, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise SitlError(
                        f"{LOCK_PATH} is still held by another real-SITL run after {wait_s:.0f} s"
                        " (only one set of real SITL may run per machine)"
                    ) from None
                time.sleep(0.5)  # waiting on another process's lock: nothing to poll but time
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def px4_module_links(directory: Path, state: Path) -> Path | None:
    """A folder of ``px4-<module>`` symlinks to the PX4 binary when the SITL folder's own are
    unusable (a copy that flattened them into 3-byte text files: rcS then fails with
    "px4-param: Permission denied"); None when they are fine. PX4's startup shell keeps
    searching PATH past a non-executable match, so appending this folder to PATH is enough."""
    bindir = directory / "px4" / "bin"
    broken = [
        p.name
        for p in sorted(bindir.glob("px4-*"))
        if not p.name.endswith(".sh") and not os.access(p, os.X_OK)
    ]
    if not broken:
        return None
    links = state / "px4-module-links"
    links.mkdir(parents=True, exist_ok=True)
    for name in broken:
        target = links / name
        if not target.is_symlink():
            target.symlink_to(bindir / "px4")
    log.warning(
        "%s: %d px4-* module links are not executable; using %s", bindir, len(broken), links
    )
    return links


def _tail(text: str, lines: int = 30) -> str:
    return "\n".join(text.strip().splitlines()[-lines:])


def _stop(stop_script: Path, state: Path, procs: list[_Proc]) -> None:
    """Run the stop script for ``state``, then check that none of ``procs`` survives."""
    out = subprocess.run(
        ["bash", str(stop_script), "--state", str(state)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    left = [p for p in procs if p.alive()]
    if left:
        for p in left:  # ours, by pid and start time: the stop script gave up on them
            with contextlib.suppress(ProcessLookupError):
                os.kill(p.pid, 9)
        raise SitlError(
            f"{stop_script.name} --state {state} left pids {[p.pid for p in left]} running "
            f"(exit {out.returncode}; killed now):\n{_tail(out.stdout + out.stderr)}"
        )
    if out.returncode != 0:
        raise SitlError(
            f"{stop_script.name} --state {state}: exit {out.returncode}\n"
            f"{_tail(out.stdout + out.stderr)}"
        )


_RUNNING: list[RealSitl] = []


@atexit.register
def _stop_leftovers() -> None:  # pragma: no cover - only after an interrupted session
    for fleet in list(_RUNNING):
        with contextlib.suppress(Exception):
            fleet.stop()


def start(
    directory: Path,
    autopilot: Autopilot,
    homes: Sequence[tuple[float, float, float]],
    speedup: float,
    state: Path,
    timeout_s: float = 60.0,
    env: Mapping[str, str] | None = None,
) -> RealSitl:
    """Run the start script (the caller holds the machine lock); ``SitlError`` with the
    script's output and every instance's log tail if the boot fails."""
    if autopilot not in SCRIPTS:
        raise ValueError(f"autopilot = {autopilot!r}: expected 'px4' or 'ardupilot'")
    if not homes:
        raise ValueError("homes: expected at least one (lat_deg, lon_deg, alt_m)")
    if not (isinstance(speedup, (int, float)) and 0.1 <= speedup <= 100):
        raise ValueError(f"speedup = {speedup!r}: expected a number in [0.1, 100]")
    n = len(homes)
    start_script, stop_script = (directory / s for s in SCRIPTS[autopilot])
    cmd = ["bash", str(start_script), str(n), "--home", homes_arg(homes)]
    cmd += ["--state", str(state), "--timeout", str(round(timeout_s))]
    if autopilot == "px4":
        cmd += ["--speed-factor", f"{speedup:g}", "--no-gcs"]
        conns = tuple(f"udpin:127.0.0.1:{PX4_BASE_PORT + i}" for i in range(n))
    else:
        cmd += ["--speedup", f"{speedup:g}"]
        conns = tuple(f"udpin:127.0.0.1:{ARDUPILOT_BASE_PORT + 10 * i}" for i in range(n))
    run_env = {**os.environ, **(env or {})}
    run_env.pop("FCDAPF_SITL_STATE", None)
    links = px4_module_links(directory, state) if autopilot == "px4" else None
    if links is not None:
        run_env["PATH"] = f"{run_env.get('PATH', '/usr/bin:/bin')}:{links}"
    pidfile = state / autopilot / "pids"
    fleet = RealSitl(
        autopilot=autopilot,
        connection_strings=conns,
        sysids=tuple(range(1, n + 1)),
        homes=tuple(tuple(float(c) for c in h) for h in homes),  # type: ignore[misc]
        speedup=float(speedup),
        state_dir=state,
        boot_wall_s=0.0,
        started_monotonic=time.monotonic(),
        _stop_script=stop_script,
    )
    _RUNNING.append(fleet)
    try:
        try:
            out = subprocess.run(
                cmd,
                capture_output=True,
                text=True,
                env=run_env,
                timeout=timeout_s + 30,
                check=False,
            )
        finally:
            fleet._procs = _recorded(pidfile)  # read now: a stop removes the file
        fleet.boot_wall_s = time.monotonic() - fleet.started_monotonic
        if out.returncode != 0:
            logs = "\n".join(
                f"--- {fleet.log_path(i).name} (tail) ---\n{fleet.log_tail(i)}" for i in range(n)
            )
            raise SitlError(
                f"{start_script.name} {n} failed (exit {out.returncode}):\n"
                f"{_tail(out.stdout + out.stderr)}\n{logs}"
            )
    except BaseException as exc:
        _RUNNING.remove(fleet)
        try:
            fleet.stop()
        except SitlError as stop_exc:
            raise SitlError(f"{exc}\n(and stopping after the failure: {stop_exc})") from exc
        raise
    log.info("real %s SITL: %d instance(s) up in %.1f s", autopilot, n, fleet.boot_wall_s)
    return fleet


def stop_all(fleet: RealSitl) -> None:
    """Stop ``fleet`` (if still running) and forget it."""
    try:
        fleet.stop()
    finally:
        if fleet in _RUNNING:
            _RUNNING.remove(fleet)


@contextlib.contextmanager
def booted(
    directory: Path,
    autopilot: Autopilot,
    homes: Sequence[tuple[float, float, float]],
    speedup: float,
    state: Path,
    timeout_s: float = 60.0,
    env: Mapping[str, str] | None = None,
) -> Iterator[RealSitl]:
    """Lock the machine, start the instances, yield them, and stop them in any case."""
    with machine_lock():
        fleet = start(directory, autopilot, homes, speedup, state, timeout_s, env)
        try:
            yield fleet
        finally:
            stop_all(fleet)


__all__ = [
    "LOCK_PATH",
    "SITL_DIR_ENV",
    "SKIP_REASON",
    "RealSitl",
    "SitlError",
    "booted",
    "homes_arg",
    "machine_lock",
    "measure_speed_ratio",
    "mission_homes",
    "px4_module_links",
    "sitl_dir",
    "start",
    "stop_all",
]
