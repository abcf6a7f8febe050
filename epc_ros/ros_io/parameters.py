"""Declare a core parameter schema as ROS parameters, and validate every change against it.

The schemas (frozen dataclasses built with ``epc_ros.core.parameters.parameter``) hold the
default, unit, bounds and description of each field. Here each field becomes a ROS
parameter with a ParameterDescriptor (description with unit, numeric range, read-only), a
schema may be given a prefix (``wheelchair.k_p``), and an on-set callback builds the
candidate dataclass and answers ``successful=False`` with the schema's reason when the new
value is invalid: never a silent coercion, never "skip and report success".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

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

__all__ = ["SchemaBinding", "declare_schemas", "ros_value", "schema_overrides"]

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def _descriptor(spec: ParameterSpec, name: str) -> ParameterDescriptor:
    kind = type(spec.default)
    unit = f" [{spec.unit}]" if spec.unit else ""
    bounds = "" if (spec.minimum is None and spec.maximum is None
                    and spec.choices is None) else f"; valid: {spec.bounds_text()}"
    descriptor = ParameterDescriptor(
        name=name, description=f"{spec.description}{unit}{bounds}", read_only=spec.read_only)
    if kind is tuple:
        descriptor.type = ParameterType.PARAMETER_DOUBLE_ARRAY
    else:
        descriptor.type = _TYPES[kind]
    # Ranges are advisory in the descriptor (exclusive bounds are checked by the schema).
    if kind is float and spec.minimum is not None and spec.maximum is not None:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0)]
    if kind is int and spec.minimum is not None and spec.maximum is not None:
        descriptor.integer_range = [IntegerRange(
            from_value=int(spec.minimum), to_value=int(spec.maximum), step=0)]
    return descriptor


def ros_value(value: Any) -> Any:
    """A schema value as rclpy accepts it (tuples become lists)."""
    return list(value) if isinstance(value, tuple) else value


@dataclasses.dataclass
class SchemaBinding:
    """One schema bound to a node: its prefix, its current validated value."""

    schema: type
    prefix: str
    value: Any

    def ros_name(self, field: str) -> str:
        return f"{self.prefix}.{field}" if self.prefix else field


def schema_overrides(binding: SchemaBinding, parameters: list[Parameter]) -> dict[str, Any]:
    """The {field: value} changes that ``parameters`` make to ``binding``'s schema."""
    changes = {}
    fields = {spec.name for spec in parameter_specs(binding.schema)}
    for param in parameters:
        name = param.name
        if binding.prefix:
            if not name.startswith(binding.prefix + "."):
                continue
            name = name[len(binding.prefix) + 1:]
        if name in fields:
            value = param.value
            changes[name] = tuple(value) if isinstance(value, (list,)) or (
                hasattr(value, "tolist") and not isinstance(value, (str, bytes))) else value
    return changes


def declare_schemas(
    node: Node,
    schemas: dict[str, type],
    on_change: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Declare every field of every schema; return the validated start-up values.

    Args:
        node: the node to declare on.
        schemas: {prefix: schema class}; prefix "" declares the fields unprefixed.
        on_change: called with {prefix: new validated value} after a successful set.

    Raises:
        ValueError: a start-up value (from a params file or ``-p``) breaks its schema; the
            message names the ROS parameter, so nothing starts half-configured.
    """
    bindings: list[SchemaBinding] = []
    values: dict[str, Any] = {}
    for prefix, schema in schemas.items():
        binding = SchemaBinding(schema=schema, prefix=prefix, value=None)
        declared = []
        for spec in parameter_specs(schema):
            name = binding.ros_name(spec.name)
            try:
                declared.append(node.declare_parameter(
                    name, ros_value(spec.default), _descriptor(spec, name),
                    ignore_override=False))
            except ParameterException as err:
                # rclpy's own range or type check on a start-up override.
                raise ValueError(f"{node.get_name()}: invalid parameter {name} "
                                 f"(valid: {spec.bounds_text()} {spec.unit}): {err}") from err
        changes = schema_overrides(binding, declared)
        try:
            binding.value = schema(**changes)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{node.get_name()}: invalid parameter: {_ros_reason(binding, err)}"
                             ) from err
        bindings.append(binding)
        values[prefix] = binding.value

    def on_set(parameters: list[Parameter]) -> SetParametersResult:
        candidates = {}
        for binding in bindings:
            changes = schema_overrides(binding, parameters)
            if not changes:
                continue
            try:
                candidates[binding.prefix] = dataclasses.replace(binding.value, **changes)
            except (TypeError, ValueError) as err:
                return SetParametersResult(successful=False, reason=_ros_reason(binding, err))
        for binding in bindings:
            if binding.prefix in candidates:
                binding.value = candidates[binding.prefix]
        if candidates and on_change is not None:
            on_change(candidates)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def _ros_reason(binding: SchemaBinding, err: Exception) -> str:
    """The schema's message with the ROS parameter name (prefix.field) in front."""
    text = str(err)
    owner = binding.schema.__name__ + "."
    if text.startswith(owner) and binding.prefix:
        text = binding.prefix + "." + text[len(owner):]
    elif text.startswith(owner):
        text = text[len(owner):]
    return text
