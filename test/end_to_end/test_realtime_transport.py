"""A realtime graph runs on UDP over the loopback interface, without Fast DDS's shared memory
(epc_ros/tools/fast_dds.py: UDP_LOOPBACK_PROFILE), and ordinary LOCALHOST participants (this
test, a `ros2` tool) still discover it and hear its topics."""

import time

import pytest

from epc_ros.tools.sim import resolve_scenario, run_scenario

pytest.importorskip("rclpy")

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(300)]

STATES_WANTED = 20
GRAPH_NODES = {"recorder", "controller", "driver", "input", "odometry", "operator", "plant"}


def test_a_localhost_participant_discovers_and_hears_a_realtime_graph(tmp_path, rclpy_context):
    from epc_ros_msgs.msg import ElasticState
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    states: list[ElasticState] = []
    nodes_seen: set[str] = set()

    def watch(graph) -> None:
        node = Node("transport_probe", context=rclpy_context)
        executor = SingleThreadedExecutor(context=rclpy_context)
        executor.add_node(node)
        try:
            node.create_subscription(ElasticState, "/epc/state", states.append, 100)
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and not (
                    len(states) >= STATES_WANTED and GRAPH_NODES <= nodes_seen):
                executor.spin_once(timeout_sec=0.1)
                nodes_seen.update(name for name, _ in node.get_node_names_and_namespaces())
        finally:
            executor.shutdown()
            node.destroy_node()

    run_dir = tmp_path / "run"
    summary = run_scenario(resolve_scenario("wheelchair_short_elastic"), run_dir, realtime=True,
                           plot=False, on_started=watch)
    assert summary["verdict"] == "pass", summary
    profile = (run_dir / "fastdds_profiles.xml").read_text()
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in profile
    assert len(states) >= STATES_WANTED
    assert GRAPH_NODES <= nodes_seen, sorted(nodes_seen)
