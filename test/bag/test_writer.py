"""BagWriter: rosbag2 layout that rosbags reads back, splitting, and a full disk (no rclpy)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys.base import Nodetype

from epc_ros.bag.metadata import default_qos
from epc_ros.bag.reader import BagReader
from epc_ros.bag.typestore import TF_MESSAGE, typestore
from epc_ros.bag.writer import BagWriter, message_definition

REPO = Path(__file__).resolve().parents[2]
TYPES = {
    "/chatter": "std_msgs/msg/String",
    "/user_intent": "epc_ros_msgs/msg/UserIntent",
    "/epc/state": "epc_ros_msgs/msg/ElasticState",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": TF_MESSAGE,
}


def sample(store, typename: str, seed: int):
    """A message with every field set from `seed` (arrays of length 2)."""
    _consts, fields = store.fielddefs[typename]
    return store.types[typename](**{
        name: _value(store, nodetype, detail, seed + index)
        for index, (name, (nodetype, detail)) in enumerate(fields)})


def _value(store, nodetype, detail, seed):
    if nodetype == Nodetype.NAME:
        return sample(store, detail, seed)
    if nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        (inner_type, inner_detail), length = detail
        items = [_value(store, inner_type, inner_detail, seed + i)
                 for i in range(length if nodetype == Nodetype.ARRAY else 2)]
        if inner_type == Nodetype.BASE and inner_detail[0] not in ("string", "bool"):
            return np.array(items)
        return items
    kind = detail[0]
    if kind == "string":
        return f"s{seed}"
    if kind == "bool":
        return seed % 2 == 1
    return seed * 0.5 if kind.startswith("float") else seed % 100


def write_bag(path: Path, count: int = 20, **options) -> dict[str, list[bytes]]:
    store = typestore()
    written: dict[str, list[bytes]] = {topic: [] for topic in TYPES}
    with BagWriter(path, **options) as writer:
        for topic, msgtype in TYPES.items():
            writer.add_topic(topic, msgtype, offered_qos_profiles=[default_qos()])
        for index in range(count):
            for offset, (topic, msgtype) in enumerate(TYPES.items()):
                data = bytes(store.serialize_cdr(sample(store, msgtype, index), msgtype))
                writer.write(topic, data, 1_000_000_000 + index * 1000 + offset)
                written[topic].append(data)
    return written


def test_round_trip_through_rosbags(tmp_path):
    bag = tmp_path / "run"
    written = write_bag(bag)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    store = typestore()
    with AnyReader([bag]) as reader:  # types from the bag's own definitions
        read: dict[str, list[bytes]] = {topic: [] for topic in TYPES}
        for connection, _stamp, raw in reader.messages():
            read[connection.topic].append(bytes(raw))
            message = reader.deserialize(raw, connection.msgtype)
            assert message.__msgtype__ == connection.msgtype
        assert {c.topic: c.msgtype for c in reader.connections} == TYPES
    assert read == written
    for topic, msgtype in TYPES.items():  # and the project typestore decodes them alike
        assert repr(store.deserialize_cdr(read[topic][3], msgtype)) == repr(
            sample(store, msgtype, 3))


def test_metadata_is_rosbag2_version_9(tmp_path):
    bag = tmp_path / "run"
    write_bag(bag, count=7)
    document = yaml.safe_load((bag / "metadata.yaml").read_text())
    info = document["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 7 * len(TYPES)
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["files"][0]["message_count"] == 7 * len(TYPES)
    assert info["starting_time"]["nanoseconds_since_epoch"] == 1_000_000_000
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == set(TYPES)
    for name, entry in topics.items():
        metadata = entry["topic_metadata"]
        assert entry["message_count"] == 7
        assert metadata["type"] == TYPES[name] and metadata["serialization_format"] == "cdr"
        assert metadata["type_description_hash"].startswith("RIHS01_")
        assert metadata["offered_qos_profiles"][0]["reliability"] == "reliable"
    with Reader(bag) as reader:  # rosbags' own metadata.yaml parser accepts it
        assert reader.message_count == 7 * len(TYPES)
        assert {c.topic: c.msgcount for c in reader.connections} == dict.fromkeys(TYPES, 7)
        assert reader.connections[0].ext.offered_qos_profiles == [default_qos()]


def test_schemas_hold_full_definitions(tmp_path):
    bag = tmp_path / "run"
    write_bag(bag, count=1)
    from mcap.reader import make_reader
    with open(bag / "run_0.mcap", "rb") as handle:
        summary = make_reader(handle).get_summary()
    schemas = {s.name: s for s in summary.schemas.values()}
    state = schemas["epc_ros_msgs/msg/ElasticState"]
    text = state.data.decode()
    assert state.encoding == "ros2msg"
    assert "=" * 80 + "\nMSG: std_msgs/Header\n" in text
    assert "=" * 80 + "\nMSG: builtin_interfaces/Time\n" in text
    assert "uint8 GUIDED=0" in text and "# m, signed distance" in text  # msg_defs verbatim
    assert schemas["nav_msgs/msg/Odometry"].data.decode() == message_definition(
        "nav_msgs/msg/Odometry")
    channel = next(c for c in summary.channels.values() if c.topic == "/odom")
    assert channel.message_encoding == "cdr"
    assert "reliability: reliable" in channel.metadata["offered_qos_profiles"]
    assert channel.metadata["topic_type_hash"].startswith("RIHS01_")


def test_split_by_size(tmp_path):
    bag = tmp_path / "split"
    with BagWriter(bag, max_bag_size_bytes=20_000, compression=_none()) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String")
        for index in range(2000):
            writer.write("/chatter", _string(f"{index:0100d}"), index)
    files = sorted(p.name for p in bag.glob("*.mcap"))
    assert len(files) >= 8
    for file in bag.glob("*.mcap"):
        assert file.stat().st_size < 20_000 + 20_000  # at most one chunk over, like rosbag2
    with Reader(bag) as reader:
        assert reader.message_count == 2000
    with BagReader(bag) as reader:
        assert [m.log_time_ns for m in reader.messages(deserialize=False)] == list(range(2000))
        assert reader.damage == []
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == [f"split_{i}.mcap" for i in range(len(files))]
    assert sum(f["message_count"] for f in info["files"]) == 2000


def test_split_by_duration(tmp_path):
    bag = tmp_path / "split"
    with BagWriter(bag, max_bag_duration_s=1.0) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String")
        for index in range(50):
            writer.write("/chatter", _string("x"), index * 100_000_000)  # 10 Hz for 5 s
    assert len(list(bag.glob("*.mcap"))) == 5
    with Reader(bag) as reader:
        assert reader.message_count == 50


FULL_DISK = textwrap.dedent("""
    import json, resource, signal, sys
    sys.path.insert(0, sys.argv[2])
    from epc_ros.bag.writer import BagWriteError, BagWriter
    from epc_ros.bag.typestore import typestore
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    store = typestore()
    cls = store.types['std_msgs/msg/String']
    writer = BagWriter(sys.argv[1], flush_period_s=0.001).open()
    writer.add_topic('/chatter', 'std_msgs/msg/String')
    resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
    index = 0
    try:
        while True:
            data = bytes(store.serialize_cdr(cls(data=f'{index:0200d}'), 'std_msgs/msg/String'))
            writer.write('/chatter', data, index)
            index += 1
    except BagWriteError as err:
        kept = writer.kept_message_count
        writer.close()
        print(json.dumps({'error': str(err), 'kept': kept, 'attempted': index}))
""")


def test_full_disk_raises_and_keeps_the_fsynced_prefix(tmp_path):
    bag = tmp_path / "full"
    result = subprocess.run([sys.executable, "-c", FULL_DISK, str(bag), str(REPO)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert "full_0.mcap" in report["error"] and "File too large" in report["error"]
    assert "fsynced and are kept" in report["error"]
    assert 0 < report["kept"] <= report["attempted"]
    with BagReader(bag) as reader:  # readable without repair, damage reported
        assert reader.damage and "full_0.mcap" in str(reader.damage[0])
        stamps = [m.log_time_ns for m in reader.messages(deserialize=False)]
    assert stamps[:report["kept"]] == list(range(report["kept"]))


def _string(text: str) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data=text),
                                     "std_msgs/msg/String"))


def _none():
    from epc_ros.bag.writer import Compression
    return Compression.NONE


def test_write_after_close_and_unknown_topic(tmp_path):
    writer = BagWriter(tmp_path / "b").open()
    writer.add_topic("/a", "std_msgs/msg/String")
    with pytest.raises(KeyError):
        writer.write("/nope", b"", 0)
    with pytest.raises(ValueError, match="std_msgs/msg/String"):
        writer.add_topic("/a", "std_msgs/msg/Bool")
    writer.close()
    with pytest.raises(RuntimeError):
        writer.write("/a", _string("x"), 0)
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / "b").open()
    assert os.path.isfile(tmp_path / "b" / "metadata.yaml")
