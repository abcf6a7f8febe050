"""The graph's contract as data (pure, no rclpy): topic, frame and joint names
(names.py), node specs with their parameter schemas (nodes.py)."""
