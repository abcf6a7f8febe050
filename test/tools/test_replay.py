"""`epc-ros replay`: recorded timing, rate, topic selection, remapping, /clock, QoS; MCAP bags of
ours, a sqlite3 bag of rosbags' writer, a truncated bag; a missing bag is a clear error."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.interfaces import QosDurability  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Joy, Range  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from epc_ros.bag.metadata import default_qos  # noqa: E402
from epc_ros.bag.reader import TopicInfo  # noqa: E402
from epc_ros.bag.typestore import typestore  # noqa: E402
from epc_ros.bag.writer import BagWriter  # noqa: E402
from epc_ros.core.playback.replay_schedule import parse_wait_for  # noqa: E402
from epc_ros.nodes.replay import ReplayExit  # noqa: E402
from epc_ros.ros_io.qos import replay_qos  # noqa: E402
from epc_ros.tools.replay import build_parser, ros_arguments  # noqa: E402

from helpers.foreign_bags import write_in_layout  # noqa: E402
from helpers.processes import NodeProcess  # noqa: E402

# Recorded timing is asserted on receive wall times.
pytestmark = pytest.mark.realtime

MS = 1_000_000
COUNT = 40
SPACING_MS = 20
RELIABLE = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = default_qos(durability=QosDurability.TRANSIENT_LOCAL, depth=1)


def serialized(msgtype: str, **fields) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types[msgtype](**fields), msgtype))


def joy(index: int) -> bytes:
    types = typestore().types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=index * SPACING_MS * MS),
        frame_id="joy")
    import numpy as np
    return serialized("sensor_msgs/msg/Joy", header=header,
                      axes=np.array([0.0, index / COUNT], dtype=np.float32),
                      buttons=np.array([1], dtype=np.int32))


@pytest.fixture(scope="module")
def mcap_bag(tmp_path_factory) -> Path:
    """40 chatter + 40 joy messages every 20 ms from t = 5 s, and a latched string."""
    bag = tmp_path_factory.mktemp("replay") / "bag"
    with BagWriter(bag) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String")
        writer.add_topic("/joy", "sensor_msgs/msg/Joy")
        writer.add_topic("/latched", "std_msgs/msg/String", offered_qos_profiles=[LATCHED_QOS])
        start = 5_000 * MS
        writer.write("/latched", serialized("std_msgs/msg/String", data="latched"), start)
        for index in range(COUNT):
            stamp = start + index * SPACING_MS * MS
            writer.write("/chatter", serialized("std_msgs/msg/String", data=str(index)), stamp)
            writer.write("/joy", joy(index), stamp)
    return bag


def replay(bag: Path, *options: str) -> NodeProcess:
    """`epc-ros replay` as a process (no fixed delay: it waits for the subscribers), from the
    installed, byte-compiled copy (-P: not the source tree, which this machine's
    PYTHONDONTWRITEBYTECODE has compiled again in every process)."""
    return NodeProcess([sys.executable, "-P", "-m", "epc_ros.tools.cli", "replay", str(bag),
                        *options])


class Listener:
    """Subscribes to topics and keeps (receive wall time, message) per topic."""

    def __init__(self, context, topics: dict[str, tuple[type, QoSProfile]]) -> None:
        self.node = Node("replay_listener", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = {name: [] for name in topics}
        for name, (cls, qos) in topics.items():
            self.node.create_subscription(cls, name, self._keeper(name), qos)

    def _keeper(self, name):
        return lambda message: self.received[name].append((time.monotonic(), message))

    def spin_until_exit(self, process: NodeProcess, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while process.is_running():
            assert time.monotonic() < deadline, f"replay did not end\n{process.output()}"
            self.executor.spin_once(timeout_sec=0.01)
        for _ in range(20):
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def listener_factory(rclpy_context):
    created = []

    def make(topics):
        listener = Listener(rclpy_context, topics)
        created.append(listener)
        return listener
    yield make
    for listener in created:
        listener.close()


def test_options_map_to_node_parameters():
    options = build_parser("x").parse_args(
        ["b", "--rate", "2", "--loop", "--topics", "/a", "/b", "--remap", "/a:=/c",
         "--no-clock", "--into-graph"])
    arguments = ros_arguments(options)
    assert arguments[0] == "--ros-args"
    pairs = dict(arguments[i + 1].split(":=", 1) for i in range(1, len(arguments), 2))
    assert pairs["rate"] == "2.0" and pairs["loop"] == "true" and pairs["clock"] == "false"
    assert pairs["topics"] == "/a,/b" and pairs["remap"] == "/a:=/c"
    assert pairs["into_graph"] == "true" and "exclude_topics" not in pairs
    assert pairs["wait.timeout_s"] == "5.0" and "wait.for_topics" not in pairs
    waits = build_parser("x").parse_args(["b", "--wait-for", "/a:2", "/b", "--wait-timeout",
                                          "1.5"])
    pairs = dict(a.split(":=", 1) for a in ros_arguments(waits)[2::2])
    assert pairs["wait.for_topics"] == "/a:2,/b" and pairs["wait.timeout_s"] == "1.5"


@pytest.mark.parametrize("text, counts", [("", {}), ("/a", {"/a": 1}),
                                          ("/a:3, b", {"/a": 3, "b": 1})])
def test_wait_for_entries(text, counts):
    assert parse_wait_for(text) == counts


@pytest.mark.parametrize("text", ["/a:0", "/a:x", ":2"])
def test_bad_wait_for_entries_are_refused(text):
    with pytest.raises(ValueError, match="TOPIC or TOPIC:N"):
        parse_wait_for(text)


def test_service_event_types_resolve_to_their_message_classes():
    """rosbag2 records service introspection as pkg/srv/<Service>_Event: replay publishes such
    a topic with the service's Event class, or skips it naming it as a service event."""
    from rcl_interfaces.srv import GetParameters

    from epc_ros.nodes.replay import message_class
    assert message_class("rcl_interfaces/srv/GetParameters_Event") is GetParameters.Event
    assert message_class("std_msgs/msg/String") is String
    with pytest.raises(ImportError, match="service event type example_interfaces/srv/"
                                          "AddTwoInts_Event is not installed"):
        message_class("example_interfaces/srv/AddTwoInts_Event")
    with pytest.raises(ImportError, match="neither a message type"):
        message_class("rcl_interfaces/srv/GetParameters")


@pytest.mark.parametrize("count, depth", [(1, 1), (7, 7), (100, 100), (500, 100)])
def test_latched_topics_keep_the_bags_messages(count, depth):
    qos = replay_qos(TopicInfo("/latched", "std_msgs/msg/String", count, (LATCHED_QOS,)))
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL and qos.depth == depth


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_plays_every_message_with_recorded_timing_and_clock(mcap_bag, listener_factory, rate):
    listener = listener_factory({
        "/chatter": (String, RELIABLE), "/joy": (Joy, RELIABLE), "/clock": (Clock, RELIABLE),
        "/latched": (String, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))})
    with replay(mcap_bag, "--rate", str(rate),
                "--wait-for", "/chatter", "/joy", "/clock", "/latched") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == 0, process.output()
    chatter = listener.received["/chatter"]
    assert [m.data for _, m in chatter] == [str(i) for i in range(COUNT)]
    assert len(listener.received["/joy"]) == COUNT
    assert [m.data for _, m in listener.received["/latched"]] == ["latched"]
    span_s = chatter[-1][0] - chatter[0][0]
    expected_s = (COUNT - 1) * SPACING_MS / 1000 / rate
    assert expected_s * 0.8 < span_s < expected_s * 1.5 + 0.1
    clock_ns = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in listener.received["/clock"]]
    assert clock_ns == sorted(clock_ns)
    assert clock_ns[0] == 5_000 * MS and clock_ns[-1] == 5_000 * MS + (COUNT - 1) * SPACING_MS * MS


def test_topics_offset_duration_remap(mcap_bag, listener_factory):
    listener = listener_factory({"/renamed": (String, RELIABLE), "/joy": (Joy, RELIABLE),
                                 "/clock": (Clock, RELIABLE)})
    with replay(mcap_bag, "--topics", "/chatter", "--remap", "/chatter:=/renamed",
                "--wait-for", "/renamed",
                "--start-offset", "0.2", "--duration", "0.4", "--no-clock") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == 0, process.output()
    assert [m.data for _, m in listener.received["/renamed"]] == [str(i) for i in range(10, 30)]
    assert listener.received["/joy"] == [] and listener.received["/clock"] == []


def test_plays_a_sqlite3_bag_of_another_writer(tmp_path, listener_factory):
    from rosbags.rosbag2 import StoragePlugin, Writer
    bag = tmp_path / "sqlite"
    store = typestore()
    with Writer(bag, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        connection = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        for index in range(10):
            writer.write(connection, 1_000 * MS + index * 10 * MS,
                         serialized("std_msgs/msg/String", data=f"s{index}"))
    listener = listener_factory({"/chatter": (String, RELIABLE)})
    with replay(bag, "--wait-for", "/chatter") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == 0, process.output()
        output = process.output()
    assert [m.data for _, m in listener.received["/chatter"]] == [f"s{i}" for i in range(10)], (
        output)


def test_truncated_bag_plays_its_readable_part(mcap_bag, tmp_path, listener_factory):
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    source = next(mcap_bag.glob("*.mcap"))
    data = source.read_bytes()
    (damaged / source.name).write_bytes(data[: len(data) - 200])
    listener = listener_factory({"/chatter": (String, RELIABLE)})
    with replay(damaged, "--wait-for", "/chatter") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == 0, process.output()
        assert "bag damaged" in process.output()
    assert len(listener.received["/chatter"]) > 0


def test_missing_bag_is_a_clear_error(tmp_path):
    with replay(tmp_path / "nothing") as process:
        process.process.wait(timeout=30)
        assert process.process.returncode == 2
        assert "cannot play bag" in process.output() and "nothing" in process.output()


def test_topics_of_other_definitions_are_converted_never_sent_undecodable(tmp_path,
                                                                          listener_factory):
    """A Humble-recorded sensor_msgs/Range (no variance) plays converted to the installed
    definition; a String recorded under an older definition where ``data`` was an int32
    cannot be converted field by field: it plays with the default ('') rather than as
    bytes the subscriber cannot decode."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    humble = get_typestore(Stores.ROS2_HUMBLE)
    old = get_typestore(Stores.EMPTY)
    old.register(get_types_from_msg("int32 data\n", "std_msgs/msg/String"))
    bag = tmp_path / "humble"
    types = humble.types
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        ranges = writer.add_connection("/range", "sensor_msgs/msg/Range", typestore=humble)
        numbers = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=old)
        for index in range(COUNT):
            stamp = 1_000 * MS + index * SPACING_MS * MS
            message = types["sensor_msgs/msg/Range"](
                header=types["std_msgs/msg/Header"](
                    stamp=types["builtin_interfaces/msg/Time"](sec=index, nanosec=0),
                    frame_id="sonar"),
                radiation_type=0, field_of_view=0.5, min_range=0.1, max_range=4.0,
                range=float(index))
            writer.write(ranges, stamp, bytes(humble.serialize_cdr(
                message, "sensor_msgs/msg/Range")))
            writer.write(numbers, stamp, bytes(old.serialize_cdr(
                old.types["std_msgs/msg/String"](data=index), "std_msgs/msg/String")))
    listener = listener_factory({"/range": (Range, RELIABLE), "/chatter": (String, RELIABLE)})
    with replay(bag, "--wait-for", "/range", "/chatter") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == 0, process.output()
        output = process.output()
    received = [m for _, m in listener.received["/range"]]
    assert [m.range for m in received] == [float(i) for i in range(COUNT)], output
    assert all(m.variance == 0.0 and m.header.frame_id == "sonar" for m in received)
    assert output.count("converting /range") == 1 and "variance: only installed" in output
    assert [m.data for _, m in listener.received["/chatter"]] == [""] * COUNT
    assert "data: int32 -> string" in output


def test_default_wait_loses_no_start(mcap_bag, listener_factory):
    """No --wait-for: the subscriptions the graph shows are awaited by default (the delay
    only lets discovery find them on a loaded machine)."""
    listener = listener_factory({"/chatter": (String, RELIABLE), "/joy": (Joy, RELIABLE)})
    with replay(mcap_bag, "--delay", "2.0", "--no-clock") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == ReplayExit.PLAYED, process.output()
    chatter = [m.data for _, m in listener.received["/chatter"]]
    assert chatter == [str(i) for i in range(COUNT)], process.output()
    assert len(listener.received["/joy"]) == COUNT


def test_unmatched_wait_for_plays_nothing(mcap_bag, listener_factory):
    listener = listener_factory({"/chatter": (String, RELIABLE)})
    with replay(mcap_bag, "--wait-for", "/chatter", "/joy:2", "--wait-timeout", "1.0") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == ReplayExit.NOTHING_PLAYED, process.output()
        assert "/joy: 0 of 2 subscribers matched" in process.output()
    assert listener.received["/chatter"] == []


def test_nothing_selected_exits_nothing_played(mcap_bag):
    with replay(mcap_bag, "--topics", "/absent", "--no-clock", "--delay", "0") as process:
        process.process.wait(timeout=30)
        assert process.process.returncode == ReplayExit.NOTHING_PLAYED, process.output()
        assert "nothing played: no topic of the bag is selected" in process.output()
        # Said at once: with nothing to publish there are no subscribers to wait for.
        assert "discovered" not in process.output() and "matched" not in process.output()


def test_into_graph_without_device_topics_runs_the_clock_warns_and_exits_nothing_played(
        tmp_path, listener_factory):
    """A bag of chatter and a vector only (no Joy, WrenchStamped, JointState): --into-graph
    publishes neither, but /clock runs over the bag's whole span, with a warning."""
    bag = tmp_path / "no_devices"
    with BagWriter(bag) as writer:
        writer.add_topic("/velocity", "geometry_msgs/msg/Vector3")
        writer.add_topic("/chatter", "std_msgs/msg/String")
        for index in range(21):
            writer.write("/chatter", serialized("std_msgs/msg/String", data=str(index)),
                         7_000 * MS + index * SPACING_MS * MS)
        writer.write("/velocity", serialized("geometry_msgs/msg/Vector3", x=1.0, y=0.0, z=0.0),
                     7_000 * MS)
    listener = listener_factory({"/clock": (Clock, RELIABLE), "/chatter": (String, RELIABLE)})
    with replay(bag, "--into-graph", "--wait-for", "/clock") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == ReplayExit.NOTHING_PLAYED, process.output()
        output = process.output()
    assert "the bag holds no device topic" in output and "only /clock is published" in output
    assert "nothing played" in output
    assert listener.received["/chatter"] == []
    clock_ns = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in listener.received["/clock"]]
    # 100 Hz of bag time from the first message to the last (400 ms): 41 ticks, every one
    assert clock_ns == [7_000 * MS + index * 10 * MS for index in range(41)], output


def test_selected_topics_outside_the_window_exit_nothing_played(mcap_bag):
    """Said at once: no wait for subscribers (wait.timeout_s) when nothing can be played."""
    with replay(mcap_bag, "--start-offset", "60", "--delay", "0") as process:
        process.process.wait(timeout=30)
        assert process.process.returncode == ReplayExit.NOTHING_PLAYED, process.output()
        assert "nothing played: the window starts after the bag's last message" in (
            process.output())
        assert "within 5.0 s (wait.timeout_s)" not in process.output()


def test_a_late_subscriber_gets_every_latched_message(tmp_path, listener_factory):
    """Five transient-local messages at the start, a chatter message 3 s later: a subscription
    made after the first ones were published still gets all five."""
    bag = tmp_path / "latched"
    with BagWriter(bag) as writer:
        writer.add_topic("/latched", "std_msgs/msg/String", offered_qos_profiles=[LATCHED_QOS])
        writer.add_topic("/chatter", "std_msgs/msg/String")
        for index in range(5):
            writer.write("/latched", serialized("std_msgs/msg/String", data=f"l{index}"),
                         1_000 * MS + index * MS)
        writer.write("/chatter", serialized("std_msgs/msg/String", data="first"), 1_000 * MS)
        writer.write("/chatter", serialized("std_msgs/msg/String", data="last"), 4_000 * MS)
    listener = listener_factory({"/chatter": (String, RELIABLE)})
    late: list[str] = []
    with replay(bag, "--wait-for", "/chatter", "--no-clock") as process:
        deadline = time.monotonic() + 30.0
        while not listener.received["/chatter"]:
            assert time.monotonic() < deadline and process.is_running(), process.output()
            listener.executor.spin_once(timeout_sec=0.01)
        listener.node.create_subscription(
            String, "/latched", lambda message: late.append(message.data),
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        listener.spin_until_exit(process)
        assert process.process.returncode == ReplayExit.PLAYED, process.output()
    assert late == [f"l{i}" for i in range(5)]


@pytest.mark.parametrize("compression", ["message", "file"])
def test_plays_a_compressed_sqlite3_bag(tmp_path, listener_factory, compression):
    from rosbags.rosbag2 import CompressionMode, StoragePlugin
    texts = [f"z{index}" for index in range(10)]
    bag = write_in_layout(tmp_path / "compressed", texts, version=8,
                          storage=StoragePlugin.SQLITE3,
                          compression=CompressionMode[compression.upper()])
    listener = listener_factory({"/chatter": (String, RELIABLE)})
    with replay(bag, "--wait-for", "/chatter", "--no-clock") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == ReplayExit.PLAYED, process.output()
    assert [m.data for _, m in listener.received["/chatter"]] == texts


def test_a_read_error_after_some_messages_exits_stopped_by_error(tmp_path, listener_factory):
    """The last message of a message-compressed bag is a cut-off zstd frame: the ones before
    it play, then playback stops with a clear error and exit status 3."""
    import sqlite3

    from rosbags.rosbag2 import CompressionMode, StoragePlugin
    texts = [f"z{index}" for index in range(10)]
    bag = write_in_layout(tmp_path / "corrupt", texts, version=8,
                          storage=StoragePlugin.SQLITE3, compression=CompressionMode.MESSAGE)
    (database,) = bag.glob("*.db3")
    with sqlite3.connect(database) as connection:
        connection.execute("UPDATE messages SET data = ? WHERE id = (SELECT max(id) FROM "
                           "messages)", (b"\x28\xb5\x2f\xfd" + b"\x00" * 8,))
    listener = listener_factory({"/chatter": (String, RELIABLE)})
    with replay(bag, "--wait-for", "/chatter", "--no-clock") as process:
        listener.spin_until_exit(process)
        assert process.process.returncode == ReplayExit.STOPPED_BY_ERROR, process.output()
        assert "does not decompress" in process.output()
    assert [m.data for _, m in listener.received["/chatter"]] == texts[:-1]
