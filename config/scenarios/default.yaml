# The default scenario (`make sim`): wheelchair_sine_obstacle.
# The wheelchair follows a sine path in elastic mode past an obstacle that sits ON the path:
# the operator pushes the joystick left before it (the path bends away), and releases after it
# (the path pulls back). The push (0.82) is sized so the whole 1.1 m x 0.68 m footprint, not
# just the axle midpoint, clears the obstacle (by 0.54 m in the lockstep graph); the stiffer
# gains settle |y| < 5 cm within 2 m of release (9 mm measured).
name: wheelchair_sine_obstacle
description: >-
  Wheelchair on a sine path (A = 0.5 m, lambda = 8 m) in elastic mode, passing an obstacle on
  the path by a lateral joystick push, released after it.
vehicle: wheelchair
path: {kind: sine, amplitude_m: 0.5, wavelength_m: 8.0, length_x_m: 24.0, start_xy: [0.0, 0.0],
       heading_rad: 0.0, phase_rad: 0.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
obstacles:
  - {s_m: 11.0, lateral_m: 0.0, radius_m: 0.2}
operator:
  forward_input: 1.0
  start_delay_s: 1.0
  pushes:
    - {start_s_m: 7.0, end_s_m: 14.0, magnitude: 0.82, ramp_m: 1.5}
duration_s: 32.0
step_s: 0.01
parameters:
  controller:
    wheelchair.k_p: 9.0
    wheelchair.k_v: 6.0
    # The joystick feels the path (README "Feeling the path"): published, not fed back.
    feedback.enabled: true
expect:
  min_footprint_clearance_m: 0.0
  max_abs_lateral_after_release_m: 0.05
  release_settle_distance_m: 2.0
