"""Every node of the graph as data: name, executable, parameter schemas per vehicle.

One :class:`NodeSpec` per node in :data:`NODES`. The nodes declare their parameters from
it (``epc_ros.ros_io.parameters.declare_node_parameters``), README's parameter tables are
generated from it (``epc-ros docs``), and the simulation tool checks scenario overrides
against it. Endpoints (topics with their QoS role) are to join each spec here, beside the
topic names of ``epc_ros.graph.names``.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Callable, Mapping
from typing import Any

from epc_ros.core.control.controller import CONTROLLER_SCHEMAS, VehicleKind
from epc_ros.core.control.driver_logic import (
    DriverParameters,
    InputParameters,
    JoystickMappingParameters,
    OdometryNodeParameters,
    check_enable_button,
)
from epc_ros.core.estimation.odometry_fusion import OdometryParameters, WheelchairGeometry
from epc_ros.core.files.recording import RecorderParameters
from epc_ros.core.input.input_shaping import JoystickShaperParameters, WrenchShaperParameters
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry
from epc_ros.core.parameters import parameter_specs
from epc_ros.core.playback.replay_schedule import ReplayParameters, SubscriberWaitParameters
from epc_ros.core.sim.fault_injection import FaultInjectorParameters
from epc_ros.core.sim.plant_models import ScooterPlantParameters, WheelchairPlantParameters
from epc_ros.core.sim.scenario import OperatorNodeParameters, PlantNodeParameters

__all__ = [
    "SchemaSlot",
    "NodeSpec",
    "NODES",
    "NODE_RCLPY_PARAMETERS",
    "is_rclpy_parameter",
    "node_spec",
    "closest_name",
    "params_file_key",
    "node_block",
]

NODE_RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")
"""Parameters every rclpy node declares itself (plus ``qos_overrides.*``): never unknown."""


def is_rclpy_parameter(name: str) -> bool:
    """Whether rclpy, not the node's schemas, owns the parameter ``name``."""
    return name in NODE_RCLPY_PARAMETERS or name.startswith("qos_overrides.")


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
    """

    name: str
    executable: str
    parameters: Mapping[VehicleKind, tuple[SchemaSlot, ...]]
    vehicle_parameter: str | None = None
    check: Callable[[Mapping[str, Any]], None] | None = None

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


def _same_for_every_vehicle(slots: tuple[SchemaSlot, ...]) -> dict[VehicleKind, tuple]:
    return {vehicle: slots for vehicle in VehicleKind}


def _geometry(vehicle: VehicleKind) -> SchemaSlot:
    schema = WheelchairGeometry if vehicle is VehicleKind.WHEELCHAIR else ScooterGeometry
    return SchemaSlot(f"{vehicle.value}_geometry", schema)


_SPECS = (
    NodeSpec("plant", "plant", {
        VehicleKind.WHEELCHAIR: (SchemaSlot("", PlantNodeParameters),
                                 SchemaSlot("wheelchair_plant", WheelchairPlantParameters),
                                 _geometry(VehicleKind.WHEELCHAIR)),
        VehicleKind.SCOOTER: (SchemaSlot("", PlantNodeParameters),
                              SchemaSlot("scooter_plant", ScooterPlantParameters),
                              _geometry(VehicleKind.SCOOTER)),
    }),
    NodeSpec("operator", "operator",
             _same_for_every_vehicle((SchemaSlot("", OperatorNodeParameters),))),
    NodeSpec("controller", "controller",
             _same_for_every_vehicle(_slots(CONTROLLER_SCHEMAS)),
             vehicle_parameter="vehicle"),
    NodeSpec("recorder", "recorder",
             _same_for_every_vehicle((SchemaSlot("", RecorderParameters),))),
    NodeSpec("input", "input", {
        VehicleKind.WHEELCHAIR: (
            SchemaSlot("", InputParameters),
            SchemaSlot("joystick", JoystickShaperParameters),
            SchemaSlot("joystick", JoystickMappingParameters, key="joystick_mapping")),
        VehicleKind.SCOOTER: (SchemaSlot("", InputParameters),
                              SchemaSlot("wrench", WrenchShaperParameters)),
    }, vehicle_parameter="vehicle", check=_input_check),
    NodeSpec("odometry", "odometry", {
        vehicle: (SchemaSlot("", OdometryNodeParameters), _geometry(vehicle),
                  SchemaSlot("odometry", OdometryParameters))
        for vehicle in VehicleKind
    }, vehicle_parameter="vehicle"),
    NodeSpec("driver", "driver", {
        vehicle: (SchemaSlot("", DriverParameters), _geometry(vehicle))
        for vehicle in VehicleKind
    }, vehicle_parameter="vehicle"),
    NodeSpec("replay", "replay", _same_for_every_vehicle((
        SchemaSlot("", ReplayParameters), SchemaSlot("wait", SubscriberWaitParameters)))),
    NodeSpec("fault_injector", "fault_injector",
             _same_for_every_vehicle((SchemaSlot("", FaultInjectorParameters),))),
)

NODES: Mapping[str, NodeSpec] = {spec.name: spec for spec in _SPECS}
"""Every node of the graph by node name."""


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
