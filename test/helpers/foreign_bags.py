"""Bags written by another tool: a copy of one of ours in rosbags' sqlite3 storage (no ROS)."""

from __future__ import annotations

from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer

from epc_ros.bag.reader import BagReader
from epc_ros.bag.typestore import typestore

__all__ = ['copy_as_sqlite3']


def copy_as_sqlite3(source: Path, destination: Path) -> Path:
    """Write every message of ``source`` again with rosbags' writer, sqlite3 storage, v8."""
    store = typestore()
    with BagReader(source) as reader, Writer(destination, version=8,
                                             storage_plugin=StoragePlugin.SQLITE3) as writer:
        connections = {}
        for message in reader.messages(deserialize=False):
            if message.topic not in connections:
                connections[message.topic] = writer.add_connection(
                    message.topic, message.msgtype, typestore=store)
            writer.write(connections[message.topic], message.log_time_ns, bytes(message.data))
    assert list(destination.glob('*.db3')), 'rosbags wrote no sqlite3 file'
    return destination
