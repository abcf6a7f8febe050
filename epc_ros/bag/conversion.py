"""Re-encode a recorded message from the bag's definition into the installed one (no rclpy).

Fields are matched by name, recursively: a field only the bag has is dropped, a field only the
installed type has takes its default (0, False, '', empty sequence, a default nested message),
and a field whose kind changed (a number became a string, a message became a number) takes its
default too. Numbers are cast to the installed type (float32 -> float64, int8 -> int32); a
value the installed type cannot hold raises :class:`ConversionError`, so nothing undecodable is
ever produced.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys.base import normalize_fieldname
from rosbags.typesys.store import Typestore

from epc_ros.bag.definitions import differing_fields

__all__ = ["ConversionError", "MessageConverter"]

_NUMPY_TYPES = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "octet": np.uint8,
    "int8": np.int8, "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16,
    "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
    "float32": np.float32, "float64": np.float64,
    "float": np.float32, "double": np.float64,
}
_STRINGS = frozenset({"string", "wstring"})


class ConversionError(ValueError):
    """A message cannot be converted to the installed definition (names type and field)."""


class _MismatchError(Exception):
    pass


class MessageConverter:
    """Convert CDR messages of one type from a bag's definition to the installed one."""

    def __init__(self, msgtype: str, source: Typestore, target: Typestore) -> None:
        """Prepare the conversion of `msgtype`.

        Args:
            msgtype: the recorded type, e.g. 'sensor_msgs/msg/Range'.
            source: the store holding the bag's definition (BagReader.typestore).
            target: the store holding the installed definition.

        Raises:
            ConversionError: the installed store has no such type.
        """
        if msgtype not in target.fielddefs:
            raise ConversionError(f"{msgtype} is not installed: nothing to convert it to")
        self.msgtype = msgtype
        self.source = source
        self.target = target
        self.differences = differing_fields(source, target, msgtype)
        """What differs, e.g. ['variance: only installed'] (see differing_fields)."""

    def convert_bytes(self, data: bytes | memoryview) -> bytes:
        """One message's CDR bytes in the bag's definition -> CDR bytes in the installed one.

        Raises:
            ConversionError: the bytes do not decode with the bag's definition, or a value
                does not fit the installed type.
        """
        try:
            message = self.source.deserialize_cdr(data, self.msgtype)
        except Exception as err:  # noqa: BLE001 - any decoding failure
            raise ConversionError(f"a {self.msgtype} does not decode with the bag's "
                                  f"definition: {err}") from err
        converted = self.convert_message(message)
        try:
            return bytes(self.target.serialize_cdr(converted, self.msgtype))
        except Exception as err:  # noqa: BLE001 - e.g. a value out of range
            raise ConversionError(f"a {self.msgtype} does not fit the installed definition: "
                                  f"{err}") from err

    def convert_message(self, message: Any) -> Any:
        """A rosbags message of the bag's definition as one of the installed definition."""
        return self._message(message, self.msgtype, self.msgtype)

    # -- internals -----------------------------------------------------------------------------
    def _message(self, message: Any, source_type: str, target_type: str) -> Any:
        source_fields = dict(self.source.fielddefs[source_type][1]) if (
            source_type in self.source.fielddefs) else {}
        values = {}
        for name, target_desc in self.target.fielddefs[target_type][1]:
            attribute = normalize_fieldname(name)
            source_desc = source_fields.get(name)
            if source_desc is None or message is None:
                values[attribute] = self._default(target_desc)
                continue
            try:
                values[attribute] = self._value(getattr(message, normalize_fieldname(name)),
                                                source_desc, target_desc, f"{target_type}.{name}")
            except _MismatchError:
                values[attribute] = self._default(target_desc)
        return self.target.types[target_type](**values)

    def _value(self, value: Any, source_desc, target_desc, path: str) -> Any:
        source_kind, source_detail = source_desc
        target_kind, target_detail = target_desc
        if target_kind == Nodetype.BASE:
            if source_kind != Nodetype.BASE:
                raise _MismatchError
            return _cast(value, source_detail[0], target_detail[0], path)
        if target_kind == Nodetype.NAME:
            if source_kind != Nodetype.NAME:
                raise _MismatchError
            return self._message(value, source_detail, target_detail)
        if source_kind not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            raise _MismatchError
        source_element, target_element = source_detail[0], target_detail[0]
        if source_element[0] != target_element[0] or (
                target_element[0] not in (Nodetype.BASE, Nodetype.NAME)):
            raise _MismatchError
        items = [self._value(item, source_element, target_element, f"{path}[]")
                 for item in value]
        if target_kind == Nodetype.ARRAY:
            length = target_detail[1]
            items = items[:length] + [self._default(target_element)
                                      for _ in range(length - len(items))]
        return self._sequence(items, target_element)

    def _default(self, desc) -> Any:
        kind, detail = desc
        if kind == Nodetype.BASE:
            return "" if detail[0] in _STRINGS else _NUMPY_TYPES[detail[0]](0).item()
        if kind == Nodetype.NAME:
            return self._message(None, "", detail)
        element = detail[0]
        count = detail[1] if kind == Nodetype.ARRAY else 0
        return self._sequence([self._default(element) for _ in range(count)], element)

    @staticmethod
    def _sequence(items: list, element) -> Any:
        kind, detail = element
        if kind == Nodetype.BASE and detail[0] in _NUMPY_TYPES:
            return np.array(items, dtype=_NUMPY_TYPES[detail[0]])
        return items


def _cast(value: Any, source_type: str, target_type: str, path: str) -> Any:
    if target_type in _STRINGS:
        if source_type not in _STRINGS:
            raise _MismatchError
        return str(value)
    if source_type in _STRINGS:
        raise _MismatchError
    numpy_type = _NUMPY_TYPES[target_type]
    if numpy_type is np.bool_:
        return bool(value)
    if np.issubdtype(numpy_type, np.integer):
        if isinstance(value, float) and not float(value).is_integer():
            raise ConversionError(f"{path}: {value!r} is not an integer ({target_type})")
        limits = np.iinfo(numpy_type)
        if not limits.min <= int(value) <= limits.max:
            raise ConversionError(f"{path}: {value!r} does not fit {target_type}")
        return int(value)
    return float(value)
