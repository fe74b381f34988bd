#!/usr/bin/env bash
# Start 3 PX4 SITL vehicles with the SIH simulator (no Gazebo) at the starts of experiment 1.
#
#   PX4_DIR=~/PX4-Autopilot sitl/px4_sih.sh [N]      # N vehicles (default 3); Ctrl-C stops all
#
# Needs a built PX4 tree (make px4_sitl_default). PX4 convention: instance i has MAV_SYS_ID i+1 and
# its offboard-API link sends to UDP 127.0.0.1:14540+i (missions/v_formation_px4_sitl.yaml).
# Each instance boots at its own home (its start position), so the ground station aligns each
# vehicle's local frame to the map from GLOBAL_POSITION_INT and the mission's `home`.
set -euo pipefail
PX4_DIR=${PX4_DIR:?set PX4_DIR to your PX4-Autopilot checkout}
N=${1:-3}
BUILD="$PX4_DIR/build/px4_sitl_default"
[[ -x "$BUILD/bin/px4" ]] || { echo "no $BUILD/bin/px4: build PX4 SITL first" >&2; exit 2; }
PY=${PYTHON:-python3}
# map origin (the mission's home) and the starts of experiment 1 (north, east in m)
HOME_LAT=47.397742 HOME_LON=8.545594 HOME_ALT=488.0
STARTS=("10 10" "10 95" "95 25")
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait || true; }
trap cleanup INT TERM EXIT
for ((i = 0; i < N; i++)); do
  read -r north east <<<"${STARTS[$((i % 3))]}"
  read -r lat lon < <("$PY" -c "
from fcdapf_mav.geo import GeoPoint, ned_to_geo
la, lo, _ = ned_to_geo(GeoPoint($HOME_LAT, $HOME_LON, $HOME_ALT), [$north, $east, 0.0])
print(f'{float(la):.7f} {float(lo):.7f}')")
  work="$BUILD/instance_$i"
  mkdir -p "$work"
  echo "PX4 instance $i: sysid $((i + 1)), start N$north E$east (lat $lat lon $lon), UDP 14540+$i"
  (cd "$work" && PX4_SYS_AUTOSTART=10040 PX4_SIMULATOR=sihsim \
      PX4_HOME_LAT=$lat PX4_HOME_LON=$lon PX4_HOME_ALT=$HOME_ALT \
      "$BUILD/bin/px4" -i "$i" -d "$BUILD/etc" >"$work/out.log" 2>&1) &
  pids+=($!)
done
echo "running; fly with: fcdapf-gcs --mission missions/v_formation_px4_sitl.yaml"
wait
