#!/usr/bin/env bash
# Start 3 ArduPilot Copter SITL vehicles at the starts of experiment 1.
#
#   ARDUPILOT_DIR=~/ardupilot sitl/ardupilot_copter.sh [N]   # Ctrl-C stops all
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
  echo "ArduCopter instance $i: sysid $((i + 1)), start N$north E$east, UDP $((14550 + 10 * i))"
  (cd "$ARDUPILOT_DIR" && "$SIM" -v ArduCopter -I "$i" --sysid "$((i + 1))" --no-rebuild \
      --custom-location="$lat,$lon,$HOME_ALT,0" --no-extra-ports \
      >"/tmp/arducopter_$i.log" 2>&1) &
  pids+=($!)
done
echo "running; fly with: fcdapf-gcs --mission missions/v_formation_ardupilot_sitl.yaml"
wait
