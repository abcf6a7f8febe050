"""`epc-ros docs [--check]`: README's node parameter tables, generated from the schemas.

Each node module exposes ``SCHEMAS = {prefix: schema class}``; every field becomes a row
(ROS name, type, unit, default, bounds, description), so the README cannot drift from the
code: ``--check`` (run by the tests) fails when README.md is not what this would write.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from pathlib import Path

from epc_ros.core.parameters import parameter_specs

__all__ = ["parameter_tables", "update_readme", "main"]

BEGIN = "<!-- BEGIN GENERATED: node parameters (epc-ros docs) -->"
END = "<!-- END GENERATED: node parameters -->"
ROOT = Path(__file__).resolve().parents[2]


def node_names() -> list[str]:
    """Node executables, read from setup.py's NODE_EXECUTABLES (the one list)."""
    source = (ROOT / "setup.py").read_text()
    return re.findall(r"'(\w+) = epc_ros\.nodes\.\w+:main'", source)


def _format(value) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, str):
        return f"`{value}`" if value else '`""`'
    return f"`{value}`".lower() if isinstance(value, bool) else str(value)


def parameter_tables() -> str:
    """Markdown: one table per node."""
    lines = []
    for name in node_names():
        module = importlib.import_module(f"epc_ros.nodes.{name}")
        schemas = getattr(module, "SCHEMAS", {})
        lines += [f"### `{name}` parameters", "",
                  "| parameter | unit | default | valid | meaning |",
                  "|---|---|---|---|---|"]
        for prefix, schema in schemas.items():
            for spec in parameter_specs(schema):
                ros_name = f"{prefix}.{spec.name}" if prefix else spec.name
                valid = "" if (spec.minimum is None and spec.maximum is None
                               and spec.choices is None) else spec.bounds_text()
                meaning = spec.description + (" (read-only)" if spec.read_only else "")
                meaning = meaning.replace("|", "\\|")   # a pipe would end the cell
                lines.append(f"| `{ros_name}` | {spec.unit} | {_format(spec.default)} | "
                             f"{valid} | {meaning} |")
        lines.append("")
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
    if options.check:
        if current != wanted:
            print(f"{prog}: {options.readme} is out of date: run `epc-ros docs`",
                  file=sys.stderr)
            return 1
        return 0
    options.readme.write_text(wanted)
    return 0
