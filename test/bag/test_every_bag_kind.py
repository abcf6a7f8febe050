"""Every kind of bag rosbag2 writes, through every command (issue 12, "done when" 1 and 3).

Each kind is built once: sqlite3 and MCAP, metadata versions 4-9, message compression
(sqlite3) and file compression (``.db3.zstd``, ``.mcap.zstd``), split files, no
metadata.yaml, a stale metadata.yaml, our own writer's bags, and service introspection events
as rosbag2 Jazzy records them. Each holds a second of /chatter and a straight forward drive
on /odom (the service-event kind only its events). Per kind: ``bag info`` and the reader
count every message, one replay process delivers every one decoded to a live subscriber
(all kinds' replays run at once, each on topics of its own), ``learn-path`` learns the drive,
and ``rerun`` and ``report`` refuse in one line naming what the bag lacks.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml
import zstandard

rclpy = pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.rosbag2 import CompressionMode, StoragePlugin  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from epc_ros.bag.reader import BagReader, BagReadError, storage_files  # noqa: E402
from epc_ros.bag.typestore import typestore  # noqa: E402
from epc_ros.bag.writer import BagWriter  # noqa: E402
from epc_ros.nodes.replay import ReplayExit  # noqa: E402
from epc_ros.tools import learn_path as learn_path_tool  # noqa: E402
from epc_ros.tools import report as report_tool  # noqa: E402
from epc_ros.tools import rerun as rerun_tool  # noqa: E402
from epc_ros.tools.bag_tools import info  # noqa: E402
from epc_ros.tools.child_processes import popen_tied  # noqa: E402

from helpers.foreign_bags import (  # noqa: E402
    SERVICE_EVENT_TOPIC,
    SERVICE_EVENT_TYPE,
    service_events,
    write_in_layout,
    write_service_event_bag,
)
from helpers.processes import NodeProcess  # noqa: E402

MS = 1_000_000
START_NS = 1_000 * MS
SPACING_NS = 40 * MS
COUNT = 25  # a second of messages per topic: replays stay short
TEXTS = [f"message {index}" for index in range(COUNT)]
STEP_M = 0.1  # the drive: COUNT poses STEP_M apart along +x, facing +x
DRIVE_M = (COUNT - 1) * STEP_M
PARAMETER_NAMES = [f"parameter_{index}" for index in range(5)]
RELIABLE = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)
CHATTER, ODOM = "/chatter", "/odom"


def odometry(index: int):
    """The drive's pose `index` as a rosbags nav_msgs/Odometry."""
    types = typestore().types
    stamp_ns = START_NS + index * SPACING_NS
    vector = types["geometry_msgs/msg/Vector3"]
    return types["nav_msgs/msg/Odometry"](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9,
                                                       nanosec=stamp_ns % 10**9),
            frame_id="odom"),
        child_frame_id="base_footprint",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=index * STEP_M, y=0.0, z=0.0),
                orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                  w=1.0)),
            covariance=np.zeros(36)),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](linear=vector(x=1.0, y=0.0, z=0.0),
                                                   angular=vector(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)))


def drive_records() -> list[tuple[int, object]]:
    return [(START_NS + index * SPACING_NS, odometry(index)) for index in range(COUNT)]


def in_layout(version: int, storage: StoragePlugin,
              compression: CompressionMode = CompressionMode.NONE,
              with_metadata: bool = True) -> Callable[[Path], Path]:
    def build(bag: Path) -> Path:
        write_in_layout(bag, TEXTS, version=version, storage=storage, compression=compression,
                        start_ns=START_NS, spacing_ns=SPACING_NS,
                        other_topics=[(ODOM, "nav_msgs/msg/Odometry", drive_records())])
        if not with_metadata:
            (bag / "metadata.yaml").unlink()
        return bag
    return build


def ours(*, max_bag_duration_s: float = 0.0, compress_files: bool = False,
         with_metadata: bool = True, stale_metadata: bool = False) -> Callable[[Path], Path]:
    """A bag of our writer (MCAP, chunk-compressed, metadata v9), split every
    `max_bag_duration_s`, its files zstd-compressed as rosbag2's file compression does."""
    def build(bag: Path) -> Path:
        store = typestore()
        with BagWriter(bag, max_bag_duration_s=max_bag_duration_s) as writer:
            writer.add_topic(CHATTER, "std_msgs/msg/String")
            writer.add_topic(ODOM, "nav_msgs/msg/Odometry")
            for index, (log_time_ns, message) in enumerate(drive_records()):
                writer.write(CHATTER, bytes(store.serialize_cdr(
                    store.types["std_msgs/msg/String"](data=TEXTS[index]),
                    "std_msgs/msg/String")), log_time_ns)
                writer.write(ODOM, bytes(store.serialize_cdr(message, "nav_msgs/msg/Odometry")),
                             log_time_ns)
        if compress_files:
            for file in storage_files(bag):
                with open(file, "rb") as source, open(f"{file}.zstd", "wb") as target:
                    zstandard.ZstdCompressor().copy_stream(source, target)
                file.unlink()
        if stale_metadata:  # as left by a recorder that died before its last update
            path = bag / "metadata.yaml"
            document = yaml.safe_load(path.read_text())
            information = document["rosbag2_bagfile_information"]
            information["message_count"] = 3
            information["topics_with_message_count"] = [
                entry for entry in information["topics_with_message_count"]
                if entry["topic_metadata"]["name"] == CHATTER]
            information["topics_with_message_count"][0]["message_count"] = 3
            path.write_text(yaml.safe_dump(document, sort_keys=False))
        if not with_metadata:
            (bag / "metadata.yaml").unlink()
        return bag
    return build


def split_sqlite3(bag: Path) -> Path:
    """A sqlite3 bag split in two files (``<name>_0.db3``, ``<name>_1.db3``) with one
    metadata.yaml (v8) listing both, as rosbag2 writes a split sqlite3 recording."""
    halves = []
    for part, indices in enumerate((range(0, 12), range(12, COUNT))):
        half = write_in_layout(
            bag.parent / f"{bag.name}_part{part}", [TEXTS[i] for i in indices], version=8,
            storage=StoragePlugin.SQLITE3, start_ns=START_NS + indices[0] * SPACING_NS,
            spacing_ns=SPACING_NS,
            other_topics=[(ODOM, "nav_msgs/msg/Odometry",
                           [drive_records()[i] for i in indices])])
        halves.append((half, indices))
    bag.mkdir()
    documents = []
    for part, (half, _indices) in enumerate(halves):
        (database,) = half.glob("*.db3")
        shutil.move(database, bag / f"{bag.name}_{part}.db3")
        documents.append(yaml.safe_load((half / "metadata.yaml").read_text()))
        shutil.rmtree(half)
    first, second = (d["rosbag2_bagfile_information"] for d in documents)
    merged = dict(first)
    merged["relative_file_paths"] = [f"{bag.name}_0.db3", f"{bag.name}_1.db3"]
    merged["message_count"] = first["message_count"] + second["message_count"]
    merged["duration"] = {"nanoseconds": (COUNT - 1) * SPACING_NS}
    for entry, later in zip(merged["topics_with_message_count"],
                            second["topics_with_message_count"]):
        entry["message_count"] += later["message_count"]
    merged["files"] = [
        {**file, "path": path} for file, path in
        zip(first["files"] + second["files"], merged["relative_file_paths"])]
    (bag / "metadata.yaml").write_text(yaml.safe_dump(
        {"rosbag2_bagfile_information": merged}, sort_keys=False))
    return bag


def services(bag: Path) -> Path:
    return write_service_event_bag(bag, service_events(PARAMETER_NAMES), start_ns=START_NS,
                                   spacing_ns=SPACING_NS)


@dataclass(frozen=True)
class BagKind:
    """A kind of bag: how to build it, and what it holds ({topic: messages})."""

    name: str
    build: Callable[[Path], Path]
    counts: dict[str, int] = field(default_factory=lambda: {CHATTER: COUNT, ODOM: COUNT})
    split_files: int = 1

    @property
    def drives(self) -> bool:
        return ODOM in self.counts


SQLITE3, MCAP = StoragePlugin.SQLITE3, StoragePlugin.MCAP
FILE, MESSAGE = CompressionMode.FILE, CompressionMode.MESSAGE
KINDS = [
    BagKind("v4-sqlite3", in_layout(4, SQLITE3)),
    BagKind("v5-mcap", in_layout(5, MCAP)),
    BagKind("v6-sqlite3", in_layout(6, SQLITE3)),
    BagKind("v7-mcap", in_layout(7, MCAP)),
    BagKind("v8-sqlite3-message-compressed", in_layout(8, SQLITE3, MESSAGE)),
    BagKind("v8-mcap", in_layout(8, MCAP)),
    BagKind("v9-sqlite3-file-compressed", in_layout(9, SQLITE3, FILE)),
    BagKind("v9-mcap-file-compressed", in_layout(9, MCAP, FILE)),
    BagKind("sqlite3-no-metadata", in_layout(9, SQLITE3, with_metadata=False)),
    BagKind("mcap-file-compressed-no-metadata", in_layout(9, MCAP, FILE, with_metadata=False)),
    BagKind("ours", ours()),
    BagKind("ours-split", ours(max_bag_duration_s=0.3), split_files=4),
    BagKind("ours-split-file-compressed-no-metadata",
            ours(max_bag_duration_s=0.3, compress_files=True, with_metadata=False),
            split_files=4),
    BagKind("sqlite3-split", split_sqlite3, split_files=2),
    BagKind("ours-stale-metadata", ours(stale_metadata=True)),
    BagKind("service-events", services,
            counts={SERVICE_EVENT_TOPIC: 2 * len(PARAMETER_NAMES)}),
]
KIND_NAMES = [kind.name for kind in KINDS]


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("every_kind")
    built = {kind.name: kind.build(root / kind.name.replace("-", "_")) for kind in KINDS}
    for kind in KINDS:
        assert len(storage_files(built[kind.name])) == kind.split_files, kind.name
    return built


def kind_named(name: str) -> BagKind:
    return next(kind for kind in KINDS if kind.name == name)


def published_name(kind_index: int, topic: str) -> str:
    """Where a kind's replay publishes `topic`: under a namespace of its own, so every
    kind's replay can run at the same time into one listener."""
    return f"/kind_{kind_index}{topic}"


MESSAGE_CLASSES = {CHATTER: String, ODOM: Odometry, SERVICE_EVENT_TOPIC: GetParameters.Event}


def replay_process(bag: Path, *options: str) -> NodeProcess:
    """`epc-ros replay` from the installed copy (-P: not the source tree)."""
    return NodeProcess([sys.executable, "-P", "-m", "epc_ros.tools.cli", "replay", str(bag),
                        *options])


@pytest.fixture(scope="module")
def replayed(bags, ros_domain_id):
    """Every kind replayed at once, each by one `epc-ros replay` process waiting for its
    listener: {kind: (exit status, output, {topic: messages received})}."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    node = Node("every_kind_listener", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received: dict[tuple[str, str], list] = {}
    processes: dict[str, NodeProcess] = {}
    try:
        for index, kind in enumerate(KINDS):
            for topic in kind.counts:
                received[kind.name, topic] = []
                node.create_subscription(
                    MESSAGE_CLASSES[topic], published_name(index, topic),
                    lambda message, key=(kind.name, topic): received[key].append(message),
                    RELIABLE)
        for index, kind in enumerate(KINDS):
            remaps = [f"{topic}:={published_name(index, topic)}" for topic in kind.counts]
            # Every kind's process starts at once on a shared machine: a long wait.
            processes[kind.name] = replay_process(
                bags[kind.name], "--no-clock", "--remap", *remaps, "--wait-timeout", "60",
                "--wait-for", *kind.counts).start()
        deadline = time.monotonic() + 120.0
        while any(p.is_running() for p in processes.values()):
            assert time.monotonic() < deadline, "replays did not end"
            executor.spin_once(timeout_sec=0.01)
        for _ in range(50):  # what is still in flight
            executor.spin_once(timeout_sec=0.01)
        return {kind.name: (processes[kind.name].process.returncode,
                            processes[kind.name].output(),
                            {topic: received[kind.name, topic] for topic in kind.counts})
                for kind in KINDS}
    finally:
        for process in processes.values():
            process.__exit__()
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


@pytest.mark.parametrize("name", KIND_NAMES)
def test_bag_info_counts_every_message(bags, capsys, name):
    kind = kind_named(name)
    assert info(str(bags[name])) == 0
    output = capsys.readouterr()
    assert f"messages:  {sum(kind.counts.values())}\n" in output.out, output
    assert f"duration:  {(COUNT - 1) * SPACING_NS if kind.drives else 9 * SPACING_NS} ns" in (
        output.out)
    topic_lines = {line.split()[0]: line.split()[1:3] for line in output.out.splitlines()
                   if line.startswith("  /")}
    assert topic_lines == {topic: [str(count), "nav_msgs/msg/Odometry" if topic == ODOM
                                   else SERVICE_EVENT_TYPE if topic == SERVICE_EVENT_TOPIC
                                   else "std_msgs/msg/String"]
                           for topic, count in kind.counts.items()}
    assert output.err == ""


@pytest.mark.parametrize("name", KIND_NAMES)
def test_the_reader_decodes_every_message(bags, name):
    kind = kind_named(name)
    with BagReader(bags[name]) as reader:
        assert reader.damage == []
        assert {topic: info.message_count for topic, info in reader.topics.items()} == (
            kind.counts)
        raw = list(reader.messages(deserialize=False))
        assert [m.log_time_ns for m in raw] == sorted(m.log_time_ns for m in raw)
        assert len(raw) == sum(kind.counts.values())
        assert all(m.data[:2] == b"\x00\x01" for m in raw)  # CDR, decompressed
        if not kind.drives:
            # rosbag2's schema of a service event is the .srv, not the Event message, and no
            # installed typestore of rosbags holds service types: the reader yields the bytes
            # (replay publishes them with the installed class) but cannot decode them.
            with pytest.raises(BagReadError, match=f"no definition of message type "
                                                   f"'{SERVICE_EVENT_TYPE}'"):
                next(reader.messages())
            return
        messages = list(reader.messages())
    by_topic = {topic: [m.message for m in messages if m.topic == topic]
                for topic in kind.counts}
    assert [m.data for m in by_topic[CHATTER]] == TEXTS
    assert [m.pose.pose.position.x for m in by_topic[ODOM]] == pytest.approx(
        [index * STEP_M for index in range(COUNT)])


@pytest.mark.parametrize("name", KIND_NAMES)
def test_replay_delivers_every_message_decoded(replayed, name):
    kind = kind_named(name)
    status, output, received = replayed[name]
    assert status == ReplayExit.PLAYED, output
    first = {topic: (messages[0].data if topic == CHATTER else None) if messages else None
             for topic, messages in received.items()}
    assert {topic: len(messages) for topic, messages in received.items()} == kind.counts, (
        f"first received: {first}\n{output}")
    if kind.drives:
        assert [m.data for m in received[CHATTER]] == TEXTS
        assert [m.pose.pose.position.x for m in received[ODOM]] == pytest.approx(
            [index * STEP_M for index in range(COUNT)])
        assert all(m.child_frame_id == "base_footprint" for m in received[ODOM])
    else:
        events = received[SERVICE_EVENT_TOPIC]
        assert [e.request[0].names for e in events[0::2]] == [[n] for n in PARAMETER_NAMES]
        assert [e.info.sequence_number for e in events] == [
            1 + index // 2 for index in range(len(events))]
        assert [e.response[0].values[0].integer_value for e in events[1::2]] == list(
            range(len(PARAMETER_NAMES)))


def one_line(capsys) -> str:
    error = capsys.readouterr().err
    assert error.count("\n") == 1, error
    return error


@pytest.mark.parametrize("name", KIND_NAMES)
def test_learn_path_learns_the_drive_or_names_what_is_missing(bags, tmp_path, capsys, name):
    kind = kind_named(name)
    out = tmp_path / "path.yaml"
    status = learn_path_tool.main([str(bags[name]), "--out", str(out)])
    if kind.drives:
        assert status == 0, capsys.readouterr()
        from epc_ros.core.files.path_files import load_path_file
        assert load_path_file(out).length_m == pytest.approx(DRIVE_M, abs=0.05)
    else:
        assert status == 1
        assert "no nav_msgs/msg/Odometry on /sim/ground_truth or /odom" in one_line(capsys)


@pytest.mark.parametrize("name", KIND_NAMES)
def test_rerun_names_everything_the_bag_lacks_in_one_line(bags, capsys, name):
    kind = kind_named(name)
    assert rerun_tool.main([str(bags[name])]) == 1
    error = one_line(capsys)
    lacking = error.split("the bag lacks ")[1].strip().split("; ")
    expected = ["/epc/state (the controller's recorded ticks)",
                "/epc/path_definition (the guiding path, or give --path-file)",
                "/odom (odometry)", "/user_intent (user intent)"]
    if kind.drives:  # its odometry was read
        expected.remove("/odom (odometry)")
    assert lacking == expected


@pytest.mark.parametrize("name", KIND_NAMES)
def test_report_names_what_the_bag_lacks_in_one_line(bags, tmp_path, capsys, name):
    kind = kind_named(name)
    assert report_tool.main([str(bags[name]), "--out", str(tmp_path / "report")]) == 1
    error = one_line(capsys)
    assert "no readable epc/state messages" in error
    assert f'(topics: {", ".join(sorted(kind.counts))})' in error
    assert error.count(str(bags[name])) == 1, error   # the bag named once


def test_a_replay_loses_no_start_while_a_busy_loop_loads_the_machine(bags, rclpy_context):
    """The default wait (no --wait-for, the default --delay): a tight loop keeps a core busy
    from before the replay starts until it ends, and every message still arrives."""
    node = Node("busy_listener", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    chatter: list[str] = []
    node.create_subscription(String, "/busy/chatter", lambda m: chatter.append(m.data),
                             RELIABLE)
    busy = popen_tied([sys.executable, "-c", "while True: pass"])
    try:
        with replay_process(bags["ours"], "--no-clock", "--topics", CHATTER,
                            "--remap", "/chatter:=/busy/chatter") as process:
            deadline = time.monotonic() + 60.0
            while process.is_running():
                assert time.monotonic() < deadline, process.output()
                executor.spin_once(timeout_sec=0.01)
            for _ in range(50):
                executor.spin_once(timeout_sec=0.01)
            assert process.process.returncode == ReplayExit.PLAYED, process.output()
            assert busy.poll() is None  # loaded throughout
            assert chatter == TEXTS, process.output()
    finally:
        busy.kill()
        busy.wait()
        executor.shutdown()
        node.destroy_node()

