"""rosbags reads msg_defs/ and round-trips every project type through CDR (no rclpy needed)."""

from __future__ import annotations

import pytest

pytest.importorskip("rosbags")

from rosbags.typesys import Stores, get_typestore  # noqa: E402

from epc_ros.bag.typestore import TF_MESSAGE, build_typestore, epc_ros_type_names  # noqa: E402
from epc_ros.interfaces import message_definitions  # noqa: E402

TYPE_NAMES = epc_ros_type_names() + [TF_MESSAGE]


def sample(store, typename: str, seed: int = 1):
    """A message of `typename` built from the typestore's field definitions, all fields set."""
    _consts, fields = store.fielddefs[typename]
    values = {}
    for index, (name, (nodetype, detail)) in enumerate(fields):
        values[name] = _value(store, nodetype, detail, seed + index)
    return store.types[typename](**values)


def _value(store, nodetype, detail, seed):
    import numpy as np
    from rosbags.typesys.base import Nodetype

    if nodetype == Nodetype.NAME:
        return sample(store, detail, seed)
    if nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        (inner_type, inner_detail), length = detail
        count = length if nodetype == Nodetype.ARRAY else 2
        items = [_value(store, inner_type, inner_detail, seed + i) for i in range(count)]
        if inner_type == Nodetype.BASE and inner_detail[0] not in ("string", "bool"):
            return np.array(items)
        return items
    kind = detail[0]
    if kind == "string":
        return f"sample-{seed}"
    if kind == "bool":
        return seed % 2 == 1
    if kind.startswith("float"):
        return seed * 0.5 + 0.25
    return seed % 100


def test_every_msg_defs_file_is_registered():
    store = build_typestore()
    assert set(message_definitions()) == {n.rsplit("/", 1)[1] for n in epc_ros_type_names()}
    for name in TYPE_NAMES:
        assert name in store.types


@pytest.mark.parametrize("typename", TYPE_NAMES)
def test_cdr_round_trip(typename):
    store = build_typestore()
    message = sample(store, typename)
    raw = store.serialize_cdr(message, typename)
    again = store.deserialize_cdr(raw, typename)
    assert repr(again) == repr(message)
    assert bytes(store.serialize_cdr(again, typename)) == bytes(raw)


def test_constants_are_registered():
    store = build_typestore()
    elastic = store.types["epc_ros_msgs/msg/ElasticState"]
    assert (elastic.GUIDED, elastic.ELASTIC, elastic.STOPPED, elastic.FAULT, elastic.MANUAL) == (
        0, 1, 2, 3, 4)
    assert store.types["epc_ros_msgs/msg/UserIntent"].FORCE_TORQUE == 1


def test_tf_message_is_the_jazzy_definition():
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    ours = build_typestore()
    assert ours.hash_rihs01(TF_MESSAGE) == jazzy.hash_rihs01(TF_MESSAGE)
