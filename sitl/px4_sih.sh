#!/usr/bin/env bash
# Start 3 PX4 SITL vehicles with the SIH simulator (no Gazebo) at the starts of experiment 1.
#
#   PX4_DIR=~/PX4-Autopilot [MISSION=missions/M.yaml] sitl/px4_sih.sh [N]   # Ctrl-C stops all
#
# N vehicles (default 3), instance i at the start of the mission's vehicle with sysid i+1.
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
MISSION=${MISSION:-$(dirname "$0")/../missions/v_formation_px4_sitl.yaml}
# the geodetic home of each instance = its vehicle's start in the mission (sysid i+1)
homes=$("$PY" "$(dirname "$0")/start_positions.py" "$MISSION" "$N") || exit 2
mapfile -t HOMES <<<"$homes"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait || true; }
trap cleanup INT TERM EXIT
for ((i = 0; i < N; i++)); do
  read -r lat lon HOME_ALT north east name <<<"${HOMES[$i]}"
  work="$BUILD/instance_$i"
  mkdir -p "$work"
  echo "PX4 instance $i: sysid $((i + 1)), $name, start N$north E$east (lat $lat lon $lon), UDP 14540+$i"
  (cd "$work" && PX4_SYS_AUTOSTART=10040 PX4_SIMULATOR=sihsim \
      PX4_HOME_LAT=$lat PX4_HOME_LON=$lon PX4_HOME_ALT=$HOME_ALT \
      "$BUILD/bin/px4" -i "$i" -d "$BUILD/etc" >"$work/out.log" 2>&1) &
  pids+=($!)
done
echo "running; fly with: fcdapf-gcs --mission $MISSION"
wait
