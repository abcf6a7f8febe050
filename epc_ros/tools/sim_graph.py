"""The simulated graph `epc-ros sim` starts, in start order: epc_ros.graph.nodes' (no rclpy).

launch/sim.launch.py reads the same list from the installed package, so the two cannot drift.
"""

from __future__ import annotations

from epc_ros.graph.nodes import SIM_NODES
from epc_ros.graph.nodes import SIM_START_LAST as START_LAST

__all__ = ["REALTIME_PRIORITY_NODES", "SIM_NODES", "START_LAST"]

REALTIME_PRIORITY_NODES = ("plant", "operator", "input", "odometry", "controller", "driver")
"""The nodes ``epc-ros sim --realtime --chain-nice N`` favours: the control chain and the
simulated devices that feed it. The recorder stays at normal priority (its queues absorb a
wait; a starved controller turns into a stale-pose stop), as do the tools a person runs
beside the graph (`ros2 topic echo`, `ros2 node list`)."""
