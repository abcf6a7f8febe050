# Orientation mode free (README "Orientation modes"): no orientation spring. The body starts
# 0.3 rad off the line and keeps that angle without torque; an 8 N*m twist over 2 m turns it
# further (theta~'' + k_v theta~' = k_tau tau), and after it the body keeps its new angle.
# Tyres stiffened 100x as in scooter_twist.
name: scooter_orientation_free
description: >-
  Scooter pushed along a line at 0.8 m/s, the body 0.3 rad off the path (orientation mode
  free): the angle holds without torque, a twist of 8 N*m over 2 m turns it, it then holds.
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 20.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.3}
operator:
  forward_input: 9.0
  start_delay_s: 1.0
  pushes:
    - {start_s_m: 3.0, end_s_m: 5.0, magnitude: 0.0, ramp_m: 0.3, torque: 8.0}
  pace: {speed_mps: 0.8, gain_n_per_mps: 40.0, max_force_n: 40.0}
parameters:
  controller:
    orientation.mode: free
  plant:
    scooter_plant.lateral_slip_damping_n_s_per_m: 300000.0
duration_s: 14.0
step_s: 0.01
