# Orientation mode world_fixed (README "Orientation modes"): the front wheel follows a line
# while the body turns to, and holds, a world heading of 0.5 rad (a car door carried at one
# heading); theta~ = yaw - 0.5 settles as theta~'' + k_v theta~' + k_p theta~ = 0 in path length.
# Tyres stiffened 100x as in scooter_twist: the law assumes wheels that roll without slipping.
name: scooter_orientation_world_fixed
description: >-
  Scooter pushed along a line at 0.8 m/s holding a world heading of 0.5 rad (orientation
  mode world_fixed); no twist, no lateral push.
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 20.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator:
  forward_input: 9.0
  start_delay_s: 1.0
  pace: {speed_mps: 0.8, gain_n_per_mps: 40.0, max_force_n: 40.0}
parameters:
  controller:
    orientation.mode: world_fixed
    orientation.world_heading_rad: 0.5
  plant:
    scooter_plant.lateral_slip_damping_n_s_per_m: 300000.0
duration_s: 14.0
step_s: 0.01
