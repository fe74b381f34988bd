#!/usr/bin/env bash
# Start ArduPilot Copter SITL vehicles where a mission expects them.
#
#   ARDUPILOT_DIR=~/ardupilot sitl/ardupilot_copter.sh [N] [--mission M] [--speedup S]
#        [--sim-vehicle [--sim-vehicle-args "..."]] [--binary PATH] [--defaults FILE]
#        [--state DIR] [--detach | --stop]
#
# Instance i = SYSID_THISMAV i+1, boots at the start of the mission's vehicle with sysid i+1, and
# its MAVLink reaches UDP 127.0.0.1:14550+10i: raw arducopter with SERIAL0 as a UDP client
# (default), or sim_vehicle.py + MAVProxy --out (--sim-vehicle). Ctrl-C stops everything it
# started. Runs sitl/launch.py with $PYTHON, else the project's .venv, else python3.
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
py=${PYTHON:-}
if [ -z "$py" ]; then
    if [ -x "$here/../.venv/bin/python" ]; then py=$here/../.venv/bin/python; else py=python3; fi
fi
export FCDAPF_SITL_SCRIPT=${FCDAPF_SITL_SCRIPT:-sitl/ardupilot_copter.sh}
exec "$py" "$here/launch.py" ardupilot "$@"
