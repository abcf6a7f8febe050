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

import yaml

from epc_ros.core.files.yaml_source import SourceError, line_of, parse_yaml
from epc_ros.core.geometry.path_geometry import GuidePath, PathSpecError, path_from_spec

__all__ = [
    "MAX_PATH_DOCUMENT_CHARS",
    "PathFileError",
    "load_path_file",
    "load_path_yaml",
    "path_from_spec",
    "path_to_yaml",
]

MAX_PATH_DOCUMENT_CHARS = 262_144
"""Longest path document read (characters): ~5000 waypoints. A longer one, e.g. a huge
string on epc/path_request, is refused before parsing, which would block its caller."""


class PathFileError(SourceError):
    """A path file cannot be read as a valid path; the message starts ``<file>:<line>:``.

    Attributes: ``filename``, ``line`` (1-based, or None) and ``problem``, as SourceError.
    """


def load_path_yaml(text: str, *, filename: str = "<string>") -> GuidePath:
    """Build a path from YAML text (see the module docstring for the format).

    Args:
        text: the YAML document.
        filename: how to name the source in error messages.

    Raises:
        PathFileError (a ValueError): invalid YAML, or an invalid spec; the message names
            ``filename`` and the line; also a document longer than
            :data:`MAX_PATH_DOCUMENT_CHARS`.
    """
    if len(text) > MAX_PATH_DOCUMENT_CHARS:
        raise PathFileError(filename, 1, f"path document of {len(text)} characters is over "
                            f"the limit of {MAX_PATH_DOCUMENT_CHARS}")
    data, lines = parse_yaml(text, filename, PathFileError, what="path file")
    if not isinstance(data, Mapping):
        raise PathFileError(filename, lines[()],
                            f"expected a mapping with a 'kind', got {type(data).__name__}")
    try:
        return path_from_spec(data)
    except PathSpecError as err:
        raise PathFileError(filename, line_of(err.field, lines), str(err)) from err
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
