#!/usr/bin/env bash
# Start PX4 SITL vehicles with the SIH simulator (no Gazebo) where a mission expects them.
#
#   PX4_DIR=~/PX4-Autopilot sitl/px4_sih.sh [N] [--mission M] [--speedup S] [--board NAME]
#                                            [--build-dir DIR] [--state DIR] [--detach | --stop]
#
# Instance i = MAV_SYS_ID i+1, boots at the start of the mission's vehicle with sysid i+1, sends
# its offboard link to UDP 127.0.0.1:14540+i. Ctrl-C stops everything it started. Runs
# sitl/launch.py with $PYTHON, else the project's .venv, else python3 (needs fcdapf_mav and
# pymavlink). See sitl/README.md.
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
py=${PYTHON:-}
if [ -z "$py" ]; then
    if [ -x "$here/../.venv/bin/python" ]; then py=$here/../.venv/bin/python; else py=python3; fi
fi
export FCDAPF_SITL_SCRIPT=${FCDAPF_SITL_SCRIPT:-sitl/px4_sih.sh}
exec "$py" "$here/launch.py" px4 "$@"
