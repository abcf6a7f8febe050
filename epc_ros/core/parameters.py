"""Parameter schemas: frozen dataclasses whose fields carry unit, bounds and description.

Each node's (or core component's) parameters are one frozen dataclass built from
:func:`parameter` fields. Construction validates every field and raises ``ValueError``
naming the field, the bad value and the bounds, so nothing starts half-configured. The ROS
shell (``epc_ros.ros_io``) reads the same metadata to declare ROS parameters with
descriptors and to reject bad ``ros2 param set`` calls, and the README tables are generated
from it, so the schema is the single source of truth.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

__all__ = [
    "ParameterSpec",
    "parameter",
    "parameter_specs",
    "validate_parameters",
    "replace_parameters",
]


@dataclasses.dataclass(frozen=True, slots=True)
class ParameterSpec:
    """What the schema says about one parameter."""

    name: str
    default: Any
    unit: str
    description: str
    minimum: float | None
    maximum: float | None
    exclusive_minimum: bool
    choices: tuple[Any, ...] | None
    read_only: bool

    def bounds_text(self) -> str:
        """Human-readable bounds, e.g. ``(0, 10]`` or ``one of ('a', 'b')``."""
        if self.choices is not None:
            return f"one of {self.choices!r}"
        low = "-inf" if self.minimum is None else f"{self.minimum:g}"
        high = "inf" if self.maximum is None else f"{self.maximum:g}"
        left = "(" if (self.minimum is None or self.exclusive_minimum) else "["
        right = ")" if self.maximum is None else "]"
        return f"{left}{low}, {high}{right}"


def parameter(
    default: Any,
    *,
    unit: str = "",
    description: str,
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive_minimum: bool = False,
    choices: Sequence[Any] | None = None,
    read_only: bool = False,
) -> Any:
    """A dataclass field with schema metadata.

    Args:
        default: the default value (its type is the parameter's type).
        unit: SI unit, e.g. ``"m/s"``; empty for dimensionless values.
        description: one sentence for the ROS descriptor and the README.
        minimum, maximum: inclusive bounds for numbers (``exclusive_minimum`` makes the lower
            bound strict, for quantities that must be > 0).
        choices: the allowed values, for enumerated strings or integers.
        read_only: cannot change after start-up (e.g. the vehicle kind).
    """
    if isinstance(default, (list, dict, set)):
        raise TypeError("use a tuple default: mutable defaults are shared between instances")
    metadata = {
        "unit": unit,
        "description": description,
        "minimum": minimum,
        "maximum": maximum,
        "exclusive_minimum": exclusive_minimum,
        "choices": None if choices is None else tuple(choices),
        "read_only": read_only,
    }
    return dataclasses.field(default=default, metadata=metadata)


def parameter_specs(schema: type | Any) -> tuple[ParameterSpec, ...]:
    """The :class:`ParameterSpec` of every field of a schema class or instance."""
    specs = []
    for field in dataclasses.fields(schema):
        meta = field.metadata
        if "description" not in meta:
            continue
        specs.append(
            ParameterSpec(
                name=field.name,
                default=field.default,
                unit=meta["unit"],
                description=meta["description"],
                minimum=meta["minimum"],
                maximum=meta["maximum"],
                exclusive_minimum=meta["exclusive_minimum"],
                choices=meta["choices"],
                read_only=meta["read_only"],
            )
        )
    return tuple(specs)


def _check_value(spec: ParameterSpec, value: Any, owner: str) -> None:
    where = f"{owner}.{spec.name}"
    expected = type(spec.default)
    if expected is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{where} must be finite, got {value!r}")
    elif expected is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} must be an integer, got {value!r}")
    elif expected is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
    elif expected is str:
        if not isinstance(value, str):
            raise ValueError(f"{where} must be a string, got {value!r}")
    elif expected is tuple:
        if not isinstance(value, tuple):
            raise ValueError(f"{where} must be a list, got {value!r}")
        for item in value:
            if isinstance(item, float) and not math.isfinite(item):
                raise ValueError(f"{where} must hold finite numbers, got {value!r}")
    if spec.choices is not None and value not in spec.choices:
        raise ValueError(f"{where} must be {spec.bounds_text()}, got {value!r}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        too_low = spec.minimum is not None and (
            value <= spec.minimum if spec.exclusive_minimum else value < spec.minimum
        )
        too_high = spec.maximum is not None and value > spec.maximum
        if too_low or too_high:
            raise ValueError(
                f"{where} must be in {spec.bounds_text()} {spec.unit}".rstrip()
                + f", got {value!r}"
            )


def validate_parameters(instance: Any) -> None:
    """Raise ``ValueError`` naming the first field whose value breaks its schema.

    Call it from a schema's ``__post_init__``. Integers are accepted for float fields and
    converted (YAML and ROS give ``1`` for ``1.0``), every other type mismatch is an error.
    """
    owner = type(instance).__name__
    for spec in parameter_specs(instance):
        value = getattr(instance, spec.name)
        if type(spec.default) is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
            object.__setattr__(instance, spec.name, value)
        if type(spec.default) is tuple and isinstance(value, list):
            value = tuple(value)
            object.__setattr__(instance, spec.name, value)
        _check_value(spec, value, owner)


def replace_parameters(instance: Any, **changes: Any) -> Any:
    """A validated copy of ``instance`` with ``changes`` applied (unknown names rejected)."""
    names = {spec.name for spec in parameter_specs(instance)}
    unknown = sorted(set(changes) - names)
    if unknown:
        raise ValueError(f"{type(instance).__name__} has no parameter {unknown[0]!r}")
    return dataclasses.replace(instance, **changes)
