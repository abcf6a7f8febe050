"""A node's health as diagnostic_msgs/DiagnosticArray on /diagnostics (one status per node)."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from epc_ros.graph import names
from epc_ros.ros_io.qos import STREAM

__all__ = ["DiagnosticsPublisher"]

LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN,
          "error": DiagnosticStatus.ERROR, "stale": DiagnosticStatus.STALE}


class DiagnosticsPublisher:
    """Publishes the status a node reports through ``report`` every ``period_s``.

    Each message carries the worst level reported since the previous one (with its message),
    so a fault shorter than the period is still on /diagnostics.
    """

    def __init__(self, node: Node, *, period_s: float = 1.0) -> None:
        self._node = node
        self._publisher = node.create_publisher(DiagnosticArray, names.DIAGNOSTICS, STREAM)
        self._level = "ok"
        self._message = "starting"
        self._worst_level = "ok"
        self._worst_message = "starting"
        self._values: dict[str, object] = {}
        node.create_timer(period_s, self.publish)

    def report(self, level: str, message: str, **values) -> None:
        """Set the current health (level: ok, warn, error or stale).

        Called every control tick: the values are kept as given and turned into text only
        when published (1 Hz).
        """
        self._level = level
        self._message = message
        if LEVELS[level] > LEVELS[self._worst_level]:
            self._worst_level = level
            self._worst_message = message
        self._values.update(values)

    def publish(self) -> None:
        level, message = self._worst_level, self._worst_message
        if LEVELS[self._level] >= LEVELS[level]:
            level, message = self._level, self._message
        status = DiagnosticStatus(
            level=LEVELS[level], name=f"epc_ros/{self._node.get_name()}",
            message=message, hardware_id=self._node.get_fully_qualified_name(),
            values=[KeyValue(key=key, value=str(value)) for key, value in self._values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)
        self._worst_level, self._worst_message = self._level, self._message
