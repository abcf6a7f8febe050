"""A small node run through epc_ros.ros_io.node_main.run_node, for testing the main() idiom."""

from __future__ import annotations

import sys
import time

from rclpy.node import Node

from epc_ros.ros_io.node_main import run_node


class DemoNode(Node):
    """Declares `rate_hz` and keeps a timer busy for 30 ms of every 50 ms (a loaded node)."""

    def __init__(self) -> None:
        super().__init__("epc_ros_demo")
        self.declare_parameter("rate_hz", 10.0)
        self.create_timer(0.05, self.on_tick)

    def on_tick(self) -> None:
        """Stay busy, as a control tick would."""
        end = time.monotonic() + 0.03
        while time.monotonic() < end:
            pass


def main(args=None) -> int:
    """Entry point, as a node module's main() is."""
    return run_node(DemoNode, args)


if __name__ == "__main__":
    sys.exit(main())
