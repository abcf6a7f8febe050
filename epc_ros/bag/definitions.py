"""Message types as a bag defines them: a typestore from the bag's own definitions (no rclpy).

A bag carries the definition of every recorded type (MCAP schema, sqlite3 ``message_definitions``
table). When that definition differs from the installed one (a bag of another distribution,
e.g. Humble's sensor_msgs/Range without ``variance``; one of ours recorded before a message
changed), the bytes were written with the bag's definition and decode only with it. So a bag is
read with :func:`bag_typestore`: the bag's definitions first, installed types for the rest.
Definitions are compared by structure (field names and types, nested types recursively), the
part that decides how the bytes decode; comments, constants and text layout do not matter.
"""

from __future__ import annotations

from collections import ChainMap
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType

from rosbags.interfaces import Nodetype
from rosbags.typesys import get_types_from_idl, get_types_from_msg
from rosbags.typesys.store import Typestore

__all__ = ["BagTypes", "bag_typestore", "differing_fields", "parse_definition",
           "same_structure"]

DefinitionFormat = str
"""'msg' (ros2msg) or 'idl' (ros2idl)."""


@dataclass(frozen=True, slots=True)
class BagTypes:
    """The typestore a bag decodes with, and which of its types differ from the installed.

    Attributes:
        store: the bag's definitions plus installed types for those the bag does not define
            (the installed store itself when every definition in the bag is the installed one).
        differing: recorded types whose bag definition differs from the installed one (or
            that are not installed at all).
        unparsable: {type: reason} of definitions that could not be parsed (installed used).
    """

    store: Typestore
    differing: frozenset[str]
    unparsable: Mapping[str, str]


@lru_cache(maxsize=1024)
def parse_definition(msgtype: str, definition_format: DefinitionFormat,
                     text: str) -> Mapping:
    """The rosbags parse trees of a full definition (the type and its nested sections);
    cached, as a report over many trials opens the same definitions again (do not modify).

    Raises:
        ValueError: unknown format or a definition that does not parse (names the type).
    """
    try:
        if definition_format == "msg":
            return MappingProxyType(dict(get_types_from_msg(text, msgtype)))
        if definition_format == "idl":
            return MappingProxyType(dict(get_types_from_idl(text)))
    except Exception as err:  # noqa: BLE001 - the parser raises several kinds
        raise ValueError(f"definition of {msgtype} does not parse: {err}") from err
    raise ValueError(f"definition of {msgtype} has unknown format {definition_format!r}")


def bag_typestore(definitions: Mapping[str, tuple[DefinitionFormat, str]],
                  installed: Typestore) -> BagTypes:
    """A typestore holding the bag's definitions, and the installed types besides.

    Args:
        definitions: {recorded type: (format, full definition text)} as the bag holds them.
        installed: the installed types (e.g. the project typestore).
    """
    parsed: dict = {}
    unparsable: dict[str, str] = {}
    for msgtype, (definition_format, text) in definitions.items():
        if not text.strip():
            continue
        try:
            types = parse_definition(msgtype, definition_format, text)
        except ValueError as err:
            unparsable[msgtype] = str(err)
            continue
        for name, tree in types.items():
            parsed.setdefault(name, tree)  # nested sections repeat across types
    # Compared on the parse trees first: generating a store's code costs ~50 ms per bag, and
    # a bag whose every definition is the installed one is read with the installed store.
    bag_view = _FieldView(ChainMap(parsed, installed.fielddefs))
    differing = frozenset(
        msgtype for msgtype in definitions
        if msgtype in parsed and not same_structure(bag_view, installed, msgtype))
    if not differing:
        return BagTypes(installed, differing, unparsable)
    store = Typestore()
    store.register(parsed)
    for name, fielddef in installed.fielddefs.items():
        if name not in store.fielddefs:
            store.fielddefs[name] = fielddef
            store.types[name] = installed.types[name]
    return BagTypes(store, differing, unparsable)


@dataclass(frozen=True, slots=True)
class _FieldView:
    """Just the ``fielddefs`` of a typestore (what the comparison reads)."""

    fielddefs: Mapping


def same_structure(first: Typestore, second: Typestore, msgtype: str) -> bool:
    """Whether `msgtype` has the same fields (names, types, nested types) in both stores."""
    return not differing_fields(first, second, msgtype, limit=1)


def differing_fields(source: Typestore, target: Typestore, msgtype: str, *,
                     limit: int = 100) -> list[str]:
    """Dotted paths of fields that differ between the two stores' `msgtype` (at most
    `limit`): 'variance: only installed', 'header.seq: only in bag', 'x: float32 -> float64'.
    A type the target does not know at all gives ['<type>: not installed']."""
    found: list[str] = []
    seen: set[tuple[str, str]] = set()

    def compare(source_type: str, target_type: str, prefix: str) -> None:
        if len(found) >= limit or (source_type, target_type) in seen:
            return
        seen.add((source_type, target_type))
        if target_type not in target.fielddefs:
            found.append(f"{prefix or target_type}: not installed")
            return
        if source_type not in source.fielddefs:
            found.append(f"{prefix or source_type}: not in the bag")
            return
        source_fields = dict(source.fielddefs[source_type][1])
        target_fields = dict(target.fielddefs[target_type][1])
        if list(source_fields) != list(target_fields):
            for name in source_fields.keys() - target_fields.keys():
                found.append(f"{prefix}{name}: only in bag")
            for name in target_fields.keys() - source_fields.keys():
                found.append(f"{prefix}{name}: only installed")
            if source_fields.keys() == target_fields.keys():
                found.append(f"{prefix or source_type}: fields in another order")
        for name in source_fields.keys() & target_fields.keys():
            compare_desc(source_fields[name], target_fields[name], f"{prefix}{name}")

    def compare_desc(source_desc, target_desc, path: str) -> None:
        source_kind, source_detail = source_desc
        target_kind, target_detail = target_desc
        if source_kind != target_kind:
            found.append(f"{path}: {describe(source_desc)} -> {describe(target_desc)}")
        elif source_kind == Nodetype.BASE:
            if source_detail != target_detail:
                found.append(f"{path}: {describe(source_desc)} -> {describe(target_desc)}")
        elif source_kind == Nodetype.NAME:
            compare(source_detail, target_detail, f"{path}.")
        else:  # ARRAY or SEQUENCE: (element, length or bound)
            if source_detail[1] != target_detail[1]:
                found.append(f"{path}: {describe(source_desc)} -> {describe(target_desc)}")
            compare_desc(source_detail[0], target_detail[0], f"{path}[]")

    compare(msgtype, msgtype, "")
    return sorted(found)[:limit]


def describe(desc) -> str:
    """A rosbags field description as .msg text: 'float32', 'std_msgs/msg/Header', 'int8[3]'."""
    kind, detail = desc
    if kind == Nodetype.BASE:
        name, bound = detail
        return f"{name}<={bound}" if bound else name
    if kind == Nodetype.NAME:
        return detail
    element, count = detail
    if kind == Nodetype.ARRAY:
        return f"{describe(element)}[{count}]"
    return f"{describe(element)}[<={count}]" if count else f"{describe(element)}[]"
