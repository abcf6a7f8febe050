"""A node's publishers and subscriptions created from its spec (epc_ros.graph.nodes.Endpoints)."""

from __future__ import annotations

import collections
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
    REQUEST_VOLATILE,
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
    QosRole.ANY_DURABILITY: LATCHED,  # and its volatile twin, REQUEST_VOLATILE
}
"""The QoS profile of each graph role."""


def qos_profile(role: QosRole) -> QoSProfile:
    """The profile of QoS ``role``."""
    return PROFILES[role]


VOLATILE_TWIN_SUFFIX = " (volatile)"
"""The key of an ANY_DURABILITY subscription's volatile twin in CreatedEndpoints."""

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
    subscriptions = {}
    for endpoint in endpoints.subscriptions:
        callback = callbacks[endpoint.topic]
        if endpoints.role(endpoint) is QosRole.ANY_DURABILITY:
            latched, volatile = _once_per_sample(callback)
            subscriptions[endpoint.topic] = node.create_subscription(
                message_class(endpoint.msgtype), endpoint.topic, latched,
                qos_profile(endpoints.role(endpoint)))
            subscriptions[endpoint.topic + VOLATILE_TWIN_SUFFIX] = node.create_subscription(
                message_class(endpoint.msgtype), endpoint.topic, volatile, REQUEST_VOLATILE)
            continue
        subscriptions[endpoint.topic] = node.create_subscription(
            message_class(endpoint.msgtype), endpoint.topic, callback,
            qos_profile(endpoints.role(endpoint)))
    return CreatedEndpoints(publishers, subscriptions)


def _once_per_sample(callback: Callable[[Any], None]
                     ) -> tuple[Callable[[Any], None], Callable[[Any], None]]:
    """Two callbacks, for the two subscriptions of one topic, that call ``callback`` once per
    published sample: a latched writer matches both readers and delivers each sample to both.
    A message is taken unless it equals one the other reader took and this one has not seen
    yet (then it is that sample's second copy). (By content: this rclpy's EventsExecutor
    cannot call a callback that takes the message info, whose sequence number would say it.)
    """
    pending: tuple[collections.deque, collections.deque] = (
        collections.deque(maxlen=16), collections.deque(maxlen=16))

    def reader(mine: int) -> Callable[[Any], None]:
        def deliver(message) -> None:
            others = pending[1 - mine]
            for index, seen in enumerate(others):
                if seen == message:
                    del others[index]
                    return
            pending[mine].append(message)
            callback(message)
        return deliver

    return reader(0), reader(1)


def create_publisher(node: Node, endpoint: Endpoint, *, lockstep: bool = False) -> Publisher:
    """One publisher of ``node`` as ``endpoint`` specifies it."""
    return node.create_publisher(message_class(endpoint.msgtype), endpoint.topic,
                                 qos_profile(endpoint.role_in(lockstep=lockstep)))


def _publisher(node: Node, endpoints: Endpoints, endpoint: Endpoint) -> Publisher:
    return create_publisher(node, endpoint, lockstep=endpoints.lockstep)
