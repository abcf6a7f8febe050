"""No test patches rclpy (issue 11, item 7): node tests build nodes through their
``**node_options`` and the shared harness, and the fuzz harness captures publications by
overriding the node's own ``create_publisher`` in a subclass (test/fuzz/conftest.py).

Read from the syntax tree: ``monkeypatch.setattr(target, ...)`` (or ``mock.patch(...)``)
whose target is a name imported from rclpy, or a dotted string naming an rclpy module, and
any assignment to an attribute of such a name.
"""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]
PATCH_CALLS = {"setattr", "patch", "object"}


def _rclpy_names(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "rclpy":
            names.update(alias.asname or alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            names.update((alias.asname or alias.name).split(".")[0] for alias in node.names
                         if alias.name.split(".")[0] == "rclpy")
    return names


def _root_name(node: ast.AST) -> str | None:
    while isinstance(node, ast.Attribute):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


def patches_of_rclpy(source: str) -> list[int]:
    """Line numbers where ``source`` patches rclpy."""
    tree = ast.parse(source)
    rclpy_names = _rclpy_names(tree)
    lines = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr in PATCH_CALLS and node.args):
            target = node.args[0]
            if isinstance(target, ast.Constant) and isinstance(target.value, str):
                if target.value.split(".")[0] == "rclpy":
                    lines.append(node.lineno)
            elif _root_name(target) in rclpy_names:
                lines.append(node.lineno)
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Attribute) and _root_name(target) in rclpy_names:
                    lines.append(node.lineno)
    return sorted(lines)


def test_the_check_finds_each_way_of_patching():
    source = (
        "import rclpy\nfrom rclpy.publisher import Publisher\nfrom rclpy.node import Node\n"
        "def test(monkeypatch):\n"
        "    monkeypatch.setattr(Publisher, 'publish', print)\n"
        "    monkeypatch.setattr('rclpy.node.Node.get_logger', print)\n"
        "    Node.__init__ = print\n"
        "    rclpy.executors.SingleThreadedExecutor.spin = print\n"
        "    monkeypatch.setattr(object(), 'x', 1)\n")
    assert patches_of_rclpy(source) == [5, 6, 7, 8]


def test_no_test_patches_rclpy():
    found = {str(path.relative_to(TESTS)): lines for path in sorted(TESTS.rglob("*.py"))
             if (lines := patches_of_rclpy(path.read_text()))}
    assert not found, f"tests patching rclpy (file: lines): {found}"
