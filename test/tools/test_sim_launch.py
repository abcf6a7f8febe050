"""The launch files: their plans (epc_ros.graph.launch_plans) and the adapters that run them.

launch and launch_ros are not pip-installable here: the plans are tested directly, and each
file is run against stand-ins that record what it asks for, which is what `ros2 launch` would
start (the files were also run under the real `ros2 launch`, see README "Launch files").
"""

import ast
import runpy
import sys
import types
from pathlib import Path

import pytest
import yaml

from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.launch_plans import (
    BRINGUP_NODES,
    DEVICE_ARGUMENTS,
    bringup_arguments,
    bringup_plan,
    sim_plan,
)
from epc_ros.graph.nodes import NODES, node_block
from epc_ros.tools.sim_graph import SIM_NODES

from helpers.package_layout import setup_py_lists

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / "launch"


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _Configuration(_Recorded):
    def perform(self, context):
        return context[self.args[0]]


def _run_launch_file(monkeypatch, name, arguments, share=REPO):
    """The actions ``launch/<name>`` gives for the launch ``arguments`` (a dict)."""
    modules = {module: types.ModuleType(module) for module in (
        "launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions",
        "ament_index_python", "ament_index_python.packages")}
    modules["launch"].LaunchDescription = _Recorded
    for action in ("DeclareLaunchArgument", "OpaqueFunction", "Shutdown", "LogInfo"):
        setattr(modules["launch.actions"], action, type(action, (_Recorded,), {}))
    modules["launch.substitutions"].LaunchConfiguration = _Configuration
    modules["launch_ros.actions"].Node = type("Node", (_Recorded,), {})
    modules["ament_index_python.packages"].get_package_share_directory = lambda _: str(share)
    for module_name, module in modules.items():
        monkeypatch.setitem(sys.modules, module_name, module)
    description = runpy.run_path(str(LAUNCH / name))["generate_launch_description"]()
    declared = {action.args[0]: action.kwargs["default_value"] for action in description.args[0]
                if type(action).__name__ == "DeclareLaunchArgument"}
    (opaque,) = [action for action in description.args[0]
                 if type(action).__name__ == "OpaqueFunction"]
    context = {**declared, **arguments}
    return declared, opaque.kwargs["function"](context)


def _nodes(actions):
    return [action for action in actions if type(action).__name__ == "Node"]


# --- plans -------------------------------------------------------------------------------------
@pytest.mark.parametrize("vehicle", list(VehicleKind))
def test_a_bringup_starts_the_four_robot_nodes_each_ending_the_launch(vehicle):
    plan = bringup_plan(vehicle, params_file="/robot/params.yaml", namespace="chair1")
    assert tuple(node.name for node in plan.nodes) == BRINGUP_NODES
    for node in plan.nodes:
        assert node.executable == NODES[node.name].executable
        assert node.namespace == "/chair1" and node.ends_launch
        assert node.parameters == ("/robot/params.yaml",
                                   {"use_sim_time": False, "vehicle": vehicle.value})
        assert node.remappings == ()


def test_device_topics_are_remapped_on_the_nodes_that_use_them():
    plan = bringup_plan("wheelchair", params_file="p.yaml", device_topics={
        "joy_topic": "/teleop/joy", "joint_states_topic": "joint_states",
        "wheel_commands_topic": "/base/forward_velocity_controller/commands"})
    assert plan.node("input").remappings == ((names.JOY, "/teleop/joy"),)
    assert plan.node("odometry").remappings == ()  # joint_states kept
    assert plan.node("driver").remappings == (
        (names.WHEEL_COMMANDS, "/base/forward_velocity_controller/commands"),)
    assert plan.node("controller").remappings == ()
    scooter = bringup_plan("scooter", params_file="p.yaml", device_topics={
        "wrench_topic": "/ati/wrench", "steering_commands_topic": "/steer/commands"})
    assert scooter.node("input").remappings == ((names.FT_WRENCH, "/ati/wrench"),)
    assert scooter.node("driver").remappings == ((names.STEERING_COMMANDS, "/steer/commands"),)


@pytest.mark.parametrize(("arguments", "message"), [
    ({"namespace": "chair 1"}, "not a valid ROS name"),
    ({"device_topics": {"joy_topic": "joy//x"}}, "not a valid ROS name"),
    ({"device_topics": {"wrench_topic": "/w"}}, "unknown device argument"),
    ({"use_sim_time": "maybe"}, "expected true or false"),
])
def test_a_bad_bringup_argument_is_refused_with_the_reason(arguments, message):
    with pytest.raises(ValueError, match=message):
        bringup_plan("wheelchair", params_file="p.yaml", **arguments)


def test_the_bringup_arguments_name_every_device_topic():
    for vehicle in VehicleKind:
        declared = {argument.name: argument.default for argument in bringup_arguments(vehicle)}
        assert {"params_file", "namespace", "use_sim_time"} <= set(declared)
        for argument, topic in DEVICE_ARGUMENTS[vehicle].items():
            assert declared[argument] == topic


def test_the_sim_plan_is_epc_ros_sims_graph_ended_by_the_plant():
    plan = sim_plan("/run/params.yaml")
    assert tuple(node.name for node in plan.nodes) == SIM_NODES
    assert [node.name for node in plan.nodes if node.ends_launch] == ["plant"]
    assert all(node.parameters == ("/run/params.yaml",) for node in plan.nodes)


# --- the launch files, on stand-ins ------------------------------------------------------------
@pytest.mark.parametrize("vehicle", ["wheelchair", "scooter"])
def test_a_bringup_file_reads_the_installed_config_under_a_namespace(monkeypatch, vehicle):
    declared, actions = _run_launch_file(monkeypatch, f"{vehicle}.launch.py",
                                         {"namespace": "chair1"})
    nodes = _nodes(actions)
    assert [node.kwargs["name"] for node in nodes] == list(BRINGUP_NODES)
    config = REPO / "config" / f"{vehicle}.yaml"
    document = yaml.safe_load(config.read_text())
    for node in nodes:
        assert node.kwargs["namespace"] == "/chair1"
        params_file, values = node.kwargs["parameters"]
        assert params_file == str(config) and values["vehicle"] == vehicle
        (shutdown,) = node.kwargs["on_exit"]
        assert "exited" in shutdown.kwargs["reason"]
    # The config's keys are /**/<node>: they reach the namespaced controller.
    assert node_block(document, "controller")["vehicle"] == vehicle
    assert all(key.startswith("/**/") for key in document)


def test_a_bringup_file_remaps_a_device_topic(monkeypatch):
    _, actions = _run_launch_file(monkeypatch, "wheelchair.launch.py",
                                  {"joy_topic": "/teleop/joy", "params_file": "/p.yaml"})
    by_name = {node.kwargs["name"]: node for node in _nodes(actions)}
    assert by_name["input"].kwargs["remappings"] == [(names.JOY, "/teleop/joy")]
    assert by_name["controller"].kwargs["parameters"][0] == "/p.yaml"


def test_the_sim_file_prepares_a_fresh_run_directory_for_a_scenario(monkeypatch, tmp_path):
    run_dir = tmp_path / "run"
    _, actions = _run_launch_file(monkeypatch, "sim.launch.py", {
        "scenario": "wheelchair_short_elastic", "out": str(run_dir)})
    nodes = _nodes(actions)
    assert tuple(node.kwargs["name"] for node in nodes) == SIM_NODES
    params = run_dir / "params.yaml"
    assert params.is_file() and (run_dir / "path.yaml").is_file()
    assert all(node.kwargs["parameters"] == [str(params)] for node in nodes)
    ending = [node.kwargs["name"] for node in nodes if "on_exit" in node.kwargs]
    assert ending == ["plant"]
    recorder = node_block(yaml.safe_load(params.read_text()), "recorder")
    assert recorder["output_dir"] == str(run_dir / "bag")
    # A run directory that already holds a bag is refused (the recorder would exit).
    (run_dir / "bag").mkdir()
    with pytest.raises(ValueError, match="already holds a run's bag"):
        _run_launch_file(monkeypatch, "sim.launch.py", {
            "scenario": "wheelchair_short_elastic", "out": str(run_dir)})


@pytest.mark.parametrize("realtime", [False, True], ids=["lockstep", "realtime"])
def test_the_sim_file_gives_its_nodes_the_environment_epc_ros_sim_gives(
        monkeypatch, tmp_path, realtime):
    """The Fast DDS profiles of the run (a short heartbeat; in realtime also UDP on 127.0.0.1
    without shared memory, on the SUBNET range: epc_ros/tools/sim.py), on every node."""
    for variable in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                     "RMW_IMPLEMENTATION", "ROS_STATIC_PEERS"):
        monkeypatch.delenv(variable, raising=False)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    run_dir = tmp_path / "run"
    _, actions = _run_launch_file(monkeypatch, "sim.launch.py", {
        "scenario": "wheelchair_short_elastic", "out": str(run_dir),
        "realtime": str(realtime).lower()})
    profiles = str(run_dir / "fastdds_profiles.xml")
    expected = ({"FASTRTPS_DEFAULT_PROFILES_FILE": profiles, "ROS_AUTOMATIC_DISCOVERY_RANGE":
                 "SUBNET"} if realtime else {"FASTRTPS_DEFAULT_PROFILES_FILE": profiles})
    assert all(node.kwargs["additional_env"] == expected for node in _nodes(actions))
    text = Path(profiles).read_text()
    assert ("<useBuiltinTransports>false</useBuiltinTransports>" in text) is realtime
    assert "<heartbeatPeriod>" in text


def test_a_namespaced_sim_file_gives_the_namespace_its_clock_and_frames(monkeypatch, tmp_path):
    run_dir = tmp_path / "run"
    _, actions = _run_launch_file(monkeypatch, "sim.launch.py", {
        "scenario": "wheelchair_short_elastic", "out": str(run_dir), "namespace": "chair1"})
    for node in _nodes(actions):
        assert node.kwargs["namespace"] == "/chair1"
        assert node.kwargs["remappings"] == [(names.CLOCK, "/chair1/clock")]
    document = yaml.safe_load((run_dir / "params.yaml").read_text())
    assert node_block(document, "odometry")["base_frame_id"] == "chair1/base_link"
    assert node_block(document, "recorder")["own_namespace_only"] is True


def test_the_launch_files_spell_no_node_list_of_their_own():
    for path in LAUNCH.glob("*.launch.py"):
        tree = ast.parse(path.read_text())
        spelled = {node.value for node in ast.walk(tree)
                   if isinstance(node, ast.Constant) and isinstance(node.value, str)}
        assert not spelled & set(NODES), (path.name, sorted(spelled & set(NODES)))


def test_every_sim_node_has_an_executable_entry_point():
    declared = set(setup_py_lists()["NODE_EXECUTABLES"])   # read as Python, not as text
    for name in SIM_NODES:
        executable = NODES[name].executable
        assert f"{executable} = epc_ros.nodes.{name}:main" in declared, name
