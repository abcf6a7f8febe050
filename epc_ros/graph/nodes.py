"""Every node of the graph as data: name, executable, parameter schemas and endpoints per vehicle.

One :class:`NodeSpec` per node in :data:`NODES`. The nodes declare their parameters from
it (``epc_ros.ros_io.parameters.declare_node_parameters``) and create their publishers and
subscriptions from it (``epc_ros.ros_io.endpoints.create_endpoints``); README's parameter and
topic tables are generated from it (``epc-ros docs``), the simulation tool checks scenario
overrides against it and starts :data:`SIM_NODES`. An endpoint is a topic of
``epc_ros.graph.names``, a message type spelled ``pkg/msg/Type`` (the graph imports no
message package) and a :class:`QosRole` that ``epc_ros.ros_io.qos`` maps to a profile.
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from epc_ros.core.parameters import parameter_specs
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names

__all__ = [
    "QosRole",
    "Endpoint",
    "Endpoints",
    "EndpointsRule",
    "SchemaSlot",
    "NodeSpec",
    "NODES",
    "SIM_NODES",
    "SIM_START_LAST",
    "STUDIO_NODES",
    "DIAGNOSTICS_ENDPOINT",
    "RELAYED_TYPES",
    "relay_endpoints",
    "default_values",
    "NODE_RCLPY_PARAMETERS",
    "is_rclpy_parameter",
    "node_spec",
    "closest_name",
    "params_file_key",
    "node_block",
    "flat_parameters",
]

NODE_RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")
"""Parameters every rclpy node declares itself (plus ``qos_overrides.*``): never unknown."""


def is_rclpy_parameter(name: str) -> bool:
    """Whether rclpy, not the node's schemas, owns the parameter ``name``."""
    return name in NODE_RCLPY_PARAMETERS or name.startswith("qos_overrides.")


class QosRole(enum.Enum):
    """What an endpoint's QoS is for; ``epc_ros.ros_io.qos`` holds the profile of each."""

    STREAM = "stream"
    """Sensor data, state and diagnostics inside the graph: reliable, volatile, deep."""
    COMMAND = "command"
    """Motion and mode commands: reliable, volatile, deep."""
    LATCHED = "latched"
    """The guiding path and the scenario's obstacles: reliable, transient local."""
    SENSOR = "sensor"
    """Subscribing to device data: best effort, so it matches any driver's publisher."""
    NEWEST_ONLY = "newest_only"
    """Subscribing where only the newest sample is used (the realtime controller's inputs,
    the odometry's absolute encoder angles, the simulated person's view of the vehicle)."""
    LOCKSTEP_CHAIN = "lockstep_chain"
    """Simulated lockstep's step chain, on both ends: reliable, transient local, deep."""
    ANY_DURABILITY = "any_durability"
    """Subscribing to requests latched and volatile publishers both send (a planner's
    nav_msgs/Path, ``ros2 topic pub``'s default): two subscriptions, transient local and
    volatile, one callback; the node drops the copy a latched publisher sends to both."""


@dataclasses.dataclass(frozen=True, slots=True)
class Endpoint:
    """One publication or subscription of a node.

    topic: its name (relative unless global, see ``epc_ros.graph.names``). msgtype:
    ``pkg/msg/Type``. role: its QoS role outside lockstep. on_chain: it is on simulated
    lockstep's step chain, so in lockstep its role is ``LOCKSTEP_CHAIN`` instead.
    """

    topic: str
    msgtype: str
    role: QosRole
    on_chain: bool = False

    def role_in(self, *, lockstep: bool) -> QosRole:
        """The QoS role the endpoint has when the node runs in lockstep or not."""
        return QosRole.LOCKSTEP_CHAIN if lockstep and self.on_chain else self.role


@dataclasses.dataclass(frozen=True, slots=True)
class Endpoints:
    """A node's publications and subscriptions for one vehicle and one set of parameters.

    lockstep: the node runs in simulated lockstep (its ``on_chain`` endpoints take that QoS).
    dynamic_publications / dynamic_subscriptions: beyond these, the node adds endpoints it
    decides at run time (the recorder subscribes every discovered topic, replay publishes a
    bag's), so in that direction only the listed ones are its contract.
    """

    publications: tuple[Endpoint, ...]
    subscriptions: tuple[Endpoint, ...]
    lockstep: bool = False
    dynamic_publications: bool = False
    dynamic_subscriptions: bool = False

    def role(self, endpoint: Endpoint) -> QosRole:
        """The QoS role of one of these endpoints."""
        return endpoint.role_in(lockstep=self.lockstep)


EndpointsRule = Callable[[VehicleKind, Mapping[str, Any]], Endpoints]
"""A node's endpoints as a function of its vehicle and validated parameter values by slot key
(what ``declare_node_parameters`` returns; :func:`default_values` gives the defaults)."""

# Message types, spelled once (the graph imports no message package).
_BOOL = "std_msgs/msg/Bool"
_CLOCK = "rosgraph_msgs/msg/Clock"
_DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
_ELASTIC_STATE = "epc_ros_msgs/msg/ElasticState"
_FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
_JOINT_STATE = "sensor_msgs/msg/JointState"
_JOY = "sensor_msgs/msg/Joy"
_MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
_JOY_FEEDBACK_ARRAY = "sensor_msgs/msg/JoyFeedbackArray"
_ODOMETRY = "nav_msgs/msg/Odometry"
_PATH = "nav_msgs/msg/Path"
_POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
_STEERING_COMMAND = "epc_ros_msgs/msg/SteeringCommand"
_STRING = "std_msgs/msg/String"
_TF_MESSAGE = "tf2_msgs/msg/TFMessage"
_TWIST = "geometry_msgs/msg/Twist"
_TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
_USER_INTENT = "epc_ros_msgs/msg/UserIntent"
_WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"

DIAGNOSTICS_ENDPOINT = Endpoint(names.DIAGNOSTICS, _DIAGNOSTIC_ARRAY, QosRole.STREAM)
"""Every node publishes its health here (``epc_ros.ros_io.diagnostics``)."""

RELAYED_TYPES: Mapping[str, str] = {
    names.JOY: _JOY, names.FT_WRENCH: _WRENCH_STAMPED, names.HANDLE_WRENCH: _WRENCH_STAMPED,
    names.ODOM: _ODOMETRY, names.JOINT_STATES: _JOINT_STATE}
"""The topics the fault injector can relay, and their message types."""


def _twist_type(is_stamped: bool) -> str:
    return _TWIST_STAMPED if is_stamped else _TWIST


def _controller_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    node = values["node"]
    steering: tuple[Endpoint, ...]
    if vehicle is VehicleKind.SCOOTER:
        command = Endpoint(names.STEERING_COMMAND, _STEERING_COMMAND, QosRole.COMMAND,
                           on_chain=True)
        steering = (Endpoint(names.JOINT_STATES, _JOINT_STATE, QosRole.NEWEST_ONLY,
                             on_chain=True),)
    else:
        command = Endpoint(names.CMD_VEL, _twist_type(node.publish_stamped_twist),
                           QosRole.COMMAND, on_chain=True)
        steering = ()
    # Reliable, as joy_linux_node subscribes; only when enabled (read-only, so it stays so).
    feedback = ((Endpoint(names.JOY_FEEDBACK, _JOY_FEEDBACK_ARRAY, QosRole.COMMAND),)
                if values["feedback"].enabled else ())
    return Endpoints(
        publications=(
            command,
            Endpoint(names.ELASTIC_STATE, _ELASTIC_STATE, QosRole.STREAM),
            Endpoint(names.GUIDE_PATH, _PATH, QosRole.LATCHED),
            Endpoint(names.PATH_DEFINITION, _STRING, QosRole.LATCHED),
            Endpoint(names.MARKERS, _MARKER_ARRAY, QosRole.STREAM),
            *feedback,
            DIAGNOSTICS_ENDPOINT),
        subscriptions=(
            # Lockstep needs every step's sample; a realtime tick uses only the newest.
            Endpoint(names.ODOM, _ODOMETRY, QosRole.NEWEST_ONLY, on_chain=True),
            Endpoint(names.USER_INTENT, _USER_INTENT, QosRole.NEWEST_ONLY, on_chain=True),
            *steering,
            Endpoint(names.PATH_REQUEST, _STRING, QosRole.ANY_DURABILITY),
            Endpoint(names.PLANNED_PATH, _PATH, QosRole.ANY_DURABILITY),
            Endpoint(names.LOCK, _BOOL, QosRole.COMMAND),
            Endpoint(names.MANUAL, _BOOL, QosRole.COMMAND)),
        lockstep=node.lockstep)


def _driver_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    params = values[""]
    if vehicle is VehicleKind.SCOOTER:
        command = Endpoint(names.STEERING_COMMANDS, _FLOAT64_ARRAY, QosRole.COMMAND,
                           on_chain=True)
        inputs: tuple[Endpoint, ...] = (
            Endpoint(names.STEERING_COMMAND, _STEERING_COMMAND, QosRole.COMMAND, on_chain=True),
            Endpoint(names.JOINT_STATES, _JOINT_STATE, QosRole.STREAM, on_chain=True))
    else:
        command = Endpoint(names.WHEEL_COMMANDS, _FLOAT64_ARRAY, QosRole.COMMAND, on_chain=True)
        inputs = (Endpoint(names.CMD_VEL, _twist_type(params.use_stamped_twist),
                           QosRole.COMMAND, on_chain=True),)
    return Endpoints((command, DIAGNOSTICS_ENDPOINT), inputs, lockstep=params.lockstep)


def _input_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    device = (Endpoint(names.FT_WRENCH, _WRENCH_STAMPED, QosRole.SENSOR, on_chain=True)
              if vehicle is VehicleKind.SCOOTER
              else Endpoint(names.JOY, _JOY, QosRole.SENSOR, on_chain=True))
    return Endpoints(
        (Endpoint(names.USER_INTENT, _USER_INTENT, QosRole.STREAM, on_chain=True),
         DIAGNOSTICS_ENDPOINT),
        (device,), lockstep=values[""].lockstep)


def _odometry_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    return Endpoints(
        (Endpoint(names.ODOM, _ODOMETRY, QosRole.STREAM, on_chain=True),
         Endpoint(names.TF, _TF_MESSAGE, QosRole.STREAM),
         DIAGNOSTICS_ENDPOINT),
        # Realtime: the newest sample only. The encoders' angles are absolute, so a sample
        # skipped after a stall loses no distance (the next one spans both intervals), where a
        # queue of them kept a starved node working seconds behind the vehicle.
        (Endpoint(names.JOINT_STATES, _JOINT_STATE, QosRole.NEWEST_ONLY, on_chain=True),),
        lockstep=values[""].lockstep)


def _operator_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    hand = (Endpoint(names.HANDLE_WRENCH, _WRENCH_STAMPED, QosRole.STREAM, on_chain=True)
            if vehicle is VehicleKind.SCOOTER
            else Endpoint(names.JOY, _JOY, QosRole.STREAM, on_chain=True))
    # Realtime: the person reacts to where the vehicle is now; a queue of poses behind a stall
    # would have them answer each old one, and every answer is stamped as old (intent stale).
    return Endpoints(
        (hand, DIAGNOSTICS_ENDPOINT),
        (Endpoint(names.GROUND_TRUTH, _ODOMETRY, QosRole.NEWEST_ONLY, on_chain=True),),
        lockstep=values[""].lockstep)


def _plant_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    if vehicle is VehicleKind.SCOOTER:
        sensors: tuple[Endpoint, ...] = (
            Endpoint(names.FT_WRENCH, _WRENCH_STAMPED, QosRole.STREAM, on_chain=True),)
        inputs: tuple[Endpoint, ...] = (
            Endpoint(names.STEERING_COMMANDS, _FLOAT64_ARRAY, QosRole.COMMAND, on_chain=True),
            Endpoint(names.HANDLE_WRENCH, _WRENCH_STAMPED, QosRole.STREAM, on_chain=True))
    else:
        sensors = ()
        inputs = (Endpoint(names.WHEEL_COMMANDS, _FLOAT64_ARRAY, QosRole.COMMAND,
                           on_chain=True),)
    if values[""].open_ended:
        inputs = (*inputs, Endpoint(names.RESET_POSE, _POSE_STAMPED, QosRole.COMMAND))
    # Run-time obstacles: not on the step chain (they change no motion, only the world the
    # clearance is measured against), so a lockstep run need not wait for a publisher.
    inputs = (*inputs, Endpoint(names.OBSTACLE_REQUEST, _STRING, QosRole.COMMAND))
    return Endpoints(
        (Endpoint(names.CLOCK, _CLOCK, QosRole.STREAM),
         Endpoint(names.GROUND_TRUTH, _ODOMETRY, QosRole.STREAM, on_chain=True),
         Endpoint(names.JOINT_STATES, _JOINT_STATE, QosRole.STREAM, on_chain=True),
         Endpoint(names.OBSTACLES, _MARKER_ARRAY, QosRole.LATCHED),
         *sensors, DIAGNOSTICS_ENDPOINT),
        inputs, lockstep=values[""].lockstep)


def _studio_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    # The page is the person: the device input the operator node would publish, plus the
    # Start/Abort (lock) and Reset controls; it watches what the page draws.
    hand = (Endpoint(names.HANDLE_WRENCH, _WRENCH_STAMPED, QosRole.STREAM)
            if vehicle is VehicleKind.SCOOTER else Endpoint(names.JOY, _JOY, QosRole.STREAM))
    # A run's bag holds the Scooter's command (a comparison's command row).
    steering = ((Endpoint(names.STEERING_COMMAND, _STEERING_COMMAND, QosRole.COMMAND),)
                if vehicle is VehicleKind.SCOOTER else ())
    # The set-up: obstacles added and removed, a path chosen (the controller takes it as any
    # path request).
    return Endpoints(
        (hand, Endpoint(names.LOCK, _BOOL, QosRole.COMMAND),
         Endpoint(names.RESET_POSE, _POSE_STAMPED, QosRole.COMMAND),
         Endpoint(names.OBSTACLE_REQUEST, _STRING, QosRole.COMMAND),
         Endpoint(names.PATH_REQUEST, _STRING, QosRole.COMMAND), DIAGNOSTICS_ENDPOINT),
        (Endpoint(names.GROUND_TRUTH, _ODOMETRY, QosRole.STREAM),
         Endpoint(names.ELASTIC_STATE, _ELASTIC_STATE, QosRole.STREAM),
         Endpoint(names.PATH_DEFINITION, _STRING, QosRole.LATCHED),
         Endpoint(names.OBSTACLES, _MARKER_ARRAY, QosRole.LATCHED), *steering))


def _recorder_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    # Subscribes every discovered topic (per topics/exclude_topics) with the QoS offered.
    return Endpoints((DIAGNOSTICS_ENDPOINT,), (), dynamic_subscriptions=True)


def _replay_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    # Publishes the bag's topics (and /clock), remapped as asked, with their recorded QoS.
    return Endpoints((DIAGNOSTICS_ENDPOINT,), (), dynamic_publications=True)


def relay_endpoints(topics: tuple[str, ...], input_prefix: str) -> Endpoints:
    """The fault injector's relays: each of ``topics`` taken from ``<input_prefix>/<topic>``.

    Raises:
        KeyError: a topic the injector cannot relay (FaultInjectorParameters validates them).
    """
    prefix = input_prefix.rstrip("/")
    return Endpoints(
        tuple(Endpoint(topic, RELAYED_TYPES[topic], QosRole.STREAM) for topic in topics),
        tuple(Endpoint(f"{prefix}/{topic}", RELAYED_TYPES[topic], QosRole.STREAM)
              for topic in topics))


def _fault_injector_endpoints(vehicle: VehicleKind, values: Mapping[str, Any]) -> Endpoints:
    # Relays the topics named by ``topics``; the node fills it from its schedule when empty.
    params = values[""]
    relays = relay_endpoints(params.topic_list(()), params.input_prefix)
    return Endpoints(
        (Endpoint(names.FAULT_EVENTS, _STRING, QosRole.STREAM), *relays.publications,
         DIAGNOSTICS_ENDPOINT),
        (Endpoint(names.FAULT_REQUESTS, _STRING, QosRole.STREAM), *relays.subscriptions))


@dataclasses.dataclass(frozen=True, slots=True)
class SchemaSlot:
    """One schema declared on a node: its ROS prefix ("" for none) and its key.

    key: the name the node reads the validated value by (the prefix unless two schemas
    share one, as the joystick shaper and the joystick mapping share ``joystick``).
    """

    prefix: str
    schema: type
    key: str | None = None

    @property
    def name(self) -> str:
        """The key the node reads this slot's value by."""
        return self.prefix if self.key is None else self.key

    def ros_name(self, field: str) -> str:
        """The ROS parameter name of ``field``."""
        return f"{self.prefix}.{field}" if self.prefix else field


def _slots(schemas: Mapping[str, type]) -> tuple[SchemaSlot, ...]:
    return tuple(SchemaSlot(prefix, schema) for prefix, schema in schemas.items())


def _input_check(values: Mapping[str, Any]) -> None:
    """The wheelchair input: a required enable button must be mapped."""
    from epc_ros.core.control.driver_logic import check_enable_button  # see _NodeTable

    if "joystick" in values and "joystick_mapping" in values:
        check_enable_button(values["joystick"].require_enable_button,
                            values["joystick_mapping"].enable_button)


@dataclasses.dataclass(frozen=True, slots=True)
class NodeSpec:
    """One node of the graph.

    name: the node name (``ros2 node list`` shows it). executable: its console script.
    parameters: per vehicle, the schemas it declares. vehicle_parameter: the ROS parameter
    that says which vehicle (None: the node is told, e.g. the plant from its scenario).
    check: a cross-field rule over the validated values by slot key; raises ValueError.
    endpoints: its publications and subscriptions from its vehicle and values (besides
    rclpy's own: /rosout, /parameter_events, the parameter services, /clock on sim time).
    """

    name: str
    executable: str
    parameters: Mapping[VehicleKind, tuple[SchemaSlot, ...]]
    vehicle_parameter: str | None = None
    check: Callable[[Mapping[str, Any]], None] | None = None
    endpoints: EndpointsRule = dataclasses.field(kw_only=True)

    def endpoints_for(self, vehicle: VehicleKind,
                      values: Mapping[str, Any] | None = None) -> Endpoints:
        """The node's endpoints serving ``vehicle`` with the validated ``values`` by slot key
        (None: every schema's defaults)."""
        return self.endpoints(vehicle, default_values(self, vehicle) if values is None
                              else values)

    def slots(self, vehicle: VehicleKind) -> tuple[SchemaSlot, ...]:
        """The schemas declared when serving ``vehicle``."""
        return self.parameters[vehicle]

    def parameter_names(self, vehicle: VehicleKind) -> tuple[str, ...]:
        """Every ROS parameter name the node declares for ``vehicle``."""
        return tuple(slot.ros_name(spec.name) for slot in self.slots(vehicle)
                     for spec in parameter_specs(slot.schema))

    def all_parameter_names(self) -> tuple[str, ...]:
        """Every ROS parameter name the node declares for some vehicle."""
        names: dict[str, None] = {}
        for vehicle in self.parameters:
            names.update(dict.fromkeys(self.parameter_names(vehicle)))
        return tuple(names)

    def is_vehicle_independent(self) -> bool:
        """Whether every vehicle gets the same schemas."""
        return len(set(self.parameters.values())) == 1


def _same_for_every_vehicle(slots: tuple[SchemaSlot, ...]
                            ) -> dict[VehicleKind, tuple[SchemaSlot, ...]]:
    return {vehicle: slots for vehicle in VehicleKind}


def _geometry(vehicle: VehicleKind) -> SchemaSlot:
    # Imported here, as every schema below: see _NodeTable.
    from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
    from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry

    schema = WheelchairGeometry if vehicle is VehicleKind.WHEELCHAIR else ScooterGeometry
    return SchemaSlot(f"{vehicle.value}_geometry", schema)


# One builder per node, in the table's order. Each imports the modules of its own schemas
# only (see _NodeTable).


def _plant_spec() -> NodeSpec:
    from epc_ros.core.sim.plant_models import ScooterPlantParameters, WheelchairPlantParameters
    from epc_ros.core.sim.scenario import PlantNodeParameters

    return NodeSpec("plant", "plant", {
        VehicleKind.WHEELCHAIR: (SchemaSlot("", PlantNodeParameters),
                                 SchemaSlot("wheelchair_plant", WheelchairPlantParameters),
                                 _geometry(VehicleKind.WHEELCHAIR)),
        VehicleKind.SCOOTER: (SchemaSlot("", PlantNodeParameters),
                              SchemaSlot("scooter_plant", ScooterPlantParameters),
                              _geometry(VehicleKind.SCOOTER)),
    }, endpoints=_plant_endpoints)


def _operator_spec() -> NodeSpec:
    from epc_ros.core.sim.scenario import OperatorNodeParameters

    return NodeSpec("operator", "operator",
                    _same_for_every_vehicle((SchemaSlot("", OperatorNodeParameters),)),
                    endpoints=_operator_endpoints)


def _controller_spec() -> NodeSpec:
    from epc_ros.core.control.controller import CONTROLLER_SCHEMAS

    return NodeSpec("controller", "controller",
                    _same_for_every_vehicle(_slots(CONTROLLER_SCHEMAS)),
                    vehicle_parameter="vehicle", endpoints=_controller_endpoints)


def _recorder_spec() -> NodeSpec:
    from epc_ros.core.files.recording import RecorderParameters

    return NodeSpec("recorder", "recorder",
                    _same_for_every_vehicle((SchemaSlot("", RecorderParameters),)),
                    endpoints=_recorder_endpoints)


def _input_spec() -> NodeSpec:
    from epc_ros.core.control.driver_logic import InputParameters, JoystickMappingParameters
    from epc_ros.core.input.input_shaping import (
        JoystickShaperParameters,
        WrenchShaperParameters,
    )

    return NodeSpec("input", "input", {
        VehicleKind.WHEELCHAIR: (
            SchemaSlot("", InputParameters),
            SchemaSlot("joystick", JoystickShaperParameters),
            SchemaSlot("joystick", JoystickMappingParameters, key="joystick_mapping")),
        VehicleKind.SCOOTER: (SchemaSlot("", InputParameters),
                              SchemaSlot("wrench", WrenchShaperParameters)),
    }, vehicle_parameter="vehicle", check=_input_check, endpoints=_input_endpoints)


def _odometry_spec() -> NodeSpec:
    from epc_ros.core.control.driver_logic import OdometryNodeParameters
    from epc_ros.core.estimation.odometry_fusion import OdometryParameters

    return NodeSpec("odometry", "odometry", {
        vehicle: (SchemaSlot("", OdometryNodeParameters), _geometry(vehicle),
                  SchemaSlot("odometry", OdometryParameters))
        for vehicle in VehicleKind
    }, vehicle_parameter="vehicle", endpoints=_odometry_endpoints)


def _driver_spec() -> NodeSpec:
    from epc_ros.core.control.driver_logic import DriverParameters

    return NodeSpec("driver", "driver", {
        vehicle: (SchemaSlot("", DriverParameters), _geometry(vehicle))
        for vehicle in VehicleKind
    }, vehicle_parameter="vehicle", endpoints=_driver_endpoints)


def _replay_spec() -> NodeSpec:
    from epc_ros.core.playback.replay_schedule import ReplayParameters, SubscriberWaitParameters

    return NodeSpec("replay", "replay", _same_for_every_vehicle((
        SchemaSlot("", ReplayParameters), SchemaSlot("wait", SubscriberWaitParameters))),
        endpoints=_replay_endpoints)


def _studio_spec() -> NodeSpec:
    from epc_ros.core.input.browser_input import StudioParameters

    return NodeSpec("studio", "studio",
                    _same_for_every_vehicle((SchemaSlot("", StudioParameters),)),
                    vehicle_parameter="vehicle", endpoints=_studio_endpoints)


def _fault_injector_spec() -> NodeSpec:
    from epc_ros.core.sim.fault_injection import FaultInjectorParameters

    return NodeSpec("fault_injector", "fault_injector",
                    _same_for_every_vehicle((SchemaSlot("", FaultInjectorParameters),)),
                    endpoints=_fault_injector_endpoints)


class _NodeTable(Mapping[str, NodeSpec]):
    """:data:`NODES`: a read-only mapping whose specs are built on first look-up.

    Why: the schemas live beside the code that uses them (the studio's beside the browser
    input, the plant's beside the scenario loader, ...), and importing all ten nodes' modules
    cost every node process ~50 ms of CPU at start (the recorder, which needs none of them,
    ~150 ms with numpy) for one spec it reads. A node process looks up its own spec only;
    iterating (docs, tests, the sim tool) builds every one. Each spec is built once and kept,
    so a name always gives the same object.
    """

    def __init__(self, builders: Mapping[str, Callable[[], NodeSpec]]) -> None:
        self._builders = dict(builders)
        self._specs: dict[str, NodeSpec] = {}

    def __getitem__(self, name: str) -> NodeSpec:
        spec = self._specs.get(name)
        if spec is None:
            built = self._builders[name]()  # KeyError for a name that is no node
            assert built.name == name, (built.name, name)
            # setdefault: two threads building at once keep the same (first) spec.
            spec = self._specs.setdefault(name, built)
        return spec

    def __contains__(self, name: object) -> bool:
        return name in self._builders  # no need to build the spec

    def __iter__(self) -> Iterator[str]:
        return iter(self._builders)

    def __len__(self) -> int:
        return len(self._builders)

    def __repr__(self) -> str:
        return f"NODES({', '.join(self._builders)})"


NODES: Mapping[str, NodeSpec] = _NodeTable({
    "plant": _plant_spec,
    "operator": _operator_spec,
    "controller": _controller_spec,
    "recorder": _recorder_spec,
    "input": _input_spec,
    "odometry": _odometry_spec,
    "driver": _driver_spec,
    "replay": _replay_spec,
    "studio": _studio_spec,
    "fault_injector": _fault_injector_spec,
})
"""Every node of the graph by node name (specs built on first look-up, see _NodeTable)."""

SIM_NODES = ("recorder", "controller", "driver", "input", "odometry", "operator", "plant")
"""The simulated graph (``epc-ros sim``, launch/sim.launch.py) in start order: the recorder
first (it must see every message), the plant (the clock) last."""

STUDIO_NODES = ("recorder", "controller", "driver", "input", "odometry", "studio", "plant")
"""The studio's graph (``epc-ros studio``): the simulated graph with the ``studio`` node (the
browser page) in place of the scripted ``operator``, the plant open-ended."""

SIM_START_LAST = "plant"
"""The simulated node started once every other one is up."""


def default_values(spec: NodeSpec, vehicle: VehicleKind) -> dict[str, Any]:
    """Every schema's defaults by slot key, the vehicle set where a schema has one."""
    values: dict[str, Any] = {}
    for slot in spec.slots(vehicle):
        value = slot.schema()
        if hasattr(value, "vehicle"):
            value = dataclasses.replace(value, vehicle=type(value.vehicle)(vehicle.value))
        values[slot.name] = value
    return values


def node_spec(name: str) -> NodeSpec:
    """The spec of node ``name``.

    Raises:
        KeyError: no node has that name.
    """
    return NODES[name]


def closest_name(name: str, candidates: tuple[str, ...] | list[str]) -> str | None:
    """The declared name closest to a misspelled ``name`` (difflib), or None."""
    matches = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    if not matches:
        # A right field under a wrong prefix (``law`` for ``wheelchair.law``...).
        tails = {candidate.rsplit(".", 1)[-1]: candidate for candidate in candidates}
        matches = [tails[m] for m in difflib.get_close_matches(
            name.rsplit(".", 1)[-1], list(tails), n=1, cutoff=0.6)]
    return matches[0] if matches else None


def params_file_key(node_name: str) -> str:
    """How a params file addresses a node: ``/**/<node>``, so any namespace reaches it."""
    return f"/**/{node_name}"


def node_block(document: Mapping[str, Any] | None, node_name: str) -> dict[str, Any]:
    """The ``ros__parameters`` of ``node_name`` in a params file document ({} if none).

    Reads ``/**/<node>`` (the project's spelling) and, for files written before it, the
    bare ``<node>`` and ``/<node>``.
    """
    for key in (params_file_key(node_name), node_name, "/" + node_name):
        section = (document or {}).get(key)
        if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"),
                                                          Mapping):
            return dict(section["ros__parameters"])
    return {}


def flat_parameters(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A params file's nested ``ros__parameters`` as {dotted ROS name: value} (rclpy reads
    either spelling; tuples become lists, as YAML has them)."""
    flat: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flat_parameters(value, name + "."))
        else:
            flat[name] = list(value) if isinstance(value, tuple) else value
    return flat
