"""The replay node into a live graph: recorded joystick and joint states drive live input,
odometry and controller nodes (realtime, use_sim_time on the replayed /clock); the recorded
outputs are not published again."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("epc_ros_msgs.msg")

from epc_ros_msgs.msg import ElasticState  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from epc_ros.bag.typestore import typestore  # noqa: E402
from epc_ros.bag.writer import BagWriter  # noqa: E402

from helpers.processes import NodeProcess  # noqa: E402

# The replay plays at the recorded pace and the nodes run on wall-clock timers.
pytestmark = pytest.mark.realtime

REPO = Path(__file__).resolve().parents[2]
MS = 1_000_000
STEP_MS = 10
STEPS = 500  # 5 s of bag time
PATH_YAML = "kind: line\nstart_xy: [0.0, 0.0]\nheading_rad: 0.0\nlength_m: 20.0\n"


def write_device_bag(bag: Path) -> None:
    """Joystick (neutral 1 s, then forward) and wheel joint states at 100 Hz, plus recorded
    outputs (/odom, /clock) that into-graph replay must leave out."""
    store = typestore()
    types = store.types

    def header(ns, frame=""):
        return types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](
            sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame)

    with BagWriter(bag) as writer:
        writer.add_topic("/joy", "sensor_msgs/msg/Joy")
        writer.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        writer.add_topic("/odom", "nav_msgs/msg/Odometry")
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        wheel = 0.0
        for step in range(STEPS):
            ns = step * STEP_MS * MS
            forward = 0.0 if step < 100 else 0.5
            joy = types["sensor_msgs/msg/Joy"](
                header=header(ns, "joy"), axes=np.array([0.0, forward], dtype=np.float32),
                buttons=np.array([1], dtype=np.int32))
            wheel += (2.0 if step >= 150 else 0.0) * STEP_MS / 1000
            joints = types["sensor_msgs/msg/JointState"](
                header=header(ns), name=["left_wheel_joint", "right_wheel_joint"],
                position=np.array([wheel, wheel]), velocity=np.array([2.0, 2.0] if step >= 150
                                                                      else [0.0, 0.0]),
                effort=np.array([], dtype=float))
            clock = types["rosgraph_msgs/msg/Clock"](clock=header(ns).stamp)
            writer.write("/clock", bytes(store.serialize_cdr(clock, "rosgraph_msgs/msg/Clock")),
                         ns)
            writer.write("/joy", bytes(store.serialize_cdr(joy, "sensor_msgs/msg/Joy")), ns)
            writer.write("/joint_states", bytes(store.serialize_cdr(
                joints, "sensor_msgs/msg/JointState")), ns)


def node_process(name: str, *parameters: str) -> NodeProcess:
    code = f"import sys\nfrom epc_ros.nodes.{name} import main\nsys.exit(main(sys.argv[1:]))"
    arguments = []
    for parameter in ("use_sim_time:=true", *parameters):
        arguments += ["-p", parameter]
    return NodeProcess([sys.executable, "-c", code, "--ros-args", *arguments], cwd=REPO,
                       env={**os.environ,
                            "PYTHONPATH": f'{REPO}:{os.environ.get("PYTHONPATH", "")}'})


def publisher_nodes(probe, topic):
    """Names of the nodes publishing ``topic``. DDS can announce an endpoint before its
    node's name ("_NODE_NAME_UNKNOWN_"): such not-yet-named entries are left out."""
    return {info.node_name for info in probe.get_publishers_info_by_topic(topic)
            if info.node_name != "_NODE_NAME_UNKNOWN_"}


def test_replay_into_live_input_odometry_controller(tmp_path, rclpy_context):
    bag = tmp_path / "devices"
    write_device_bag(bag)
    (tmp_path / "path.yaml").write_text(PATH_YAML)
    probe = Node("replay_graph_probe", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)
    states: list[ElasticState] = []
    probe.create_subscription(ElasticState, "epc/state", states.append,
                              QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE))
    # The wiring is under test, not the timing: generous sample ages, so that a loaded
    # machine's late deliveries (0.26-0.30 s seen) do not stop the controller.
    live = [node_process("input", "vehicle:=wheelchair", "joystick.max_age_s:=2.0"),
            node_process("odometry", "vehicle:=wheelchair"),
            node_process("controller", "vehicle:=wheelchair", "node.lockstep:=false",
                         "pose_timeout_s:=2.0", "intent_timeout_s:=2.0",
                         f'node.path_file:={tmp_path / "path.yaml"}')]
    for process in live:
        process.start()
    try:
        replay = node_process("replay", f"bag:={bag}", "into_graph:=true", "delay_s:=3.0")
        with replay:
            odom_publishers = set()
            deadline = time.monotonic() + 40.0
            while replay.is_running():
                assert time.monotonic() < deadline, replay.output()
                executor.spin_once(timeout_sec=0.05)
                odom_publishers |= publisher_nodes(probe, "/odom")
                assert publisher_nodes(probe, "/clock") <= {"replay"}
            assert replay.process.returncode == 0, replay.output()
            assert "playing /joy" in replay.output() and "playing /odom" not in replay.output()
        for _ in range(20):
            executor.spin_once(timeout_sec=0.05)
        outputs = {p.argv[-1]: p.output() for p in live}
        assert all(p.is_running() for p in live), outputs
    finally:
        for process in live:
            process.stop()
        executor.shutdown()
        probe.destroy_node()
    assert "replay" not in odom_publishers and "odometry" in odom_publishers
    assert len(states) > 100, outputs
    modes = {int(s.mode) for s in states}
    stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in states]
    assert max(stamps) > 3 * 10**9  # the controller followed the bag's clock
    assert modes & {ElasticState.GUIDED, ElasticState.ELASTIC}, (
        modes, {s.fault_reason for s in states})
