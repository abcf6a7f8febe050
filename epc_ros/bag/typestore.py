"""The rosbags typestore for epc_ros bags: Jazzy types, msg_defs/ and TFMessage (no rclpy)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from epc_ros.interfaces import (
    MSGS_PACKAGE,
    TF2_MSGS_PACKAGE,
    TF_MESSAGE_DEFINITION,
    message_definitions,
)

__all__ = ["TF_MESSAGE", "build_typestore", "epc_ros_type_names", "typestore"]

TF_MESSAGE = f"{TF2_MSGS_PACKAGE}/msg/TFMessage"


def epc_ros_type_names(msg_defs_dir: Path | None = None) -> list[str]:
    """Full type names of the msg_defs types, e.g. 'epc_ros_msgs/msg/UserIntent'."""
    return [f"{MSGS_PACKAGE}/msg/{name}" for name in message_definitions(msg_defs_dir)]


def build_typestore(msg_defs_dir: Path | None = None) -> Typestore:
    """A new Jazzy typestore with the msg_defs types and tf2_msgs/msg/TFMessage registered.

    Args:
        msg_defs_dir: directory of .msg files; None finds the project's (source or installed).
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name, text in message_definitions(msg_defs_dir).items():
        types.update(get_types_from_msg(text, f"{MSGS_PACKAGE}/msg/{name}"))
    types.update(get_types_from_msg(TF_MESSAGE_DEFINITION, TF_MESSAGE))
    store.register(types)
    return store


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The project's typestore, built once per process from the project's msg_defs."""
    return build_typestore()
