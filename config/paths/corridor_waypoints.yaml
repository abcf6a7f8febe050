# Corridor with a left turn into a side corridor (m, in the map frame of the guiding path).
# Smoothed by a quintic spline through the points (continuous curvature); the path
# continues straight beyond both ends.
kind: waypoints
closed: false
points:
  - [0.0, 0.0]
  - [4.0, 0.0]
  - [8.0, 0.0]
  - [11.0, 0.5]
  - [13.0, 2.0]
  - [14.0, 4.5]
  - [14.5, 8.0]
  - [14.5, 12.0]
