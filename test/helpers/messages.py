"""Deterministic sample messages and a plain-data view of rclpy and rosbags messages."""

from __future__ import annotations

import importlib
from typing import Any

_INT_BITS = {"int8": 8, "int16": 16, "int32": 32, "int64": 64, "char": 8, "octet": 8, "byte": 8}


def _int_sample(kind: str, seed: int) -> int:
    if kind.startswith("uint") or kind in ("octet", "byte", "char"):
        bits = int(kind[4:]) if kind.startswith("uint") else 8
        return (seed * 37 + 11) % (1 << bits)
    bits = _INT_BITS[kind]
    half = 1 << (bits - 1)
    return ((seed * 37 + 11) % (2 * half)) - half


def _message_class(namespaced) -> type:
    module = importlib.import_module(".".join(namespaced.namespaces))
    return getattr(module, namespaced.name)


def _sample(slot_type, seed: int) -> Any:
    from rosidl_parser import definition as d

    if isinstance(slot_type, d.NamespacedType):
        message = _message_class(slot_type)()
        fill_rclpy_message(message, seed)
        return message
    if isinstance(slot_type, d.AbstractNestedType):
        count = slot_type.size if isinstance(slot_type, d.Array) else 2
        return [_sample(slot_type.value_type, seed + i) for i in range(count)]
    if isinstance(slot_type, d.AbstractGenericString):
        return f"sample-{seed}"
    kind = slot_type.typename
    if kind in ("double", "float"):
        return seed * 0.5 + 0.25
    if kind == "boolean":
        return seed % 2 == 1
    return _int_sample(kind, seed)


def fill_rclpy_message(message, seed: int = 1):
    """Set every field of an rclpy message (recursively) to a value derived from `seed`."""
    for index, (name, slot_type) in enumerate(zip(message.get_fields_and_field_types(),
                                                 type(message).SLOT_TYPES)):
        setattr(message, name, _sample(slot_type, seed + index))
    return message


def rclpy_to_plain(message) -> Any:
    """An rclpy message as nested dicts/lists of Python scalars."""
    if hasattr(message, "get_fields_and_field_types"):
        return {name: rclpy_to_plain(getattr(message, name))
                for name in message.get_fields_and_field_types()}
    if isinstance(message, (list, tuple)) or hasattr(message, "tolist"):
        return [rclpy_to_plain(v) for v in (message.tolist() if hasattr(message, "tolist")
                                            else message)]
    return message


def rosbags_to_plain(message, store) -> Any:
    """A rosbags message (of typestore `store`) as nested dicts/lists of Python scalars."""
    typename = getattr(message, "__msgtype__", None)
    if typename is not None:
        return {name: rosbags_to_plain(getattr(message, name), store)
                for name, _ in store.fielddefs[typename][1]}
    if hasattr(message, "tolist"):
        return message.tolist()
    if isinstance(message, (list, tuple)):
        return [rosbags_to_plain(v, store) for v in message]
    return message
