"""The simulated graph: which nodes `epc-ros sim` starts, in which order (no rclpy).

launch/sim.launch.py starts the same list on a ROS machine; a test parses it and checks
it against this one, so the two cannot drift.
"""

from __future__ import annotations

__all__ = ["SIM_NODES", "START_LAST"]

SIM_NODES = ("recorder", "controller", "driver", "input", "odometry", "operator", "plant")
"""Start order: the recorder first (it must see every message), the plant (the clock) last."""

START_LAST = "plant"
