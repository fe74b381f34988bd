# Experiment 3 of the paper (sec. III, Fig. 9): two static obstacles and one moving obstacle that
# flies from (50,90) to (50,10) at 2.5 m/s (radius 3 cells), crossing green's path around t = 9 s
# and sweeping through yellow's slot (50,50) around t = 16 s, then stopping at (50,10).
# The goals are the paper's, written as a V (eqs 13-16): leader green at (60,60), spacing
# 10*sqrt(2) cells, heading north, half-opening 45 deg -> slots (50,50) and (70,50), assigned by
# the Hungarian method (yellow -> left slot (50,50), blue -> right slot (70,50), as in the paper).
name: exp3_moving
description: "Paper exp. 3: static obstacles at (25,20), (80,25), moving obstacle (50,90) -> (50,10); goals blue (70,50), yellow (50,50), green (60,60)."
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
  moving:
    - {waypoints_cells: [[50, 90], [50, 10]], speed_m_s: 2.5, radius_cells: 3, start_time_s: 0.0, loop: false}
vehicles:
  - {name: yellow, role: follower, start_cells: [10, 10]}
  - {name: blue, role: follower, start_cells: [95, 10]}
  - {name: green, role: leader, start_cells: [15, 95], goal_cells: [60, 60]}
formation:
  type: v
  spacing_cells: 14.142135623730951
  heading_deg: 0.0
  half_angle_deg: 45.0
  assign: hungarian
algorithm:
  name: fcdapf
  params: {}
metrics: {tolerance_m: 1.0, settle_speed_m_s: 0.3, dwell_s: 1.0}
sim: {dt_s: 0.02, t_max_s: 150.0, max_speed_m_s: 12.0, max_accel_m_s2: 3.0, kp_pos_1_s: 1.5, stop_hold_s: 3.0}
