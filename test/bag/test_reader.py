"""BagReader: our bags, bare .mcap, sqlite3 bags by rosbags, stale metadata, filters, damage."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from epc_ros.bag.metadata import default_qos
from epc_ros.bag.reader import BagReader, BagReadError, read_messages
from epc_ros.bag.typestore import typestore
from epc_ros.bag.writer import BagWriter

STRING = "std_msgs/msg/String"
INTENT = "epc_ros_msgs/msg/UserIntent"


def serialized(text: str) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types[STRING](data=text), STRING))


def intent(seed: int):
    store = typestore()
    types = store.types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=seed, nanosec=0), frame_id="base_link")
    return types[INTENT](header=header, source=0, speed_demand=0.5, force_x=0.5,
                         force_y=seed * 0.1, torque_z=0.0, enabled=True,
                         elastic_requested=False)


def our_bag(path: Path, count: int = 10) -> Path:
    store = typestore()
    with BagWriter(path) as writer:
        writer.add_topic("/chatter", STRING)
        writer.add_topic("/user_intent", INTENT)
        for index in range(count):
            writer.write("/chatter", serialized(f"m{index}"), 100 + 10 * index)
            writer.write("/user_intent", bytes(store.serialize_cdr(intent(index), INTENT)),
                         105 + 10 * index)
    return path


def test_reads_our_bag_with_filters(tmp_path):
    bag = our_bag(tmp_path / "bag")
    with BagReader(bag) as reader:
        assert {n: (t.msgtype, t.message_count) for n, t in reader.topics.items()} == {
            "/chatter": (STRING, 10), "/user_intent": (INTENT, 10)}
        assert (reader.start_ns, reader.end_ns, reader.message_count) == (100, 195, 20)
        everything = list(reader.messages())
        assert [m.log_time_ns for m in everything] == sorted(m.log_time_ns for m in everything)
        window = list(reader.messages(["/user_intent"], start_ns=120, stop_ns=150))
        assert [m.log_time_ns for m in window] == [125, 135, 145]
        assert window[0].message.force_y == pytest.approx(0.2)
        assert window[0].message.header.frame_id == "base_link"
    assert [m.message.data for m in read_messages(bag, ["/chatter"])][:2] == ["m0", "m1"]


def test_bare_mcap_without_metadata(tmp_path):
    bag = our_bag(tmp_path / "bag")
    bare = tmp_path / "alone.mcap"
    shutil.copy(bag / "bag_0.mcap", bare)
    with BagReader(bare) as reader:
        assert reader.message_count == 20 and reader.damage == []
    (bag / "metadata.yaml").unlink()  # a directory whose metadata.yaml is gone
    with BagReader(bag) as reader:
        assert sum(1 for _ in reader.messages()) == 20


def test_stale_metadata_does_not_hide_messages(tmp_path):
    bag = our_bag(tmp_path / "bag")
    path = bag / "metadata.yaml"
    document = yaml.safe_load(path.read_text())
    info = document["rosbag2_bagfile_information"]
    info["message_count"] = 3
    info["topics_with_message_count"] = info["topics_with_message_count"][:1]
    path.write_text(yaml.safe_dump(document))
    with BagReader(bag) as reader:
        assert reader.topics["/user_intent"].message_count == 10
        assert sum(1 for _ in reader.messages()) == 20


def test_sqlite3_bag_written_by_rosbags(tmp_path):
    bag = tmp_path / "other_tool"
    store = typestore()
    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        chatter = writer.add_connection("/chatter", STRING, typestore=store,
                                        offered_qos_profiles=[default_qos()])
        intents = writer.add_connection("/user_intent", INTENT, typestore=store)
        for index in range(5):
            writer.write(chatter, 1000 + index, serialized(f"s{index}"))
            writer.write(intents, 1001 + index, bytes(store.serialize_cdr(intent(index),
                                                                          INTENT)))
    with BagReader(bag) as reader:
        assert reader.topics["/chatter"].message_count == 5
        assert reader.topics["/chatter"].offered_qos_profiles == (default_qos(),)
        messages = list(reader.messages())
    assert [m.topic for m in messages[:2]] == ["/chatter", "/user_intent"]
    assert messages[-1].message.force_y == pytest.approx(0.4)
    db3 = next(bag.glob("*.db3"))
    with BagReader(db3) as reader:  # the storage file alone
        assert reader.message_count == 10


def test_truncated_file_clear_error_and_readable_part(tmp_path):
    bag = our_bag(tmp_path / "bag", count=50)
    mcap = bag / "bag_0.mcap"
    with open(mcap, "r+b") as handle:
        handle.truncate(mcap.stat().st_size // 2)
    with pytest.raises(BagReadError, match="bag_0.mcap"):
        BagReader(bag, strict=True).open()
    with BagReader(bag) as reader:
        assert reader.damage and "bag_0.mcap" in str(reader.damage[0])
        assert "truncated" in reader.damage[0].reason
        readable = list(reader.messages())
    assert len(readable) <= 100  # the cut may fall in the summary, after every message
    assert all(m.message is not None for m in readable)


def test_not_a_bag(tmp_path):
    with pytest.raises(BagReadError, match="no such bag"):
        BagReader(tmp_path / "missing").open()
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagReadError, match=r"no storage file in the bag \(none of .mcap, .db3"):
        BagReader(tmp_path / "empty").open()
    junk = tmp_path / "junk" / "junk_0.mcap"
    junk.parent.mkdir()
    junk.write_bytes(b"not an mcap file at all")
    with BagReader(junk.parent) as reader:
        assert "bad magic" in reader.damage[0].reason and reader.message_count == 0
