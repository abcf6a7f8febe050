"""Which fleet member a name, a frame or a global topic's message belongs to (graph.namespaces).

The messages are the ROS message classes the recorder deserializes, built as each node of the
graph fills them (a node's logger name, its diagnostics' hardware_id, its parameter events,
odometry's transform).
"""

from __future__ import annotations

import pytest

from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.namespaces import (
    GLOBAL_TOPIC_ORIGINS,
    fleet_namespaces,
    frame_parameters,
    frame_prefix,
    has_frame_prefix,
    is_logger_under,
    is_name_under,
    is_namespace_topic,
    is_own_message,
    namespace_remaps,
    normalized_namespace,
    prefixed_frame,
)
from epc_ros.graph.nodes import NODES, SIM_NODES

diagnostic_msgs = pytest.importorskip("diagnostic_msgs.msg")
rcl_interfaces = pytest.importorskip("rcl_interfaces.msg")
geometry_msgs = pytest.importorskip("geometry_msgs.msg")
tf2_msgs = pytest.importorskip("tf2_msgs.msg")


@pytest.mark.parametrize(("given", "expected"), [
    ("chair1", "/chair1"), ("/chair1/", "/chair1"), ("fleet/chair2", "/fleet/chair2"),
    ("", "/"), ("/", "/"), (" chair1 ", "/chair1")])
def test_a_namespace_is_spelled_as_ros_does(given, expected):
    assert normalized_namespace(given) == expected


@pytest.mark.parametrize("bad", ["chair 1", "1chair", "chair-1", "a//b"])
def test_a_namespace_that_is_no_ros_name_is_refused_naming_the_part(bad):
    with pytest.raises(ValueError, match="not a valid ROS namespace"):
        normalized_namespace(bad)


@pytest.mark.parametrize(("name", "namespace", "expected"), [
    ("/chair1/odom", "/chair1", True),
    ("/chair1/controller", "chair1", True),
    ("chair1/joint_states", "/chair1", True),   # hardware_id spelled without the slash
    ("/chair10/odom", "/chair1", False),        # a prefix of the name is not its namespace
    ("/chair1", "/chair1", False),              # the namespace itself names no node
    ("/chair2/odom", "/chair1", False),
    ("/odom", "/chair1", False),
    ("/odom", "/", True), ("/chair2/odom", "/", True),
])
def test_a_name_lies_under_its_namespace_only(name, namespace, expected):
    assert is_name_under(name, namespace) is expected


@pytest.mark.parametrize(("logger", "namespace", "expected"), [
    ("chair1.controller", "/chair1", True),
    ("chair1.controller.path", "/chair1", True),   # a child logger
    ("fleet.chair1.plant", "/fleet/chair1", True),
    ("chair10.controller", "/chair1", False),
    ("controller", "/chair1", False),
    ("chair2.controller", "/chair1", False),
    ("controller", "/", True),
])
def test_a_logger_is_a_node_of_the_namespace_by_its_dotted_name(logger, namespace, expected):
    assert is_logger_under(logger, namespace) is expected


def test_frames_take_the_namespace_as_their_prefix():
    assert frame_prefix("/chair1") == "chair1/" and frame_prefix("/") == ""
    assert prefixed_frame("odom", "/chair1") == "chair1/odom"
    assert prefixed_frame("/base_link", "fleet/chair2") == "fleet/chair2/base_link"
    assert prefixed_frame("odom", "/") == "odom"
    assert has_frame_prefix("chair1/odom", "/chair1")
    assert has_frame_prefix("/chair1/odom", "/chair1")   # tf2 drops a leading slash
    assert not has_frame_prefix("chair10/odom", "/chair1")
    assert not has_frame_prefix("odom", "/chair1")


def test_a_namespace_records_its_own_topics_and_the_global_ones_with_an_origin():
    assert is_namespace_topic("/chair1/epc/state", "/chair1")
    assert all(is_namespace_topic(topic, "/chair1") for topic in GLOBAL_TOPIC_ORIGINS)
    assert not is_namespace_topic("/chair2/epc/state", "/chair1")
    assert not is_namespace_topic(names.CLOCK, "/chair1")   # remapped into the namespace
    assert not is_namespace_topic("/epc/state", "/chair1")
    assert is_namespace_topic("/epc/state", "/")


def _log(name):
    return rcl_interfaces.Log(name=name, msg="recording")


def _status(name, hardware_id):
    return diagnostic_msgs.DiagnosticStatus(name=name, hardware_id=hardware_id)


def _transform(parent, child):
    transform = geometry_msgs.TransformStamped(child_frame_id=child)
    transform.header.frame_id = parent
    return transform


OWN_AND_FOREIGN = [
    (names.ROSOUT, _log("chair1.controller"), _log("chair2.controller")),
    (names.ROSOUT, _log("chair1.recorder"), _log("recorder")),   # an un-namespaced graph's
    (names.PARAMETER_EVENTS, rcl_interfaces.ParameterEvent(node="/chair1/odometry"),
     rcl_interfaces.ParameterEvent(node="/chair2/odometry")),
    (names.DIAGNOSTICS,
     diagnostic_msgs.DiagnosticArray(status=[
         _status("epc_ros/controller", "/chair1/controller")]),
     diagnostic_msgs.DiagnosticArray(status=[
         _status("epc_ros/controller", "/chair2/controller")])),
    (names.DIAGNOSTICS,   # the driver's status names its command topic
     diagnostic_msgs.DiagnosticArray(status=[
         _status("epc_ros/driver", "/chair1/wheel_controller/commands")]),
     diagnostic_msgs.DiagnosticArray(status=[
         _status("epc_ros/driver", "/wheel_controller/commands")])),
    (names.DIAGNOSTICS,   # no hardware_id: the status's name says whose it is
     diagnostic_msgs.DiagnosticArray(status=[_status("chair1/battery", "")]),
     diagnostic_msgs.DiagnosticArray(status=[_status("battery", "")])),
    (names.TF, tf2_msgs.TFMessage(transforms=[_transform("chair1/odom", "chair1/base_link")]),
     tf2_msgs.TFMessage(transforms=[_transform("chair2/odom", "chair2/base_link")])),
    (names.TF_STATIC,
     tf2_msgs.TFMessage(transforms=[_transform("chair1/base_link", "chair1/ft_sensor")]),
     tf2_msgs.TFMessage(transforms=[_transform("base_link", "ft_sensor")])),
]


@pytest.mark.parametrize(("topic", "own", "foreign"), OWN_AND_FOREIGN)
def test_a_global_message_belongs_to_the_namespace_its_origin_names(topic, own, foreign):
    assert is_own_message(topic, own, "/chair1")
    assert not is_own_message(topic, foreign, "/chair1")
    # The root namespace holds every member's.
    assert is_own_message(topic, own, "/") and is_own_message(topic, foreign, "/")


def test_a_message_mixing_members_or_naming_none_is_nobodys():
    mixed_tf = tf2_msgs.TFMessage(transforms=[
        _transform("chair1/odom", "chair1/base_link"),
        _transform("chair2/odom", "chair2/base_link")])
    crossing = tf2_msgs.TFMessage(transforms=[_transform("map", "chair1/odom")])
    mixed_array = diagnostic_msgs.DiagnosticArray(status=[
        _status("epc_ros/plant", "/chair1/plant"), _status("epc_ros/plant", "/chair2/plant")])
    for topic, message in ((names.TF, mixed_tf), (names.TF, crossing),
                           (names.DIAGNOSTICS, mixed_array),
                           (names.TF, tf2_msgs.TFMessage()),
                           (names.DIAGNOSTICS, diagnostic_msgs.DiagnosticArray())):
        assert not is_own_message(topic, message, "/chair1"), message


def test_a_topic_without_an_origin_rule_is_refused():
    with pytest.raises(KeyError, match="no origin rule"):
        is_own_message(names.CLOCK, object(), "/chair1")


def test_a_namespace_gets_its_own_clock():
    assert namespace_remaps("chair1") == ((names.CLOCK, "/chair1/clock"),)
    assert namespace_remaps("/") == ()


def test_every_frame_parameter_of_the_simulated_graph_moves_into_the_namespace():
    frames = {name: frame_parameters(NODES[name], VehicleKind.WHEELCHAIR, "/chair1")
              for name in SIM_NODES}
    assert frames["plant"] == {"odom_frame_id": "chair1/odom",
                               "base_frame_id": "chair1/base_link",
                               "ft_frame_id": "chair1/ft_sensor"}
    assert frames["controller"] == {"node.path_frame_id": "chair1/odom",
                                    "node.base_frame_id": "chair1/base_link"}
    assert frames["odometry"] == {"odom_frame_id": "chair1/odom",
                                  "base_frame_id": "chair1/base_link"}
    assert frames["input"] == {"expected_frame_id": "chair1/ft_sensor",
                               "base_frame_id": "chair1/base_link"}
    assert frames["operator"] == {"base_frame_id": "chair1/base_link"}
    assert frames["recorder"] == {} and frames["driver"] == {}
    assert all(frame_parameters(NODES[name], VehicleKind.WHEELCHAIR, "/") == {}
               for name in SIM_NODES)


def test_a_fleet_is_numbered_from_one_per_vehicle():
    assert fleet_namespaces(VehicleKind.WHEELCHAIR, 2) == ("/chair1", "/chair2")
    assert fleet_namespaces(VehicleKind.SCOOTER, 1) == ("/scooter1",)
    with pytest.raises(ValueError, match="at least 1"):
        fleet_namespaces(VehicleKind.WHEELCHAIR, 0)
