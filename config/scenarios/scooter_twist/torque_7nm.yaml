# Rotational elasticity (thesis eqs. 4.4.2-4.4.3): the person walks the Scooter along a line
# and twists the handle by 7 N*m for 21 m, then lets go. The steady orientation error
# solves (1 - alpha_2) k_p,theta theta~ = alpha_2 k_tau tau (README "Rotational elasticity").
# The tyres are stiffened 100x: the formula assumes wheels that roll without slipping, and
# the default tyres' viscous slip under the torque biases theta~ up (README says by how much).
name: scooter_twist_7nm
description: >-
  Scooter pushed along a line at 1 m/s, the handle twisted by 7 N*m for 21 m (no lateral
  push), then released; tyres without slip.
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 40.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator:
  forward_input: 9.0          # N: about the rolling resistance; the pace regulator adds the rest
  start_delay_s: 1.0
  stop_time_s: 33.0          # hands off at s ~ 31 m: it rolls to a stop before the end
  pushes:
    - {start_s_m: 1.5, end_s_m: 24.0, magnitude: 0.0, ramp_m: 1.5, torque: 7.0}
  pace: {speed_mps: 1.0, gain_n_per_mps: 40.0, max_force_n: 40.0}
parameters:
  plant:
    scooter_plant.lateral_slip_damping_n_s_per_m: 300000.0
duration_s: 38.0
step_s: 0.01
