"""Fuzz of the simulation nodes' callbacks, in-process: plant (driver commands, the handle
wrench) and operator (ground truth).

The plant in lockstep answers every command, good or bad, with exactly one step; a command
of the wrong length or not finite is counted in ``rejected_commands``, a handle wrench that
is not finite or in a wrong frame in ``rejected_wrenches`` (and taken as hands off); the
simulated world stays finite. The operator answers every ground truth with one input,
finite and stamped like it; a non-finite ground truth is counted and answered hands off.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from epc_ros.nodes.operator import OperatorNode  # noqa: E402
from epc_ros.nodes.plant import PlantNode  # noqa: E402
from epc_ros.ros_io.conversions import ns_from_stamp, ns_to_stamp  # noqa: E402

FUZZ = settings.get_profile("epc_ros_fuzz")
S = 1_000_000_000

SCENARIO = """\
name: fuzz
vehicle: VEHICLE
path: {kind: line, length_m: 20.0}
operator:
  forward_input: FORWARD
  start_delay_s: 0.5
  pushes: [{start_s_m: 2.0, end_s_m: 6.0, magnitude: PUSH, ramp_m: 1.0, torque: 0.0}]
duration_s: 100000.0
step_s: 0.01
"""
numbers = st.one_of(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(),
                    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e9]))


def scenario(tmp_path, vehicle: str):
    file = tmp_path / f"{vehicle}.yaml"
    text = SCENARIO.replace("VEHICLE", vehicle)
    if vehicle == "scooter":
        text = text.replace("FORWARD", "9.0").replace("PUSH", "30.0")
    else:
        text = text.replace("FORWARD", "1.0").replace("PUSH", "0.7")
    file.write_text(text)
    return str(file)


def is_finite_odometry(message: Odometry) -> bool:
    pose, twist = message.pose.pose, message.twist.twist
    return all(math.isfinite(value) for value in (
        pose.position.x, pose.position.y, pose.orientation.z, pose.orientation.w,
        twist.linear.x, twist.linear.y, twist.angular.z))


@pytest.fixture(params=["wheelchair", "scooter"])
def plant(request, node_under_fuzz, tmp_path):
    harness = node_under_fuzz(PlantNode, scenario_file=scenario(tmp_path, request.param),
                              wait_for_graph=False, graph_topics="")
    harness.is_scooter = request.param == "scooter"
    truths = harness.take("sim/ground_truth")
    assert len(truths) == 1  # step 0, published at once
    harness.time_ns = ns_from_stamp(truths[0].header.stamp)
    return harness


def plant_counts(harness) -> dict[str, int]:
    values = harness.diagnostics(harness.node.diagnostics.publish)
    return {key: int(values[key]) for key in (
        "rejected_commands", "rejected_wrenches", "stale_wrenches", "unexpected_commands",
        "unexpected_wrenches")}


@FUZZ
@given(st.lists(st.tuples(st.one_of(st.lists(numbers, min_size=2, max_size=3),
                                    st.lists(numbers, max_size=4)), numbers, numbers, numbers,
                          st.sampled_from(["base_link", "base_link", "", "ft_sensor", "odom"]),
                          st.booleans()),
                min_size=1, max_size=8))
def test_plant_counts_bad_inputs_and_answers_every_step(plant, steps):
    count = 3 if plant.is_scooter else 2
    plant.published.clear()  # /clock and the rest, not looked at: keep the capture short
    before = plant_counts(plant)
    for command, force_x, force_y, torque_z, frame_id, is_stamp_right in steps:
        expected = dict(before)
        if plant.is_scooter:  # lockstep: the operator's wrench of this step comes first
            wrench = WrenchStamped()
            wrench.header.frame_id = frame_id
            wrench.header.stamp = ns_to_stamp(plant.time_ns + (0 if is_stamp_right else -S))
            wrench.wrench.force.x, wrench.wrench.force.y = force_x, force_y
            wrench.wrench.torque.z = torque_z
            plant.node.on_handle_wrench(wrench)
            is_bad_wrench = frame_id not in ("", "base_link") or not all(
                abs(value) <= 1e4 for value in (force_x, force_y, torque_z))
            expected["rejected_wrenches"] += is_bad_wrench
            if not is_stamp_right:
                expected["stale_wrenches"] += 1
                assert plant_counts(plant) == expected
                assert plant.take("sim/ground_truth") == []  # the step still waits
                before = expected
                continue
            event("wrench rejected" if is_bad_wrench else "wrench accepted")
        is_bad = len(command) != count or not all(math.isfinite(value) for value in command)

        plant.node.on_command(Float64MultiArray(data=command))

        truths = plant.take("sim/ground_truth")
        assert len(truths) == 1, "one step per command, a bad one too"
        assert is_finite_odometry(truths[0]), (command, truths[0])
        assert ns_from_stamp(truths[0].header.stamp) > plant.time_ns
        plant.time_ns = ns_from_stamp(truths[0].header.stamp)
        for joints in plant.take("joint_states"):
            assert all(math.isfinite(value) for value in joints.position), joints
        expected["rejected_commands"] += is_bad
        after = plant_counts(plant)
        assert after == expected, command
        event("command rejected" if is_bad else "command accepted")
        before = after


@pytest.fixture(params=["wheelchair", "scooter"])
def operator(request, node_under_fuzz, tmp_path):
    harness = node_under_fuzz(OperatorNode, scenario_file=scenario(tmp_path, request.param))
    harness.is_scooter = request.param == "scooter"
    return harness


@FUZZ
@given(st.lists(st.tuples(numbers, numbers, numbers, numbers,
                          st.integers(-(2**31), 2**31 - 1), st.integers(0, S - 1)),
                min_size=1, max_size=8))
def test_operator_counts_bad_ground_truth_and_answers_each(operator, samples):
    operator.published.clear()
    before = None
    for x, y, speed, lateral_speed, seconds, nanoseconds in samples:
        truth = Odometry()
        truth.header.stamp.sec, truth.header.stamp.nanosec = seconds, nanoseconds
        truth.pose.pose.position.x, truth.pose.pose.position.y = x, y
        truth.twist.twist.linear.x, truth.twist.twist.linear.y = speed, lateral_speed
        is_bad = not (abs(x) <= 1e7 and abs(y) <= 1e7
                      and math.isfinite(math.hypot(speed, lateral_speed)))
        if before is None:
            before = int(operator.diagnostics(operator.node.diagnostics.publish)[
                "rejected_ground_truth"])

        operator.node.on_ground_truth(truth)

        topic = "operator/handle_wrench" if operator.is_scooter else "joy"
        answers = operator.take(topic)
        assert len(answers) == 1
        answer = answers[0]
        assert ns_from_stamp(answer.header.stamp) == ns_from_stamp(truth.header.stamp)
        if operator.is_scooter:
            values = (answer.wrench.force.x, answer.wrench.force.y, answer.wrench.torque.z)
        else:
            values = tuple(answer.axes)
            assert all(abs(value) <= 1.0 for value in values), answer
        assert all(math.isfinite(value) for value in values), (truth, answer)
        if is_bad:
            assert not any(values), answer  # hands off
        after = int(operator.diagnostics(operator.node.diagnostics.publish)[
            "rejected_ground_truth"])
        assert after - before == int(is_bad), truth
        event("rejected" if is_bad else "accepted")
        before = after


@pytest.mark.parametrize("x_m", [1e300, -1e155, 2e7, math.nan, "nan y"])
@pytest.mark.parametrize("vehicle", ["wheelchair", "scooter"])
def test_operator_refuses_an_absurd_first_ground_truth(node_under_fuzz, tmp_path, vehicle, x_m):
    """The first sample has no projection hint: a global search, which an absurd point
    would overflow; it is refused (hands off), and a sane sample is answered after it."""
    operator = node_under_fuzz(OperatorNode, scenario_file=scenario(tmp_path, vehicle))
    topic = "operator/handle_wrench" if vehicle == "scooter" else "joy"
    for x, expected_s_m in ((x_m, ""), (1.0, "1.000")):
        truth = Odometry()
        truth.header.stamp.sec = 10
        if x == "nan y":  # a NaN beside a sane coordinate
            truth.pose.pose.position.x, truth.pose.pose.position.y = 1.0, math.nan
        else:
            truth.pose.pose.position.x = x
        operator.node.on_ground_truth(truth)
        assert len(operator.take(topic)) == 1
        values = operator.diagnostics(operator.node.diagnostics.publish)
        assert int(values["rejected_ground_truth"]) == 1
        assert values["s_m"] == expected_s_m
