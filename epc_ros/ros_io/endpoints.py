"""A node's publishers and subscriptions created from its spec (epc_ros.graph.nodes.Endpoints)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription

from epc_ros.graph.nodes import DIAGNOSTICS_ENDPOINT, Endpoint, Endpoints, QosRole
from epc_ros.ros_io.qos import (
    COMMAND,
    LATCHED,
    LOCKSTEP_CHAIN,
    NEWEST_ONLY,
    SENSOR_SUBSCRIPTION,
    STREAM,
)

__all__ = ["CreatedEndpoints", "PROFILES", "create_endpoints", "create_publisher", "message_class",
           "qos_profile"]

PROFILES: Mapping[QosRole, QoSProfile] = {
    QosRole.STREAM: STREAM,
    QosRole.COMMAND: COMMAND,
    QosRole.LATCHED: LATCHED,
    QosRole.SENSOR: SENSOR_SUBSCRIPTION,
    QosRole.NEWEST_ONLY: NEWEST_ONLY,
    QosRole.LOCKSTEP_CHAIN: LOCKSTEP_CHAIN,
}
"""The QoS profile of each graph role."""


def qos_profile(role: QosRole) -> QoSProfile:
    """The profile of QoS ``role``."""
    return PROFILES[role]


SERVICE_EVENT_SUFFIX = "_Event"
"""rosbag2 (Jazzy) records a service's introspection events on ``<service>/_service_event`` as
type ``pkg/srv/<Service>_Event``, the message class ``pkg.srv.<Service>.Event``."""


def message_class(msgtype: str) -> type:
    """The Python class of 'pkg/msg/Type', or of a service event type 'pkg/srv/Name_Event'
    (rosidl_runtime_py is not in the pip wheels).

    Raises:
        ImportError: not a message or service event type name, the package is not installed
            for Python, or it has no such type.
    """
    package, separator, name = msgtype.partition("/msg/")
    if separator:
        module, attribute, kind = f"{package}.msg", (name,), "message type"
    else:
        package, separator, name = msgtype.partition("/srv/")
        if not separator or not name.endswith(SERVICE_EVENT_SUFFIX):
            raise ImportError(f"{msgtype!r} is neither a message type (pkg/msg/Type) nor a "
                              "service event type (pkg/srv/Service_Event)")
        module, kind = f"{package}.srv", "service event type"
        attribute = (name[: -len(SERVICE_EVENT_SUFFIX)], "Event")
    try:
        found = importlib.import_module(module)
        for part in attribute:
            found = getattr(found, part)
        return found
    except (ImportError, AttributeError) as err:
        raise ImportError(f"{kind} {msgtype} is not installed for Python ({err})") from err


class CreatedEndpoints(NamedTuple):
    """What create_endpoints made, by the spec's topic name."""

    publishers: dict[str, Publisher]
    subscriptions: dict[str, Subscription]


def create_endpoints(node: Node, endpoints: Endpoints,
                     callbacks: Mapping[str, Callable[[Any], None]]) -> CreatedEndpoints:
    """Create every publication and subscription of ``endpoints`` on ``node``.

    The /diagnostics publisher is the node's DiagnosticsPublisher's (it creates it from
    ``DIAGNOSTICS_ENDPOINT``), so it is not created here.

    Args:
        node: the node they belong to.
        endpoints: its spec's endpoints (``NodeSpec.endpoints_for``).
        callbacks: the callback of each subscription, by its topic name.

    Raises:
        ValueError: a subscription has no callback, or a callback no subscription.
    """
    topics = {endpoint.topic for endpoint in endpoints.subscriptions}
    if topics != set(callbacks):
        raise ValueError(f"{node.get_name()}: callbacks for {sorted(callbacks)} but the spec "
                         f"subscribes {sorted(topics)}")
    publishers = {endpoint.topic: _publisher(node, endpoints, endpoint)
                  for endpoint in endpoints.publications if endpoint != DIAGNOSTICS_ENDPOINT}
    subscriptions = {
        endpoint.topic: node.create_subscription(
            message_class(endpoint.msgtype), endpoint.topic, callbacks[endpoint.topic],
            qos_profile(endpoints.role(endpoint)))
        for endpoint in endpoints.subscriptions}
    return CreatedEndpoints(publishers, subscriptions)


def create_publisher(node: Node, endpoint: Endpoint, *, lockstep: bool = False) -> Publisher:
    """One publisher of ``node`` as ``endpoint`` specifies it."""
    return node.create_publisher(message_class(endpoint.msgtype), endpoint.topic,
                                 qos_profile(endpoint.role_in(lockstep=lockstep)))


def _publisher(node: Node, endpoints: Endpoints, endpoint: Endpoint) -> Publisher:
    return create_publisher(node, endpoint, lockstep=endpoints.lockstep)
