# Shipped INVALID on purpose: points 2 and 3 coincide, so no tangent is defined between
# them. load_path_file() rejects it naming this file and the line of point 3; the test
# test/core/test_path_files.py proves that.
kind: waypoints
closed: false
points:
  - [0.0, 0.0]
  - [3.0, 0.0]
  - [6.0, 1.0]
  - [6.0, 1.0]
  - [9.0, 1.0]
