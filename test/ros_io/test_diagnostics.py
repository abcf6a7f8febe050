"""DiagnosticsPublisher: a fault shorter than the publish period still reaches /diagnostics."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from epc_ros.ros_io.diagnostics import DiagnosticsPublisher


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
        [("ok", "guided"), ("error", "pose not finite"), ("ok", "guided")],   # brief fault
        [("ok", "guided")],                                                   # healthy again
        [("warn", "waiting"), ("error", "stale"), ("error", "still stale")],  # current = worst
    ])
    assert statuses == [(DiagnosticStatus.ERROR, "pose not finite"),
                        (DiagnosticStatus.OK, "guided"),
                        (DiagnosticStatus.ERROR, "still stale")]
