"""Each node's real endpoints, per vehicle and variant, are its spec's (epc_ros.graph.nodes).

Every node is started in-process, in a namespace of its own, and looked at through the ROS
graph (by-node names and types, per-topic endpoint info for reliability and durability) and
through its own publisher and subscription objects (history depth, which discovery does not
carry). Expected QoS comes from a table here, not from ros_io, so a wrong role mapping fails.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import itertools
import time
from pathlib import Path

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES, SIM_NODES, Endpoints, NodeSpec, QosRole, default_values

ROOT = Path(__file__).resolve().parents[2]
WHEELCHAIR_SCENARIO = str(ROOT / "config" / "scenarios" / "default.yaml")
SCOOTER_SCENARIO = str(ROOT / "config" / "scenarios" / "scooter_line_obstacle.yaml")
W, S = VehicleKind.WHEELCHAIR, VehicleKind.SCOOTER

ROLE_QOS = {
    QosRole.STREAM: (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 500),
    QosRole.COMMAND: (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 500),
    QosRole.NEWEST_ONLY: (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, 1),
    QosRole.LATCHED: (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1),
    QosRole.SENSOR: (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, 500),
    QosRole.LOCKSTEP_CHAIN: (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 500),
}
TWINNED_QOS = {
    QosRole.ANY_DURABILITY: ((ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1),
                             (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 10)),
}
"""Roles that subscribe twice, once per durability."""
"""(reliability, durability, depth) each role must have: STYLE's "QoS by role"."""

RCLPY_PUBLICATIONS = {names.ROSOUT, names.PARAMETER_EVENTS}
RCLPY_SUBSCRIPTIONS = {names.PARAMETER_EVENTS}

CASES = [
    ("controller", W, {"vehicle": "wheelchair", "node.lockstep": True}),
    ("controller", W, {"vehicle": "wheelchair", "node.lockstep": False,
                       "node.publish_stamped_twist": False}),
    ("controller", S, {"vehicle": "scooter", "node.lockstep": True}),
    ("controller", S, {"vehicle": "scooter", "node.lockstep": False}),
    ("driver", W, {"vehicle": "wheelchair"}),
    ("driver", W, {"vehicle": "wheelchair", "lockstep": True, "use_stamped_twist": False}),
    ("driver", S, {"vehicle": "scooter", "lockstep": True}),
    ("input", W, {"vehicle": "wheelchair"}),
    ("input", S, {"vehicle": "scooter", "lockstep": True}),
    ("odometry", W, {"vehicle": "wheelchair", "lockstep": True}),
    ("odometry", S, {"vehicle": "scooter"}),
    ("operator", W, {"scenario_file": WHEELCHAIR_SCENARIO}),
    ("operator", S, {"scenario_file": SCOOTER_SCENARIO, "lockstep": True}),
    ("plant", W, {"scenario_file": WHEELCHAIR_SCENARIO}),
    ("plant", S, {"scenario_file": SCOOTER_SCENARIO, "lockstep": False}),
    ("recorder", W, {"output_dir": "{tmp}/bag"}),
    ("replay", W, {}),
    ("fault_injector", W, {}),
    ("studio", W, {"vehicle": "wheelchair", "port": 0}),
    ("studio", S, {"vehicle": "scooter", "port": 0}),
    ("fault_injector", W, {"topics": "joy,odom,joint_states"}),
]

_NAMESPACES = itertools.count()


def _case_id(case) -> str:
    name, vehicle, overrides = case
    shown = (f"{k}={v}" for k, v in overrides.items()
             if k not in ("vehicle", "scenario_file", "output_dir"))
    return "-".join([name, vehicle.value, *shown])


def expected_values(spec: NodeSpec, vehicle: VehicleKind, overrides: dict) -> dict:
    """The spec's values by slot key with ``overrides`` (ROS names) applied."""
    values = default_values(spec, vehicle)
    for ros_name, value in overrides.items():
        prefix, _, field = ros_name.rpartition(".")
        slot = next(slot for slot in spec.slots(vehicle) if slot.prefix == prefix
                    and field in {f.name for f in dataclasses.fields(slot.schema)})
        current = values[slot.name]
        if isinstance(getattr(current, field), enum.Enum):
            value = type(getattr(current, field))(value)
        values[slot.name] = dataclasses.replace(current, **{field: value})
    return values


def start_node(rclpy_context, name: str, namespace: str, overrides: dict):
    """The node ``name`` built in ``rclpy_context`` under ``namespace`` with ``overrides``."""
    module = importlib.import_module(f"epc_ros.nodes.{name}")
    node_class = getattr(module, "".join(part.title() for part in name.split("_")) + "Node")
    return node_class(context=rclpy_context, namespace=namespace, parameter_overrides=[
        Parameter(key, value=value) for key, value in overrides.items()])


def graph_endpoints(node, namespace: str, expected: Endpoints, timeout_s: float = 10.0):
    """({topic: types} published, {topic: types} subscribed) by ``node``, once every expected
    one has appeared (or the timeout passed), spinning the node meanwhile."""
    wanted_publications = {names.resolved(e.topic, namespace) for e in expected.publications}
    wanted_subscriptions = {names.resolved(e.topic, namespace) for e in expected.subscriptions}
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            publications = dict(node.get_publisher_names_and_types_by_node(
                node.get_name(), namespace))
            subscriptions = dict(node.get_subscriber_names_and_types_by_node(
                node.get_name(), namespace))
            if ((wanted_publications <= set(publications)
                 and wanted_subscriptions <= set(subscriptions))
                    or time.monotonic() > deadline):
                break
            executor.spin_once(timeout_sec=0.05)
        executor.spin_once(timeout_sec=0.2)  # anything created with them has appeared too
        publications = dict(node.get_publisher_names_and_types_by_node(
            node.get_name(), namespace))
        subscriptions = dict(node.get_subscriber_names_and_types_by_node(
            node.get_name(), namespace))
        return publications, subscriptions
    finally:
        executor.remove_node(node)
        executor.shutdown()


def _offered(node, topic: str, namespace: str, *, publisher: bool):
    infos = (node.get_publishers_info_by_topic(topic) if publisher
             else node.get_subscriptions_info_by_topic(topic))
    return [info.qos_profile for info in infos
            if info.node_name == node.get_name() and info.node_namespace == namespace]


@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_a_nodes_real_endpoints_are_its_spec(rclpy_context, tmp_path, case):
    name, vehicle, overrides = case
    overrides = {k: (v.format(tmp=tmp_path) if isinstance(v, str) else v)
                 for k, v in overrides.items()}
    spec = NODES[name]
    expected = spec.endpoints_for(vehicle, expected_values(spec, vehicle, overrides))
    namespace = f"/endpoints_{next(_NAMESPACES)}"
    node = start_node(rclpy_context, name, namespace, overrides)
    try:
        publications, subscriptions = graph_endpoints(node, namespace, expected)
        objects = {
            True: {(p.topic_name, _msgtype(p.msg_type)):
                   p.qos_profile for p in node.publishers},
            False: {},
        }
        for subscription in node.subscriptions:
            objects[False].setdefault((subscription.topic_name,
                                       _msgtype(subscription.msg_type)), []).append(
                subscription.qos_profile)
        for is_publication, endpoints, found in ((True, expected.publications, publications),
                                                 (False, expected.subscriptions, subscriptions)):
            kind = "publication" if is_publication else "subscription"
            for endpoint in endpoints:
                topic = names.resolved(endpoint.topic, namespace)
                assert topic in found, f"{name}: no {kind} {topic} ({sorted(found)})"
                assert found[topic] == [endpoint.msgtype], (name, topic, found[topic])
                role = expected.role(endpoint)
                wanted = TWINNED_QOS.get(role, (ROLE_QOS.get(role),))
                offers = _offered(node, topic, namespace, publisher=is_publication)
                assert sorted((o.reliability, o.durability) for o in offers) == sorted(
                    (r, d) for r, d, _ in wanted), (name, kind, topic, role, offers)
                profiles = objects[is_publication][(topic, endpoint.msgtype)]
                profiles = profiles if isinstance(profiles, list) else [profiles]
                assert sorted((p.durability, p.depth) for p in profiles) == sorted(
                    (d, depth) for _, d, depth in wanted), (name, kind, topic, profiles)
            dynamic = (expected.dynamic_publications if is_publication
                       else expected.dynamic_subscriptions)
            if not dynamic:
                own = RCLPY_PUBLICATIONS if is_publication else RCLPY_SUBSCRIPTIONS
                specified = {names.resolved(e.topic, namespace) for e in endpoints}
                unspecified = set(found) - specified - own
                assert not unspecified, f"{name}: {kind}s not in its spec: {sorted(unspecified)}"
    finally:
        node.destroy_node()


def _msgtype(message_class) -> str:
    """'pkg/msg/Type' of a message class."""
    package = message_class.__module__.split(".")[0]
    return f"{package}/msg/{message_class.__name__}"


def test_every_node_and_every_vehicle_has_a_case():
    covered = {(name, vehicle) for name, vehicle, _ in CASES}
    vehicles_of = {name: ((W,) if spec.is_vehicle_independent()
                          and spec.endpoints_for(W) == spec.endpoints_for(S)
                          else tuple(VehicleKind))
                   for name, spec in NODES.items()}
    assert covered == {(name, v) for name, vs in vehicles_of.items() for v in vs}


def test_both_lockstep_variants_of_every_chain_node_are_covered():
    for name in SIM_NODES:
        spec = NODES[name]
        if not any(e.on_chain for v in VehicleKind for e in (
                *spec.endpoints_for(v).publications, *spec.endpoints_for(v).subscriptions)):
            continue
        lockstep = {expected_values(spec, vehicle, overrides).get(
            "node", expected_values(spec, vehicle, overrides)[""]).lockstep
            for case_name, vehicle, overrides in CASES if case_name == name}
        assert lockstep == {True, False}, name
