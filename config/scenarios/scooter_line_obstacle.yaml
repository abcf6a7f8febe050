# The Scooter passing an obstacle on a line (thesis 6.1): the person pushes it forward at a
# walking pace and pushes the handle left before the obstacle, releasing after it.
name: scooter_line_obstacle
description: >-
  Scooter pushed along a straight line at walking pace, passing an obstacle on the path by a
  lateral push on the handle (released after it).
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 14.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
obstacles:
  - {s_m: 7.0, lateral_m: 0.0, radius_m: 0.15}
operator:
  forward_input: 9.0          # N: about the rolling resistance; the pace regulator adds the rest
  start_delay_s: 1.0
  pushes:
    - {start_s_m: 3.0, end_s_m: 10.5, magnitude: 18.0, ramp_m: 1.5, torque: 0.0}
  pace: {speed_mps: 0.65, gain_n_per_mps: 40.0, max_force_n: 40.0}
duration_s: 26.0
step_s: 0.01
expect:
  min_footprint_clearance_m: 0.0
