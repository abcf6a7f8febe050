# The fault campaign's wheelchair run (`epc-ros faults`, test/end_to_end/test_faults.py): a long
# straight path driven at full forward deflection, in real time, so that faults injected along
# the way (epc_ros/tools/faults.py adds the schedule) hit a moving vehicle. The operator waits
# 4 s: the start-up checks (no path yet, a deflected joystick) happen before. duration_s is an
# upper bound: the campaign ends the run once the restarted nodes are back and it moves again.
name: wheelchair_faults
description: >-
  Wheelchair driven straight ahead in real time, the base of the fault-injection campaign.
vehicle: wheelchair
path: {kind: line, start_xy: [0.0, 0.0], heading_rad: 0.0, length_m: 90.0}
start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}
operator:
  forward_input: 1.0
  start_delay_s: 4.0
# 100 s: room for the process faults' recovery on a loaded machine (a fresh-clone run reached
# the 70 s it had before while a restarted controller was still being rejoined).
duration_s: 100.0
step_s: 0.02
realtime: true
# 50 Hz and timeouts of 0.5 s (defaults: 100 Hz, 0.25 s): the campaign runs beside other work
# on two cores, and a realtime graph starved of CPU delivers samples late; every stale sample
# is itself a fault (FAULT, a safe stop, neutral needed), which would hide the injected ones.
parameters:
  controller: {control_rate_hz: 50.0, pose_timeout_s: 0.5, intent_timeout_s: 0.5}
  input: {joystick.max_age_s: 0.4}
