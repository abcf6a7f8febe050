"""One thin rclpy Node per module; each module's main() is a `ros2 run epc_ros` executable."""
