"""Bags as other tools write and read them (no ROS): a copy of one of ours in rosbags' sqlite3
storage, and our bags parsed the way rosbag2 and independent readers parse them."""

from __future__ import annotations

from pathlib import Path

import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys.store import Typestore

from epc_ros.bag.metadata import default_qos, parse_qos_profiles, read_metadata
from epc_ros.bag.reader import BagReader, storage_files
from epc_ros.bag.typestore import typestore

__all__ = ['channel_offers', 'copy_as_sqlite3', 'independent_counts', 'metadata_offers',
           'rosbag2_records', 'write_in_layout', 'write_with_rosbags']


def write_with_rosbags(bag: Path, store: Typestore, topic: str, msgtype: str,
                       messages: list, *, storage: StoragePlugin = StoragePlugin.MCAP,
                       start_ns: int = 1_000_000_000, spacing_ns: int = 10_000_000) -> Path:
    """A bag of one topic written by rosbags' writer (metadata v9) with `store`'s definition
    of `msgtype` embedded, as another distribution (or an older epc_ros) records it; the
    messages are ``spacing_ns`` apart from ``start_ns``."""
    with Writer(bag, version=9, storage_plugin=storage) as writer:
        connection = writer.add_connection(topic, msgtype, typestore=store)
        for index, message in enumerate(messages):
            writer.write(connection, start_ns + index * spacing_ns,
                         bytes(store.serialize_cdr(message, msgtype)))
    return bag


_KEYS_SINCE_VERSION = {'files': 5, 'custom_data': 6, 'ros_distro': 8}


def write_in_layout(bag: Path, texts: list[str], *, version: int,
                    storage: StoragePlugin = StoragePlugin.SQLITE3,
                    compression: CompressionMode = CompressionMode.NONE,
                    start_ns: int = 1_000_000_000, spacing_ns: int = 10_000_000) -> Path:
    """A bag of std_msgs/String messages on /chatter in rosbag2's layout of metadata `version`
    (4-9), as rosbag2's own test resources show each: v4 without ``files``, v5 with them,
    v6 ``custom_data``, v7 ``type_description_hash``, v8 ``ros_distro``, all with the offered
    QoS as a YAML string of integer enums until v9 makes it a list. Storage files and
    compression (zstd ``file``: ``.db3.zstd``/``.mcap.zstd``; ``message``: each message a zstd
    frame) are rosbags' writer's, which follows rosbag2."""
    store = typestore()
    writer = Writer(bag, version=9 if version >= 9 else 8, storage_plugin=storage)
    writer.set_compression(compression, CompressionFormat.ZSTD)
    with writer:
        connection = writer.add_connection(
            '/chatter', 'std_msgs/msg/String', typestore=store,
            offered_qos_profiles=[default_qos(durability=QosDurability.TRANSIENT_LOCAL)])
        for index, text in enumerate(texts):
            writer.write(connection, start_ns + index * spacing_ns, bytes(store.serialize_cdr(
                store.types['std_msgs/msg/String'](data=text), 'std_msgs/msg/String')))
    path = bag / 'metadata.yaml'
    document = yaml.safe_load(path.read_text())
    information = document['rosbag2_bagfile_information']
    information['version'] = version
    for key, since in _KEYS_SINCE_VERSION.items():
        if version < since:
            information.pop(key, None)
    if version < 7:
        for entry in information['topics_with_message_count']:
            entry['topic_metadata'].pop('type_description_hash', None)
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return bag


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


def rosbag2_records(mcap_file: Path) -> list[dict]:
    """Each ``rosbag2`` Metadata record of a file, loaded as rosbag2's MCAP storage loads
    it: ``YAML::Load(metadata.at("serialized_metadata"))``."""
    with open(mcap_file, 'rb') as stream:
        records = [record for record in make_reader(stream).iter_metadata()
                   if record.name == 'rosbag2']
    assert all(set(record.metadata) == {'serialized_metadata'} for record in records)
    return [yaml.safe_load(record.metadata['serialized_metadata']) for record in records]


def channel_offers(mcap_file: Path) -> dict[str, list]:
    """{topic: offered QoS list} of a file's channels (from its summary)."""
    with open(mcap_file, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    return {channel.topic: parse_qos_profiles(channel.metadata['offered_qos_profiles'])
            for channel in summary.channels.values()}


def metadata_offers(bag: Path) -> dict[str, list]:
    return {entry['topic_metadata']['name']: parse_qos_profiles(
        entry['topic_metadata']['offered_qos_profiles'])
        for entry in read_metadata(bag)['topics_with_message_count']}


def independent_counts(bag: Path) -> dict[str, int]:
    """Messages each independent reader yields: rosbags on the directory, on each bare .mcap
    file, and the mcap library's ROS 2 decoder (which decodes every one)."""
    with AnyReader([bag], default_typestore=typestore()) as reader:
        directory = sum(1 for _ in reader.messages())
    bare = 0
    for file in storage_files(bag):
        with AnyReader([file], default_typestore=typestore()) as reader:
            bare += sum(1 for _ in reader.messages())
    decoded = 0
    for file in storage_files(bag):
        with open(file, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            decoded += sum(1 for _ in reader.iter_decoded_messages())
    return {'rosbags directory': directory, 'rosbags bare mcap': bare, 'mcap ros2': decoded}
