# Hidden paths (thesis 6.2): the person does not see the path. It runs straight past an
# obstacle, which the person passes on the left, then turns left 45 deg;
# trial 3 of 3 (trials differ in push strength and tremor seed).
name: scooter_hidden_paths_left_45_trial3
description: Hidden path, straight then left 45 deg, obstacle passed on the left, trial 3.
vehicle: scooter
path:
  kind: waypoints
  points: [[0.0000, 0.0000], [1.0000, 0.0000], [2.0000, 0.0000], [3.0000, 0.0000], [4.0000, 0.0000], [5.0000, 0.0000], [6.0000, 0.0000], [6.5176, 0.0681], [7.0000, 0.2679], [7.4142, 0.5858], [8.1213, 1.2929], [8.8284, 2.0000], [9.5355, 2.7071], [10.2426, 3.4142]]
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
