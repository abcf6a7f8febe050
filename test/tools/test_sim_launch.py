"""launch/sim.launch.py starts the nodes `epc-ros sim` starts, from the graph's one list.

launch and launch_ros are not pip-installable here: the file is run against stand-ins that
record what it asks for, which is what `ros2 launch` would start.
"""

import ast
import runpy
import sys
import types
from pathlib import Path

import pytest

from epc_ros.graph.nodes import NODES
from epc_ros.tools.sim_graph import SIM_NODES

from helpers.package_layout import setup_py_lists

LAUNCH_FILE = Path(__file__).resolve().parents[2] / "launch" / "sim.launch.py"


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def launch_description(monkeypatch):
    """What generate_launch_description() returns, with launch and launch_ros stood in for."""
    modules = {name: types.ModuleType(name) for name in (
        "launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions")}
    modules["launch"].LaunchDescription = _Recorded
    modules["launch.actions"].DeclareLaunchArgument = _Recorded
    modules["launch.substitutions"].LaunchConfiguration = _Recorded
    modules["launch_ros.actions"].Node = type("Node", (_Recorded,), {})
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    namespace = runpy.run_path(str(LAUNCH_FILE))
    return namespace["generate_launch_description"]()


def _nodes(description):
    return [action for action in description.args[0] if type(action).__name__ == "Node"]


def test_the_launch_file_starts_the_sim_graph_in_its_order(launch_description):
    assert tuple(node.kwargs["name"] for node in _nodes(launch_description)) == SIM_NODES


def test_each_node_is_the_epc_ros_executable_of_its_spec_with_the_params_file(
        launch_description):
    (argument,) = [action for action in launch_description.args[0]
                   if type(action).__name__ != "Node"]
    assert argument.args == ("params_file",)
    for node in _nodes(launch_description):
        assert node.kwargs["package"] == "epc_ros"
        assert node.kwargs["executable"] == NODES[node.kwargs["name"]].executable
        (params_file,) = node.kwargs["parameters"]
        assert params_file.args == ("params_file",)


def test_the_launch_file_spells_no_node_list_of_its_own():
    tree = ast.parse(LAUNCH_FILE.read_text())
    spelled = {node.value for node in ast.walk(tree)
               if isinstance(node, ast.Constant) and isinstance(node.value, str)}
    assert not spelled & set(NODES), sorted(spelled & set(NODES))


def test_every_sim_node_has_an_executable_entry_point():
    declared = set(setup_py_lists()["NODE_EXECUTABLES"])   # read as Python, not as text
    for name in SIM_NODES:
        executable = NODES[name].executable
        assert f"{executable} = epc_ros.nodes.{name}:main" in declared, name
