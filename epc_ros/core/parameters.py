"""Parameter schemas: frozen dataclasses whose fields carry unit, bounds and description.

Each node's (or core component's) parameters are one frozen dataclass declared with
:func:`parameter_schema` from :func:`parameter` fields. Construction validates every field
(type, every bound, every choice) before the class's own ``__post_init__`` (cross-field
rules) runs, and raises ``ValueError`` naming the field, the bad value and the rule, so
nothing starts half-configured and no schema can forget a check. An option is an Enum: its
field accepts the member or its ROS value (``3``, ``"radial"``) and refuses any other. The ROS
shell (``epc_ros.ros_io``) reads the same metadata to declare ROS parameters with
descriptors and to reject bad ``ros2 param set`` calls, and the README tables are generated
from it, so the schema is the single source of truth.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Sequence
from typing import Any, TypeVar

__all__ = [
    "ParameterSpec",
    "parameter",
    "parameter_schema",
    "is_parameter_schema",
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
    options: type[enum.Enum] | None = None

    @property
    def ros_type(self) -> type:
        """The Python type of the ROS value: an option's value type, else the default's."""
        if self.options is not None:
            return type(self.default.value)
        return type(self.default)

    @property
    def ros_default(self) -> Any:
        """The default as ROS holds it (an option's value, a list for a tuple)."""
        if isinstance(self.default, enum.Enum):
            return self.default.value
        return list(self.default) if isinstance(self.default, tuple) else self.default

    @property
    def is_constrained(self) -> bool:
        """Whether the field has a bound or a choice to enforce."""
        return not (self.minimum is None and self.maximum is None and self.choices is None)

    @property
    def has_exclusive_bound(self) -> bool:
        """A strict lower bound (rcl's ranges are inclusive, so it cannot be a range)."""
        return self.minimum is not None and self.exclusive_minimum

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
        choices: the allowed values, for enumerated integers or strings; for an Enum
            default they are the enum's values (an option is best an Enum).
        read_only: cannot change after start-up (e.g. the vehicle kind).
    """
    if isinstance(default, (list, dict, set)):
        raise TypeError("use a tuple default: mutable defaults are shared between instances")
    options = type(default) if isinstance(default, enum.Enum) else None
    if options is not None:
        allowed = tuple(member.value for member in options)
        if choices is not None and tuple(choices) != allowed:
            raise TypeError(f"an Enum field's choices are its values {allowed!r}")
        choices = allowed
    metadata = {
        "unit": unit,
        "description": description,
        "minimum": minimum,
        "maximum": maximum,
        "exclusive_minimum": exclusive_minimum,
        "choices": None if choices is None else tuple(choices),
        "read_only": read_only,
        "options": options,
    }
    return dataclasses.field(default=default, metadata=metadata)


_SCHEMA_MARK = "__parameter_schema__"
SchemaT = TypeVar("SchemaT", bound=type)


def parameter_schema(cls: SchemaT) -> SchemaT:
    """Make ``cls`` a frozen, slotted dataclass that validates every field at construction.

    Every bound and choice a :func:`parameter` field declares is enforced (and raw option
    values become their Enum member) before the class's own ``__post_init__`` runs, so a
    schema holds only cross-field rules there and cannot forget a field's check.
    """
    own_post_init = cls.__dict__.get("__post_init__")

    def validate_then_check(self: Any) -> None:
        validate_parameters(self)
        if own_post_init is not None:
            own_post_init(self)

    validate_then_check.__name__ = "__post_init__"
    cls.__post_init__ = validate_then_check  # type: ignore[attr-defined]
    setattr(cls, _SCHEMA_MARK, True)
    return dataclasses.dataclass(frozen=True, slots=True)(cls)  # type: ignore[return-value]


def is_parameter_schema(schema: type | Any) -> bool:
    """Whether ``schema`` was declared with :func:`parameter_schema`."""
    return bool(getattr(schema, _SCHEMA_MARK, False))


def parameter_specs(schema: type | Any) -> tuple[ParameterSpec, ...]:
    """The :class:`ParameterSpec` of every field of a schema class or instance.

    Raises:
        TypeError: ``schema`` has parameter fields but is not a :func:`parameter_schema`
            (its construction would not check them).
    """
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
                options=meta.get("options"),
            )
        )
    if specs and not is_parameter_schema(schema):
        name = getattr(schema, "__name__", type(schema).__name__)
        raise TypeError(f"{name} has parameter() fields: declare it with @parameter_schema "
                        "so that construction enforces them")
    return tuple(specs)


def _option(spec: ParameterSpec, value: Any, where: str) -> enum.Enum:
    """The option member named by ``value`` (a member or its ROS value)."""
    assert spec.options is not None
    if isinstance(value, spec.options):
        return value
    kind = spec.ros_type
    if type(value) is kind or (kind is int and isinstance(value, int)
                               and not isinstance(value, bool)):
        for member in spec.options:
            if member.value == value:
                return member
    raise ValueError(f"{where} must be {spec.bounds_text()}, got {value!r}")


def _check_value(spec: ParameterSpec, value: Any, owner: str) -> None:
    where = f"{owner}.{spec.name}"
    expected = type(spec.default)
    if spec.options is not None:
        return  # converted (or refused) by _option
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

    :func:`parameter_schema` calls it before the class's own ``__post_init__``. Integers
    are accepted for float fields and converted (YAML and ROS give ``1`` for ``1.0``), an
    option's ROS value becomes its Enum member; every other mismatch is an error.
    """
    owner = type(instance).__name__
    for spec in parameter_specs(instance):
        value = getattr(instance, spec.name)
        if spec.options is not None:
            object.__setattr__(instance, spec.name, _option(spec, value, f"{owner}.{spec.name}"))
            continue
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
