"""Joint names of the graph (sensor_msgs/JointState), matched by name and never by index."""

from __future__ import annotations

__all__ = ["WHEELCHAIR_JOINTS", "GLIDE_WHEEL_JOINTS", "STEERING_JOINTS"]

WHEELCHAIR_JOINTS = ("left_wheel_joint", "right_wheel_joint")
"""The wheelchair's drive wheels: cumulative angle (rad), + rolling forward."""

GLIDE_WHEEL_JOINTS = ("glide_wheel_0", "glide_wheel_1", "glide_wheel_2")
"""The Scooter's glide-wheel encoders: cumulative angle (rad)."""

STEERING_JOINTS = ("steering_0", "steering_1", "steering_2")
"""The Scooter's measured steering angles (rad); steering_0 is the front wheel M."""
