# Guided convergence (thesis Figs. 5.4-5.5): start on the path, 45 deg off its direction; the
# operator only pushes forward, so the path is rigid and the vehicle converges onto it.
name: wheelchair_line_guided
description: Wheelchair guided onto a straight line from theta0 = 45 deg, forward input only.
vehicle: wheelchair
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 12.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.7853981633974483}
operator:
  forward_input: 1.0
  start_delay_s: 1.0
duration_s: 12.0
expect:
  converged_lateral_m: 0.01
  converged_heading_rad: 0.017453292519943295
  converged_after_s_m: 8.0
