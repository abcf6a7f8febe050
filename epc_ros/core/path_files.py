"""Guiding-path files: YAML path specs loaded with file-and-line error messages.

A path file holds one spec, the same mapping ``GuidePath.spec()`` returns, e.g.::

    kind: waypoints          # or line, arc, circle, sine, figure_eight
    closed: false
    points: [[0.0, 0.0], [5.0, 0.5], [10.0, 0.0]]   # m, in the path's world frame

Every problem is reported as ``PathFileError("<file>:<line>: <what is wrong>")``, with the
line of the offending field (or point) where the YAML parser knows it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import yaml

from epc_ros.core.path_geometry import GuidePath, PathSpecError, path_from_spec

__all__ = [
    "PathFileError",
    "load_path_file",
    "load_path_yaml",
    "path_from_spec",
    "path_to_yaml",
]

_LineMap = dict[tuple[Any, ...], int]


class PathFileError(ValueError):
    """A path file cannot be read as a valid path; the message starts ``<file>:<line>:``.

    Attributes:
        filename: the file (as given).
        line: 1-based line of the problem, or None when the parser does not know it.
    """

    def __init__(self, filename: str, line: int | None, problem: str) -> None:
        location = f"{filename}:{line}" if line is not None else filename
        super().__init__(f"{location}: {problem}")
        self.filename = filename
        self.line = line
        self.problem = problem


def _record_lines(node: yaml.Node, path: tuple[Any, ...], lines: _LineMap) -> None:
    """Map each key path (``("points", 3)``) to the 1-based line where its value starts."""
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            _record_lines(value_node, path + (key,), lines)
            # A key's own line, for "unknown field" errors that point at the key.
            lines.setdefault(path + (key,), key_node.start_mark.line + 1)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _record_lines(item, path + (index,), lines)


def _line_of(field: tuple[Any, ...], lines: _LineMap) -> int | None:
    for end in range(len(field), -1, -1):
        if field[:end] in lines:
            return lines[field[:end]]
    return None


def load_path_yaml(text: str, *, filename: str = "<string>") -> GuidePath:
    """Build a path from YAML text (see the module docstring for the format).

    Args:
        text: the YAML document.
        filename: how to name the source in error messages.

    Raises:
        PathFileError (a ValueError): invalid YAML, or an invalid spec; the message names
            ``filename`` and the line.
    """
    loader = yaml.SafeLoader(text)
    try:
        try:
            node = loader.get_single_node()
            data = loader.construct_document(node) if node is not None else None
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line = mark.line + 1 if mark is not None else None
        problem = err.problem or err.context or str(err)
        raise PathFileError(filename, line, f"invalid YAML: {problem}") from err
    except yaml.YAMLError as err:
        raise PathFileError(filename, None, f"invalid YAML: {err}") from err
    if node is None:
        raise PathFileError(filename, 1, "empty path file: expected a mapping with a 'kind'")
    lines: _LineMap = {}
    _record_lines(node, (), lines)
    if not isinstance(data, Mapping):
        raise PathFileError(filename, lines[()],
                            f"expected a mapping with a 'kind', got {type(data).__name__}")
    try:
        return path_from_spec(data)
    except PathSpecError as err:
        raise PathFileError(filename, _line_of(err.field, lines), str(err)) from err
    except ValueError as err:  # a constructor check without a field: blame the document
        raise PathFileError(filename, lines[()], str(err)) from err


def load_path_file(path: str | os.PathLike[str]) -> GuidePath:
    """Load the guiding path a YAML file describes.

    Args:
        path: the file.

    Raises:
        PathFileError (a ValueError): invalid YAML or spec, ``"<file>:<line>: <problem>"``.
        OSError: the file cannot be read (the message names it).
    """
    filename = os.fspath(path)
    with open(filename, encoding="utf-8") as stream:
        text = stream.read()
    return load_path_yaml(text, filename=filename)


def path_to_yaml(path: GuidePath) -> str:
    """The path's spec as YAML text that :func:`load_path_yaml` reads back identically.

    Floats are written with ``repr`` precision, so the round trip is exact; point lists are
    written one ``[x, y]`` pair per line.
    """
    return yaml.safe_dump(path.spec(), sort_keys=False, default_flow_style=None)
