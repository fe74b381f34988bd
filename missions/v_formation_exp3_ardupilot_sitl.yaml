# Experiment 3 (a moving obstacle crossing the formation) against 3 ArduPilot Copter SITL vehicles.
# Real SITL has no scripted intruder: a simulated ADS-B receiver plays the scenario's moving
# obstacle as ADSB_VEHICLE to the ground station's traffic link, starting at planning start:
#
#   sitl/ardupilot_copter.sh --mission missions/v_formation_exp3_ardupilot_sitl.yaml --speedup 10
#   fcdapf-gcs traffic --mission missions/v_formation_exp3_ardupilot_sitl.yaml --speedup 10 &
#   fcdapf-gcs --mission missions/v_formation_exp3_ardupilot_sitl.yaml
#
# Instance i has SYSID_THISMAV i+1 and sends to UDP 14550+10i (raw SITL or sim_vehicle.py).
name: v_formation_exp3_ardupilot_sitl
scenario: exp3_moving.yaml
autopilot: ardupilot
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}   # map origin
vehicles:
  - {name: green, sysid: 1, connection: "udpin:127.0.0.1:14550", link: pymavlink}
  - {name: yellow, sysid: 2, connection: "udpin:127.0.0.1:14560", link: pymavlink}
  - {name: blue, sysid: 3, connection: "udpin:127.0.0.1:14570", link: pymavlink}
traffic: {connection: "udpin:127.0.0.1:14600"}   # ADSB_VEHICLE from a receiver (or fcdapf-gcs traffic)
flight: {at_end: land, hold_s: 5.0}
rates: {setpoint_hz: 20, plan_hz: 20, heartbeat_hz: 1, status_hz: 2}
timeouts: {heartbeat_s: 20, armable_s: 120, command_ack_s: 0.5, command_retries: 10, mode_s: 5,
           takeoff_s: 60, formation_s: 300, land_s: 90, link_loss_s: 3}
failsafe: {link_loss: land, refusal: land, planner_error: land, interrupt: land}
gcs: {sysid: 255, compid: 190}
log: {dir: runs}
