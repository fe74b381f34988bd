# Experiment 3 of the paper (sec. III, Fig. 9): two static obstacles and one moving obstacle from
# (50, 90) to (50, 10). The moving obstacle lives in the emulator's world only: the ground station
# senses it as ADSB_VEHICLE traffic. The goals form a symmetric V (eqs 13-16). Flown against the built-in emulator (no `connection` lines):
#
#   fcdapf-gcs --mission missions/v_formation_exp3.yaml [--speedup 10]
#
# Format: docs/mission-format.md. `scenario` is the planner's scenario format, verbatim
# (fcdapf_mav/planner/scenario.py): the offline simulator flies the very same mapping.
name: v_formation_exp3
scenario:
  name: exp3_dynamic
  description: paper experiment 3 - static (25, 20), (80, 25); moving (50, 90) -> (50, 10)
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
      - {type: circle, centre_cells: [80, 25], radius_cells: 6}
    moving:
      - {waypoints_cells: [[50, 90], [50, 10]], speed_m_s: 2.5, radius_cells: 3,
         start_time_s: 0.0, loop: false}
  vehicles:
    - {name: green, role: leader, start_cells: [15, 95], goal_cells: [60, 60]}
    - {name: yellow, role: follower, start_cells: [10, 10]}
    - {name: blue, role: follower, start_cells: [95, 10]}
  formation:                      # V: followers at (50, 50) and (70, 50) behind the leader
    type: v
    spacing_cells: 14.142         # D
    heading_deg: 0.0              # the V points north
    half_angle_deg: 45.0          # theta1 = 225 deg, theta2 = 135 deg
  algorithm:
    name: fcdapf                  # fcd | fcdapf | fcdapf_geo
  metrics: {tolerance_m: 1.0, settle_speed_m_s: 0.3, dwell_s: 1.0}
autopilot: auto                   # from the heartbeat; the emulator flavour is below
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}   # map origin
vehicles:                         # no connection: the built-in emulator provides the endpoints
  - {name: green, sysid: 1}
  - {name: yellow, sysid: 2}
  - {name: blue, sysid: 3}
flight: {at_end: land, hold_s: 3.0}
rates: {setpoint_hz: 20, plan_hz: 20, heartbeat_hz: 1, status_hz: 2}
timeouts: {heartbeat_s: 10, armable_s: 60, command_ack_s: 0.5, command_retries: 10, mode_s: 5,
           takeoff_s: 40, formation_s: 300, land_s: 60, link_loss_s: 3}
failsafe: {link_loss: land, refusal: land, planner_error: land, interrupt: land}
gcs: {sysid: 255, compid: 190}
emulator: {autopilot: px4}
log: {dir: runs}
