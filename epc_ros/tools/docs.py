"""`epc-ros docs [--check]`: README's node parameter tables, generated from the graph spec.

Every node of ``epc_ros.graph.nodes.NODES`` gets a table (one per vehicle when the vehicle
changes what it declares); every field of its schemas becomes a row (ROS name, unit,
default, valid values, meaning), so the README cannot drift from the code. ``--check`` (run
by the tests) fails when README.md is not what this would write, and when a node that
declares parameters would get an empty table (it has no spec, or its spec lists nothing).
"""

from __future__ import annotations

import argparse
import enum
import re
import sys
from pathlib import Path

from epc_ros.core.parameters import parameter_specs
from epc_ros.graph.nodes import NODES, NodeSpec, SchemaSlot

__all__ = ["parameter_tables", "table_problems", "update_readme", "main"]

BEGIN = "<!-- BEGIN GENERATED: node parameters (epc-ros docs) -->"
END = "<!-- END GENERATED: node parameters -->"
ROOT = Path(__file__).resolve().parents[2]


def node_names() -> list[str]:
    """Node executables, read from setup.py's NODE_EXECUTABLES (the one list)."""
    source = (ROOT / "setup.py").read_text()
    return re.findall(r"[\"'](\w+) = epc_ros\.nodes\.\w+:main[\"']", source)


def _format(value) -> str:
    if isinstance(value, enum.Enum):
        return _format(value.value)
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, str):
        return f"`{value}`" if value else '`""`'
    return f"`{value}`".lower() if isinstance(value, bool) else str(value)


def _rows(slots: tuple[SchemaSlot, ...]) -> list[str]:
    rows = []
    for slot in slots:
        for spec in parameter_specs(slot.schema):
            valid = spec.bounds_text() if spec.is_constrained else ""
            meaning = spec.description + (" (read-only)" if spec.read_only else "")
            meaning = meaning.replace("|", "\\|")   # a pipe would end the cell
            rows.append(f"| `{slot.ros_name(spec.name)}` | {spec.unit} | "
                        f"{_format(spec.default)} | {valid} | {meaning} |")
    return rows


def _tables(spec: NodeSpec) -> list[tuple[str, list[str]]]:
    """(heading, rows) of the node's tables: one, or one per vehicle."""
    if spec.is_vehicle_independent():
        slots = next(iter(spec.parameters.values()))
        return [(f"### `{spec.name}` parameters", _rows(slots))]
    return [(f"### `{spec.name}` parameters ({vehicle.value})", _rows(slots))
            for vehicle, slots in spec.parameters.items()]


def _declares_parameters(name: str) -> bool:
    source = ROOT / "epc_ros" / "nodes" / f"{name}.py"
    return source.is_file() and "declare_" in source.read_text()


def table_problems() -> list[str]:
    """Why the tables would be incomplete: a node declaring parameters with no rows."""
    problems = []
    for name in node_names():
        spec = NODES.get(name)
        if spec is None:
            if _declares_parameters(name):
                problems.append(f"node {name!r} declares parameters but has no spec in "
                                "epc_ros.graph.nodes.NODES: its table would be empty")
            continue
        for heading, rows in _tables(spec):
            if not rows and _declares_parameters(name):
                problems.append(f"{heading.lstrip('# ')}: empty table, but node {name!r} "
                                "declares parameters")
    return problems


def parameter_tables() -> str:
    """Markdown: one table per node (per vehicle where the vehicle matters)."""
    lines = []
    for name in node_names():
        spec = NODES.get(name)
        for heading, rows in _tables(spec) if spec is not None else []:
            lines += [heading, "",
                      "| parameter | unit | default | valid | meaning |",
                      "|---|---|---|---|---|", *rows, ""]
    return "\n".join(lines).rstrip() + "\n"


def update_readme(text: str) -> str:
    """README text with the generated block replaced (or appended under ## Nodes)."""
    block = f"{BEGIN}\n{parameter_tables()}{END}"
    if BEGIN in text and END in text:
        start = text.index(BEGIN)
        end = text.index(END) + len(END)
        return text[:start] + block + text[end:]
    marker = "## Nodes\n"
    if marker in text:
        index = text.index(marker) + len(marker)
        return text[:index] + "\n" + block + "\n" + text[index:]
    return text.rstrip() + "\n\n## Nodes\n\n" + block + "\n"


def main(argv: list[str], prog: str = "epc-ros docs") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="fail if README.md is not up to date (do not write)")
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    options = parser.parse_args(argv)
    current = options.readme.read_text()
    wanted = update_readme(current)
    problems = table_problems()
    for problem in problems:
        print(f"{prog}: {problem}", file=sys.stderr)
    if options.check:
        if problems:
            return 1
        if current != wanted:
            print(f"{prog}: {options.readme} is out of date: run `epc-ros docs`",
                  file=sys.stderr)
            return 1
        return 0
    options.readme.write_text(wanted)
    return 1 if problems else 0
