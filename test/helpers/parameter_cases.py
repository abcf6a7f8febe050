"""The graph contract's parameter rules as a table: every bounded or enumerated field of
every node in NODES, with a value breaking each rule (no rclpy)."""

from __future__ import annotations

import dataclasses
from typing import Any

from epc_ros.core.parameters import ParameterSpec, parameter_specs
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph.nodes import NODES, NodeSpec, SchemaSlot

__all__ = ["Violation", "violations", "violations_of", "valid_change"]


@dataclasses.dataclass(frozen=True)
class Violation:
    """One rule of one field and a value breaking it."""

    node: str
    vehicle: VehicleKind
    slot: SchemaSlot
    spec: ParameterSpec
    rule: str            # "choice", "minimum", "maximum"
    value: Any           # the ROS value (int, float or str)

    @property
    def ros_name(self) -> str:
        return self.slot.ros_name(self.spec.name)

    @property
    def id(self) -> str:
        return f"{self.node}[{self.vehicle.value}]:{self.ros_name}:{self.rule}"


def _bad_values(spec: ParameterSpec) -> list[tuple[str, Any]]:
    kind = spec.ros_type
    if spec.choices is not None:
        if kind is int:
            return [("choice", max(spec.choices) + 1)]
        return [("choice", f"not_{spec.choices[0]}")]
    bad = []
    if spec.minimum is not None:
        low = spec.minimum if spec.exclusive_minimum else spec.minimum - 1
        bad.append(("minimum", kind(low)))
    if spec.maximum is not None:
        bad.append(("maximum", kind(spec.maximum + 1)))
    return bad


def violations_of(spec_: NodeSpec, vehicle: VehicleKind) -> list[Violation]:
    """Every (field, rule) violation of one node serving ``vehicle``."""
    found = []
    for slot in spec_.slots(vehicle):
        for field in parameter_specs(slot.schema):
            for rule, value in _bad_values(field):
                found.append(Violation(spec_.name, vehicle, slot, field, rule, value))
    return found


def violations() -> list[Violation]:
    """Every violation of every node for every vehicle it serves differently."""
    found = []
    for spec_ in NODES.values():
        vehicles = [next(iter(spec_.parameters))] if spec_.is_vehicle_independent() else list(
            spec_.parameters)
        for vehicle in vehicles:
            found += violations_of(spec_, vehicle)
    return found


def _other_value(field: ParameterSpec) -> Any:
    kind = field.ros_type
    if field.choices is not None or kind not in (float, int, bool):
        return None
    if kind is bool:
        return not field.default
    step = kind(1)
    if field.minimum is not None and field.maximum is not None and kind is float:
        return (field.minimum + field.maximum) / 2.0
    if field.maximum is not None:
        return field.default - step
    return field.default + step


def valid_change(spec_: NodeSpec, vehicle: VehicleKind) -> tuple[str, Any] | None:
    """A writable number (else flag) and a valid value other than its default."""
    fields = [(slot, field) for slot in spec_.slots(vehicle)
              for field in parameter_specs(slot.schema) if not field.read_only]
    fields.sort(key=lambda pair: (pair[1].ros_type is not float, pair[1].ros_type is not int))
    for slot, field in fields:
        value = _other_value(field)
        if value is None or value == field.default:
            continue
        try:
            slot.schema(**{field.name: value})
        except ValueError:
            continue
        return slot.ros_name(field.name), value
    return None
