"""rosbag2 metadata.yaml (version 9, as Jazzy writes it) and QoS profiles as bags store them.

Jazzy's rosbag2 (metadata version 9) stores a topic's offered QoS profiles in metadata.yaml as a
YAML *list* of maps with lower-case enum names (``history: keep_last``), and in each MCAP
channel's ``offered_qos_profiles`` metadata as the same list serialized to a YAML *string*. Both
forms are produced here from rosbags' ``Qos`` tuples, so no rclpy is needed.

The bag's *information map* (``version: 9``, ``storage_identifier``, ...) appears twice: in
metadata.yaml under the top-level key ``rosbag2_bagfile_information``, and bare (no wrapping key)
as the ``serialized_metadata`` value of each MCAP file's ``rosbag2`` Metadata record, which
rosbag2's MCAP storage plugin loads as YAML and reads ``node["version"]`` from.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

__all__ = [
    "METADATA_FILENAME",
    "METADATA_KEY",
    "METADATA_RECORD_KEY",
    "METADATA_RECORD_NAME",
    "METADATA_VERSION",
    "NO_MESSAGES_START_NS",
    "FileSummary",
    "TopicSummary",
    "bag_metadata",
    "metadata_document",
    "metadata_text",
    "serialized_metadata",
    "default_qos",
    "dump_qos_list",
    "dump_qos_string",
    "parse_qos_profiles",
    "read_metadata",
    "write_metadata",
    "write_text_atomically",
]

METADATA_FILENAME = "metadata.yaml"
METADATA_KEY = "rosbag2_bagfile_information"
"""metadata.yaml's top-level key, whose value is the bag's information map."""
METADATA_RECORD_NAME = "rosbag2"
METADATA_RECORD_KEY = "serialized_metadata"
"""The MCAP Metadata record (name, key) holding the bare information map as YAML."""
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
NO_MESSAGES_START_NS = 2**63 - 1
"""starting_time of a bag or file without messages (rosbag2 starts from time_point::max())."""

_INFINITE = QosTime(9223372036, 854775807)  # RMW_DURATION_INFINITE as rosbag2 writes it


def default_qos(
    *,
    reliability: QosReliability = QosReliability.RELIABLE,
    durability: QosDurability = QosDurability.VOLATILE,
    depth: int = 10,
    history: QosHistory = QosHistory.KEEP_LAST,
) -> Qos:
    """A QoS profile with infinite deadline/lifespan/lease and automatic liveliness."""
    return Qos(history, depth, reliability, durability, _INFINITE, _INFINITE,
               QosLiveliness.AUTOMATIC, _INFINITE, False)


def dump_qos_list(profiles: Iterable[Qos]) -> list[dict[str, Any]]:
    """Profiles as metadata.yaml v9 holds them: maps with lower-case enum names."""
    return [
        {
            "history": qos.history.name.lower(),
            "depth": int(qos.depth),
            "reliability": qos.reliability.name.lower(),
            "durability": qos.durability.name.lower(),
            "deadline": {"sec": int(qos.deadline.sec), "nsec": int(qos.deadline.nsec)},
            "lifespan": {"sec": int(qos.lifespan.sec), "nsec": int(qos.lifespan.nsec)},
            "liveliness": qos.liveliness.name.lower(),
            "liveliness_lease_duration": {
                "sec": int(qos.liveliness_lease_duration.sec),
                "nsec": int(qos.liveliness_lease_duration.nsec),
            },
            "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
        }
        for qos in profiles
    ]


def dump_qos_string(profiles: Iterable[Qos]) -> str:
    """Profiles as an MCAP channel's ``offered_qos_profiles`` string (YAML, v9 enums)."""
    dumped = dump_qos_list(profiles)
    if not dumped:
        return ""
    return yaml.safe_dump(dumped, sort_keys=False, default_flow_style=False).strip()


def parse_qos_profiles(value: Any) -> list[Qos]:
    """Profiles from either form (v9 list, v8 string with integer enums, '' or None)."""
    if not value:
        return []
    # Imported here: rosbags.rosbag2 loads its reader, writer and ruamel.yaml (~20 ms), which
    # a process that only writes bags (the recorder, the studio) never needs.
    from rosbags.rosbag2.metadata import parse_qos

    return parse_qos(value)


@dataclass(frozen=True, slots=True)
class TopicSummary:
    """One topic's entry in metadata.yaml."""

    name: str
    msgtype: str
    message_count: int
    offered_qos_profiles: tuple[Qos, ...] = ()
    type_description_hash: str = ""
    serialization_format: str = "cdr"


@dataclass(frozen=True, slots=True)
class FileSummary:
    """One storage file's entry in metadata.yaml (times in ns; start NO_MESSAGES_START_NS if
    it holds no message)."""

    path: str
    start_ns: int
    duration_ns: int
    message_count: int


def bag_metadata(
    topics: Sequence[TopicSummary],
    files: Sequence[FileSummary],
    *,
    storage_identifier: str = "mcap",
    custom_data: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """The bag's information map (``{'version': 9, ...}``, bare: see metadata_document)."""
    with_messages = [f for f in files if f.message_count]
    if with_messages:
        start_ns = min(f.start_ns for f in with_messages)
        end_ns = max(f.start_ns + f.duration_ns for f in with_messages)
        duration_ns = end_ns - start_ns
    else:
        start_ns, duration_ns = NO_MESSAGES_START_NS, 0
    information = {
        "version": METADATA_VERSION,
        "storage_identifier": storage_identifier,
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": int(sum(f.message_count for f in files)),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": topic.name,
                    "type": topic.msgtype,
                    "serialization_format": topic.serialization_format,
                    "offered_qos_profiles": dump_qos_list(topic.offered_qos_profiles),
                    "type_description_hash": topic.type_description_hash,
                },
                "message_count": int(topic.message_count),
            }
            for topic in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": int(f.start_ns)},
                "duration": {"nanoseconds": int(f.duration_ns)},
                "message_count": int(f.message_count),
            }
            for f in files
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ROS_DISTRO,
    }
    return information


def metadata_document(information: Mapping[str, Any]) -> dict[str, Any]:
    """metadata.yaml's document: the information map under METADATA_KEY."""
    return {METADATA_KEY: dict(information)}


def metadata_text(information: Mapping[str, Any]) -> str:
    """metadata.yaml's text (block style, keys in rosbag2's order)."""
    return _yaml_text(metadata_document(information))


def serialized_metadata(information: Mapping[str, Any]) -> str:
    """The MCAP ``rosbag2`` record's ``serialized_metadata`` value: the bare information map
    as YAML (what rosbag2's MCAP storage writes with YAML::Dump and reads back)."""
    return _yaml_text(dict(information))


def _yaml_text(document: Mapping[str, Any]) -> str:
    return yaml.safe_dump(dict(document), sort_keys=False, default_flow_style=False,
                          allow_unicode=True)


def write_text_atomically(path: Path, text: str) -> None:
    """Write `text` to `path` so a reader sees the old or the new file, never half of one:
    write a temporary file beside it, fsync it, rename it over `path`, fsync the directory."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    _fsync_directory(path.parent)


def write_metadata(bag_dir: Path, information: Mapping[str, Any]) -> Path:
    """Write `<bag_dir>/metadata.yaml` (the information map under METADATA_KEY) atomically;
    returns its path."""
    path = Path(bag_dir) / METADATA_FILENAME
    write_text_atomically(path, metadata_text(information))
    return path


def read_metadata(bag_dir: Path) -> dict[str, Any] | None:
    """The information map (under METADATA_KEY) of `<bag_dir>/metadata.yaml`, or None if
    absent.

    Raises:
        ValueError: the file exists but is not a rosbag2 metadata document (names the file).
    """
    path = Path(bag_dir) / METADATA_FILENAME
    if not path.is_file():
        return None
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: not valid YAML: {err}") from err
    if not isinstance(document, dict) or not isinstance(document.get(METADATA_KEY), dict):
        raise ValueError(f"{path}: no {METADATA_KEY} map")
    return document[METADATA_KEY]


def _fsync_directory(directory: Path) -> None:
    try:
        descriptor = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)
