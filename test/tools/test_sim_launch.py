"""launch/sim.launch.py starts the nodes `epc-ros sim` starts (parsed: no launch_ros here)."""

import ast
from pathlib import Path

from epc_ros.tools.sim_graph import SIM_NODES

LAUNCH_FILE = Path(__file__).resolve().parents[2] / "launch" / "sim.launch.py"


def test_launch_file_node_list_matches_the_sim_graph():
    tree = ast.parse(LAUNCH_FILE.read_text())
    lists = [node.value for node in ast.walk(tree)
             if isinstance(node, ast.Assign)
             and any(getattr(t, "id", None) == "SIM_NODES" for t in node.targets)]
    assert len(lists) == 1
    assert tuple(ast.literal_eval(lists[0])) == SIM_NODES


def test_launch_file_starts_each_node_from_epc_ros_with_the_params_file():
    source = LAUNCH_FILE.read_text()
    assert 'package="epc_ros", executable=name, name=name' in source
    assert "parameters=[params_file]" in source


def test_every_sim_node_has_an_executable_entry_point():
    setup_source = (LAUNCH_FILE.parents[1] / "setup.py").read_text()
    for name in SIM_NODES:
        assert f"'{name} = epc_ros.nodes.{name}:main'" in setup_source, name
