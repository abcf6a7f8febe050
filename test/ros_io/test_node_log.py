"""NodeLog: run-time lines reach rclpy's outputs without frame inspection; throttled lines
print once per call site per period, decided before anything is emitted."""

from __future__ import annotations

import inspect
import time

import pytest

pytest.importorskip("rclpy")

from epc_ros.ros_io.node_log import NodeLog  # noqa: E402


class RecordingEmit:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str, int]] = []

    def __call__(self, logger, severity, text, caller) -> None:
        self.lines.append((severity.name, text, caller.f_lineno))


def test_each_call_site_prints_once_per_period_and_counts_the_rest():
    now = [0.0]
    emit = RecordingEmit()
    log = NodeLog(object(), period_s=1.0, clock=lambda: now[0], emit=emit)

    def first_site(index: int) -> None:
        log.throttled_warning(f"first {index}")

    def second_site(index: int) -> None:
        log.throttled_error(f"second {index}")

    for index in range(50):  # 50 samples 20 ms apart: 1 s
        first_site(index)
        second_site(index)
        now[0] += 0.02
    # Each site printed once, at t = 0: the 50th sample is at 0.98 s, inside the period.
    assert [line[:2] for line in emit.lines] == [("WARN", "first 0"), ("ERROR", "second 0")]
    assert log.suppressed == 98
    first_site(50)  # t = 1.0 s: a period after the first print
    assert emit.lines[-1][:2] == ("WARN", "first 50")
    second_site(50)
    assert emit.lines[-1][:2] == ("ERROR", "second 50") and len(emit.lines) == 4


def test_unthrottled_lines_all_print_attributed_to_their_caller():
    emit = RecordingEmit()
    log = NodeLog(object(), clock=lambda: 0.0, emit=emit)
    for index in range(3):
        log.info(f"event {index}")
        line = inspect.currentframe().f_lineno - 1
    log.warning("w")
    log.error("e")
    assert [text for _, text, _ in emit.lines] == ["event 0", "event 1", "event 2", "w", "e"]
    assert {lineno for _, text, lineno in emit.lines if text.startswith("event")} == {line}
    assert [severity for severity, _, _ in emit.lines] == ["INFO"] * 3 + ["WARN", "ERROR"]
    assert log.suppressed == 0


def test_lines_reach_rosout_with_their_call_site_and_no_frame_inspection(rclpy_context,
                                                                        monkeypatch):
    """rclpy's own logger calls inspect.getframeinfo (40-45 ms on a module's first line in a
    realtime campaign); NodeLog must not: here that would raise. The /rosout record keeps
    the node's logger name, the severity, and the caller's function, file and line; a line
    below the logger's level is not emitted."""
    from rcl_interfaces.msg import Log
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.logging import LoggingSeverity
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    node = Node("node_log_probe", context=rclpy_context)
    listener = Node("node_log_listener", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    received: list = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    listener.create_subscription(Log, "/rosout", received.append, qos)
    executor.add_node(node)
    executor.add_node(listener)
    try:
        log = NodeLog(node.get_logger())

        def forbidden(*args, **kwargs):
            raise AssertionError("NodeLog inspected a frame")

        monkeypatch.setattr(inspect, "getframeinfo", forbidden)
        monkeypatch.setattr(inspect, "getmodule", forbidden)
        node.get_logger().set_level(LoggingSeverity.WARN)
        log.info("below the level: not emitted")
        log.warning("wheel fault: suspect wheel 0")
        warning_line = inspect.currentframe().f_lineno - 1
        log.throttled_error("rejected joint_states")
        error_line = inspect.currentframe().f_lineno - 1
        monkeypatch.undo()
        deadline = time.monotonic() + 20.0
        mine = []
        while len(mine) < 2 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            mine = [m for m in received if m.name == node.get_logger().name]
        assert [(m.level, m.msg) for m in mine] == [
            (int(Log.WARN), "wheel fault: suspect wheel 0"),
            (int(Log.ERROR), "rejected joint_states")]
        function = "test_lines_reach_rosout_with_their_call_site_and_no_frame_inspection"
        assert [(m.function, m.file, m.line) for m in mine] == [
            (function, __file__, warning_line), (function, __file__, error_line)]
    finally:
        executor.shutdown()
        node.destroy_node()
        listener.destroy_node()
