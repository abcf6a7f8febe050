"""Declare a node's parameters from its graph spec; validate every change, then apply it.

A node's :class:`~epc_ros.graph.nodes.NodeSpec` lists, per vehicle, the schemas (frozen
dataclasses built with ``epc_ros.core.parameters``) it declares. :func:`declare_node_parameters`
declares every field once, with a ParameterDescriptor (description with unit and rule, an
inclusive numeric range where rcl can state it, read-only), and

* refuses start-up (``ValueError``, one line: ``run_node`` exits 2) when a value breaks its
  schema or the node's cross-field check, or when a params file or ``-p`` names a parameter
  the node does not declare (naming the file, the node and the closest declared name);
* validates in the on-set callback only: candidate dataclasses are built for the whole
  request and the cross-field check run, and any failure answers ``successful=False`` with
  the schema's reason, so an atomic set is all-or-nothing;
* applies a successful set in the post-set callback (new validated values, then the node's
  ``on_change``), as ros2/demos' set_parameters_callback and Nav2's handler split it.
"""

from __future__ import annotations

import dataclasses
import enum
import re
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from epc_ros.core.parameters import ParameterSpec, parameter_specs
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph.nodes import NodeSpec, SchemaSlot, closest_name, is_rclpy_parameter

__all__ = [
    "NodeParameters",
    "declare_node_parameters",
    "descriptor",
    "remember_arguments",
    "ros_value",
    "startup_value",
    "unknown_parameter_problem",
]

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
    tuple: ParameterType.PARAMETER_DOUBLE_ARRAY,
}

_arguments: list[str] | None = None


def remember_arguments(args: Sequence[str] | None) -> None:
    """The command line rclpy was initialised with (``run_node`` calls this), so that an
    unknown parameter can be traced to its params file; None: ``sys.argv``."""
    global _arguments
    _arguments = None if args is None else list(args)


def descriptor(spec: ParameterSpec, name: str) -> ParameterDescriptor:
    """The ROS descriptor of one schema field.

    rcl's ranges are inclusive and need both ends, so a range is given only for a field
    bounded on both sides by inclusive bounds; every rule (an exclusive bound, a one-sided
    bound, a choice) is stated in the description and enforced by the schema's validation.
    """
    kind = spec.ros_type
    unit = f" [{spec.unit}]" if spec.unit else ""
    rule = f"; valid: {spec.bounds_text()}" if spec.is_constrained else ""
    result = ParameterDescriptor(
        name=name, description=f"{spec.description}{unit}{rule}", read_only=spec.read_only,
        type=_TYPES[kind])
    has_range = (spec.minimum is not None and spec.maximum is not None
                 and not spec.exclusive_minimum and spec.choices is None)
    if has_range and kind is float:
        result.floating_point_range = [FloatingPointRange(
            from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0)]
    if has_range and kind is int:
        result.integer_range = [IntegerRange(
            from_value=int(spec.minimum), to_value=int(spec.maximum), step=0)]
    return result


def ros_value(value: Any) -> Any:
    """A schema value as rclpy accepts it (tuples become lists, options their value)."""
    if isinstance(value, enum.Enum):
        return value.value
    return list(value) if isinstance(value, tuple) else value


def _schema_value(value: Any) -> Any:
    """A ROS value as the schema takes it (arrays become tuples)."""
    if isinstance(value, (list, tuple)):
        return tuple(value)
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return tuple(value.tolist())
    return value


def _changes(slot: SchemaSlot, parameters: Iterable[Parameter]) -> dict[str, Any]:
    """The {field: value} changes ``parameters`` make to ``slot``'s schema."""
    fields = {spec.name for spec in parameter_specs(slot.schema)}
    changes = {}
    for parameter in parameters:
        name = parameter.name
        if slot.prefix:
            if not name.startswith(slot.prefix + "."):
                continue
            name = name[len(slot.prefix) + 1:]
        if name in fields:
            changes[name] = _schema_value(parameter.value)
    return changes


def _reason(slot: SchemaSlot, err: Exception) -> str:
    """The schema's message with the ROS parameter name (prefix.field) in front."""
    text = str(err)
    owner = slot.schema.__name__ + "."
    if text.startswith(owner):
        text = slot.ros_name(text[len(owner):])
    return text


class NodeParameters:
    """A node's declared parameters: the validated values by slot key, kept current."""

    def __init__(self, node: Node, spec: NodeSpec, slots: tuple[SchemaSlot, ...],
                 values: dict[str, Any],
                 on_change: Callable[[dict[str, Any]], None] | None) -> None:
        self.node = node
        self.spec = spec
        self.slots = slots
        self.values = values
        self.on_change = on_change

    def candidates(self, parameters: Sequence[Parameter]) -> dict[str, Any]:
        """The new values ``parameters`` would give, by slot key.

        Raises:
            ValueError: naming the ROS parameter and the rule it breaks.
        """
        changed = {}
        for slot in self.slots:
            changes = _changes(slot, parameters)
            if not changes:
                continue
            try:
                changed[slot.name] = dataclasses.replace(self.values[slot.name], **changes)
            except (TypeError, ValueError) as err:
                raise ValueError(_reason(slot, err)) from err
        if changed and self.spec.check is not None:
            self.spec.check({**self.values, **changed})
        return changed

    def on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate only: all-or-nothing, nothing applied here."""
        try:
            self.candidates(parameters)
        except (TypeError, ValueError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def on_post_set(self, parameters: list[Parameter]) -> None:
        """Apply a set that every on-set callback accepted."""
        changed = self.candidates(parameters)
        if not changed:
            return
        self.values.update(changed)
        if self.on_change is not None:
            self.on_change(changed)


def startup_value(node: Node, name: str, default: Any) -> Any:
    """The start-up override of ``name`` (params file, ``-p``), else ``default``: for what a
    node must know before it declares (the plant's scenario names its vehicle)."""
    return _override(node, name, default)


def _override(node: Node, name: str, default: Any) -> Any:
    # rclpy keeps the overrides meant for this node (params files, -p, parameter_overrides)
    # in Node._parameter_overrides and has no public accessor; the unknown-name check needs
    # every one of them, declared or not.
    overrides = getattr(node, "_parameter_overrides", {})
    return overrides[name].value if name in overrides else default


def _vehicle(node: Node, spec: NodeSpec, vehicle: VehicleKind | None) -> VehicleKind:
    if vehicle is not None:
        return vehicle
    if spec.vehicle_parameter is None:
        if not spec.is_vehicle_independent():
            raise TypeError(f"{spec.name}: the node must say which vehicle it serves")
        return next(iter(spec.parameters))
    slot = next(slot for vehicles in spec.parameters.values() for slot in vehicles
                if not slot.prefix)
    default = next(spec_.default for spec_ in parameter_specs(slot.schema)
                   if spec_.name == spec.vehicle_parameter)
    raw = _override(node, spec.vehicle_parameter, default)
    try:
        return VehicleKind(getattr(raw, "value", raw))
    except ValueError:
        try:
            slot.schema(**{spec.vehicle_parameter: raw})
        except (TypeError, ValueError) as err:
            raise ValueError(f"{node.get_fully_qualified_name()}: invalid parameter: "
                             f"{_reason(slot, err)}") from err
        raise


def declare_node_parameters(
    node: Node,
    spec: NodeSpec,
    *,
    vehicle: VehicleKind | None = None,
    on_change: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Declare every parameter of ``spec`` for the node's vehicle; the validated values.

    Args:
        node: the node to declare on (its name is ``spec.name`` unless remapped).
        spec: the node's entry of ``epc_ros.graph.nodes.NODES``.
        vehicle: which vehicle's schemas; None: read ``spec.vehicle_parameter`` (its
            start-up override or default).
        on_change: called with {slot key: new validated value} after a successful set.

    Returns:
        {slot key: validated value}; the dict is kept current by later sets.

    Raises:
        ValueError: a start-up value breaks its schema or the cross-field check, or a
            params file or ``-p`` names a parameter the node does not declare; one line.
    """
    where = node.get_fully_qualified_name()
    vehicle = _vehicle(node, spec, vehicle)
    slots = spec.slots(vehicle)
    values: dict[str, Any] = {}
    for slot in slots:
        declared = []
        for field in parameter_specs(slot.schema):
            name = slot.ros_name(field.name)
            try:
                declared.append(node.declare_parameter(
                    name, field.ros_default, descriptor(field, name), ignore_override=False))
            except ParameterException as err:
                # rcl's own type or range check on a start-up override: the schema's reason.
                raise ValueError(f"{where}: invalid parameter: "
                                 f"{_startup_reason(node, slot, field, name, err)}") from err
        try:
            values[slot.name] = slot.schema(**_changes(slot, declared))
        except (TypeError, ValueError) as err:
            raise ValueError(f"{where}: invalid parameter: {_reason(slot, err)}") from err
    if spec.check is not None:
        try:
            spec.check(values)
        except ValueError as err:
            raise ValueError(f"{where}: invalid parameters: {err}") from err
    declared_names = {slot.ros_name(field.name) for slot in slots
                      for field in parameter_specs(slot.schema)}
    problem = unknown_parameter_problem(node, declared_names)
    if problem:
        raise ValueError(problem)
    bound = NodeParameters(node, spec, slots, values, on_change)
    node.add_on_set_parameters_callback(bound.on_set)
    node.add_post_set_parameters_callback(bound.on_post_set)
    return values


def _startup_reason(node: Node, slot: SchemaSlot, field: ParameterSpec, name: str,
                    err: Exception) -> str:
    raw = _override(node, name, None)
    try:
        slot.schema(**{field.name: _schema_value(raw)})
    except (TypeError, ValueError) as schema_err:
        return _reason(slot, schema_err)
    return f"{name} (valid: {field.bounds_text()} {field.unit}): {err}".replace(" )", ")")


# --- unknown names -------------------------------------------------------------------------


def _params_files(arguments: Sequence[str]) -> list[str]:
    files = []
    for index, argument in enumerate(arguments):
        if argument == "--params-file" and index + 1 < len(arguments):
            files.append(arguments[index + 1])
    return files


def _node_pattern(key: str) -> re.Pattern[str]:
    """rcl's node-name wildcards: ``/**`` any namespaces, ``/*`` one token."""
    key = key if key.startswith("/") else "/" + key
    parts = []
    for token in key.split("/")[1:]:
        if token == "**":
            parts.append(r"(?:/[^/]+)*")
        elif token == "*":
            parts.append(r"/[^/]+")
        else:
            parts.append("/" + re.escape(token))
    return re.compile("".join(parts) + r"\Z")


def _flat_names(values: Mapping[str, Any], prefix: str = "") -> list[str]:
    names = []
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            names += _flat_names(value, name + ".")
        else:
            names.append(name)
    return names


def _file_blocks(path: str) -> list[tuple[str, list[str]]]:
    """(node key, parameter names) of every block of a params file."""
    try:
        document = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError):
        return []
    blocks = []
    for key, section in document.items() if isinstance(document, Mapping) else ():
        if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping):
            blocks.append((str(key), _flat_names(section["ros__parameters"])))
    return blocks


def unknown_parameter_problem(node: Node, declared: set[str]) -> str:
    """One line about the first parameter given to ``node`` that it does not declare, or ''.

    Also refused: a params file block named after this node that does not reach it (a
    ``controller:`` block under ``-r __ns:=/chair1``: the node would run on defaults);
    address a node as ``/**/<node>:``.
    """
    where = node.get_fully_qualified_name()
    overrides = getattr(node, "_parameter_overrides", {})  # see _override
    unknown = [name for name in overrides if name not in declared and not is_rclpy_parameter(name)]
    arguments = sys.argv if _arguments is None else _arguments
    files = _params_files(arguments)
    for path in files:
        for key, names in _file_blocks(path):
            if not _node_pattern(key).match(where):
                if key.rstrip("/").rsplit("/", 1)[-1] == node.get_name():
                    return (f"{path}: block {key!r} does not reach node {where} (address "
                            f"it as '/**/{node.get_name()}')")
                continue
            for name in names:
                if name not in declared and not is_rclpy_parameter(name):
                    return _unknown_line(path, where, name, declared)
    for name in unknown:
        return _unknown_line("command line (-p or parameter_overrides)", where, name, declared)
    return ""


def _unknown_line(source: str, where: str, name: str, declared: set[str]) -> str:
    closest = closest_name(name, sorted(declared))
    hint = f" (closest: {closest!r})" if closest else ""
    return f"{source}: node {where} has no parameter {name!r}{hint}"
