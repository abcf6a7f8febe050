"""The parameter contract over ROS: every rule of every node in NODES, in one process.

For each node (and vehicle, where the vehicle changes what it declares) an rclpy Node
declares its spec with ``declare_node_parameters``; every bounded or enumerated field is set
to a value breaking each of its rules over the node's parameter service, and each set must
come back ``successful=False`` with a reason naming the parameter, leaving both the ROS value
and the node's applied value unchanged. An atomic set of one valid and one invalid value
changes nothing. Unknown names and misaddressed params-file blocks stop the declaration.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from epc_ros.core.parameters import parameter_specs
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph.nodes import NODES, node_block
from epc_ros.ros_io import parameters as ros_parameters
from epc_ros.ros_io.parameters import declare_node_parameters, descriptor

from helpers.parameter_cases import valid_change, violations

ROOT = Path(__file__).resolve().parents[2]
NAMESPACE = "/contract"
CASES = violations()
GROUPS = sorted({(case.node, case.vehicle) for case in CASES}, key=lambda g: (g[0], g[1].value))


def _declare(context, name: str, vehicle: VehicleKind, *, namespace=NAMESPACE, overrides=()):
    spec = NODES[name]
    overrides = list(overrides)
    if spec.vehicle_parameter is not None:
        overrides.append(Parameter(spec.vehicle_parameter, value=vehicle.value))
    node = Node(name, namespace=namespace, context=context, parameter_overrides=overrides)
    try:
        values = declare_node_parameters(
            node, spec, vehicle=None if spec.vehicle_parameter else vehicle)
    except Exception:
        node.destroy_node()
        raise
    return node, values


def _call(context, nodes, client, request, timeout_s=20.0):
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        assert client.wait_for_service(timeout_sec=timeout_s)
        future = client.call_async(request)
        deadline = time.monotonic() + timeout_s
        while not future.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert future.done(), "no answer from the parameter service"
        return future.result()
    finally:
        executor.shutdown()


def _ros(value):
    return list(value) if isinstance(value, tuple) else getattr(value, "value", value)


@pytest.mark.parametrize("name,vehicle", GROUPS,
                         ids=[f"{name}-{vehicle.value}" for name, vehicle in GROUPS])
def test_every_violation_is_refused_over_the_service_and_changes_nothing(
        rclpy_context, name, vehicle):
    node, values = _declare(rclpy_context, name, vehicle)
    probe = Node("contract_probe", context=rclpy_context)
    try:
        cases = [case for case in CASES if case.node == name and case.vehicle == vehicle]
        before = dict(values)
        ros_before = {case.ros_name: _ros(node.get_parameter(case.ros_name).value)
                      for case in cases}
        service = f"{NAMESPACE}/{name}/set_parameters"
        client = probe.create_client(SetParameters, service)
        request = SetParameters.Request(parameters=[
            Parameter(case.ros_name, value=case.value).to_parameter_msg() for case in cases])
        results = _call(rclpy_context, (node, probe), client, request).results
        assert len(results) == len(cases)
        for case, result in zip(cases, results):
            assert not result.successful, f"{case.id}: {case.value!r} was accepted"
            assert case.spec.name in result.reason, (case.id, result.reason)
        for ros_name, value in ros_before.items():
            assert _ros(node.get_parameter(ros_name).value) == value, ros_name
        assert values == before and all(values[k] is before[k] for k in before)

        # Atomic: one valid change with one violation of another field -> nothing changes.
        change = valid_change(NODES[name], vehicle)
        if change is None:   # no writable number or flag (the fault injector, the recorder)
            assert all(field.read_only or field.ros_type is str
                       for slot in NODES[name].slots(vehicle)
                       for field in parameter_specs(slot.schema)), name
            return
        good_name, good_value = change
        bad = next(case for case in cases if case.ros_name != good_name
                   and not case.spec.read_only)
        atomic = probe.create_client(SetParametersAtomically,
                                     f"{NAMESPACE}/{name}/set_parameters_atomically")
        good_before = node.get_parameter(good_name).value
        result = _call(rclpy_context, (node, probe), atomic, SetParametersAtomically.Request(
            parameters=[Parameter(good_name, value=good_value).to_parameter_msg(),
                        Parameter(bad.ros_name, value=bad.value).to_parameter_msg()])).result
        assert not result.successful and bad.spec.name in result.reason
        assert node.get_parameter(good_name).value == good_before
        assert values == before and all(values[k] is before[k] for k in before)

        # The valid change alone is applied (post-set), to the ROS value and the node's value.
        result = _call(rclpy_context, (node, probe), atomic, SetParametersAtomically.Request(
            parameters=[Parameter(good_name, value=good_value).to_parameter_msg()])).result
        assert result.successful, result.reason
        assert node.get_parameter(good_name).value == good_value
        slot = next(slot for slot in NODES[name].slots(vehicle)
                    if good_name.startswith(slot.prefix) and any(
                        slot.ros_name(field.name) == good_name
                        for field in parameter_specs(slot.schema)))
        assert getattr(values[slot.name], good_name.rsplit(".", 1)[-1]) == good_value
    finally:
        probe.destroy_node()
        node.destroy_node()


def test_the_controller_node_refuses_the_measured_bugs_and_keeps_running(rclpy_context,
                                                                          tmp_path):
    from epc_ros.core.control.elastic import NormalInputMethod
    from epc_ros.nodes.controller import ControllerNode

    controller = ControllerNode(context=rclpy_context, namespace=NAMESPACE)
    probe = Node("contract_probe", context=rclpy_context)
    try:
        params = controller.core.params
        atomic = probe.create_client(SetParametersAtomically,
                                     f"{NAMESPACE}/controller/set_parameters_atomically")
        for bad in (Parameter("normal_input_method", value=4),
                    Parameter("max_deceleration_mps2", value=0.0),
                    Parameter("pose_timeout_s", value=0.0)):
            result = _call(rclpy_context, (controller, probe), atomic,
                           SetParametersAtomically.Request(parameters=[
                               Parameter("max_speed_mps", value=0.5).to_parameter_msg(),
                               bad.to_parameter_msg()])).result
            assert not result.successful and bad.name in result.reason
            assert controller.core.params is params
            assert controller.get_parameter("max_speed_mps").value == params.max_speed_mps
        result = _call(rclpy_context, (controller, probe), atomic,
                       SetParametersAtomically.Request(parameters=[
                           Parameter("normal_input_method", value=2).to_parameter_msg()])).result
        assert result.successful
        assert controller.core.params.normal_input_method is NormalInputMethod.VEHICLE_NORMAL
    finally:
        probe.destroy_node()
        controller.destroy_node()


def test_descriptors_carry_a_range_only_for_inclusive_two_sided_bounds():
    from epc_ros.core.control.controller import ControllerParameters

    specs = {spec.name: spec for spec in parameter_specs(ControllerParameters)}
    exclusive = descriptor(specs["max_deceleration_mps2"], "max_deceleration_mps2")
    assert not exclusive.floating_point_range and "(0, 5]" in exclusive.description
    inclusive = descriptor(specs["control_rate_hz"], "control_rate_hz")
    assert inclusive.floating_point_range[0].from_value == 1.0
    assert inclusive.floating_point_range[0].to_value == 2000.0
    choice = descriptor(specs["normal_input_method"], "normal_input_method")
    assert not choice.integer_range and "one of (1, 2, 3)" in choice.description
    for spec in NODES.values():
        for slots in spec.parameters.values():
            for slot in slots:
                for field in parameter_specs(slot.schema):
                    made = descriptor(field, slot.ros_name(field.name))
                    if made.floating_point_range or made.integer_range:
                        assert not field.exclusive_minimum and field.maximum is not None


# --- unknown names and params-file addressing ----------------------------------------------


@pytest.fixture
def file_context(request, ros_domain_id):
    """An rclpy context initialised with a command line (params files, remaps)."""
    import rclpy

    contexts = []

    def make(args):
        context = rclpy.Context()
        rclpy.init(args=["test", *args], context=context, domain_id=ros_domain_id)
        ros_parameters.remember_arguments(["test", *args])
        contexts.append(context)
        return context

    yield make
    ros_parameters.remember_arguments(None)
    for context in contexts:
        context.try_shutdown()


def _flat(values, prefix=""):
    flat = {}
    for key, value in values.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


@pytest.mark.parametrize("vehicle", list(VehicleKind), ids=[v.value for v in VehicleKind])
def test_a_namespaced_node_reads_every_configured_value_of_the_vehicle_config(
        file_context, tmp_path, vehicle):
    config = yaml.safe_load((ROOT / "config" / f"{vehicle.value}.yaml").read_text())
    document = {"/**": {"ros__parameters": {"use_sim_time": False}}, **config}
    params = tmp_path / f"{vehicle.value}_with_sim_time.yaml"
    params.write_text(yaml.safe_dump(document))
    context = file_context(["--ros-args", "--params-file", str(params),
                            "-r", "__ns:=/chair1"])
    checked = 0
    for name, spec in NODES.items():
        block = node_block(config, name)
        if not block:
            continue
        node = Node(name, context=context)
        try:
            assert node.get_fully_qualified_name() == f"/chair1/{name}"
            values = declare_node_parameters(node, spec)
            for ros_name, configured in _flat(block).items():
                assert _ros(node.get_parameter(ros_name).value) == configured, ros_name
                slot = next(slot for slot in spec.slots(vehicle)
                            if ros_name in {slot.ros_name(field.name)
                                            for field in parameter_specs(slot.schema)})
                field = ros_name[len(slot.prefix) + 1:] if slot.prefix else ros_name
                assert _ros(getattr(values[slot.name], field)) == configured, ros_name
                checked += 1
        finally:
            node.destroy_node()
    assert checked == sum(len(_flat(node_block(config, n))) for n in NODES) >= 15


def test_a_bare_node_block_that_does_not_reach_a_namespaced_node_is_an_error(
        file_context, tmp_path):
    params = tmp_path / "old_style.yaml"
    params.write_text("controller:\n  ros__parameters:\n    max_speed_mps: 0.8\n")
    context = file_context(["--ros-args", "--params-file", str(params),
                            "-r", "__ns:=/chair1"])
    node = Node("controller", context=context)
    try:
        with pytest.raises(ValueError) as caught:
            declare_node_parameters(node, NODES["controller"])
        message = str(caught.value)
        assert str(params) in message and "/chair1/controller" in message
        assert "/**/controller" in message and "\n" not in message
    finally:
        node.destroy_node()


def test_an_unknown_name_in_a_params_file_names_file_node_parameter_and_closest(
        file_context, tmp_path):
    params = tmp_path / "typo.yaml"
    params.write_text("/**:\n  ros__parameters:\n    use_sim_time: false\n"
                      "/**/controller:\n  ros__parameters:\n    max_sped_mps: 0.8\n")
    context = file_context(["--ros-args", "--params-file", str(params)])
    node = Node("controller", context=context)
    try:
        with pytest.raises(ValueError) as caught:
            declare_node_parameters(node, NODES["controller"])
        message = str(caught.value)
        assert str(params) in message and "/controller" in message
        assert "'max_sped_mps'" in message and "'max_speed_mps'" in message
    finally:
        node.destroy_node()


def test_an_unknown_override_is_an_error_and_rclpy_parameters_are_not(rclpy_context):
    with pytest.raises(ValueError, match=r"no parameter 'path_law'"):
        _declare(rclpy_context, "controller", VehicleKind.WHEELCHAIR,
                 overrides=[Parameter("path_law", value="lyapunov")])
    node, _ = _declare(rclpy_context, "controller", VehicleKind.WHEELCHAIR, overrides=[
        Parameter("use_sim_time", value=False),
        Parameter("start_type_description_service", value=True)])
    node.destroy_node()


def test_a_scenario_override_naming_an_unknown_parameter_stops_the_run(tmp_path):
    from epc_ros.core.sim.scenario import ScenarioError, load_scenario
    from epc_ros.tools.sim import check_scenario_parameters

    source = ROOT / "config" / "scenarios" / "wheelchair_short_elastic.yaml"
    document = yaml.safe_load(source.read_text())
    document["parameters"] = {"controller": {"path_law": "lyapunov"}}
    scenario_file = tmp_path / "typo_scenario.yaml"
    scenario_file.write_text(yaml.safe_dump(document))
    with pytest.raises(ScenarioError) as caught:
        check_scenario_parameters(load_scenario(scenario_file), scenario_file)
    message = str(caught.value)
    assert str(scenario_file) in message and "controller" in message and "'path_law'" in message
    for shipped in sorted((ROOT / "config" / "scenarios").rglob("*.yaml")):
        check_scenario_parameters(load_scenario(shipped), shipped)
