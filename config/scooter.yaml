# Deployment values for the Scooter cobot (handle force/torque input, three steered wheels).
controller:
  ros__parameters:
    vehicle: scooter
    control_rate_hz: 100.0
    normal_input_method: 3
    scooter:
      k_f: 0.03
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
input:
  ros__parameters:
    vehicle: scooter
odometry:
  ros__parameters:
    vehicle: scooter
driver:
  ros__parameters:
    vehicle: scooter
