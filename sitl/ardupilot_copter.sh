#!/usr/bin/env bash
# Start 3 ArduPilot Copter SITL vehicles at the starts of experiment 1.
#
#   ARDUPILOT_DIR=~/ardupilot [MISSION=missions/M.yaml] sitl/ardupilot_copter.sh [N]   # Ctrl-C stops all
#
# N vehicles (default 3), instance i at the start of the mission's vehicle with sysid i+1.
#
# Needs a built ArduPilot tree (./waf copter) with Tools/autotest/sim_vehicle.py. ArduPilot
# convention: instance i has SYSID_THISMAV i+1 and (through MAVProxy) sends to UDP
# 127.0.0.1:14550+10*i (missions/v_formation_ardupilot_sitl.yaml). Real ArduPilot needs 30-40 s
# after boot before its EKF allows arming; the mission's timeouts.armable_s allows for that.
set -euo pipefail
ARDUPILOT_DIR=${ARDUPILOT_DIR:?set ARDUPILOT_DIR to your ardupilot checkout}
N=${1:-3}
SIM="$ARDUPILOT_DIR/Tools/autotest/sim_vehicle.py"
[[ -f "$SIM" ]] || { echo "no $SIM" >&2; exit 2; }
PY=${PYTHON:-python3}
MISSION=${MISSION:-$(dirname "$0")/../missions/v_formation_ardupilot_sitl.yaml}
# the geodetic home of each instance = its vehicle's start in the mission (sysid i+1)
homes=$("$PY" "$(dirname "$0")/start_positions.py" "$MISSION" "$N") || exit 2
mapfile -t HOMES <<<"$homes"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait || true; }
trap cleanup INT TERM EXIT
for ((i = 0; i < N; i++)); do
  read -r lat lon HOME_ALT north east name <<<"${HOMES[$i]}"
  echo "ArduCopter instance $i: sysid $((i + 1)), $name, start N$north E$east, UDP $((14550 + 10 * i))"
  (cd "$ARDUPILOT_DIR" && "$SIM" -v ArduCopter -I "$i" --sysid "$((i + 1))" --no-rebuild \
      --custom-location="$lat,$lon,$HOME_ALT,0" --no-extra-ports \
      >"/tmp/arducopter_$i.log" 2>&1) &
  pids+=($!)
done
echo "running; fly with: fcdapf-gcs --mission $MISSION"
wait
