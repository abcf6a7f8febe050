# The default scenario (wheelchair_sine_obstacle) with the Lyapunov-based path law
# (controller.law: lyapunov) in place of the linearizing one: the same sine, obstacle, push
# and release. The steady deviation under the push is the same by construction
# ((1 - alpha) k_p sat(y) = alpha k_f F_perp); the transients differ. `epc-ros compare` of the
# two runs: README "The second path law".
name: wheelchair_sine_obstacle_lyapunov
description: >-
  The default scenario (a sine path, an obstacle passed by a lateral joystick push, released
  after it) with the Lyapunov path law.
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
    law: lyapunov
    # The joystick feels the path (README "Feeling the path"): published, not fed back.
    feedback.enabled: true
expect:
  min_footprint_clearance_m: 0.0
  max_abs_lateral_after_release_m: 0.05
  release_settle_distance_m: 2.0
