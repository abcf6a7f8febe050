"""`epc-ros bag info`: exact integer nanoseconds; a bag that is not CDR is refused in one line."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from mcap.writer import Writer as McapWriter
from rosbags.typesys import Stores, get_typestore

from epc_ros.bag.reader import BagReader, BagReadError
from epc_ros.bag.typestore import typestore
from epc_ros.bag.writer import BagWriter
from epc_ros.tools.bag_tools import info, seconds

from helpers.foreign_bags import write_with_rosbags

START_NS = 1_700_000_000_123_456_789  # not representable as a float64 number of seconds
STRING = "std_msgs/msg/String"


def string_bag(path: Path) -> Path:
    store = typestore()
    with BagWriter(path) as writer:
        writer.add_topic("/chatter", STRING)
        for index in range(3):
            writer.write("/chatter", bytes(store.serialize_cdr(
                store.types[STRING](data=str(index)), STRING)), START_NS + index * 1_000_001)
    return path


def test_info_prints_exact_integer_nanoseconds(tmp_path, capsys):
    assert START_NS / 1e9 * 1e9 != START_NS  # what a float would have printed is wrong
    assert info(str(string_bag(tmp_path / "bag"))) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "duration:  2000002 ns (0.002000002 s)" in lines
    assert f"start:     {START_NS} ns (1700000000.123456789 s)" in lines
    assert f"end:       {START_NS + 2_000_002} ns (1700000000.125456791 s)" in lines


@pytest.mark.parametrize("time_ns, text", [(0, "0.000000000"), (1, "0.000000001"),
                                           (10**9, "1.000000000"), (2**63 - 1,
                                                                    "9223372036.854775807")])
def test_seconds_are_exact(time_ns, text):
    assert seconds(time_ns) == text


def test_metadata_naming_another_serialization_is_refused_in_one_line(tmp_path, capsys):
    bag = string_bag(tmp_path / "bag")
    path = bag / "metadata.yaml"
    document = yaml.safe_load(path.read_text())
    topic = document["rosbag2_bagfile_information"]["topics_with_message_count"][0]
    topic["topic_metadata"]["serialization_format"] = "json"
    path.write_text(yaml.safe_dump(document))
    assert info(str(bag)) == 1
    error = capsys.readouterr().err
    assert error.count("\n") == 1
    assert "topic /chatter has serialization_format 'json'; only 'cdr' can be read" in error


@pytest.mark.parametrize("complete", [True, False], ids=["intact", "truncated"])
def test_an_mcap_channel_of_another_encoding_is_refused(tmp_path, capsys, complete):
    file = tmp_path / "json.mcap"
    with open(file, "wb") as stream:
        writer = McapWriter(stream)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(STRING, "ros2msg", b"string data\n")
        channel = writer.register_channel("/chatter", "json", schema)
        writer.add_message(channel, 1, b'{"data": "x"}', 1)
        writer.finish()
    if not complete:
        file.write_bytes(file.read_bytes()[:-60])
    with pytest.raises(BagReadError, match=r"serialization_format 'json'; only 'cdr'"):
        BagReader(file).open()
    assert info(str(file)) == 1
    assert capsys.readouterr().err.count("\n") == 1


def test_info_names_definitions_that_differ_from_the_installed(tmp_path, capsys):
    humble = get_typestore(Stores.ROS2_HUMBLE)
    types = humble.types
    ranges = [types["sensor_msgs/msg/Range"](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="s"),
        radiation_type=0, field_of_view=0.5, min_range=0.1, max_range=4.0, range=2.0)]
    bag = write_with_rosbags(tmp_path / "humble", humble, "/range", "sensor_msgs/msg/Range",
                             ranges)
    assert info(str(bag)) == 0
    assert ("definition: sensor_msgs/msg/Range differs from the installed one (variance: only "
            "installed); decoded with the bag's") in capsys.readouterr().out.splitlines()
