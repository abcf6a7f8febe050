"""The one harness of the node tests: a node under test and a probe node on one executor.

Both live in the test's own rclpy context (the ``rclpy_context`` fixture); the node is built
by the test with ``context=`` and ``parameter_overrides=`` like any rclpy node (every node
constructor passes ``**node_options`` on), so nothing of rclpy is patched. The probe plays
the rest of the graph: it publishes the node's inputs and collects its outputs.

Waiting spins the executor until a condition on received messages holds; the timeout only
bounds a broken run (assertions are on the messages and their stamps, never on time).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


class NodeHarness:
    """``node`` (may be None: a probe alone) and a probe node named ``probe_name``."""

    def __init__(self, context, node: Node | None, probe_name: str) -> None:
        self.context = context
        self.node = node
        self.probe = Node(probe_name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.probe)
        if node is not None:
            self.executor.add_node(node)

    def collect(self, message_type: type, topic: str, qos: Any,
                into: Callable[[Any], None] | None = None) -> list:
        """Subscribe the probe to ``topic``; the messages received, in arrival order (or
        each handed to ``into``, when given)."""
        received: list = []
        self.probe.create_subscription(message_type, topic, into or received.append, qos)
        return received

    def spin_until(self, condition: Callable[[], bool], timeout_s: float = 10.0, *,
                   period_s: float = 0.01) -> bool:
        """Spin until ``condition()`` holds or ``timeout_s`` passed; whether it holds."""
        deadline = time.monotonic() + timeout_s
        while not condition() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=period_s)
        return condition()

    def wait_for(self, condition: Callable[[], bool], timeout_s: float = 5.0) -> None:
        """:meth:`spin_until`, failing the test when the condition never holds."""
        assert self.spin_until(condition, timeout_s), "timed out"

    def close(self) -> None:
        self.executor.shutdown()
        if self.node is not None:
            self.node.destroy_node()
        self.probe.destroy_node()
