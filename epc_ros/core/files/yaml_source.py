"""YAML documents with line numbers, so file errors can say ``<file>:<line>: <problem>``.

Shared by path files and scenario files: one parser, one line map, one error shape.
"""

from __future__ import annotations

from typing import Any

import yaml

__all__ = ["LineMap", "SourceError", "parse_yaml", "line_of"]

LineMap = dict[tuple[Any, ...], int]
"""1-based line of each value, keyed by its path (``("points", 3)``); a mapping key's own
line is under ``path + (key, "<key>")``."""


class SourceError(ValueError):
    """A file's content is invalid; the message starts ``<file>:<line>:``.

    Attributes:
        filename: the file (as given).
        line: 1-based line of the problem, or None when the parser does not know it.
        problem: the message without the location.
    """

    def __init__(self, filename: str, line: int | None, problem: str) -> None:
        location = f"{filename}:{line}" if line is not None else filename
        super().__init__(f"{location}: {problem}")
        self.filename = filename
        self.line = line
        self.problem = problem


def _record_lines(node: yaml.Node, path: tuple[Any, ...], lines: LineMap) -> None:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            lines[path + (key, "<key>")] = key_node.start_mark.line + 1
            _record_lines(value_node, path + (key,), lines)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _record_lines(item, path + (index,), lines)


def parse_yaml(text: str, filename: str, error: type[SourceError], *, what: str
               ) -> tuple[Any, LineMap]:
    """Parse one YAML document (safe loader) and map its values to lines.

    Args:
        text: the document. filename: how errors name it.
        error: the SourceError subclass to raise. what: e.g. "path file", for messages.

    Raises:
        error: invalid or empty YAML, at the parser's line.
    """
    try:
        # The reader checks the characters already in the constructor: inside the try.
        loader = yaml.SafeLoader(text)
        try:
            node = loader.get_single_node()
            data = loader.construct_document(node) if node is not None else None
        finally:
            loader.dispose()
    except yaml.reader.ReaderError as err:  # a non-printable character, at a position
        line = text.count("\n", 0, err.position) + 1 if isinstance(text, str) else None
        raise error(filename, line, f"invalid YAML: {err.reason} "
                    f"(character #x{err.character:04x})") from err
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        problem = err.problem or err.context or str(err)
        raise error(filename, mark.line + 1 if mark is not None else None,
                    f"invalid YAML: {problem}") from err
    except yaml.YAMLError as err:
        raise error(filename, None, f"invalid YAML: {err}") from err
    if node is None:
        raise error(filename, 1, f"empty {what}: expected a mapping")
    lines: LineMap = {}
    _record_lines(node, (), lines)
    return data, lines


def line_of(field: tuple[Any, ...], lines: LineMap) -> int | None:
    """The line of ``field``, or of its nearest enclosing value the map knows."""
    for end in range(len(field), -1, -1):
        if field[:end] in lines:
            return lines[field[:end]]
    return None
