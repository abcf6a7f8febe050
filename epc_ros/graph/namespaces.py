"""Which namespace a topic, a frame or a global topic's message belongs to (fleets; pure).

A fleet runs one graph per vehicle, each under its own namespace (``/chair1``, ``/chair2``),
in one ROS domain. The relative topics move with the namespace; so does ``/clock``, remapped
into it (:func:`namespace_remaps`), so that each plant drives its own vehicle's sim time.
Frames carry the namespace as a prefix (``chair1/odom``, ``chair1/base_link``: the tf
convention that keeps two vehicles' trees apart on the one ``/tf``). The global topics every
node shares (:data:`GLOBAL_TOPIC_ORIGINS`) carry every member's messages side by side; a
member's recorder keeps a message there only if its origin, read from the message itself, is
in the member's namespace (:func:`is_own_message`).

Messages are read by attribute, so rclpy's messages and the bag layer's (rosbags) both do.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from epc_ros.core.parameters import parameter_specs
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NodeSpec

__all__ = [
    "FLEET_STEMS",
    "GLOBAL_TOPIC_ORIGINS",
    "fleet_namespaces",
    "frame_parameters",
    "frame_prefix",
    "has_frame_prefix",
    "is_logger_under",
    "is_name_under",
    "is_namespace_topic",
    "is_own_message",
    "namespace_remaps",
    "normalized_namespace",
    "prefixed_frame",
]

GLOBAL_TOPIC_ORIGINS: Mapping[str, str] = {
    names.ROSOUT: "the log's `name`: the logger of a node in the namespace "
                  "(`chair1.controller`)",
    names.DIAGNOSTICS: "every status's `hardware_id` (its `name` when that is empty): a name "
                       "in the namespace (`/chair1/controller`, `/chair1/joint_states`)",
    names.PARAMETER_EVENTS: "the event's `node`: a node in the namespace "
                            "(`/chair1/controller`)",
    names.TF: "every transform's `header.frame_id` and `child_frame_id`: frames with the "
              "namespace's prefix (`chair1/odom`)",
    names.TF_STATIC: "as /tf",
}
"""The global topics a namespace's recorder records, each filtered by the origin its messages
name (topic -> how the origin is read). Any other topic outside the namespace is another
member's, or nobody's: a global topic whose messages name no origin cannot be split."""

FLEET_STEMS: Mapping[VehicleKind, str] = {VehicleKind.WHEELCHAIR: "chair",
                                          VehicleKind.SCOOTER: "scooter"}
"""The namespace stem of a fleet's members by vehicle: ``chair1``, ``chair2``, ..."""

_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def normalized_namespace(namespace: str) -> str:
    """``namespace`` as ROS spells it: absolute, no trailing slash, ``/`` for none.

    Raises:
        ValueError: a token that is not a ROS name token (letters, digits, ``_``; not
            starting with a digit).
    """
    tokens = [token for token in namespace.strip().strip("/").split("/")]
    if tokens == [""]:
        return "/"
    bad = [token for token in tokens if not _TOKEN.match(token)]
    if bad:
        raise ValueError(f"namespace {namespace!r} is not a valid ROS namespace "
                         f"(bad part {bad[0]!r})")
    return "/" + "/".join(tokens)


def is_name_under(name: str, namespace: str) -> bool:
    """Whether the ROS name ``name`` (a topic, a node's full name; a leading ``/`` is assumed)
    lies in ``namespace`` (every name lies in ``/``)."""
    namespace = normalized_namespace(namespace)
    absolute = "/" + name.lstrip("/")
    return namespace == "/" or absolute.startswith(namespace + "/")


def is_logger_under(logger_name: str, namespace: str) -> bool:
    """Whether a logger (rosout's ``name``) is one of a node's in ``namespace``: a node's
    logger is its namespace and name joined by dots (``/chair1`` + ``controller`` ->
    ``chair1.controller``), its child loggers add more."""
    namespace = normalized_namespace(namespace)
    return namespace == "/" or logger_name.startswith(namespace[1:].replace("/", ".") + ".")


def frame_prefix(namespace: str) -> str:
    """The frame prefix of ``namespace``: ``/chair1`` -> ``chair1/`` (``/``: none)."""
    namespace = normalized_namespace(namespace)
    return "" if namespace == "/" else namespace[1:] + "/"


def prefixed_frame(frame_id: str, namespace: str) -> str:
    """``frame_id`` in ``namespace``'s vehicle: ``odom`` -> ``chair1/odom``."""
    return frame_prefix(namespace) + frame_id.lstrip("/")


def has_frame_prefix(frame_id: str, namespace: str) -> bool:
    """Whether ``frame_id`` is one of ``namespace``'s frames (tf2 ignores a leading ``/``)."""
    return frame_id.lstrip("/").startswith(frame_prefix(namespace))


def is_namespace_topic(topic: str, namespace: str) -> bool:
    """Whether a namespace's own graph uses ``topic`` (absolute): one in the namespace, or a
    global one whose messages name their origin (:data:`GLOBAL_TOPIC_ORIGINS`)."""
    return is_name_under(topic, namespace) or topic in GLOBAL_TOPIC_ORIGINS


def is_own_message(topic: str, message: Any, namespace: str) -> bool:
    """Whether a message on the global ``topic`` comes from ``namespace``'s nodes or frames
    (see :data:`GLOBAL_TOPIC_ORIGINS`). A message naming several origins (an aggregated
    diagnostic array, a TFMessage of several transforms) is own only if every one is;
    one naming none is nobody's.

    Raises:
        KeyError: ``topic`` has no origin rule.
    """
    if topic == names.ROSOUT:
        return is_logger_under(message.name, namespace)
    if topic == names.PARAMETER_EVENTS:
        return is_name_under(message.node, namespace)
    if topic == names.DIAGNOSTICS:
        origins = [status.hardware_id or status.name for status in message.status]
        return bool(origins) and all(is_name_under(origin, namespace) for origin in origins)
    if topic in (names.TF, names.TF_STATIC):
        frames = [frame for transform in message.transforms
                  for frame in (transform.header.frame_id, transform.child_frame_id)]
        return bool(frames) and all(has_frame_prefix(frame, namespace) for frame in frames)
    raise KeyError(f"{topic}: no origin rule (known: {', '.join(GLOBAL_TOPIC_ORIGINS)})")


def namespace_remaps(namespace: str) -> tuple[tuple[str, str], ...]:
    """The remaps that give a namespaced graph its own clock: ``/clock`` -> ``/chair1/clock``
    for every node of the namespace (the plant publishes it, the sim-time nodes read it).
    None for ``/``."""
    namespace = normalized_namespace(namespace)
    if namespace == "/":
        return ()
    return ((names.CLOCK, names.resolved(names.CLOCK.lstrip("/"), namespace)),)


def frame_parameters(spec: NodeSpec, vehicle: VehicleKind, namespace: str) -> dict[str, str]:
    """Every frame parameter of a node (a field named ``*frame_id`` with a default frame) set
    to that frame in ``namespace``'s vehicle: ``{"odom_frame_id": "chair1/odom", ...}``
    (empty for ``/``)."""
    if normalized_namespace(namespace) == "/":
        return {}
    return {slot.ros_name(field.name): prefixed_frame(field.default, namespace)
            for slot in spec.slots(vehicle) for field in parameter_specs(slot.schema)
            if field.name.endswith("frame_id") and isinstance(field.default, str)
            and field.default}


def fleet_namespaces(vehicle: VehicleKind, count: int) -> tuple[str, ...]:
    """The namespaces of a fleet of ``count`` vehicles: ``/chair1`` .. ``/chair<count>``.

    Raises:
        ValueError: ``count`` below 1.
    """
    if count < 1:
        raise ValueError(f"a fleet has at least 1 member, got {count!r}")
    return tuple(f"/{FLEET_STEMS[vehicle]}{index}" for index in range(1, count + 1))
