"""The simulated graph `epc-ros sim` starts, in start order: epc_ros.graph.nodes' (no rclpy).

launch/sim.launch.py reads the same list from the installed package, so the two cannot drift.
"""

from __future__ import annotations

from epc_ros.graph.nodes import SIM_NODES
from epc_ros.graph.nodes import SIM_START_LAST as START_LAST

__all__ = ["SIM_NODES", "START_LAST"]
