# Free mode (MANUAL, the virtual caster: README "Free mode"): the Scooter stands, the
# person twists the handle by 8 N*m, leaning on it sideways by 3 N (below
# free_mode.force_threshold_n), and does not push: the wheels turn from parallel until the
# one motion they allow is a rotation about the handle, and the Scooter turns about it.
# The push spans every arc length: it acts from the start delay on, wherever M is.
name: scooter_free_torque
description: >-
  Scooter in free mode from rest: the handle twisted by 8 N*m with 3 N sideways (below the
  force threshold), no push; it turns about the handle.
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 20.0}
start: {s_m: 5.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator:
  forward_input: 0.0
  start_delay_s: 1.0
  pushes:
    - {start_s_m: -100.0, end_s_m: 100.0, magnitude: 3.0, ramp_m: 1.0, torque: 8.0}
parameters:
  controller:
    start_in_manual: true
duration_s: 3.2
step_s: 0.01
