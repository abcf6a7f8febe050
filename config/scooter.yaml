# Deployment values for the Scooter cobot (handle force/torque input, three steered wheels).
/**/controller:
  ros__parameters:
    vehicle: scooter
    control_rate_hz: 100.0
    normal_input_method: 3
    scooter:
      # Critically damped return with a 0.5 m length constant: back within a few cm of the
      # path about 3 m after the person lets go; k_f sized for the stiffer spring (an 18 N
      # push holds the Scooter about 1 m off the path).
      k_p_lateral: 4.0
      k_v_lateral: 4.0
      k_f: 0.25
      k_tau: 0.05
    # Handle force in N and torque in N*m (threshold 5 N and 5 N*m, as in the thesis).
    elastic_translation:
      threshold: 5.0
      ramp: 1.0
      max_input: 40.0
      max_distance_m: 3.0
    elastic_rotation:
      threshold: 5.0
      ramp: 1.0
      max_input: 15.0
      max_distance_m: 3.0
/**/input:
  ros__parameters:
    vehicle: scooter
/**/odometry:
  ros__parameters:
    vehicle: scooter
    odometry:
      # The tyres slip a few mm/s under a sideways push: systematic, not noise. Weighting the
      # steering no-slip rows like the encoders turned that slip into heading drift.
      lateral_slip_std_mps: 0.05
/**/driver:
  ros__parameters:
    vehicle: scooter
