"""Pure-Python core of epc_ros: geometry, kinematics, control laws, models (no rclpy)."""
