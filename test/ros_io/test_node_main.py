"""run_node: a node started like `ros2 run` appears with its parameter and stops within 2 s."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from helpers.processes import NodeProcess  # noqa: E402

# Each node must stop within STOP_WITHIN_S of wall time.
pytestmark = pytest.mark.realtime

DEMO = Path(__file__).resolve().parents[1] / "helpers" / "demo_node.py"
STOP_WITHIN_S = 2.0


@pytest.mark.parametrize("sigint_ignored", [False, True], ids=["sigint-default", "sigint-ignored"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_demo_node_stops_promptly(sig, sigint_ignored, rclpy_context, tmp_path):
    from rclpy.node import Node

    from helpers.graph import get_parameter_values, parameter_value, wait_for_node

    probe = Node("node_main_probe", context=rclpy_context)
    argv = [sys.executable, str(DEMO), "--ros-args", "-p", "rate_hz:=25.0"]
    try:
        with NodeProcess(argv, sigint_ignored=sigint_ignored,
                         log_path=tmp_path / "demo.log") as node:
            assert wait_for_node(probe, "epc_ros_demo", timeout_s=30.0), node.output()
            values = get_parameter_values(probe, "/epc_ros_demo", ["rate_hz"])
            assert parameter_value(values[0]) == 25.0
            result = node.stop(sig, timeout_s=STOP_WITHIN_S)
            assert not result.killed, f"{result}\n{node.output()}"
            assert result.returncode == 0, node.output()
            assert "Traceback" not in node.output()
    finally:
        probe.destroy_node()


def test_after_its_teardown_a_node_process_ignores_a_late_sigint(tmp_path):
    """Ctrl-C under `ros2 launch` reaches a node twice (from the terminal, and forwarded by
    launch); a copy that came while the interpreter exited, its handlers reset to the
    default, killed the process ("process has died [... exit code -2]", no traceback). Once
    run_node has torn down, SIGINT is ignored; the stop itself is a request (no signal)."""
    import subprocess

    script = tmp_path / "late_signal.py"
    script.write_text(
        "import os, signal\n"
        "from rclpy.node import Node\n"
        "from epc_ros.ros_io.node_main import StopRequest, run_node\n"
        "stop = StopRequest()\n"
        "stop.request()\n"
        "code = run_node(lambda: Node('late_signal_probe'), [], stop=stop)\n"
        "os.kill(os.getpid(), signal.SIGINT)  # the late copy\n"
        "print('disposition', signal.getsignal(signal.SIGINT) is signal.SIG_IGN, code)\n")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert "disposition True 0" in done.stdout, done.stdout + done.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_events_executor_also_stops_promptly(sig, rclpy_context, tmp_path):
    """The EventsExecutor (the controller's) keeps the same prompt, clean stop."""
    import os

    from rclpy.node import Node

    from helpers.graph import wait_for_node

    probe = Node("node_main_events_probe", context=rclpy_context)
    env = dict(os.environ, EPC_ROS_EXECUTOR="events")
    try:
        with NodeProcess([sys.executable, str(DEMO)], sigint_ignored=True, env=env,
                         log_path=tmp_path / "demo.log") as node:
            assert wait_for_node(probe, "epc_ros_demo", timeout_s=30.0), node.output()
            result = node.stop(sig, timeout_s=STOP_WITHIN_S)
            assert not result.killed, f"{result}\n{node.output()}"
            assert result.returncode == 0, node.output()
    finally:
        probe.destroy_node()


def test_an_unknown_executor_is_a_configuration_error(tmp_path):
    import os
    import subprocess

    env = dict(os.environ, EPC_ROS_EXECUTOR="multi")
    completed = subprocess.run([sys.executable, str(DEMO)], env=env, capture_output=True,
                               text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert completed.returncode == 2
    assert "EPC_ROS_EXECUTOR must be one of ('events', 'single'), got 'multi'" in (
        completed.stderr)
    assert "Traceback" not in completed.stderr


def test_create_executor_by_name(rclpy_context):
    from rclpy.executors import SingleThreadedExecutor

    from epc_ros.ros_io.node_main import create_executor

    single = create_executor("single", context=rclpy_context)
    assert isinstance(single, SingleThreadedExecutor)
    events = create_executor("events", context=rclpy_context)
    assert type(events).__name__ == "EventsExecutor"
    for executor in (single, events):
        executor.shutdown(timeout_sec=0.1)


PERIOD_NS = 1_000_000  # 1 kHz


def test_a_punctual_timer_is_due_once_per_period():
    from epc_ros.ros_io.node_main import DeadlineSchedule

    schedule = DeadlineSchedule(PERIOD_NS)
    start = 5_000_000_000
    # On time, a little early and a little late (under half a period): one tick each.
    calls = [start, start + 1_000_000, start + 1_800_000, start + 3_400_000, start + 4_000_000]
    assert [schedule.due(now) for now in calls] == [1, 1, 1, 1, 1]
    assert schedule.restarts == 0


def test_a_late_timer_call_owes_the_ticks_it_missed():
    from epc_ros.ros_io.node_main import DeadlineSchedule

    schedule = DeadlineSchedule(PERIOD_NS)
    assert schedule.due(0) == 1
    assert schedule.due(1_000_000) == 1
    # Woken 3 periods after the previous call (an rcl timer skips the two it missed).
    assert schedule.due(4_000_000) == 3
    assert schedule.due(5_000_000) == 1
    # Ten periods in total over ten periods: the rate a plain deadline loop keeps.
    assert sum(schedule.due(now) for now in range(6_000_000, 10_000_001, 1_000_000)) == 5


def test_a_stall_longer_than_the_lag_limit_restarts_instead_of_bursting():
    from epc_ros.ros_io.node_main import DeadlineSchedule

    schedule = DeadlineSchedule(PERIOD_NS, max_lag_ns=50_000_000)
    assert schedule.due(0) == 1
    assert schedule.due(40_000_000) == 40        # within the limit: caught up
    assert schedule.due(200_000_000) == 1        # 160 ms stall: restart at now
    assert schedule.restarts == 1
    assert schedule.due(201_000_000) == 1
    assert schedule.due(150_000_000) == 1        # clock went backwards: restart
    assert schedule.due(151_000_000) == 1


def test_a_new_period_restarts_the_schedule():
    from epc_ros.ros_io.node_main import DeadlineSchedule

    schedule = DeadlineSchedule(PERIOD_NS)
    assert schedule.due(0) == 1
    schedule.set_period(2 * PERIOD_NS)
    assert schedule.due(10_000_000) == 1
    assert schedule.due(16_000_000) == 3
    with pytest.raises(ValueError, match="period_ns must be > 0, got 0"):
        schedule.set_period(0)
    with pytest.raises(ValueError, match="period_ns must be > 0, got -1"):
        DeadlineSchedule(-1)
