"""Bags whose definitions differ from the installed ones decode with the bag's own: a Humble
sensor_msgs/Range (no ``variance``), one of our messages before a change; MessageConverter
re-encodes them for the installed definitions (fields by name, missing ones at defaults)."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from epc_ros.bag.conversion import ConversionError, MessageConverter
from epc_ros.bag.reader import BagReader
from epc_ros.bag.typestore import typestore

from helpers.foreign_bags import write_with_rosbags

RANGE = "sensor_msgs/msg/Range"
INTENT = "epc_ros_msgs/msg/UserIntent"
# UserIntent as it was before torque_z and elastic_requested, with a field since removed.
OLD_INTENT = """uint8 JOYSTICK=0
std_msgs/Header header
uint8 source
float32 speed_demand
float64 force_x
float64 force_y
bool enabled
int32 retired_counter
"""
STORAGES = [StoragePlugin.MCAP, StoragePlugin.SQLITE3]


def humble_ranges(store, count: int) -> list:
    types = store.types
    return [types[RANGE](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=index, nanosec=0), frame_id="sonar"),
        radiation_type=0, field_of_view=0.5, min_range=0.1, max_range=4.0,
        range=1.0 + index / 10) for index in range(count)]


def old_intent_store():
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(OLD_INTENT, INTENT))
    return store


def old_intents(store, count: int) -> list:
    types = store.types
    return [types[INTENT](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=index, nanosec=0), frame_id="base"),
        source=0, speed_demand=0.25 * index, force_x=1.5, force_y=-0.5 * index, enabled=True,
        retired_counter=7) for index in range(count)]


@pytest.mark.parametrize("storage", STORAGES, ids=lambda s: s.name.lower())
def test_humble_range_decodes_with_the_bags_definition(tmp_path, storage):
    humble = get_typestore(Stores.ROS2_HUMBLE)
    bag = write_with_rosbags(tmp_path / "humble", humble, "/range", RANGE,
                             humble_ranges(humble, 5), storage=storage)
    with BagReader(bag) as reader:
        assert reader.types_differing_from_installed == {RANGE}
        ranges = [m.message for m in reader.messages()]
        raw = [m.data for m in reader.messages(deserialize=False)]
    assert [r.range for r in ranges] == pytest.approx([1.0, 1.1, 1.2, 1.3, 1.4])
    assert [r.header.frame_id for r in ranges] == ["sonar"] * 5
    with pytest.raises(Exception):  # noqa: B017 - the installed definition cannot decode it
        typestore().deserialize_cdr(raw[0], RANGE)


@pytest.mark.parametrize("storage", STORAGES, ids=lambda s: s.name.lower())
def test_our_message_before_a_change_decodes_and_converts(tmp_path, storage):
    old = old_intent_store()
    bag = write_with_rosbags(tmp_path / "old", old, "/user_intent", INTENT,
                             old_intents(old, 4), storage=storage)
    with BagReader(bag) as reader:
        assert reader.types_differing_from_installed == {INTENT}
        decoded = [m.message for m in reader.messages()]
        converter = reader.converter(INTENT)
        converted = [typestore().deserialize_cdr(converter.convert_bytes(m.data), INTENT)
                     for m in reader.messages(deserialize=False)]
    assert [m.speed_demand for m in decoded] == [0.0, 0.25, 0.5, 0.75]
    assert [m.retired_counter for m in decoded] == [7] * 4
    assert converter.differences == [
        "elastic_requested: only installed", "retired_counter: only in bag",
        "speed_demand: float32 -> float64", "torque_z: only installed"]
    assert [m.force_y for m in converted] == [0.0, -0.5, -1.0, -1.5]
    assert [m.speed_demand for m in converted] == [0.0, 0.25, 0.5, 0.75]
    assert [m.header.stamp.sec for m in converted] == [0, 1, 2, 3]
    assert all(m.torque_z == 0.0 and m.elastic_requested is False and m.enabled
               for m in converted)


def test_humble_range_converts_with_variance_at_its_default():
    humble = get_typestore(Stores.ROS2_HUMBLE)
    (message,) = humble_ranges(humble, 1)
    converter = MessageConverter(RANGE, humble, typestore())
    assert converter.differences == ["variance: only installed"]
    data = converter.convert_bytes(bytes(humble.serialize_cdr(message, RANGE)))
    installed = typestore().deserialize_cdr(data, RANGE)
    assert installed.range == pytest.approx(1.0) and installed.variance == 0.0
    assert installed.max_range == pytest.approx(4.0)


def test_sequences_arrays_and_nested_messages_convert_by_name():
    source = get_typestore(Stores.ROS2_JAZZY)
    source.register(get_types_from_msg("float32[] values\nint16[2] pair\nstring[] names\n"
                                       "std_msgs/Header[] headers\n", "test_msgs/msg/Shape"))
    target = get_typestore(Stores.ROS2_JAZZY)
    target.register(get_types_from_msg("float64[] values\nint32[3] pair\nstring[] names\n"
                                       "std_msgs/Header[] headers\nuint8[] extra\n",
                                       "test_msgs/msg/Shape"))
    types = source.types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=3, nanosec=4), frame_id="f")
    message = types["test_msgs/msg/Shape"](
        values=np.array([0.5, 1.5], dtype=np.float32), pair=np.array([-2, 9], dtype=np.int16),
        names=["a", "b"], headers=[header, header])
    converter = MessageConverter("test_msgs/msg/Shape", source, target)
    data = converter.convert_bytes(bytes(source.serialize_cdr(message, "test_msgs/msg/Shape")))
    result = target.deserialize_cdr(data, "test_msgs/msg/Shape")
    np.testing.assert_array_equal(result.values, [0.5, 1.5])
    np.testing.assert_array_equal(result.pair, [-2, 9, 0])  # a longer array: padded
    assert result.names == ["a", "b"] and [h.frame_id for h in result.headers] == ["f", "f"]
    assert len(result.extra) == 0


def test_a_value_the_installed_type_cannot_hold_is_refused():
    source = get_typestore(Stores.ROS2_JAZZY)
    source.register(get_types_from_msg("int32 count\n", "test_msgs/msg/Count"))
    target = get_typestore(Stores.ROS2_JAZZY)
    target.register(get_types_from_msg("uint8 count\n", "test_msgs/msg/Count"))
    message = source.types["test_msgs/msg/Count"](count=300)
    converter = MessageConverter("test_msgs/msg/Count", source, target)
    with pytest.raises(ConversionError, match=r"count: 300 does not fit uint8"):
        converter.convert_bytes(bytes(source.serialize_cdr(message, "test_msgs/msg/Count")))
    with pytest.raises(ConversionError, match="not installed"):
        MessageConverter("test_msgs/msg/Count", source, typestore())


def test_a_bag_of_installed_definitions_uses_the_installed_store(tmp_path):
    store = typestore()
    text = store.types["std_msgs/msg/String"](data="same")
    bag = write_with_rosbags(tmp_path / "same", store, "/chatter", "std_msgs/msg/String",
                             [text], storage=StoragePlugin.MCAP)
    with BagReader(bag) as reader:
        assert reader.types_differing_from_installed == frozenset()
        assert reader.typestore is store
        assert [m.message.data for m in reader.messages()] == ["same"]

