"""STYLE's import rule by construction: core and bag import with rclpy (and bag libs) blocked.

Modules are discovered with pkgutil, so a new module is covered the moment it exists.
"""

from __future__ import annotations

import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# tools may import rclpy only if they start nodes; list such modules here when they exist.
TOOLS_THAT_START_NODES: set = set()

CHECK = r"""
import importlib, json, sys
blocked, modules, forbidden_prefixes = json.loads(sys.argv[1])
for name in blocked:
    sys.modules[name] = None          # `import name` now raises ImportError
failures = {}
for module in modules:
    try:
        importlib.import_module(module)
    except Exception as err:          # report every module, not just the first
        failures[module] = f'{type(err).__name__}: {err}'
leaked = sorted(m for m in sys.modules if m.startswith(tuple(forbidden_prefixes)))
print(json.dumps({'failures': failures, 'leaked': leaked}))
"""


def modules_of(package: str) -> list:
    path = REPO.joinpath(*package.split("."))
    if not path.is_dir():
        return []
    return [package] + sorted(m.name for m in pkgutil.walk_packages([str(path)], package + "."))


def run_check(blocked, modules, forbidden_prefixes=()):
    result = subprocess.run(
        [sys.executable, "-c", CHECK,
         json.dumps([list(blocked), modules, list(forbidden_prefixes)])],
        cwd=REPO, capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": str(REPO)})
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


# Blocked while core imports: ROS and bag libraries (core is usable without any ROS install).
ROS_AND_BAG_LIBRARIES = ["rclpy", "rosbags", "mcap", "mcap_ros2", "ament_index_python",
                         "epc_ros_msgs", "std_msgs", "geometry_msgs", "matplotlib"]


def test_core_imports_without_ros():
    modules = modules_of("epc_ros.core")
    if not modules:
        pytest.skip("epc_ros/core does not exist yet")
    report = run_check(ROS_AND_BAG_LIBRARIES, modules,
                       ["epc_ros.graph", "epc_ros.ros_io", "epc_ros.nodes", "epc_ros.bag",
                        "epc_ros.tools"])
    assert report["failures"] == {}
    assert report["leaked"] == [], "core imports upward (graph, ros_io, nodes, bag or tools)"


def test_graph_imports_only_core():
    modules = modules_of("epc_ros.graph")
    assert "epc_ros.graph.nodes" in modules
    report = run_check(ROS_AND_BAG_LIBRARIES, modules,
                       ["epc_ros.ros_io", "epc_ros.nodes", "epc_ros.bag", "epc_ros.tools"])
    assert report["failures"] == {}
    assert report["leaked"] == [], "graph imports upward (ros_io, nodes, bag or tools)"


def test_bag_interfaces_and_tools_import_without_rclpy():
    tools = [m for m in modules_of("epc_ros.tools") if m not in TOOLS_THAT_START_NODES]
    modules = modules_of("epc_ros.bag") + ["epc_ros.interfaces"] + tools
    report = run_check(["rclpy"], modules, ["epc_ros.nodes", "epc_ros.ros_io"])
    assert report["failures"] == {}
    assert report["leaked"] == [], "bag/tools import nodes or ros_io"


def test_discovery_sees_the_modules():
    assert "epc_ros.bag.typestore" in modules_of("epc_ros.bag")
    assert "epc_ros.tools.cli" in modules_of("epc_ros.tools")


def test_no_node_imports_the_compiled_batch_kernels():
    """numba and the batch simulator's compiled kernels (core.sim.compiled_batch) are for
    offline simulation only: importing every node leaves both out."""
    modules = modules_of("epc_ros.nodes")
    assert "epc_ros.nodes.controller" in modules
    report = run_check([], modules, ["numba", "epc_ros.core.sim.compiled_batch"])
    assert report["failures"] == {}
    assert report["leaked"] == [], "a node imports numba or the compiled batch kernels"
