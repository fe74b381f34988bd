# The same generator as paper.yaml on 60 scenarios (15 on the 12-state model, 4 of those also
# flown over MAVLink): the sweep behind docs/sweep.md while the machine is shared. Scenario i is
# the same scenario as in paper.yaml.
name: dev
seed: 1
scenarios: 60
algorithms: [fcd, fcdapf, fcd_escape, fcdapf_geo]
fleet_model: {scenarios: 15}
mavlink: {scenarios: 4}           # the ground station against the emulator, lockstep
generator:
  map_side_m: [60, 100]
  safety_radius_m: 1.5
  vehicle_radius_m: 0.5
  static: {density: [0.0, 0.2], radius_m: [2.0, 8.0], max_count: 14, box_fraction: 0.3}
  moving: {count: [0, 1], speed_m_s: [1.0, 3.0], radius_m: [1.5, 3.0]}
  formation:
    v_fraction: 0.75
    followers_per_side: [1, 3]
    vehicles: [2, 4]
    spacing_m: [6.0, 12.0]
    half_angle_deg: [30.0, 60.0]
  start_separation_m: 4.0
  min_travel_m: 15.0
sim: {dt_s: 0.02, t_max_s: 150.0, t_max_per_bound: 4.0, t_max_margin_s: 20.0, stall_stop_s: 10.0}
