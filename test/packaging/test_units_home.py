"""Nanoseconds per second have one home, epc_ros/core/units.py (NS_PER_S and the stamp
conversions): no module under epc_ros/ spells the factor itself.

Numeric literals are read from the syntax tree, so a tolerance written 1e-9 is not a factor;
the factor is 1e9 or 1_000_000_000 (10 ** 9 too), and a stamp's nanosec scaled by 1e-9.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "epc_ros"
HOME = PACKAGE / "core" / "units.py"


def _spellings(tree: ast.AST) -> list[int]:
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and type(node.value) in (int, float) and (
                node.value == 1e9):
            lines.append(node.lineno)
        elif (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow)
              and isinstance(node.left, ast.Constant) and node.left.value == 10
              and isinstance(node.right, ast.Constant) and node.right.value == 9):
            lines.append(node.lineno)
        elif (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult)
              and any(isinstance(side, ast.Attribute) and side.attr == "nanosec"
                      for side in (node.left, node.right))):
            lines.append(node.lineno)
    return sorted(set(lines))


def test_no_module_spells_nanoseconds_per_second():
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == HOME:
            continue
        lines = _spellings(ast.parse(path.read_text(), filename=str(path)))
        if lines:
            found[str(path.relative_to(PACKAGE))] = lines
    assert found == {}, "use epc_ros.core.units (NS_PER_S, ns_from_stamp, s_from_stamp)"


def test_the_check_finds_each_spelling():
    for source in ("x = t / 1e9", "x = 1_000_000_000 * s", "x = 10 ** 9",
                   "x = stamp.sec + stamp.nanosec * 1e-9"):
        assert _spellings(ast.parse(source)) == [1], source
    assert _spellings(ast.parse("ok = abs(a - b) <= 1e-9")) == []
