"""Bag writing and reading and the typestore built from msg_defs (no rclpy)."""
