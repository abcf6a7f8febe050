# Orientation mode waypoint_headings (README "Orientation modes"): the path file gives one
# world heading per waypoint, a C2 spline theta_w(s) of the unwrapped angle; the body follows
# it (theta~ = yaw - theta_w(s)) while the front wheel follows the waypoints.
# Tyres stiffened 100x as in scooter_twist.
name: scooter_orientation_waypoint_headings
description: >-
  Scooter pushed at 0.8 m/s along a waypoint path whose headings hold the body at 0 rad,
  then swing it to 0.5 rad and back from 5 m on (orientation mode waypoint_headings).
vehicle: scooter
path:
  kind: waypoints
  points: [[0.0, 0.0], [2.5, 0.25], [5.0, 0.0], [7.5, -0.25], [10.0, 0.0], [12.5, 0.0]]
  headings_rad: [0.0, 0.0, 0.0, 0.5, 0.0, 0.0]
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator:
  forward_input: 9.0
  start_delay_s: 1.0
  pace: {speed_mps: 0.8, gain_n_per_mps: 40.0, max_force_n: 40.0}
parameters:
  controller:
    orientation.mode: waypoint_headings
  plant:
    scooter_plant.lateral_slip_damping_n_s_per_m: 300000.0
duration_s: 14.0
step_s: 0.01
