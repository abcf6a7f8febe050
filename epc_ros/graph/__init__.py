"""The graph's contract as data: node specs with their parameter schemas (pure, no rclpy)."""
