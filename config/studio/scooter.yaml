# The studio's Scooter world (`epc-ros studio --vehicle scooter`): a straight guiding path, the
# Scooter at its start, pushed from the browser (the handle's drag is the hand's push). The
# plant runs open-ended; rates and timeouts as in wheelchair.yaml.
name: studio_scooter
description: >-
  Scooter on a straight guiding path, pushed from the browser (epc-ros studio).
vehicle: scooter
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 40.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator: {forward_input: 0.0}
duration_s: 3600.0
step_s: 0.02
realtime: true
parameters:
  controller: {control_rate_hz: 50.0, pose_timeout_s: 0.5, intent_timeout_s: 0.5}
  input: {wrench.max_age_s: 0.4}
