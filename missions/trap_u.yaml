# A U-shaped trap (three rectangles) open toward the start: the goal lies straight behind the
# closed end, so descending a Euclidean potential leads into the cup and stops at its bottom.
name: trap_u
description: "U trap: one vehicle from (50,10) to (50,90) behind a cup spanning x 35..65, y 40..63."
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
    - {type: polygon, vertices_cells: [[35, 60], [65, 60], [65, 63], [35, 63]]}
    - {type: polygon, vertices_cells: [[35, 40], [38, 40], [38, 63], [35, 63]]}
    - {type: polygon, vertices_cells: [[62, 40], [65, 40], [65, 63], [62, 63]]}
  moving: []
vehicles:
  - {name: green, role: leader, start_cells: [50, 10], goal_cells: [50, 90]}
formation:
  type: explicit
algorithm:
  name: fcdapf
  params: {}
metrics: {tolerance_m: 1.0, settle_speed_m_s: 0.3, dwell_s: 1.0}
sim: {dt_s: 0.02, t_max_s: 200.0, max_speed_m_s: 12.0, max_accel_m_s2: 3.0, kp_pos_1_s: 1.5, stop_hold_s: 3.0}
