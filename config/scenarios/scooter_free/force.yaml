# Free mode (MANUAL, the virtual caster: README "Free mode"): from rest the person walks
# the Scooter forward (pace 0.8 m/s) and pushes the handle left by 12 N, without a twist:
# the wheels stay parallel and turn with the push's direction, and the Scooter translates.
# The push spans every arc length: it acts from the start delay on, wherever M is.
name: scooter_free_force
description: >-
  Scooter in free mode from rest: pushed forward at a walking pace and left by 12 N, no
  twist; it translates along the push.
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 20.0}
start: {s_m: 5.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator:
  forward_input: 9.0          # N: about the rolling resistance; the pace regulator adds the rest
  start_delay_s: 1.0
  pushes:
    - {start_s_m: -100.0, end_s_m: 100.0, magnitude: 12.0, ramp_m: 1.0, torque: 0.0}
  pace: {speed_mps: 0.8, gain_n_per_mps: 40.0, max_force_n: 40.0}
parameters:
  controller:
    start_in_manual: true
duration_s: 3.2
step_s: 0.01
