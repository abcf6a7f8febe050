# The fault campaign's Scooter run (`epc-ros faults`): pushed along a straight line at walking
# pace, in real time, while epc_ros/tools/faults.py injects F/T and glide-wheel encoder faults.
name: scooter_faults
description: >-
  Scooter pushed straight ahead at walking pace in real time, the base of the fault campaign.
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 40.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator:
  forward_input: 9.0
  start_delay_s: 3.0
  pace: {speed_mps: 0.65, gain_n_per_mps: 40.0, max_force_n: 40.0}
duration_s: 35.0
step_s: 0.02
realtime: true
# 50 Hz and longer timeouts than the defaults: see wheelchair_faults.yaml.
parameters:
  controller: {control_rate_hz: 50.0, pose_timeout_s: 0.5, intent_timeout_s: 0.5}
  input: {wrench.max_age_s: 0.4}
