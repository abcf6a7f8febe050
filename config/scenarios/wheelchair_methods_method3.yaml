# The three F_perp methods under one input (thesis Fig. 5.8): forward 1 and a constant lateral
# input 0.6 on a line; only controller.normal_input_method differs between the three files.
name: wheelchair_methods_method3
description: Constant lateral input 0.6 with forward 1 on a line, F_perp method 3.
vehicle: wheelchair
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 14.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator:
  forward_input: 1.0
  start_delay_s: 1.0
  pushes:
    - {start_s_m: 1.0, end_s_m: 1000.0, magnitude: 0.6, ramp_m: 0.5}
duration_s: 16.0
parameters:
  controller:
    normal_input_method: 3
