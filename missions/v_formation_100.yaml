# A 100-vehicle V (eqs 13-16: the leader and 50 followers on the left branch, 49 on the right, the
# generator's n // 2 left and (n - 1) // 2 right) on a map with three static obstacles. The
# vehicles start in a 10 x 10 grid 6 m apart south of the obstacles and fly up to 160 m to their
# slots, the slots assigned by minimum total distance (Hungarian). Flown against the built-in
# emulator (no `connection` lines; system ids 1..100 in file order), in real time with the
# emulator in a process of its own on its own clock, as 100 real vehicles would fly:
#
#   fcdapf-gcs --mission missions/v_formation_100.yaml --emulator-process
#
# or in lockstep in the ground station's process (deterministic, as fast as one process goes):
#
#   fcdapf-gcs --mission missions/v_formation_100.yaml --speedup max
#
# Why, and what it costs: docs/ground-station.md, "100 vehicles"; docs/performance-gcs.md.
#
# Format: docs/mission-format.md. `scenario` is the planner's scenario format, verbatim
# (fcdapf_mav/planner/scenario.py): the offline simulator flies the very same mapping.
name: v_formation_100
scenario:
  name: v100_static
  description: 100 vehicles from a 10 x 10 grid into a V of 50 + 49 followers past 3 obstacles
  map:
    size_cells: [320, 240]        # x (east) by y (north): the V is 246 m wide
    m_per_cell: 1.0
    origin_ned_m: [0.0, 0.0]
    altitude_m: 10.0              # flight altitude above home (m)
    safety_radius_m: 1.5
    vehicle_radius_m: 0.5
    sensor_range_m: .inf          # the paper's global view
  obstacles:
    static:                       # in the way of the grid's middle and of both branches
      - {type: circle, centre_cells: [160, 120], radius_cells: 8}
      - {type: circle, centre_cells: [105, 90], radius_cells: 6}
      - {type: circle, centre_cells: [215, 90], radius_cells: 6}
  vehicles:                       # the grid: x 133..187, y 15..69 (cells); the leader in front
    - {name: v001, role: leader, start_cells: [163, 69], goal_cells: [160, 200]}
    - {name: v002, role: follower, start_cells: [133, 15]}
    - {name: v003, role: follower, start_cells: [139, 15]}
    - {name: v004, role: follower, start_cells: [145, 15]}
    - {name: v005, role: follower, start_cells: [151, 15]}
    - {name: v006, role: follower, start_cells: [157, 15]}
    - {name: v007, role: follower, start_cells: [163, 15]}
    - {name: v008, role: follower, start_cells: [169, 15]}
    - {name: v009, role: follower, start_cells: [175, 15]}
    - {name: v010, role: follower, start_cells: [181, 15]}
    - {name: v011, role: follower, start_cells: [187, 15]}
    - {name: v012, role: follower, start_cells: [133, 21]}
    - {name: v013, role: follower, start_cells: [139, 21]}
    - {name: v014, role: follower, start_cells: [145, 21]}
    - {name: v015, role: follower, start_cells: [151, 21]}
    - {name: v016, role: follower, start_cells: [157, 21]}
    - {name: v017, role: follower, start_cells: [163, 21]}
    - {name: v018, role: follower, start_cells: [169, 21]}
    - {name: v019, role: follower, start_cells: [175, 21]}
    - {name: v020, role: follower, start_cells: [181, 21]}
    - {name: v021, role: follower, start_cells: [187, 21]}
    - {name: v022, role: follower, start_cells: [133, 27]}
    - {name: v023, role: follower, start_cells: [139, 27]}
    - {name: v024, role: follower, start_cells: [145, 27]}
    - {name: v025, role: follower, start_cells: [151, 27]}
    - {name: v026, role: follower, start_cells: [157, 27]}
    - {name: v027, role: follower, start_cells: [163, 27]}
    - {name: v028, role: follower, start_cells: [169, 27]}
    - {name: v029, role: follower, start_cells: [175, 27]}
    - {name: v030, role: follower, start_cells: [181, 27]}
    - {name: v031, role: follower, start_cells: [187, 27]}
    - {name: v032, role: follower, start_cells: [133, 33]}
    - {name: v033, role: follower, start_cells: [139, 33]}
    - {name: v034, role: follower, start_cells: [145, 33]}
    - {name: v035, role: follower, start_cells: [151, 33]}
    - {name: v036, role: follower, start_cells: [157, 33]}
    - {name: v037, role: follower, start_cells: [163, 33]}
    - {name: v038, role: follower, start_cells: [169, 33]}
    - {name: v039, role: follower, start_cells: [175, 33]}
    - {name: v040, role: follower, start_cells: [181, 33]}
    - {name: v041, role: follower, start_cells: [187, 33]}
    - {name: v042, role: follower, start_cells: [133, 39]}
    - {name: v043, role: follower, start_cells: [139, 39]}
    - {name: v044, role: follower, start_cells: [145, 39]}
    - {name: v045, role: follower, start_cells: [151, 39]}
    - {name: v046, role: follower, start_cells: [157, 39]}
    - {name: v047, role: follower, start_cells: [163, 39]}
    - {name: v048, role: follower, start_cells: [169, 39]}
    - {name: v049, role: follower, start_cells: [175, 39]}
    - {name: v050, role: follower, start_cells: [181, 39]}
    - {name: v051, role: follower, start_cells: [187, 39]}
    - {name: v052, role: follower, start_cells: [133, 45]}
    - {name: v053, role: follower, start_cells: [139, 45]}
    - {name: v054, role: follower, start_cells: [145, 45]}
    - {name: v055, role: follower, start_cells: [151, 45]}
    - {name: v056, role: follower, start_cells: [157, 45]}
    - {name: v057, role: follower, start_cells: [163, 45]}
    - {name: v058, role: follower, start_cells: [169, 45]}
    - {name: v059, role: follower, start_cells: [175, 45]}
    - {name: v060, role: follower, start_cells: [181, 45]}
    - {name: v061, role: follower, start_cells: [187, 45]}
    - {name: v062, role: follower, start_cells: [133, 51]}
    - {name: v063, role: follower, start_cells: [139, 51]}
    - {name: v064, role: follower, start_cells: [145, 51]}
    - {name: v065, role: follower, start_cells: [151, 51]}
    - {name: v066, role: follower, start_cells: [157, 51]}
    - {name: v067, role: follower, start_cells: [163, 51]}
    - {name: v068, role: follower, start_cells: [169, 51]}
    - {name: v069, role: follower, start_cells: [175, 51]}
    - {name: v070, role: follower, start_cells: [181, 51]}
    - {name: v071, role: follower, start_cells: [187, 51]}
    - {name: v072, role: follower, start_cells: [133, 57]}
    - {name: v073, role: follower, start_cells: [139, 57]}
    - {name: v074, role: follower, start_cells: [145, 57]}
    - {name: v075, role: follower, start_cells: [151, 57]}
    - {name: v076, role: follower, start_cells: [157, 57]}
    - {name: v077, role: follower, start_cells: [163, 57]}
    - {name: v078, role: follower, start_cells: [169, 57]}
    - {name: v079, role: follower, start_cells: [175, 57]}
    - {name: v080, role: follower, start_cells: [181, 57]}
    - {name: v081, role: follower, start_cells: [187, 57]}
    - {name: v082, role: follower, start_cells: [133, 63]}
    - {name: v083, role: follower, start_cells: [139, 63]}
    - {name: v084, role: follower, start_cells: [145, 63]}
    - {name: v085, role: follower, start_cells: [151, 63]}
    - {name: v086, role: follower, start_cells: [157, 63]}
    - {name: v087, role: follower, start_cells: [163, 63]}
    - {name: v088, role: follower, start_cells: [169, 63]}
    - {name: v089, role: follower, start_cells: [175, 63]}
    - {name: v090, role: follower, start_cells: [181, 63]}
    - {name: v091, role: follower, start_cells: [187, 63]}
    - {name: v092, role: follower, start_cells: [133, 69]}
    - {name: v093, role: follower, start_cells: [139, 69]}
    - {name: v094, role: follower, start_cells: [145, 69]}
    - {name: v095, role: follower, start_cells: [151, 69]}
    - {name: v096, role: follower, start_cells: [157, 69]}
    - {name: v097, role: follower, start_cells: [169, 69]}
    - {name: v098, role: follower, start_cells: [175, 69]}
    - {name: v099, role: follower, start_cells: [181, 69]}
    - {name: v100, role: follower, start_cells: [187, 69]}
  formation:                      # the tip at the leader's goal (160, 200), opening south
    type: v
    spacing_cells: 3.0            # D: 3 m between neighbours along a branch
    heading_deg: 0.0              # the V points north
    half_angle_deg: 55.0          # theta1 = 235 deg, theta2 = 125 deg
    assign: hungarian
  algorithm:
    name: fcdapf                  # fcd | fcdapf | fcdapf_geo
  metrics: {tolerance_m: 1.0, settle_speed_m_s: 0.3, dwell_s: 1.0}
autopilot: auto                   # from the heartbeat; the emulator flavour is below
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}   # map origin
# no `vehicles` list: every scenario vehicle flies on the built-in emulator, system id i + 1
flight: {at_end: land, hold_s: 3.0}
rates:
  setpoint_hz: 20
  plan_hz: 20
  heartbeat_hz: 1
  status_hz: 2
  # Only what the ground station reads, at the rate it reads it: 100 vehicles at the defaults
  # (90 messages/s each) are 9,000 messages a second for one Python process to decode. Position
  # at 25 Hz: the 20 Hz planner never sees one older than 40 ms. No GLOBAL_POSITION_INT beyond
  # 1 Hz (the built-in emulator reports in the map frame: no alignment from GPS), attitude and
  # battery only for the log, no PX4 target echo or time sync.
  telemetry_hz: {LOCAL_POSITION_NED: 25, ATTITUDE: 2, GLOBAL_POSITION_INT: 1,
                 EXTENDED_SYS_STATE: 2, SYS_STATUS: 1, GPS_RAW_INT: 1, BATTERY_STATUS: 0.5,
                 POSITION_TARGET_LOCAL_NED: 0, TIMESYNC: 0}
timeouts: {heartbeat_s: 10, armable_s: 60, command_ack_s: 0.5, command_retries: 10, mode_s: 5,
           takeoff_s: 40, formation_s: 300, land_s: 60, link_loss_s: 3}
failsafe: {link_loss: land, refusal: land, planner_error: land, interrupt: land}
gcs: {sysid: 255, compid: 190}
# streams: mission - the emulated vehicles boot at rates.telemetry_hz (a PX4 with its mavlink
# instance configured so), not at PX4's 400 messages a second each until the ground station asks
emulator: {autopilot: px4, streams: mission}
log: {dir: runs}
