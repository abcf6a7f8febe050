# Deployment values for the collaborative wheelchair (joystick input, unicycle base).
# Defaults live in the parameter schemas (README "Nodes"); this file sets what differs.
/**/controller:
  ros__parameters:
    vehicle: wheelchair
    control_rate_hz: 100.0
    normal_input_method: 3
    max_speed_mps: 0.8
    max_reverse_speed_mps: 0.3
    wheelchair:
      k_p: 4.0
      k_v: 4.0
      # The feel (README "Elastic feel"): D_m = 0.8 k_f F_m / k_p, so the compliance dy/dF
      # falls with the deviation (the person feels where the path is) and full input holds
      # the chair 1.67 m off the path; the spring saturates beyond that, at 2.5 m.
      k_f: 8.0
      max_restoring_deviation_m: 2.5
      # Spelled out although it is the default: a run's params.yaml then records it (`rerun`
      # of one without it: the thesis's 1 - alpha).
      elastic_damping: unscaled
    # The drive's response, which the lag compensation inverts (the simulated plant's
    # defaults; 0.0 s switches it off). Spelled out although they are the defaults: a run's
    # params.yaml then records that it ran compensated (`rerun` of one without drive.*: 0 s).
    drive:
      time_constant_s: 0.15
      max_wheel_acceleration_rad_per_s2: 6.0
      # Lead by tau + T/2 (the command is held one period; `rerun` of a run without it: tau).
      compensate_command_hold: true
    # Joystick axes are in [-1, 1]: the elastic surface in joystick units.
    elastic_translation:
      threshold: 0.15
      ramp: 0.05
      max_input: 1.0
      max_distance_m: 1.6
/**/input:
  ros__parameters:
    vehicle: wheelchair
/**/odometry:
  ros__parameters:
    vehicle: wheelchair
    # The drive encoders read whole counts (the simulated plant's 4096 per revolution): the
    # odometry tracks each wheel's angle inside its count (EncoderCountTracker).
    odometry:
      encoder_counts_per_revolution: 4096
/**/driver:
  ros__parameters:
    vehicle: wheelchair
