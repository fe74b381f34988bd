"""Where each SITL instance boots: the mission's start of the vehicle with system id i+1.

    python sitl/start_positions.py MISSION.yaml N

prints one line per instance i = 0..N-1: ``lat_deg lon_deg alt_m north_m east_m name``, the
geodetic home an autopilot needs (PX4_HOME_LAT/LON/ALT, sim_vehicle.py --custom-location) so that
it starts where the mission's scenario puts that vehicle. Used by px4_sih.sh and
ardupilot_copter.sh; exits 2 with the mission's own error message on a bad file.
"""

from __future__ import annotations

import sys

from fcdapf_mav.gcs.errors import GcsError
from fcdapf_mav.gcs.mission import load_mission
from fcdapf_mav.geo import ned_to_geo


def main(argv: list[str]) -> int:
    if len(argv) != 2 or not argv[1].isdigit():
        print("usage: start_positions.py MISSION.yaml N", file=sys.stderr)
        return 2
    try:
        mission = load_mission(argv[0])
    except (GcsError, ValueError, OSError) as exc:
        print(f"start_positions.py: {exc}", file=sys.stderr)
        return 2
    if mission.home is None:
        print(f"start_positions.py: {argv[0]}: expected a `home` (lat/lon/alt)", file=sys.stderr)
        return 2
    by_sysid = {v.sysid: i for i, v in enumerate(mission.vehicles)}
    for i in range(int(argv[1])):
        if i + 1 not in by_sysid:
            print(
                f"start_positions.py: no vehicle with sysid {i + 1} in {argv[0]}", file=sys.stderr
            )
            return 2
        k = by_sysid[i + 1]
        north, east = (float(c) for c in mission.scenario.starts_ne_m[k])
        lat, lon, _ = ned_to_geo(mission.home, [north, east, 0.0])
        name = mission.vehicles[k].name
        print(f"{float(lat):.7f} {float(lon):.7f} {mission.home.alt_m:g} {north:g} {east:g} {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
