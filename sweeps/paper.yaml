# The issue's measured sweep: 2,000 generated scenarios x the four algorithms on point masses, the
# first 200 also on the 12-state model + flight controller, and the first 30 of those also flown
# by the ground station against the built-in emulator over MAVLink (120 runs of ~51 vehicle
# seconds each, takeoff included: about 4-5 min on 2 idle cores at the lockstep's ~18x, estimated;
# the dev sweep's 16 took a median 9.5 s wall each at a load average of 6-13 on 2 cores). A folder
# of this sweep without them is extended in place.
# Run on a quiet machine:
#   fcdapf-sweep run sweeps/paper.yaml --out runs/paper && fcdapf-sweep report runs/paper
# Every key is documented in fcdapf_mav/sweep/spec.py.
name: paper
seed: 1
scenarios: 2000
algorithms: [fcd, fcdapf, fcd_escape, fcdapf_geo]
fleet_model: {scenarios: 200}
mavlink: {scenarios: 30}          # the ground station against the emulator, lockstep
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
