# Shipped on purpose: every value below breaks its schema, and the nodes refuse to start.
# test/nodes/test_controller_node.py proves the controller exits naming the parameter.
/**/controller:
  ros__parameters:
    vehicle: wheelchair
    wheelchair:
      k_p: -1.0          # must be > 0
    max_deceleration_mps2: 0.0   # must be > 0
