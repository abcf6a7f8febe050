"""Our bags as rosbag2 (Jazzy) writes them, checked the way rosbag2 and independent readers parse
them: the MCAP ``rosbag2`` metadata record, metadata.yaml's QoS lists against the channels',
and rosbags' AnyReader (directory and bare .mcap) and the mcap ROS 2 decoder yielding every
message."""

from __future__ import annotations

from pathlib import Path

import yaml
from rosbags.interfaces import QosDurability, QosReliability

from epc_ros.bag.metadata import default_qos, read_metadata
from epc_ros.bag.reader import repair, storage_files
from epc_ros.bag.typestore import typestore
from epc_ros.bag.writer import BagWriter

from helpers.foreign_bags import (
    channel_offers,
    independent_counts,
    metadata_offers,
    rosbag2_records,
)

STRING = "std_msgs/msg/String"
STATUS = "diagnostic_msgs/msg/DiagnosticArray"
OFFERS = (default_qos(depth=1), default_qos(depth=10, reliability=QosReliability.BEST_EFFORT),
          default_qos(depth=100, durability=QosDurability.TRANSIENT_LOCAL))
MS = 1_000_000


def serialized(msgtype: str, **fields) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types[msgtype](**fields), msgtype))


def status(index: int) -> bytes:
    types = typestore().types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=index, nanosec=0), frame_id="")
    return serialized(STATUS, header=header, status=[])


def split_bag(path: Path, *, count: int = 30) -> Path:
    """Two topics over three files (split every 10 ms); /status has three publishers' offers,
    /chatter one; a third topic (/never) has no message at all."""
    with BagWriter(path, max_bag_duration_s=0.01) as writer:
        writer.add_topic("/status", STATUS, offered_qos_profiles=OFFERS[:1])
        writer.add_topic("/chatter", STRING, offered_qos_profiles=OFFERS[:1])
        writer.add_topic("/never", STRING, offered_qos_profiles=OFFERS[1:2])
        assert writer.set_offered_qos("/status", OFFERS)  # two more publishers found
        for index in range(count):
            stamp = 1_000 * MS + index * MS
            writer.write("/status", status(index), stamp)
            writer.write("/chatter", serialized(STRING, data=str(index)), stamp)
            # a publisher leaving after the first message changes nothing in the bag
            assert not writer.set_offered_qos("/status", OFFERS[:1])
    return path


def test_metadata_record_is_the_bare_information_map(tmp_path):
    bag = split_bag(tmp_path / "split")
    files = storage_files(bag)
    assert len(files) == 3
    for file in files:
        (record,) = rosbag2_records(file)
        assert "rosbag2_bagfile_information" not in record
        assert isinstance(record["version"], int) and record["version"] == 9
        assert record["storage_identifier"] == "mcap" and record["ros_distro"] == "jazzy"
        assert file.name in record["relative_file_paths"]
    # The last file's record is the whole bag's, as metadata.yaml holds it.
    assert rosbag2_records(files[-1])[0] == read_metadata(bag)
    assert yaml.safe_load((bag / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"] == read_metadata(bag)


def test_qos_lists_equal_every_channels_and_every_reader_yields_all(tmp_path):
    bag = split_bag(tmp_path / "split", count=30)
    recorded = metadata_offers(bag)
    assert recorded["/status"] == list(OFFERS)
    assert recorded["/chatter"] == list(OFFERS[:1]) and recorded["/never"] == list(OFFERS[1:2])
    for file in storage_files(bag):
        assert channel_offers(file) == recorded, file.name
    assert independent_counts(bag) == dict.fromkeys(
        ("rosbags directory", "rosbags bare mcap", "mcap ros2"), 60)


def test_repaired_file_keeps_a_loadable_metadata_record(tmp_path):
    bag = tmp_path / "crashed"
    with BagWriter(bag) as writer:
        writer.add_topic("/chatter", STRING, offered_qos_profiles=OFFERS[:1])
        for index in range(20):
            writer.write("/chatter", serialized(STRING, data=str(index)), 1_000 + index)
    file = storage_files(bag)[0]
    data = file.read_bytes()
    file.write_bytes(data[: len(data) - 100])  # footer and summary lost
    repair(bag)
    (record,) = rosbag2_records(file)
    assert record["version"] == 9 and record["message_count"] == 20
    assert [t["topic_metadata"]["name"] for t in record["topics_with_message_count"]] == [
        "/chatter"]
    assert channel_offers(file) == metadata_offers(bag)
    assert independent_counts(bag)["rosbags directory"] == 20
