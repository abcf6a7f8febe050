"""What each launch file in ``launch/`` starts, as data: nodes, parameters, remaps, namespace.

``launch`` and ``launch_ros`` are not on the package index, so the launch files are thin
adapters: they read their arguments, call one function here and turn each :class:`NodePlan`
into a ``launch_ros.actions.Node``. ``make test`` tests these plans; the files themselves
were run under the real ``ros2 launch`` (built from its jazzy sources, see DEVELOPERS notes in
README "Developing").

Bring-up (``wheelchair.launch.py``, ``scooter.launch.py``): the controller, input, odometry
and driver of one vehicle, reading a params file (``config/<vehicle>.yaml`` by default; its
``/**/<node>`` keys apply under any namespace), with each device topic remappable onto the
robot's drivers. Exit rule: the stack is needed whole, so **any bring-up node's exit ends
the launch** (a graph never runs on without its controller or driver; the base's own command
timeout then stops it, as the driver's does when the controller dies).

Simulation (``sim.launch.py``): the nodes of ``epc-ros sim`` on a fresh run directory that
:func:`epc_ros.tools.sim.prepare_run` writes for a bundled scenario (or on a given params
file); the plant's exit (the scenario's end) ends the launch.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.namespaces import namespace_remaps
from epc_ros.graph.nodes import NODES, SIM_NODES

__all__ = [
    "BRINGUP_NODES",
    "DEVICE_ARGUMENTS",
    "LaunchArgument",
    "LaunchPlan",
    "NodePlan",
    "bringup_arguments",
    "bringup_plan",
    "sim_plan",
]

BRINGUP_NODES = ("controller", "input", "odometry", "driver")
"""A robot's epc_ros nodes (the simulation adds plant, operator and recorder)."""

DEVICE_ARGUMENTS: Mapping[VehicleKind, Mapping[str, str]] = {
    VehicleKind.WHEELCHAIR: {"joy_topic": names.JOY, "joint_states_topic": names.JOINT_STATES,
                             "wheel_commands_topic": names.WHEEL_COMMANDS},
    VehicleKind.SCOOTER: {"wrench_topic": names.FT_WRENCH,
                          "joint_states_topic": names.JOINT_STATES,
                          "steering_commands_topic": names.STEERING_COMMANDS},
}
"""Per vehicle, the launch argument that remaps each device topic, and the topic it remaps."""

_NAME = re.compile(r"^/?[A-Za-z_~{][A-Za-z0-9_/{}~]*$")


@dataclasses.dataclass(frozen=True, slots=True)
class LaunchArgument:
    """A launch argument: name, default ('' for none required), description."""

    name: str
    default: str
    description: str


@dataclasses.dataclass(frozen=True, slots=True)
class NodePlan:
    """One node to start.

    parameters: params files (paths) and dicts of values, in the order ROS applies them.
    remappings: (from, to) topic pairs. namespace: '' for the launch's own.
    ends_launch: its exit shuts the whole launch down.
    """

    name: str
    executable: str
    parameters: tuple[str | dict[str, Any], ...]
    remappings: tuple[tuple[str, str], ...] = ()
    namespace: str = ""
    ends_launch: bool = False


@dataclasses.dataclass(frozen=True, slots=True)
class LaunchPlan:
    """The nodes a launch starts, in start order; ``environment``: (name, value) pairs set
    for every one of them (the simulation's Fast DDS profiles and discovery range)."""

    nodes: tuple[NodePlan, ...]
    environment: tuple[tuple[str, str], ...] = ()

    def node(self, name: str) -> NodePlan:
        """The plan of the node ``name``."""
        for node in self.nodes:
            if node.name == name:
                return node
        raise KeyError(name)


def _check_name(what: str, value: str) -> str:
    if not _NAME.match(value) or "//" in value or value.endswith("/"):
        raise ValueError(f"{what}: {value!r} is not a valid ROS name")
    return value


def _namespace(namespace: str) -> str:
    namespace = namespace.strip()
    if namespace in ("", "/"):
        return ""
    return _check_name("namespace", "/" + namespace.strip("/"))


def bringup_arguments(vehicle: VehicleKind | str) -> tuple[LaunchArgument, ...]:
    """The arguments of ``<vehicle>.launch.py``."""
    vehicle = VehicleKind(vehicle)
    devices = tuple(
        LaunchArgument(argument, topic, f"the robot's topic for `{topic}` (remapped onto it)")
        for argument, topic in DEVICE_ARGUMENTS[vehicle].items())
    return (
        LaunchArgument("params_file", "",
                       f"params file (default: the installed config/{vehicle.value}.yaml)"),
        LaunchArgument("namespace", "", "namespace of every node (e.g. chair1)"),
        LaunchArgument("use_sim_time", "false", "read time from /clock"),
        *devices,
    )


def _as_bool(what: str, value: str | bool) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("true", "1", "yes"):
        return True
    if text in ("false", "0", "no"):
        return False
    raise ValueError(f"{what}: expected true or false, got {value!r}")


def bringup_plan(vehicle: VehicleKind | str, *, params_file: str | Path,
                 namespace: str = "", use_sim_time: str | bool = False,
                 device_topics: Mapping[str, str] | None = None) -> LaunchPlan:
    """The bring-up of one vehicle's nodes on a robot.

    Args:
        vehicle: wheelchair or scooter (each node is told which, over the params file).
        params_file: the params file every node reads.
        namespace: of every node ('' or '/': none).
        use_sim_time: true to read time from /clock.
        device_topics: launch argument name -> the robot's topic (``DEVICE_ARGUMENTS``);
            each node that uses the device topic gets the remap.

    Raises:
        ValueError: an unknown vehicle or device argument, an invalid name or boolean.
    """
    vehicle = VehicleKind(vehicle)
    known = DEVICE_ARGUMENTS[vehicle]
    given = dict(device_topics or {})
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise ValueError(f"unknown device argument(s) {unknown} for the {vehicle.value}; "
                         f"known: {sorted(known)}")
    remaps = {known[argument]: _check_name(argument, topic.strip())
              for argument, topic in given.items() if topic.strip() != known[argument]}
    use_sim_time = _as_bool("use_sim_time", use_sim_time)
    plans = []
    for name in BRINGUP_NODES:
        values: dict[str, Any] = {"use_sim_time": use_sim_time}
        vehicle_parameter = NODES[name].vehicle_parameter
        if vehicle_parameter:
            values[vehicle_parameter] = vehicle.value
        endpoints = NODES[name].endpoints_for(vehicle)
        used = {endpoint.topic for endpoint in (*endpoints.publications,
                                                *endpoints.subscriptions)}
        plans.append(NodePlan(
            name=name, executable=NODES[name].executable,
            parameters=(str(params_file), dict(values)),
            remappings=tuple((topic, target) for topic, target in remaps.items()
                             if topic in used),
            namespace=_namespace(namespace), ends_launch=True))
    return LaunchPlan(tuple(plans))


def sim_plan(params_file: str | Path, *, namespace: str = "",
             environment: Mapping[str, str] | None = None) -> LaunchPlan:
    """The simulated graph on a run directory's params file (``epc-ros sim``'s nodes and
    order); the plant's exit ends the launch. Under a namespace every node takes the
    namespace's own clock (``/clock`` -> ``/chair1/clock``), as ``epc-ros sim --namespace``
    starts them (the run directory's frames and recorder are the params file's).
    ``environment``: variables for every node (``epc_ros.tools.sim.launch_environment``)."""
    namespace = _namespace(namespace)
    remappings = namespace_remaps(namespace or "/")
    return LaunchPlan(tuple(
        NodePlan(name=name, executable=NODES[name].executable,
                 parameters=(str(params_file),), remappings=remappings,
                 namespace=namespace, ends_launch=name == "plant")
        for name in SIM_NODES), tuple(sorted((environment or {}).items())))
