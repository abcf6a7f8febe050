# The study's obstacle-learning trial (thesis 6.1, shortened so that seventy of them fit in
# `make study`): the Scooter pushed along a line past an obstacle 4 m in; each simulated
# subject's own push replaces the one below.
name: scooter_learning_line
description: >-
  Scooter pushed along a 12 m line at walking pace past an obstacle 4 m in (study trial).
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 12.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
obstacles:
  - {s_m: 4.0, lateral_m: 0.0, radius_m: 0.15}
operator:
  forward_input: 9.0
  start_delay_s: 1.0
  pushes:
    - {start_s_m: 0.5, end_s_m: 6.0, magnitude: 18.0, ramp_m: 1.0, torque: 0.0}
  pace: {speed_mps: 0.65, gain_n_per_mps: 40.0, max_force_n: 40.0}
duration_s: 17.0
step_s: 0.01
