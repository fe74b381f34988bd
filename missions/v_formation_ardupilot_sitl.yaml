# Experiment 1 against 3 ArduPilot Copter SITL vehicles, started with sitl/ardupilot_copter.sh:
#
#   fcdapf-gcs --mission missions/v_formation_ardupilot_sitl.yaml
#
# ArduPilot convention: instance i has SYSID_THISMAV i+1 and sends to UDP 14550+10i (raw SITL:
# SERIAL0 as a UDP client; sim_vehicle.py: MAVProxy's --out).
# Real ArduPilot needs 30-40 s after boot before it is armable (armable_s: 120).
# Each instance boots at its own start, so every local frame is aligned to the map through `home`.
name: v_formation_ardupilot_sitl
scenario:
  name: exp1_static
  description: paper experiment 1 - static obstacles at (25, 20) and (80, 20)
  map:
    size_cells: [100, 100]        # paper x (east) by paper y (north)
    m_per_cell: 1.0
    origin_ned_m: [0.0, 0.0]
    altitude_m: 10.0              # flight altitude above home (m)
    safety_radius_m: 1.5
    vehicle_radius_m: 0.5
    sensor_range_m: .inf          # the paper's global view
  obstacles:
    static:
      - {type: circle, centre_cells: [25, 20], radius_cells: 6}
      - {type: circle, centre_cells: [80, 20], radius_cells: 6}
  vehicles:
    - {name: green, role: leader, start_cells: [25, 95], goal_cells: [50, 50]}
    - {name: yellow, role: follower, start_cells: [10, 10], goal_cells: [50, 40]}
    - {name: blue, role: follower, start_cells: [95, 10], goal_cells: [70, 40]}
  formation: {type: explicit}
  algorithm:
    name: fcdapf                  # fcd | fcdapf | fcdapf_geo
  metrics: {tolerance_m: 1.0, settle_speed_m_s: 0.3, dwell_s: 1.0}
autopilot: ardupilot
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}   # map origin (sitl/ardupilot_copter.sh uses it)
vehicles:
  - {name: green, sysid: 1, connection: "udpin:127.0.0.1:14550", link: pymavlink}
  - {name: yellow, sysid: 2, connection: "udpin:127.0.0.1:14560", link: pymavlink}
  - {name: blue, sysid: 3, connection: "udpin:127.0.0.1:14570", link: pymavlink}
flight: {at_end: land, hold_s: 5.0}
rates: {setpoint_hz: 20, plan_hz: 20, heartbeat_hz: 1, status_hz: 2}
timeouts: {heartbeat_s: 20, armable_s: 120, command_ack_s: 0.5, command_retries: 10, mode_s: 5,
           takeoff_s: 60, formation_s: 300, land_s: 90, link_loss_s: 3}
failsafe: {link_loss: land, refusal: land, planner_error: land, interrupt: land}
gcs: {sysid: 255, compid: 190}
log: {dir: runs}
