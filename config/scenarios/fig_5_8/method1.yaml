# Thesis Fig. 5.8 (section 5.3), F_perp method 1: the wheelchair starts on a line at -45 deg
# to it; the person drives forward (1) and pushes left (0.6) from 1 m on, to deviate and stay
# off the path. The thesis recorded the method-2 run's joystick and fed that stream to
# methods 1 and 3: `epc-ros sim fig_5_8/method1 --input-from <method2 run>/bag` (README
# "Fig. 5.8"); run alone, each file follows the same script. The gains and the elastic
# surface are the thesis's simulator units (k_p 1, k_v 2, k_f 1, D_m 10 m, its damping
# scaling): with the deployed D_m of 1.6 m the path takes method 1 back at 1.6 m and it
# swings about it instead of running away. The run ends before method 1's runaway reaches D_m.
name: fig_5_8_method1
description: >-
  From -45 deg on a line, forward 1 and lateral 0.6 from 1 m on, F_perp method 1
  (thesis Fig. 5.8).
vehicle: wheelchair
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 30.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: -0.7853981633974483}
operator:
  forward_input: 1.0
  start_delay_s: 1.0
  pushes:
    - {start_s_m: 1.0, end_s_m: 1000.0, magnitude: 0.6, ramp_m: 0.5}
duration_s: 13.0
parameters:
  controller:
    normal_input_method: 1
    wheelchair.k_p: 1.0
    wheelchair.k_v: 2.0
    wheelchair.k_f: 1.0
    wheelchair.max_restoring_deviation_m: 20.0
    wheelchair.elastic_damping: one_minus_alpha
    elastic_translation.max_distance_m: 10.0
