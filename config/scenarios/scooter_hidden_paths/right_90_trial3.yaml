# Hidden paths (thesis 6.2): the person does not see the path. It runs straight past an
# obstacle, which the person passes on the left, then turns right 90 deg;
# trial 3 of 3 (trials differ in push strength and tremor seed).
name: scooter_hidden_paths_right_90_trial3
description: Hidden path, straight then right 90 deg, obstacle passed on the left, trial 3.
vehicle: scooter
path:
  kind: waypoints
  points: [[0.0000, 0.0000], [1.0000, 0.0000], [2.0000, 0.0000], [3.0000, 0.0000], [4.0000, 0.0000], [5.0000, 0.0000], [6.0000, 0.0000], [7.0000, -0.2679], [7.7321, -1.0000], [8.0000, -2.0000], [8.0000, -3.0000], [8.0000, -4.0000], [8.0000, -5.0000], [8.0000, -6.0000]]
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
obstacles:
  - {s_m: 3.5, lateral_m: 0.0, radius_m: 0.15}
operator:
  forward_input: 9.0
  start_delay_s: 1.0
  pushes:
    - {start_s_m: 0.8, end_s_m: 5.5, magnitude: 20.0, ramp_m: 1.0, torque: 0.0}
  tremor_amplitude: 1.0
  tremor_frequency_hz: 10.0
  seed: 3
  pace: {speed_mps: 0.65, gain_n_per_mps: 40.0, max_force_n: 40.0}
duration_s: 24.0
step_s: 0.01
