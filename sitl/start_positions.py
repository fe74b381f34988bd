"""Where each SITL instance boots: the mission's start of the vehicle with system id i+1.

    python sitl/start_positions.py MISSION.yaml N

prints one line per instance i = 0..N-1: ``lat_deg lon_deg alt_m north_m east_m name``, the
geodetic home an autopilot needs (PX4_HOME_LAT/LON/ALT, arducopter --home, sim_vehicle.py
--custom-location) so that it starts where the mission's scenario puts that vehicle: the map
start (north, east) converted with the mission's ``home`` (the map origin). The launchers
(``launch.py`` behind ``px4_sih.sh`` / ``ardupilot_copter.sh``) call :func:`mission_starts`;
the command exits 2 with the mission's own error message on a bad file.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fcdapf_mav.gcs.mission import Mission


class StartError(ValueError):
    """The mission cannot place the instances: the message names the file and what is wrong."""


@dataclass(frozen=True)
class Start:
    """Boot place and link of the mission vehicle that instance ``index`` plays."""

    index: int
    sysid: int
    name: str
    north_m: float
    east_m: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    """AMSL, the mission's home altitude (the map is flat)."""
    connection: str | None
    """The vehicle's ``connection`` in the mission (pymavlink form), None if it has none."""
    link_kind: str | None
    """``udpin``, ``udpout``, ``tcp``, ... of that connection."""
    link_port: int | None


def check_mission_file(mission_path: str | Path) -> None:
    """Raise :class:`StartError` unless ``mission_path`` is a file (cheap, before loading)."""
    path = Path(mission_path)
    if not path.is_file():
        raise StartError(
            f"mission {path}: no such file (expected a mission YAML such as "
            "missions/v_formation_px4_sitl.yaml)"
        )


def _load(mission_path: str | Path) -> Mission:
    # imported here: the project's mission loader pulls in the planner (about 1 s), which the
    # launchers' checks of the checkout and binaries should not wait for
    from fcdapf_mav.gcs.errors import GcsError
    from fcdapf_mav.gcs.mission import load_mission

    check_mission_file(mission_path)
    path = Path(mission_path)
    try:
        return load_mission(path)
    except (GcsError, ValueError, OSError) as exc:
        raise StartError(str(exc)) from exc


def mission_starts(mission_path: str | Path, n: int | None = None) -> list[Start]:
    """Instances 0..n-1 as the vehicles with sysid 1..n of the mission, with their homes.

    ``n`` None: one instance per mission vehicle. Raises :class:`StartError` for a missing or
    invalid file, a mission without ``home`` or one that has no vehicle with sysid i+1 for some
    i < n.
    """
    from fcdapf_mav.geo import ned_to_geo

    mission = _load(mission_path)
    if mission.home is None:
        raise StartError(f"{mission_path}: expected a `home` (lat_deg, lon_deg, alt_m)")
    by_sysid = {v.sysid: k for k, v in enumerate(mission.vehicles)}
    if n is None:
        n = len(mission.vehicles)
    starts = []
    for i in range(n):
        if i + 1 not in by_sysid:
            have = sorted(s for s in by_sysid if s is not None)
            raise StartError(
                f"no vehicle with sysid {i + 1} in {mission_path} (it has sysids {have}): "
                f"instance {i} plays sysid {i + 1}, so start at most {len(have)} instances"
            )
        k = by_sysid[i + 1]
        north, east = (float(c) for c in mission.scenario.starts_ne_m[k])
        lat, lon, _ = ned_to_geo(mission.home, [north, east, 0.0])
        spec = mission.vehicles[k]
        conn = spec.connection
        starts.append(
            Start(
                index=i,
                sysid=i + 1,
                name=spec.name,
                north_m=north,
                east_m=east,
                lat_deg=float(lat),
                lon_deg=float(lon),
                alt_m=float(mission.home.alt_m),
                connection=None if conn is None else conn.pymavlink,
                link_kind=None if conn is None else conn.kind,
                link_port=None if conn is None else conn.port,
            )
        )
    return starts


def main(argv: list[str]) -> int:
    if len(argv) != 2 or not argv[1].isdigit():
        print("usage: start_positions.py MISSION.yaml N", file=sys.stderr)
        return 2
    try:
        starts = mission_starts(argv[0], int(argv[1]))
    except StartError as exc:
        print(f"start_positions.py: {exc}", file=sys.stderr)
        return 2
    for s in starts:
        print(f"{s.lat_deg:.7f} {s.lon_deg:.7f} {s.alt_m:g} {s.north_m:g} {s.east_m:g} {s.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
