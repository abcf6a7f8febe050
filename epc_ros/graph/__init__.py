"""The graph's contract, as data: topic, frame and joint names (names.py), no rclpy."""
