"""Nodes composed into one process (epc_ros.nodes.composed, node_main.run_nodes): each node
keeps its own name and parameters, a bad value in one stops all with exit 2, a stop closes
the recorder's bag, and a callback that raises ends the process with exit 1.

The composed graph's figures against separate processes: test/end_to_end/test_sim_scenarios.py.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest
import yaml

pytest.importorskip("rclpy")

from helpers.processes import NodeProcess  # noqa: E402

COMPOSED = [sys.executable, "-m", "epc_ros.nodes.composed"]


def _run(argv, timeout_s=120.0) -> subprocess.CompletedProcess:
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s,
                          stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("names", [[], ["controller", "planner"], ["driver", "driver"]],
                         ids=["none", "unknown", "twice"])
def test_unknown_missing_or_repeated_node_names_exit_2(names):
    result = _run([*COMPOSED, *names, "--ros-args"])
    assert result.returncode == 2, result
    assert "error: name each of recorder, controller, driver" in result.stderr
    if "planner" in names:
        assert "unknown: planner" in result.stderr


def test_a_bad_value_for_one_node_stops_all_naming_it(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({
        "odometry": {"ros__parameters": {}},
        "controller": {"ros__parameters": {"wheelchair": {"k_p": -1.0}}}}))
    result = _run([*COMPOSED, "odometry", "controller", "--ros-args", "--params-file",
                   str(params)])
    assert result.returncode == 2, result
    assert "k_p" in result.stderr and "Traceback" not in result.stderr


def test_each_node_has_its_parameters_and_a_stop_closes_the_bag(rclpy_context, tmp_path):
    from rclpy.node import Node

    from helpers.graph import get_parameter_values, parameter_value, wait_for_node

    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({
        "recorder": {"ros__parameters": {"output_dir": str(tmp_path / "bag")}},
        "driver": {"ros__parameters": {"vehicle": "wheelchair",
                                       "max_wheel_speed_rad_per_s": 7.5}}}))
    probe = Node("composed_probe", context=rclpy_context)
    try:
        with NodeProcess([*COMPOSED, "recorder", "driver", "--ros-args", "--params-file",
                          str(params)], sigint_ignored=True,
                         log_path=tmp_path / "composed.log") as process:
            for name in ("recorder", "driver"):
                assert wait_for_node(probe, name, timeout_s=60.0), process.output()
            (value,) = get_parameter_values(probe, "/driver", ["max_wheel_speed_rad_per_s"])
            assert parameter_value(value) == 7.5
            result = process.stop(signal.SIGINT, timeout_s=20.0)
            assert not result.killed and result.returncode == 0, process.output()
            assert "Traceback" not in process.output()
    finally:
        probe.destroy_node()
    assert (tmp_path / "bag" / "metadata.yaml").is_file()  # closed, not cut off


RAISING = textwrap.dedent("""
    import sys
    from rclpy.node import Node
    from epc_ros.ros_io.node_main import run_nodes

    destroyed = []

    class Quiet(Node):
        def __init__(self):
            super().__init__("quiet")
        def destroy_node(self):
            destroyed.append(self.get_name())
            super().destroy_node()

    class Raising(Quiet):
        def __init__(self):
            Node.__init__(self, "raising")
            self.create_timer(0.01, self.boom)
        def boom(self):
            raise RuntimeError("a callback failed")

    status = run_nodes([Quiet, Raising], ["composed"])
    print("destroyed", ",".join(destroyed))
    sys.exit(status)
""")


def test_a_raising_callback_stops_every_node_and_exits_1():
    result = _run([sys.executable, "-c", RAISING])
    assert result.returncode == 1, result
    assert "RuntimeError: a callback failed" in result.stderr
    # Destroyed in the reverse order of building: the raising node first, then the other.
    assert "destroyed raising,quiet" in result.stdout


THREADS = textwrap.dedent("""
    import sys
    import threading
    from rclpy.node import Node
    from epc_ros.ros_io.node_main import StopRequest, run_nodes

    stop = StopRequest()
    threads = {}

    def node(name):
        class Ticking(Node):
            def __init__(self):
                super().__init__(name)
                self.create_timer(0.01, self.tick)
            def tick(self):
                threads.setdefault(name, set()).add(threading.get_ident())
                if len(threads) == 3 and all(len(ids) for ids in threads.values()):
                    stop.request()
        return Ticking

    status = run_nodes([node("a"), node("b"), node("c")], ["composed"], stop=stop,
                       executor=["events", "single", "events"])
    print("threads", threads["a"] == threads["c"], threads["a"] != threads["b"])
    sys.exit(status)
""")


def test_the_events_nodes_share_one_thread_and_a_single_executor_node_has_its_own():
    """The nodes asking for the EventsExecutor share one (one thread, as a component_container
    spins its nodes); a SingleThreadedExecutor node (the recorder) spins in a thread of its
    own, as in component_container_isolated."""
    result = _run([sys.executable, "-c", THREADS], timeout_s=60.0)
    assert result.returncode == 0, result
    assert "threads True True" in result.stdout, result


def test_the_nodes_on_sim_time_share_one_clock_subscription(rclpy_context):
    """share_sim_time: one /clock subscription sets every composed node's clock (not one per
    node), and each node's use_sim_time still works: off, its clock is system time; on again,
    sim time."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.time import Time
    from rosgraph_msgs.msg import Clock

    from epc_ros.ros_io.node_main import share_sim_time

    sim_time = [Parameter("use_sim_time", value=True)]
    first, second = (Node(name, context=rclpy_context, parameter_overrides=sim_time)
                     for name in ("shares_a", "shares_b"))
    wall = Node("shares_wall", context=rclpy_context)
    clock_publisher = wall.create_publisher(Clock, "/clock", 10)
    executor = SingleThreadedExecutor(context=rclpy_context)
    nodes = (first, second, wall)
    try:
        assert share_sim_time(nodes, host=[second, first]) is not None
        for node in nodes:
            executor.add_node(node)
        clock_subscriptions = [node for node in nodes for subscription in node.subscriptions
                               if subscription.topic_name == "/clock"]
        assert clock_subscriptions == [second], "one subscription, on the first host"

        def publish_until(seconds: int, clocks) -> None:
            for _ in range(200):
                clock_publisher.publish(Clock(clock=Time(seconds=seconds).to_msg()))
                executor.spin_once(timeout_sec=0.05)
                if all(c.now().nanoseconds == seconds * 10**9 for c in clocks):
                    return
            pytest.fail(f"the clocks never read {seconds} s: "
                        f"{[c.now().nanoseconds for c in clocks]}")

        publish_until(7, [first.get_clock(), second.get_clock()])
        first.set_parameters([Parameter("use_sim_time", value=False)])
        assert first.get_clock().now().nanoseconds > 10**18  # system time (ns since 1970)
        publish_until(8, [second.get_clock()])  # the other node keeps sim time
        first.set_parameters([Parameter("use_sim_time", value=True)])
        publish_until(9, [first.get_clock(), second.get_clock()])
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
