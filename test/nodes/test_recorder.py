"""The recorder node as a process: every message of several types, QoS, latched topics, SIGINT
closes the bag; a write error stops recording but not the node."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("epc_ros_msgs.msg")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from epc_ros_msgs.msg import UserIntent  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from std_msgs.msg import String  # noqa: E402

from epc_ros.bag.metadata import read_metadata  # noqa: E402
from epc_ros.bag.reader import BagReader  # noqa: E402

from helpers.foreign_bags import (  # noqa: E402
    channel_offers,
    independent_counts,
    metadata_offers,
    rosbag2_records,
)
from helpers.processes import NodeProcess  # noqa: E402

# Publishers pace themselves with sleeps and the flush period is wall time.
pytestmark = pytest.mark.realtime

REPO = Path(__file__).resolve().parents[2]
COUNT = 300
RELIABLE = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=500, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TOPICS = "user_intent,chatter,odom,epc/path_definition"


def recorder(bag: Path, *extra: str, prelude: str = "", topics: str = TOPICS) -> NodeProcess:
    code = (f"import sys\n{prelude}\nfrom epc_ros.nodes.recorder import main\n"
            "sys.exit(main(sys.argv[1:]))")
    return NodeProcess(
        [sys.executable, "-c", code, "--ros-args", "-p", f"output_dir:={bag}",
         "-p", f"topics:={topics}", "-p", "discovery_period_s:=0.2", *extra],
        cwd=REPO, env={**os.environ, "PYTHONPATH": f'{REPO}:{os.environ.get("PYTHONPATH", "")}'})


def wait_until(condition, executor, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        executor.spin_once(timeout_sec=0.05)


def recorded_sequences(bag: Path, topic: str) -> list[int]:
    """The MCAP sequence field of a topic's messages, in file order."""
    from mcap.reader import make_reader

    from epc_ros.bag.reader import storage_files

    numbers = []
    for file in storage_files(bag):
        with open(file, "rb") as stream:
            numbers += [message.sequence for _schema, channel, message in
                        make_reader(stream).iter_messages(log_time_order=False)
                        if channel.topic == topic]
    return numbers


def test_records_every_message_with_qos_and_latched(tmp_path, rclpy_context):
    bag = tmp_path / "run"
    node = Node("recorder_test_publisher", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    latched = node.create_publisher(String, "epc/path_definition", LATCHED)
    latched.publish(String(data="path: {type: line}"))  # before the recorder exists
    publishers = {
        "user_intent": node.create_publisher(UserIntent, "user_intent", RELIABLE),
        "chatter": node.create_publisher(String, "chatter", RELIABLE),
        "odom": node.create_publisher(Odometry, "odom", BEST_EFFORT),
    }
    with recorder(bag) as process:
        wait_until(lambda: all(p.get_subscription_count() for p in publishers.values())
                   and latched.get_subscription_count(), executor, 20.0,
                   f"the recorder to subscribe\n{process.output()}")
        time.sleep(0.3)
        for index in range(COUNT):
            intent = UserIntent(force_y=float(index))
            intent.header.stamp.sec = index
            publishers["user_intent"].publish(intent)
            publishers["chatter"].publish(String(data=str(index)))
            odometry = Odometry()
            odometry.pose.pose.position.x = float(index)
            publishers["odom"].publish(odometry)
            time.sleep(0.002)
        executor.spin_once(timeout_sec=0.5)
        time.sleep(1.0)
        result = process.stop(signal.SIGINT, timeout_s=5.0)
        assert result.returncode == 0 and not result.killed, process.output()
    node.destroy_node()

    with BagReader(bag, strict=True) as reader:
        topics = reader.topics
        assert {name: info.message_count for name, info in topics.items()} == {
            "/user_intent": COUNT, "/chatter": COUNT, "/odom": COUNT,
            "/epc/path_definition": 1}
        values = [m.message.force_y for m in reader.messages(["/user_intent"])]
        assert values == [float(i) for i in range(COUNT)]
        assert [m.message.data for m in reader.messages(["/epc/path_definition"])] == [
            "path: {type: line}"]
    # Each message carries its publisher's DDS sequence number (what a loss check counts on).
    assert recorded_sequences(bag, "/chatter") == list(range(1, COUNT + 1))
    info = read_metadata(bag)
    assert info["message_count"] == 3 * COUNT + 1
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in info["topics_with_message_count"]}
    assert qos["/odom"][0]["reliability"] == "best_effort"
    assert qos["/chatter"][0]["reliability"] == "reliable"
    assert qos["/epc/path_definition"][0]["durability"] == "transient_local"
    types = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"]
             for t in info["topics_with_message_count"]}
    assert types["/user_intent"] == "epc_ros_msgs/msg/UserIntent"


def test_write_error_stops_recording_not_the_node(tmp_path, rclpy_context):
    bag = tmp_path / "full"
    node = Node("recorder_test_full_disk", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    statuses: list[DiagnosticStatus] = []
    node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda array: statuses.extend(s for s in array.status if "recorder" in s.name), 10)
    chatter = node.create_publisher(String, "chatter", RELIABLE)
    # (Fast DDS then cannot create its shared-memory segments either: it falls back to UDP.)
    prelude = ("import resource\n"
               "resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))")
    with recorder(bag, "-p", "flush_period_s:=0.05", prelude=prelude) as process:
        wait_until(lambda: chatter.get_subscription_count() > 0, executor, 20.0,
                   f"the recorder to subscribe\n{process.output()}")
        for _ in range(200):
            # 400 kB of incompressible text > the 100 kB limit
            chatter.publish(String(data=os.urandom(1000).hex()))
            executor.spin_once(timeout_sec=0.002)
        wait_until(lambda: any(s.level == DiagnosticStatus.ERROR for s in statuses),
                   executor, 10.0, f"an ERROR diagnostic\n{process.output()}")
        assert process.is_running()
        assert "recording stopped" in process.output()
        error = next(s for s in statuses if s.level == DiagnosticStatus.ERROR)
        assert "File too large" in error.message and "full_0.mcap" in error.message
        result = process.stop(signal.SIGINT, timeout_s=5.0)
        assert result.returncode == 0, process.output()
    node.destroy_node()
    with BagReader(bag) as reader:  # the fsynced prefix is readable
        assert reader.damage
        assert 0 < reader.topics["/chatter"].message_count < 200


def recorder_counts(statuses: list[DiagnosticStatus]) -> dict[str, int]:
    """The latest per-topic counts the recorder reported ('count /topic' values)."""
    for status in reversed(statuses):
        counts = {v.key.removeprefix("count "): int(v.value) for v in status.values
                  if v.key.startswith("count ")}
        if counts:
            return counts
    return {}


def test_several_publishers_a_bag_every_reader_reads_whole(tmp_path, rclpy_context):
    """Three nodes publish a diagnostics-like topic with three QoS offers (told apart by their
    lifespans: DDS discovery does not carry the depth), and every node logs to /rosout:
    metadata.yaml lists every offer as each channel does, the MCAP record is the bare
    information map, and rosbags (directory, bare .mcap) and the mcap ROS 2 decoder each yield
    every recorded message."""
    bag = tmp_path / "graph"
    lifespans_s = (10, 20, 30)
    nodes = [Node(f"recorder_test_status_{index}", context=rclpy_context) for index in range(3)]
    executor = SingleThreadedExecutor(context=rclpy_context)
    for node in nodes:
        executor.add_node(node)
    statuses: list[DiagnosticStatus] = []
    nodes[0].create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda array: statuses.extend(s for s in array.status if "recorder" in s.name), 10)
    publishers = [node.create_publisher(DiagnosticArray, "status", QoSProfile(
        depth=500, reliability=ReliabilityPolicy.RELIABLE, lifespan=Duration(seconds=seconds)))
        for node, seconds in zip(nodes, lifespans_s)]
    with recorder(bag, topics="status,rosout") as process:
        wait_until(lambda: all(p.get_subscription_count() for p in publishers), executor, 20.0,
                   f"the recorder to subscribe\n{process.output()}")
        for index in range(COUNT):
            for number, publisher in enumerate(publishers):
                array = DiagnosticArray()
                array.status = [DiagnosticStatus(name=f"part {number}", message=str(index))]
                publisher.publish(array)
            if index % 100 == 0:
                for node in nodes:
                    node.get_logger().info(f"published {index}")
            executor.spin_once(timeout_sec=0.001)
        wait_until(lambda: recorder_counts(statuses).get("/status") == 3 * COUNT, executor,
                   20.0, f"the recorder to write every /status message\n{process.output()}")
        result = process.stop(signal.SIGINT, timeout_s=5.0)
        assert result.returncode == 0 and not result.killed, process.output()
    executor.shutdown()
    for node in nodes:
        node.destroy_node()

    information = read_metadata(bag)
    (mcap_file,) = bag.glob("*.mcap")
    (record,) = rosbag2_records(mcap_file)
    assert record == information and record["version"] == 9
    offers = metadata_offers(bag)
    assert offers == channel_offers(mcap_file)
    assert sorted(q.lifespan.sec for q in offers["/status"]) == list(lifespans_s)
    # /rosout's list is fixed by its first message, often the recorder's own start-up line
    # before the test nodes are discovered: whatever it holds, every file and metadata agree.
    assert offers["/rosout"]
    with BagReader(bag, strict=True) as reader:
        counts = {name: info.message_count for name, info in reader.topics.items()}
        assert counts["/status"] == 3 * COUNT and counts["/rosout"] >= 3 * 3
        assert reader.message_count == information["message_count"]
    assert independent_counts(bag) == dict.fromkeys(
        ("rosbags directory", "rosbags bare mcap", "mcap ros2"), information["message_count"])
