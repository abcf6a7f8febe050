# The studio's wheelchair world (`epc-ros studio`): a straight guiding path along x with one
# obstacle beside it, the vehicle at its start. No operator script: the person is at the browser.
# The plant runs open-ended (duration_s is ignored). 50 Hz and 0.5 s timeouts as the fault
# campaign's realtime runs (wheelchair_faults.yaml): a realtime graph beside a browser on two
# cores delivers samples late, and each stale one would be a fault.
name: studio_wheelchair
description: >-
  Wheelchair on a straight guiding path, driven from the browser (epc-ros studio).
vehicle: wheelchair
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 40.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
obstacles:
  - {s_m: 8.0, lateral_m: 1.2, radius_m: 0.3}
operator: {forward_input: 0.0}
duration_s: 3600.0
step_s: 0.02
realtime: true
parameters:
  controller: {control_rate_hz: 50.0, pose_timeout_s: 0.5, intent_timeout_s: 0.5}
  # The on-screen stick's hold is the joystick's enable (deadman) button 0.
  input: {joystick.max_age_s: 0.4, joystick.require_enable_button: true,
          joystick.enable_button: 0}
