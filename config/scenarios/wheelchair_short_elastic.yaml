# The default scenario shortened to 8 s with the elastic push early: a small recorded run for
# the re-run tests (test/tools/test_rerun.py) and benchmark 3 (bench/offline_speed.py).
name: wheelchair_short_elastic
description: the default scenario, shortened (elastic push early), for re-run tests and benchmarks
vehicle: wheelchair
path: {kind: sine, amplitude_m: 0.5, wavelength_m: 8.0, length_x_m: 24.0, start_xy: [0.0, 0.0],
       heading_rad: 0.0, phase_rad: 0.0}
start: {s_m: 0.0, lateral_m: 0.05, heading_error_rad: 0.1}
obstacles:
  - {s_m: 3.0, lateral_m: 0.0, radius_m: 0.2}
operator:
  forward_input: 1.0
  start_delay_s: 1.0
  pushes:
    - {start_s_m: 1.0, end_s_m: 3.5, magnitude: 0.8, ramp_m: 0.5}
duration_s: 8.0
step_s: 0.01
parameters:
  controller:
    wheelchair.k_p: 9.0
    wheelchair.k_v: 6.0
  plant:
    lockstep_watchdog_s: 30.0  # a loaded machine can stall the chain for seconds
