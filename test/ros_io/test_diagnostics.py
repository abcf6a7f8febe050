"""DiagnosticsPublisher: one status per node, the worst level since the last message, sampled or
reported health, published on the steady clock even while sim time stands still."""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from epc_ros.graph import names
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Health, Level


def published_statuses(rclpy_context, reports_per_message):
    node = Node("diagnostics_under_test", context=rclpy_context)
    try:
        diagnostics = DiagnosticsPublisher(node, period_s=3600.0)
        sent = []
        diagnostics._publisher.publish = lambda array: sent.append(array.status[0])
        for reports in reports_per_message:
            for level, message in reports:
                diagnostics.report(level, message, ticks=len(reports))
            diagnostics.publish()
        return [(status.level, status.message) for status in sent]
    finally:
        node.destroy_node()


def test_the_worst_level_since_the_last_message_is_published_then_the_current_one(
        rclpy_context):
    statuses = published_statuses(rclpy_context, [
        [(Level.OK, "guided"), (Level.ERROR, "pose not finite"), (Level.OK, "guided")],
        [(Level.OK, "guided")],                                                   # healthy again
        [(Level.WARN, "waiting"), (Level.ERROR, "stale"), (Level.ERROR, "still stale")],
    ])
    assert statuses == [(DiagnosticStatus.ERROR, "pose not finite"),
                        (DiagnosticStatus.OK, "guided"),
                        (DiagnosticStatus.ERROR, "still stale")]


def test_a_sampled_health_is_published_under_the_node_name_on_the_steady_clock(rclpy_context):
    """A node on sim time whose clock never advances (no /clock) still reports: the timer is
    on the steady clock. The status is named epc_ros/<node>, its values are the sample's."""
    node = Node("sampled_node", context=rclpy_context,
                parameter_overrides=[Parameter("use_sim_time", value=True)])
    listener = Node("diagnostics_listener", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    received: list[DiagnosticArray] = []
    try:
        samples = iter([Health(Level.WARN, "no input yet", {"samples": 0})]
                       + [Health(Level.OK, "enabled", {"samples": 3, "ratio": 0.5})] * 1000)
        DiagnosticsPublisher(node, sample=lambda: next(samples), hardware_id="joy",
                             period_s=0.05)
        listener.create_subscription(DiagnosticArray, names.DIAGNOSTICS, received.append, 10)
        executor.add_node(node)
        executor.add_node(listener)
        deadline = time.monotonic() + 20.0  # a generous bound on a loaded machine, not a bar
        while len(received) < 3 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert len(received) >= 3
        statuses = [array.status[0] for array in received]
        assert {status.name for status in statuses} == {"epc_ros/sampled_node"}
        assert {status.hardware_id for status in statuses} == {"joy"}
        assert all(array.header.stamp.sec == 0 and array.header.stamp.nanosec == 0
                   for array in received)
        last = {value.key: value.value for value in statuses[-1].values}
        assert statuses[-1].level == DiagnosticStatus.OK and last == {"samples": "3",
                                                                      "ratio": "0.5"}
    finally:
        executor.shutdown()
        node.destroy_node()
        listener.destroy_node()


def test_a_namespaced_nodes_status_carries_its_namespace(rclpy_context):
    """Two vehicles' controllers in one domain must not share a status name in a monitor."""
    nodes = [Node("controller", namespace=namespace, context=rclpy_context)
             for namespace in ("/", "/chair1")]
    try:
        assert [DiagnosticsPublisher(node, period_s=3600.0).name for node in nodes] == [
            "epc_ros/controller", "epc_ros/chair1/controller"]
    finally:
        for node in nodes:
            node.destroy_node()
