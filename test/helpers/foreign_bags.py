"""Bags as other tools write and read them (no ROS): a copy of one of ours in rosbags' sqlite3
storage, and our bags parsed the way rosbag2 and independent readers parse them."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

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

__all__ = ["SERVICE_EVENT_TOPIC", "SERVICE_EVENT_TYPE", "channel_offers", "copy_as_sqlite3",
           "independent_counts", "metadata_offers", "rosbag2_records",
           "rosbag2_service_event_definition", "service_event_typestore", "service_events",
           "write_in_layout", "write_service_event_bag", "write_with_rosbags"]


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


_KEYS_SINCE_VERSION = {"files": 5, "custom_data": 6, "ros_distro": 8}


def write_in_layout(bag: Path, texts: list[str], *, version: int,
                    storage: StoragePlugin = StoragePlugin.SQLITE3,
                    compression: CompressionMode = CompressionMode.NONE,
                    start_ns: int = 1_000_000_000, spacing_ns: int = 10_000_000,
                    other_topics: Sequence[tuple[str, str, list[tuple[int, Any]]]] = ()
                    ) -> Path:
    """A bag of std_msgs/String messages on /chatter in rosbag2's layout of metadata `version`
    (4-9), as rosbag2's own test resources show each: v4 without ``files``, v5 with them,
    v6 ``custom_data``, v7 ``type_description_hash``, v8 ``ros_distro``, all with the offered
    QoS as a YAML string of integer enums until v9 makes it a list. Storage files and
    compression (zstd ``file``: ``.db3.zstd``/``.mcap.zstd``; ``message``: each message a zstd
    frame) are rosbags' writer's, which follows rosbag2. ``other_topics`` adds topics as
    (name, type, [(log time ns, rosbags message)])."""
    store = typestore()
    writer = Writer(bag, version=9 if version >= 9 else 8, storage_plugin=storage)
    writer.set_compression(compression, CompressionFormat.ZSTD)
    with writer:
        connection = writer.add_connection(
            "/chatter", "std_msgs/msg/String", typestore=store,
            offered_qos_profiles=[default_qos(durability=QosDurability.TRANSIENT_LOCAL)])
        records = [(start_ns + index * spacing_ns, index, connection, bytes(store.serialize_cdr(
            store.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String")))
            for index, text in enumerate(texts)]
        for name, msgtype, timed in other_topics:
            other = writer.add_connection(name, msgtype, typestore=store)
            records += [(log_time_ns, index, other, bytes(store.serialize_cdr(message, msgtype)))
                        for index, (log_time_ns, message) in enumerate(timed)]
        # In log-time order, as a recorder writes them (ties: /chatter first).
        for log_time_ns, _index, target, data in sorted(records, key=lambda r: (r[0], r[2].id)):
            writer.write(target, log_time_ns, data)
    path = bag / "metadata.yaml"
    document = yaml.safe_load(path.read_text())
    information = document["rosbag2_bagfile_information"]
    information["version"] = version
    for key, since in _KEYS_SINCE_VERSION.items():
        if version < since:
            information.pop(key, None)
    if version < 7:
        for entry in information["topics_with_message_count"]:
            entry["topic_metadata"].pop("type_description_hash", None)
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
    assert list(destination.glob("*.db3")), "rosbags wrote no sqlite3 file"
    return destination


def rosbag2_records(mcap_file: Path) -> list[dict]:
    """Each ``rosbag2`` Metadata record of a file, loaded as rosbag2's MCAP storage loads
    it: ``YAML::Load(metadata.at("serialized_metadata"))``."""
    with open(mcap_file, "rb") as stream:
        records = [record for record in make_reader(stream).iter_metadata()
                   if record.name == "rosbag2"]
    assert all(set(record.metadata) == {"serialized_metadata"} for record in records)
    return [yaml.safe_load(record.metadata["serialized_metadata"]) for record in records]


def channel_offers(mcap_file: Path) -> dict[str, list]:
    """{topic: offered QoS list} of a file's channels (from its summary)."""
    with open(mcap_file, "rb") as stream:
        summary = make_reader(stream).get_summary()
    return {channel.topic: parse_qos_profiles(channel.metadata["offered_qos_profiles"])
            for channel in summary.channels.values()}


def metadata_offers(bag: Path) -> dict[str, list]:
    return {entry["topic_metadata"]["name"]: parse_qos_profiles(
        entry["topic_metadata"]["offered_qos_profiles"])
        for entry in read_metadata(bag)["topics_with_message_count"]}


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
        with open(file, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            decoded += sum(1 for _ in reader.iter_decoded_messages())
    return {"rosbags directory": directory, "rosbags bare mcap": bare, "mcap ros2": decoded}


SERVICE_EVENT_TOPIC = "/talker/get_parameters/_service_event"
SERVICE_EVENT_TYPE = "rcl_interfaces/srv/GetParameters_Event"
ROSBAGS_SERVICE_EVENT_TYPE = "rcl_interfaces/srv/msg/GetParameters_Event"
"""The same message as rosbags' typestores name it (they put a service's messages under msg/)."""

GET_PARAMETERS_SRV = """\
# TODO(wjwwood): Decide on the rules for grouping, nodes, and parameter "names"
# in general, then link to that.
#
# The names are expected to be fully qualified, as parameters are local to nodes.
string[] names

---
# List of values which is the same length and order as the provided names. If a
# parameter was not yet set, the value will have PARAMETER_NOT_SET as the
# type.
ParameterValue[] values
"""


def rosbag2_service_event_definition() -> str:
    """The MCAP schema rosbag2 (Jazzy) writes for ``rcl_interfaces/srv/GetParameters_Event``.

    Its LocalMessageDefinitionSource::get_full_text, for a type with ``/srv/`` in its name,
    strips ``_Event`` and writes the *service's* .srv text under an ``SRV:`` delimiter, then
    each type the .srv names under ``MSG:`` delimiters (the name as the .srv spells it,
    resolved in the service's package): not the Event message itself, nor
    service_msgs/ServiceEventInfo (ros2/rosbag2#2365). Readers cannot decode the Event from
    it; they need the installed definition.
    """
    from epc_ros.bag.writer import message_definition
    delimiter = "=" * 80 + "\n"
    return (f"{delimiter}SRV: rcl_interfaces/srv/GetParameters\n{GET_PARAMETERS_SRV}\n"
            f"{delimiter}MSG: rcl_interfaces/ParameterValue\n"
            + message_definition("rcl_interfaces/msg/ParameterValue", typestore()))


def service_event_typestore() -> Typestore:
    """The project typestore plus GetParameters' request, response and Event messages, as
    rosidl generates them from the .srv (rosbags' Jazzy store holds no service types; its
    parser files them under ``rcl_interfaces/srv/msg/``, the CDR is the same)."""
    from rosbags.typesys import get_types_from_msg

    from epc_ros.bag.typestore import build_typestore
    store = build_typestore()
    types = {}
    types.update(get_types_from_msg("string[] names\n",
                                    "rcl_interfaces/srv/GetParameters_Request"))
    types.update(get_types_from_msg("rcl_interfaces/msg/ParameterValue[] values\n",
                                    "rcl_interfaces/srv/GetParameters_Response"))
    types.update(get_types_from_msg(
        "service_msgs/msg/ServiceEventInfo info\n"
        "rcl_interfaces/srv/GetParameters_Request[<=1] request\n"
        "rcl_interfaces/srv/GetParameters_Response[<=1] response\n", SERVICE_EVENT_TYPE))
    store.register(types)
    return store


def service_events(names: list[str]) -> list[bytes]:
    """One GetParameters call per name, as service introspection publishes it: a
    REQUEST_RECEIVED event with the request, then RESPONSE_SENT with an integer value."""
    import numpy as np

    store = service_event_typestore()
    types = store.types
    request_type = types["rcl_interfaces/srv/msg/GetParameters_Request"]
    response_type = types["rcl_interfaces/srv/msg/GetParameters_Response"]
    events = []
    for index, name in enumerate(names):
        for event_type in (1, 2):  # ServiceEventInfo REQUEST_RECEIVED, RESPONSE_SENT
            info = types["service_msgs/msg/ServiceEventInfo"](
                event_type=event_type,
                stamp=types["builtin_interfaces/msg/Time"](sec=index, nanosec=event_type),
                client_gid=np.arange(16, dtype=np.uint8), sequence_number=index + 1)
            value = types["rcl_interfaces/msg/ParameterValue"](
                type=2, bool_value=False, integer_value=index, double_value=0.0,
                string_value="", byte_array_value=np.array([], dtype=np.uint8),
                bool_array_value=np.array([], dtype=bool),
                integer_array_value=np.array([], dtype=np.int64),
                double_array_value=np.array([], dtype=np.float64), string_array_value=[])
            message = types[ROSBAGS_SERVICE_EVENT_TYPE](
                info=info,
                request=[request_type(names=[name])] if event_type == 1 else [],
                response=[response_type(values=[value])] if event_type == 2 else [])
            events.append(bytes(store.serialize_cdr(message, ROSBAGS_SERVICE_EVENT_TYPE)))
    return events


def write_service_event_bag(bag: Path, events: list[bytes], *, start_ns: int = 1_000_000_000,
                            spacing_ns: int = 10_000_000) -> Path:
    """A bag of `events` on a service event topic as rosbag2 (Jazzy) records it with
    ``ros2 bag record --all-services`` in MCAP: topic ``<service>/_service_event``, type
    ``pkg/srv/<Service>_Event``, the schema of :func:`rosbag2_service_event_definition`, the
    introspection publisher's offer (the default QoS: reliable, volatile)."""
    from epc_ros.bag.writer import BagWriter
    with BagWriter(bag) as writer:
        writer.add_topic(SERVICE_EVENT_TOPIC, SERVICE_EVENT_TYPE,
                         offered_qos_profiles=[default_qos()],
                         definition=rosbag2_service_event_definition())
        for index, data in enumerate(events):
            writer.write(SERVICE_EVENT_TOPIC, data, start_ns + index * spacing_ns)
    return bag
