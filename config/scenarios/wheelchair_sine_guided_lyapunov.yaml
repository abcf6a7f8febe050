# wheelchair_sine_guided with the Lyapunov-based path law (controller.law: lyapunov) in place
# of the linearizing one: the same start 45 deg off the sine, forward input only. Near the path
# both give y'' + k_v y' + k_p y = 0 in path length; farther out the Lyapunov law turns in
# more gently (its sin(theta)/theta term). `epc-ros compare` of the two runs: README.
name: wheelchair_sine_guided_lyapunov
description: Wheelchair guided onto a sine (A = 0.5 m, lambda = 8 m) from theta0 = 45 deg by the Lyapunov path law.
vehicle: wheelchair
path: {kind: sine, amplitude_m: 0.5, wavelength_m: 8.0, length_x_m: 16.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.7853981633974483}
operator:
  forward_input: 1.0
  start_delay_s: 1.0
duration_s: 12.0
expect:
  converged_lateral_m: 0.01
  converged_heading_rad: 0.017453292519943295
  converged_after_s_m: 8.0
parameters:
  controller:
    law: lyapunov
