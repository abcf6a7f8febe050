"""`epc-ros docs [--check]`: README's node topic and parameter tables, from the graph spec.

Every node of ``epc_ros.graph.nodes.NODES`` gets a row in the topic table (its publications
and subscriptions per vehicle with default parameters: name, type, QoS role) and a parameter
table (one per vehicle when the vehicle changes what it declares; every field of its schemas
a row: ROS name, unit, default, valid values, meaning), so the README cannot drift from the
code. ``--check`` (run by the tests) fails when README.md is not what this would write, and
when a node that declares parameters would get an empty table (no spec, or nothing listed).
"""

from __future__ import annotations

import argparse
import enum
import re
import sys
from pathlib import Path

from epc_ros.core.parameters import parameter_specs
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph.nodes import NODES, Endpoint, NodeSpec, SchemaSlot

__all__ = ["parameter_tables", "topic_table", "table_problems", "update_readme", "main"]

BEGIN = "<!-- BEGIN GENERATED: node parameters (epc-ros docs) -->"
END = "<!-- END GENERATED: node parameters -->"
TOPICS_BEGIN = "<!-- BEGIN GENERATED: node topics (epc-ros docs) -->"
TOPICS_END = "<!-- END GENERATED: node topics -->"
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


def _endpoint_cell(endpoints: tuple[Endpoint, ...], dynamic: str) -> str:
    cells = [f"`{e.topic}` {e.msgtype.rsplit('/', 1)[-1]} ({e.role.value.replace('_', ' ')})"
             for e in endpoints]
    return " · ".join(cells + ([dynamic] if dynamic else [])) or "–"


def topic_table() -> str:
    """Markdown: each node's publications and subscriptions, per vehicle where they differ
    (default parameters, outside lockstep; rclpy's own endpoints left out)."""
    lines = ["| node | vehicle | subscribes | publishes |", "|---|---|---|---|"]
    for name in node_names():
        spec = NODES.get(name)
        if spec is None:
            continue
        by_vehicle = {vehicle: spec.endpoints_for(vehicle) for vehicle in VehicleKind}
        rows = ([("both", by_vehicle[VehicleKind.WHEELCHAIR])]
                if len(set(by_vehicle.values())) == 1
                else [(vehicle.value, endpoints) for vehicle, endpoints in by_vehicle.items()])
        for vehicle, endpoints in rows:
            subscribes = _endpoint_cell(
                endpoints.subscriptions,
                "every discovered topic" if endpoints.dynamic_subscriptions else "")
            publishes = _endpoint_cell(
                endpoints.publications,
                "the bag's topics" if endpoints.dynamic_publications else "")
            lines.append(f"| `{name}` | {vehicle} | {subscribes} | {publishes} |")
    return "\n".join(lines) + "\n"


def _replace_block(text: str, begin: str, end: str, content: str, marker: str) -> str:
    block = f"{begin}\n{content}{end}"
    if begin in text and end in text:
        return text[:text.index(begin)] + block + text[text.index(end) + len(end):]
    if marker in text:
        index = text.index(marker) + len(marker)
        return text[:index] + "\n" + block + "\n" + text[index:]
    return text.rstrip() + "\n\n" + marker + "\n" + block + "\n"


def update_readme(text: str) -> str:
    """README text with the generated blocks replaced (or added under ## Nodes)."""
    text = _replace_block(text, BEGIN, END, parameter_tables(), "## Nodes\n")
    return _replace_block(text, TOPICS_BEGIN, TOPICS_END, topic_table(), "## Nodes\n")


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
