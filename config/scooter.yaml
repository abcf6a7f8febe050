# Deployment values for the Scooter cobot (handle force/torque input, three steered wheels).
/**/controller:
  ros__parameters:
    vehicle: scooter
    control_rate_hz: 100.0
    normal_input_method: 3
    scooter:
      # Critically damped return with a 0.5 m length constant: back within a few cm of the
      # path about 3 m after the person lets go; k_f sized for the stiffer spring (an 18 N
      # push holds the Scooter about 1 m off the path, 40 N about 2.1 m).
      k_p_lateral: 4.0
      k_v_lateral: 4.0
      k_f: 0.25
      k_tau: 0.05
      # Beyond the deviation at full input (README "Elastic feel").
      max_restoring_deviation_m: 3.0
      # Spelled out although it is the default: a run's params.yaml then records it (`rerun`
      # of one without it: the thesis's 1 - alpha).
      elastic_damping: unscaled
    # Handle force in N and torque in N*m (threshold 5 N and 5 N*m, as in the thesis).
    elastic_translation:
      threshold: 5.0
      ramp: 1.0
      max_input: 40.0
      # D_m = 0.8 k_f F_m / k_p: the compliance dy/dF falls with the deviation.
      max_distance_m: 2.0
    elastic_rotation:
      threshold: 5.0
      ramp: 1.0
      max_input: 15.0
      max_distance_m: 3.0
    # MANUAL (free) mode as a virtual caster (README "Free mode"). Spelled out although it
    # is the default: a run's params.yaml then records it (`rerun` of one without it:
    # translation, the free mode before the caster).
    free_mode:
      law: caster
/**/input:
  ros__parameters:
    vehicle: scooter
/**/odometry:
  ros__parameters:
    vehicle: scooter
    odometry:
      # The glide wheels own the pose; the steering no-slip rows only test them (chi-square).
      # Scaled so the test's statistic has its nominal mean on healthy data (0.96 x dof in
      # scooter_line_obstacle with 2048-count glide encoders): one count is 2 pi/2048 rad and
      # an increment of two floored readings has std count/sqrt(6) = 1.25e-3 rad (1.3e-3
      # with the plant's 2e-4 rad reading noise); the tyres' sideways slip under the push is
      # about 9 mm/s rms. (At 0.05 m/s the mean was 0.04 x dof: a test with no power.)
      encoder_increment_std_rad: 1.3e-3
      lateral_slip_std_mps: 0.009
/**/driver:
  ros__parameters:
    vehicle: scooter
