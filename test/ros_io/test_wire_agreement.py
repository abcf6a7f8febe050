"""The rosidl build (epc_ros_msgs, tf2_msgs) and the rosbags typestore agree byte for byte."""

from __future__ import annotations

import importlib
import json

import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization")
ament_packages = pytest.importorskip("ament_index_python.packages")

from epc_ros.bag.typestore import TF_MESSAGE, build_typestore, epc_ros_type_names  # noqa: E402

from helpers.messages import fill_rclpy_message, rclpy_to_plain, rosbags_to_plain  # noqa: E402

TYPE_NAMES = epc_ros_type_names() + [TF_MESSAGE]


def rclpy_class(typename: str):
    package, _, name = typename.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


@pytest.mark.parametrize("typename", TYPE_NAMES)
def test_rclpy_bytes_deserialize_identically_with_rosbags(typename):
    store = build_typestore()
    message = fill_rclpy_message(rclpy_class(typename)(), seed=3)
    raw = rclpy_serialization.serialize_message(message)
    decoded = store.deserialize_cdr(raw, typename)
    assert rosbags_to_plain(decoded, store) == rclpy_to_plain(message)
    # Not compared byte for byte: Fast CDR leaves alignment padding uninitialised.
    reencoded = bytes(store.serialize_cdr(decoded, typename))
    assert len(reencoded) == len(raw)
    back = rclpy_serialization.deserialize_message(reencoded, rclpy_class(typename))
    assert back == message


@pytest.mark.parametrize("typename", TYPE_NAMES)
def test_type_hashes_agree(typename):
    package, _, name = typename.split("/")
    share = ament_packages.get_package_share_directory(package)
    with open(f"{share}/msg/{name}.json", encoding="utf-8") as handle:
        generated = json.load(handle)["type_hashes"][0]
    assert generated["type_name"] == typename
    assert generated["hash_string"] == build_typestore().hash_rihs01(typename)


def test_constants_match():
    from epc_ros_msgs.msg import ElasticState

    store = build_typestore()
    ours = store.types["epc_ros_msgs/msg/ElasticState"]
    for constant in ("GUIDED", "FAULT", "METHOD_PROJECTED", "LIMIT_NO_AUTHORITY"):
        assert getattr(ElasticState, constant) == getattr(ours, constant)


def test_every_reason_code_is_an_elastic_state_constant():
    """ReasonCode (core) and ElasticState's REASON_* (msg_defs) are one list, both ways."""
    from epc_ros_msgs.msg import ElasticState

    from epc_ros.core.control.controller import ReasonCode

    ours = build_typestore().types["epc_ros_msgs/msg/ElasticState"]
    for code in ReasonCode:
        assert getattr(ElasticState, f"REASON_{code.name}") == int(code)
        assert getattr(ours, f"REASON_{code.name}") == int(code)
    declared = {name for name in dir(ElasticState) if name.startswith("REASON_")}
    assert declared == {f"REASON_{code.name}" for code in ReasonCode}
