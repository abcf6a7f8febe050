"""What setup.py declares, read from its source (the one list) and from the installed metadata."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import NamedTuple

REPO_ROOT = Path(__file__).resolve().parents[2]
PACKAGE_NAME = "epc_ros"


class EntryPoint(NamedTuple):
    """One console_scripts line: executable name, module, function."""

    name: str
    module: str
    function: str

    @classmethod
    def parse(cls, line: str) -> EntryPoint:
        """Parse 'name = module:function'."""
        name, _, target = line.partition("=")
        module, _, function = target.strip().partition(":")
        return cls(name.strip(), module.strip(), function.strip())


def setup_py_lists() -> dict[str, list[str]]:
    """The module-level list literals of setup.py (NODE_EXECUTABLES, CONSOLE_COMMANDS)."""
    tree = ast.parse((REPO_ROOT / "setup.py").read_text(encoding="utf-8"))
    lists: dict[str, list[str]] = {}
    for statement in tree.body:
        if isinstance(statement, ast.Assign) and isinstance(statement.value, ast.List):
            for target in statement.targets:
                if isinstance(target, ast.Name):
                    lists[target.id] = [ast.literal_eval(e) for e in statement.value.elts]
    return lists


def node_executables() -> list[EntryPoint]:
    """setup.py's node executables: one per node, `ros2 run epc_ros <name>`."""
    return [EntryPoint.parse(line) for line in setup_py_lists()["NODE_EXECUTABLES"]]


def console_commands() -> list[EntryPoint]:
    """setup.py's project commands (epc-ros)."""
    return [EntryPoint.parse(line) for line in setup_py_lists()["CONSOLE_COMMANDS"]]
