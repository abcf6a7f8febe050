"""A node's health as diagnostic_msgs/DiagnosticArray on /diagnostics: one publisher, every node.

Each node has one status, named ``epc_ros/<node name>`` (``epc_ros/chair1/<node name>`` under
a namespace, so that a fleet's members stay apart in a monitor), published once a period on
the steady clock (so a slow lockstep run, whose sim clock crawls, still reports every wall
second), stamped with the node's clock. A node either reports its health as it changes
(``report``, e.g. every control tick) or hands the publisher a ``sample`` callable that builds
the health when it is due; both may be used. Each message carries the worst level seen since
the previous one (with its message), so a fault shorter than the period is still on
/diagnostics.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from typing import NamedTuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from epc_ros.core.units import NS_PER_S
from epc_ros.graph.nodes import DIAGNOSTICS_ENDPOINT
from epc_ros.ros_io.endpoints import create_publisher

__all__ = ["DIAGNOSTICS_PERIOD_S", "DiagnosticsPublisher", "Health", "Level"]

DIAGNOSTICS_PERIOD_S = 1.0
"""Wall seconds between two health messages of a node."""


class Level(enum.IntEnum):
    """A status level, ordered by severity (values are DiagnosticStatus's bytes)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


class Health(NamedTuple):
    """A node's health at one moment: level, one-line message and key values."""

    level: Level
    message: str
    values: Mapping[str, object] = {}


def _text(value: object) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


class DiagnosticsPublisher:
    """Publishes one node's health on /diagnostics every ``period_s`` of steady time.

    Args:
        node: the node whose health this is (status name ``epc_ros/<namespace/node name>``).
        sample: called when a message is due; its Health is the current one (optional).
        hardware_id: the device or topic the status is about (default: the node's full name).
        stamp_ns: the header stamp (ns) of a message due now (default: the node's clock; the
            plant, which makes the simulated time, stamps with that).
        period_s: wall seconds between messages.
    """

    def __init__(self, node: Node, *, sample: Callable[[], Health] | None = None,
                 hardware_id: str = "", stamp_ns: Callable[[], int] | None = None,
                 period_s: float = DIAGNOSTICS_PERIOD_S) -> None:
        self._node = node
        self._sample = sample
        self._stamp_ns = stamp_ns or (lambda: node.get_clock().now().nanoseconds)
        self._hardware_id = hardware_id or node.get_fully_qualified_name()
        self._publisher = create_publisher(node, DIAGNOSTICS_ENDPOINT)
        self._current = Health(Level.OK, "starting")
        self._worst = self._current
        self._values: dict[str, object] = {}
        node.create_timer(period_s, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def name(self) -> str:
        """The status name: ``epc_ros/`` and the node's full name (``epc_ros/controller``,
        ``epc_ros/chair1/controller``)."""
        return f"epc_ros/{self._node.get_fully_qualified_name().lstrip('/')}"

    def report(self, level: Level, message: str, **values: object) -> None:
        """Set the current health. Cheap enough to call every control tick: values are kept as
        given and turned into text only when published."""
        self._note(Health(level, message))
        self._values.update(values)

    def publish(self) -> None:
        """Publish now (the timer calls this; a node may too, e.g. before it exits). A failure
        is logged, never raised: no exception may escape a callback."""
        try:
            if self._sample is not None:
                sampled = self._sample()
                self._note(Health(sampled.level, sampled.message))
                self._values.update(sampled.values)
            shown = self._current if self._current.level >= self._worst.level else self._worst
            status = DiagnosticStatus(
                level=bytes([int(shown.level)]), name=self.name, message=shown.message,
                hardware_id=self._hardware_id,
                values=[KeyValue(key=key, value=_text(value))
                        for key, value in self._values.items()])
            array = DiagnosticArray(status=[status])
            stamp_ns = max(int(self._stamp_ns()), 0)
            array.header.stamp.sec, array.header.stamp.nanosec = divmod(stamp_ns, NS_PER_S)
            self._publisher.publish(array)
            self._worst = self._current
        except Exception as err:  # noqa: BLE001
            self._node.get_logger().error(f"diagnostics failed: {err}",
                                          throttle_duration_sec=10.0)

    def _note(self, health: Health) -> None:
        self._current = health
        if health.level > self._worst.level:
            self._worst = health
