# Experiment 2 of the paper (sec. III, Fig. 8): four static obstacles; (50,80) and (40,80) overlap
# into a wall across green's straight path. Starts and goals as experiment 1 (the issue's reading;
# the paper's text swaps the colours of the two followers' starts here).
name: exp2_static4
description: "Paper exp. 2: static obstacles at (25,20), (80,25), (50,80), (40,80); starts and goals as exp. 1."
map:
  size_cells: [100, 100]
  m_per_cell: 1.0
  origin_ned_m: [0.0, 0.0]
  altitude_m: 10.0
  safety_radius_m: 1.5
  vehicle_radius_m: 0.5
  sensor_range_m: .inf
obstacles:
  static:
    - {type: circle, centre_cells: [25, 20], radius_cells: 6}
    - {type: circle, centre_cells: [80, 25], radius_cells: 6}
    - {type: circle, centre_cells: [50, 80], radius_cells: 6}
    - {type: circle, centre_cells: [40, 80], radius_cells: 6}
  moving: []
vehicles:
  - {name: yellow, role: follower, start_cells: [10, 10], goal_cells: [50, 40]}
  - {name: blue, role: follower, start_cells: [95, 10], goal_cells: [70, 40]}
  - {name: green, role: leader, start_cells: [25, 95], goal_cells: [50, 50]}
formation:
  type: explicit
algorithm:
  name: fcdapf
  params: {}
metrics: {tolerance_m: 1.0, settle_speed_m_s: 0.3, dwell_s: 1.0}
sim: {dt_s: 0.02, t_max_s: 150.0, max_speed_m_s: 12.0, max_accel_m_s2: 3.0, kp_pos_1_s: 1.5, stop_hold_s: 3.0}
