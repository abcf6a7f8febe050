"""A namespaced bring-up reads every configured value (issue 18, item 3).

The bring-up launch files (launch/wheelchair.launch.py, scooter.launch.py) start the nodes of
``bringup_plan`` under ``namespace:=``. Here each planned node is built in process exactly as
the plan says (its namespace, its params file through ``--ros-args --params-file``, its
values), and every value config/<vehicle>.yaml sets for it must be the node's parameter: a
key that did not match the namespaced node (``controller:`` instead of ``/**/controller:``)
would leave it on its default, silently.
"""

from __future__ import annotations

import importlib
import math
from pathlib import Path

import pytest
import yaml

from epc_ros.graph.launch_plans import bringup_plan
from epc_ros.graph.nodes import flat_parameters, node_block

CONFIG = Path(__file__).resolve().parents[2] / "config"
NODE_CLASSES = {"controller": "ControllerNode", "input": "InputNode",
                "odometry": "OdometryNode", "driver": "DriverNode"}


def same(declared, configured) -> bool:
    if isinstance(configured, float) or isinstance(declared, float):
        return math.isclose(float(declared), float(configured), rel_tol=1e-12)
    if isinstance(configured, list):
        return list(declared) == configured
    return declared == configured


@pytest.mark.parametrize("vehicle", ["wheelchair", "scooter"])
def test_every_configured_value_reaches_the_namespaced_nodes(rclpy_context, vehicle):
    from rclpy.parameter import Parameter

    config = CONFIG / f"{vehicle}.yaml"
    document = yaml.safe_load(config.read_text())
    plan = bringup_plan(vehicle, params_file=config, namespace="chair1")
    checked = 0
    for node_plan in plan.nodes:
        params_file, values = node_plan.parameters
        module = importlib.import_module(f"epc_ros.nodes.{node_plan.name}")
        node = getattr(module, NODE_CLASSES[node_plan.name])(
            context=rclpy_context, namespace=node_plan.namespace,
            cli_args=["--ros-args", "--params-file", str(params_file)],
            parameter_overrides=[Parameter(name, value=value)
                                 for name, value in values.items()])
        try:
            assert node.get_fully_qualified_name() == f"/chair1/{node_plan.name}"
            configured = flat_parameters(node_block(document, node_plan.name))
            assert configured, f"config/{vehicle}.yaml sets nothing for {node_plan.name}"
            for name, value in configured.items():
                declared = node.get_parameter(name).value
                assert same(declared, value), (node_plan.name, name, declared, value)
                checked += 1
        finally:
            node.destroy_node()
    assert checked >= 20


def test_a_bare_node_key_would_not_reach_a_namespaced_node(rclpy_context, tmp_path):
    """The check above has teeth: with ``controller:`` as the key (what the configs had
    before), the namespaced controller runs on its defaults."""
    from epc_ros.nodes.controller import ControllerNode

    document = yaml.safe_load((CONFIG / "wheelchair.yaml").read_text())
    bare = tmp_path / "bare.yaml"
    bare.write_text(yaml.safe_dump(
        {"controller": {"ros__parameters": node_block(document, "controller")}}))
    plan = bringup_plan("wheelchair", params_file=bare, namespace="chair1").node("controller")
    node = ControllerNode(context=rclpy_context, namespace=plan.namespace,
                          cli_args=["--ros-args", "--params-file", str(bare)])
    try:
        configured = flat_parameters(node_block(document, "controller"))
        assert configured["wheelchair.k_p"] != node.get_parameter("wheelchair.k_p").value
    finally:
        node.destroy_node()
