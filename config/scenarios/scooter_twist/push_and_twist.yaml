# Both elastic channels at once: the person walks the Scooter along a line, pushes the handle
# left by 18 N and twists it by 8 N*m for 21 m, then lets go. y and theta~ settle where
# (1 - alpha_1) k_p sat(y) = alpha_1 k_f F_perp and (1 - alpha_2) k_p,theta theta~ =
# alpha_2(tau, |y|) k_tau tau (README "Rotational elasticity").
# The tyres are stiffened 100x: the formula assumes wheels that roll without slipping, and
# the default tyres' viscous slip under the torque biases theta~ up (README says by how much).
name: scooter_push_and_twist
description: >-
  Scooter pushed along a line at 1 m/s, the handle pushed left by 18 N and twisted by
  8 N*m for 21 m, then released; tyres without slip.
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 40.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator:
  forward_input: 9.0          # N: about the rolling resistance; the pace regulator adds the rest
  start_delay_s: 1.0
  stop_time_s: 42.0          # hands off at s ~ 31 m: it rolls to a stop before the end
  pushes:
    - {start_s_m: 1.5, end_s_m: 24.0, magnitude: 18.0, ramp_m: 1.5, torque: 8.0}
  pace: {speed_mps: 1.0, gain_n_per_mps: 40.0, max_force_n: 40.0}
parameters:
  plant:
    scooter_plant.lateral_slip_damping_n_s_per_m: 300000.0
duration_s: 48.0
step_s: 0.01
