"""PX4 SITL with SIH (no Gazebo): find the user's build and plan one ``px4`` per instance.

Where the build is:

* ``--build-dir DIR`` / ``PX4_BUILD_DIR``: a SITL build folder itself, ``DIR/bin/px4`` with the
  ROMFS in ``DIR/etc`` beside it (a PX4 build dir, or a prebuilt copy of one);
* else ``PX4_DIR`` (a PX4-Autopilot checkout) and ``PX4_DIR/build/<board>/bin/px4`` for the one
  board built there, whatever its name (px4_sitl_default, px4_sitl_sihlite, ...), or the one
  named with ``--board`` / ``PX4_BOARD`` when there are several.

What each build needs: its own ROMFS (``etc/init.d-posix/rcS``) passed as the data dir, and the
SIH quadrotor airframe found there by name (``airframes/<N>_sihsim_quadx``, PX4 >= v1.14;
``PX4_SYS_AUTOSTART=<N>``), so a board that numbers it differently still works. PX4's startup
script calls its modules through ``bin/px4-<module>`` links to ``px4``; a copy that turned those
links into plain files cannot boot, so then the launcher makes the links itself in the state
dir and starts ``px4`` from there (PX4 looks its modules up beside ``argv[0]``).

PX4 conventions kept as they are (the missions rely on them): instance i has MAV_SYS_ID i+1 (set
by rcS from ``-i``), its offboard/API link sends to UDP 127.0.0.1:14540+i from local port
14580+i, its GCS link sends to 127.0.0.1:14550 from 18570+i. The speed factor is
``PX4_SIM_SPEED_FACTOR``; rcS then multiplies COM_DL_LOSS_T, COM_RC_LOSS_T, COM_OF_LOSS_T and
COM_OBC_LOSS_T by it using ``bc``. Without ``bc`` rcS would leave them unscaled (offboard loss
after 1 s of vehicle time = 0.1 s wall at 10x), so then the same products go in as
``PX4_PARAM_<NAME>``, which rcS applies afterwards.
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from instance_plan import InstancePlan, LaunchError, LaunchPlan, check_mission_link, check_speedup
from port_check import PortNeed
from start_positions import Start

OFFBOARD_REMOTE_BASE = 14540
OFFBOARD_LOCAL_BASE = 14580
GCS_LOCAL_BASE = 18570
PAYLOAD_LOCAL_BASE = 14280
GIMBAL_LOCAL_BASE = 13030
SIH_DISPLAY_LOCAL_BASE = 19450
MAX_INSTANCES = 10
"""PX4 sends the offboard link of every instance >= 10 to the same port 14549."""
SIH_AIRFRAME_SUFFIX = "_sihsim_quadx"
LOSS_TIMEOUTS_S = {
    "COM_DL_LOSS_T": 10.0,
    "COM_RC_LOSS_T": 1.0,
    "COM_OF_LOSS_T": 1.0,
    "COM_OBC_LOSS_T": 5.0,
}
"""rcS's factors for PX4_SIM_SPEED_FACTOR (vehicle s per unit of speed-up)."""


@dataclass(frozen=True)
class Px4Build:
    """A usable PX4 SITL build."""

    root: Path
    """The build dir (holds bin/ and etc/)."""
    binary: Path
    etc: Path
    """ROMFS: the data dir given to ``px4``."""
    autostart: int
    """SYS_AUTOSTART of the SIH quadrotor airframe in this ROMFS."""
    command_links_ok: bool
    """False when bin/px4-<module> are not executable (links lost in a copy)."""


def _sitl_builds(px4_dir: Path) -> list[Path]:
    build = px4_dir / "build"
    if not build.is_dir():
        return []
    return sorted(d for d in build.iterdir() if (d / "bin" / "px4").is_file())


def locate_build(px4_dir: str | None, board: str | None, build_dir: str | None) -> Px4Build:
    """The build to run, from the arguments or PX4_DIR / PX4_BOARD / PX4_BUILD_DIR."""
    if build_dir:
        return inspect_build(Path(build_dir).expanduser(), "--build-dir / PX4_BUILD_DIR")
    if not px4_dir:
        raise LaunchError(
            "set PX4_DIR to your PX4-Autopilot checkout (with a SITL build in build/<board>/), "
            "or PX4_BUILD_DIR (--build-dir) to a build folder holding bin/px4 and etc/"
        )
    root = Path(px4_dir).expanduser()
    if not root.is_dir():
        raise LaunchError(
            f"PX4_DIR={px4_dir}: no such directory (expected a PX4-Autopilot checkout)"
        )
    builds = _sitl_builds(root)
    names = [b.name for b in builds]
    if board:
        chosen = root / "build" / board
        if not (chosen / "bin" / "px4").is_file():
            raise LaunchError(
                f"board {board}: no {chosen}/bin/px4; SITL builds found in {root}/build: "
                f"{', '.join(names) or 'none'}"
            )
        return inspect_build(chosen, f"board {board}")
    if not builds:
        raise LaunchError(
            f"no SITL build in {root}/build (looked for build/*/bin/px4): build one first, e.g. "
            "`make px4_sitl_default` in the checkout"
        )
    if len(builds) > 1:
        raise LaunchError(
            f"{root}/build has {len(builds)} SITL builds ({', '.join(names)}): pick one with "
            "--board NAME or PX4_BOARD=NAME"
        )
    return inspect_build(builds[0], f"board {builds[0].name}")


def inspect_build(root: Path, what: str) -> Px4Build:
    """Check a build dir (bin/px4, its ROMFS, the SIH airframe) and describe it."""
    binary = root / "bin" / "px4"
    if not binary.is_file():
        raise LaunchError(f"{what}: no {binary} (expected a PX4 SITL build folder: bin/px4, etc/)")
    if not os.access(binary, os.X_OK):
        raise LaunchError(f"{what}: {binary} is not executable")
    etc = root / "etc"
    if not (etc / "init.d-posix" / "rcS").is_file():
        raise LaunchError(
            f"{what}: no {etc}/init.d-posix/rcS: the ROMFS PX4 copies beside bin/ when it builds "
            "a SITL target is missing (an incomplete build, or not a SITL board)"
        )
    airframes = etc / "init.d-posix" / "airframes"
    sih = sorted(airframes.glob(f"*{SIH_AIRFRAME_SUFFIX}")) if airframes.is_dir() else []
    numbers = [int(m.group(1)) for p in sih if (m := re.fullmatch(r"(\d+)_sihsim_quadx", p.name))]
    if not numbers:
        raise LaunchError(
            f"{what}: no SIH quadrotor airframe ({airframes}/<N>{SIH_AIRFRAME_SUFFIX}); SIH as "
            "SITL needs PX4 v1.14 or newer"
        )
    modules = [p for p in (root / "bin").glob("px4-*") if p.name != "px4-alias.sh"]
    links_ok = bool(modules) and all(os.access(p, os.X_OK) for p in modules)
    return Px4Build(root, binary, etc, numbers[0], links_ok)


def command_dir(build: Px4Build, state: Path) -> Path:
    """A bin dir whose ``px4-<module>`` links work: the build's own, or one made in ``state``."""
    if build.command_links_ok:
        return build.binary.parent
    made = state / "px4-bin"
    if made.exists():
        shutil.rmtree(made)
    made.mkdir(parents=True)
    (made / "px4").symlink_to(build.binary.resolve())
    for src in (build.binary.parent).iterdir():
        if src.name == "px4-alias.sh":
            (made / src.name).symlink_to(src.resolve())
        elif src.name.startswith("px4-"):
            (made / src.name).symlink_to("px4")
    return made


def plan_px4(
    build: Px4Build, starts: list[Start], speedup: float, state: Path, bc_available: bool
) -> LaunchPlan:
    """One ``px4 -i i -d ETC`` per start, in ``state/<i>/``, at the start's home."""
    check_speedup(speedup)
    if len(starts) > MAX_INSTANCES:
        raise LaunchError(
            f"{len(starts)} instances: PX4 gives each of the first {MAX_INSTANCES} its own "
            f"offboard port (14540..14549) and sends the rest to 14549; start at most "
            f"{MAX_INSTANCES}"
        )
    if any(c.isspace() for c in str(state)):
        raise LaunchError(f"state dir {state!s}: PX4's startup script fails in a path with spaces")
    bindir = command_dir(build, state)
    notes = []
    if not build.command_links_ok:
        notes.append(
            f"{build.root}/bin/px4-* are not executable links to px4 (lost in a copy?): "
            f"using links made in {bindir}"
        )
    speed_env: dict[str, str] = {}
    if speedup != 1.0:
        speed_env["PX4_SIM_SPEED_FACTOR"] = f"{speedup:g}"
        if not bc_available:
            notes.append(
                "bc(1) is missing, which PX4's rcS uses to scale the link-loss timeouts by the "
                "speed factor: setting them as PX4_PARAM_* instead"
            )
            for name, base_s in LOSS_TIMEOUTS_S.items():
                speed_env[f"PX4_PARAM_{name}"] = f"{base_s * speedup:g}"
    plans = []
    for s in starts:
        i = s.index
        port = OFFBOARD_REMOTE_BASE + i
        check_mission_link(s, port, f"PX4 instance {i}")
        env = {
            "PX4_SIMULATOR": "sihsim",
            "PX4_SIM_MODEL": "sihsim_quadx",
            "PX4_SYS_AUTOSTART": str(build.autostart),
            "PX4_HOME_LAT": f"{s.lat_deg:.7f}",
            "PX4_HOME_LON": f"{s.lon_deg:.7f}",
            "PX4_HOME_ALT": f"{s.alt_m:g}",
            **speed_env,
        }
        label = f"PX4 instance {i}"
        ports = (
            PortNeed("udp", OFFBOARD_LOCAL_BASE + i, f"{label} offboard link, local"),
            PortNeed("udp", GCS_LOCAL_BASE + i, f"{label} GCS link, local"),
            PortNeed("udp", PAYLOAD_LOCAL_BASE + i, f"{label} payload link, local"),
            PortNeed("udp", GIMBAL_LOCAL_BASE + i, f"{label} gimbal link, local"),
            PortNeed("udp", SIH_DISPLAY_LOCAL_BASE + i, f"{label} SIH display link, local"),
        )
        plans.append(
            InstancePlan(
                label=label,
                start=s,
                argv=(str(bindir / "px4"), "-i", str(i), "-d", str(build.etc)),
                env=env,
                workdir=state / str(i),
                log_path=state / str(i) / "console.log",
                mission_port=port,
                ports=ports,
                px4_instance_lock=i,
            )
        )
    return LaunchPlan("px4", tuple(plans), notes=tuple(notes))
