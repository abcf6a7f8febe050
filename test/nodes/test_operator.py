"""The operator node: the scripted push between its arc lengths, stamped with the ground truth."""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import pytest
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import Joy

from epc_ros.ros_io.conversions import ns_from_stamp, ns_to_stamp
from epc_ros.ros_io.qos import STREAM

from helpers.node_harness import NodeHarness

SCENARIO = """\
name: operator_test
vehicle: VEHICLE
path: {kind: line, length_m: 20.0}
operator:
  forward_input: FORWARD
  start_delay_s: 0.5
  pushes: [{start_s_m: 2.0, end_s_m: 6.0, magnitude: PUSH, ramp_m: 1.0, torque: TORQUE}]
  PACE
duration_s: 30.0
"""


def _scenario_file(directory: Path, vehicle: str, *, pace: bool = False) -> Path:
    """SCENARIO for ``vehicle`` (the Scooter's push in N, the joystick's as a deflection),
    with the Scooter's walking pace when ``pace``."""
    text = SCENARIO.replace("VEHICLE", vehicle)
    if vehicle == "scooter":
        text = text.replace("FORWARD", "9.0").replace("PUSH", "30.0").replace("TORQUE", "2.0")
    else:
        text = text.replace("FORWARD", "1.0").replace("PUSH", "0.7").replace("TORQUE", "0.0")
    text = (text.replace("PACE", "pace: {speed_mps: 0.65, gain_n_per_mps: 40.0, "
                                 "max_force_n: 40.0}") if pace
            else text.replace("  PACE\n", ""))
    file = directory / "scenario.yaml"
    file.write_text(text)
    return file


def _truth(stamp_ns: int, x_m: float = 0.0, speed_mps: float = 0.0) -> Odometry:
    """A ground-truth sample on the x axis, heading along it."""
    message = Odometry()
    message.header.stamp = ns_to_stamp(stamp_ns)
    message.header.frame_id = "odom"
    message.pose.pose.position.x = x_m
    message.pose.pose.orientation.w = 1.0
    message.twist.twist.linear.x = speed_mps
    return message


class OperatorProbe(NamedTuple):
    """An operator node wired to a probe: its hand output collected, ground truth to feed."""

    harness: NodeHarness
    outputs: list
    truth: Any


def _operator_probe(context, file: Path, vehicle: str, *, probe_name: str = "operator_probe",
                    recorded_input_bag: Path | None = None) -> OperatorProbe:
    """The operator node on scenario ``file``, matched with a probe that collects its joy (or
    handle wrench) and publishes ground truth."""
    from epc_ros.nodes.operator import OperatorNode

    overrides = [Parameter("scenario_file", value=str(file))]
    if recorded_input_bag is not None:
        overrides.append(Parameter("recorded_input_bag", value=str(recorded_input_bag)))
    operator = OperatorNode(context=context, parameter_overrides=overrides)
    harness = NodeHarness(context, operator, probe_name)
    hand_topic, hand_type = (("operator/handle_wrench", WrenchStamped) if vehicle == "scooter"
                             else ("joy", Joy))
    outputs = harness.collect(hand_type, hand_topic, STREAM)
    truth = harness.probe.create_publisher(Odometry, "sim/ground_truth", STREAM)
    assert harness.spin_until(lambda: truth.get_subscription_count() > 0
                              and operator.count_subscribers(hand_topic) > 0)
    return OperatorProbe(harness, outputs, truth)


@pytest.fixture
def harness(rclpy_context, tmp_path, request):
    vehicle = request.param
    probe = _operator_probe(rclpy_context, _scenario_file(tmp_path, vehicle,
                                                          pace=vehicle == "scooter"), vehicle)

    def answer(stamp_ns, x_m, speed_mps=0.0):
        count = len(probe.outputs)
        probe.truth.publish(_truth(stamp_ns, x_m, speed_mps))
        assert probe.harness.spin_until(lambda: len(probe.outputs) == count + 1)
        return probe.outputs[-1]

    yield answer
    probe.harness.close()


@pytest.mark.parametrize("harness", ["wheelchair"], indirect=True)
def test_joystick_pushes_between_the_scripted_arc_lengths(harness):
    cases = [  # (stamp ns, x m, lateral expected, forward expected)
        (100_000_000, 0.0, 0.0, 0.0),      # start delay: hands off (neutral)
        (1_000_000_000, 1.0, 0.0, 1.0),    # before the push
        (2_000_000_000, 3.5, 0.7, 1.0),    # in the push, past its ramp
        (2_500_000_000, 5.5, 0.35, 1.0),   # halfway down the ramp (raised cosine)
        (3_000_000_000, 7.0, 0.0, 1.0),    # released
    ]
    for stamp_ns, x_m, lateral, forward in cases:
        joy = harness(stamp_ns, x_m)
        assert ns_from_stamp(joy.header.stamp) == stamp_ns
        assert list(joy.axes) == pytest.approx([lateral, forward], abs=1e-6)  # float32
        assert list(joy.buttons) == [1]


@pytest.mark.parametrize("harness", ["scooter"], indirect=True)
def test_handle_wrench_pushes_at_walking_pace(harness):
    still = harness(1_000_000_000, 1.0, speed_mps=0.0)
    assert ns_from_stamp(still.header.stamp) == 1_000_000_000
    assert still.header.frame_id == "base_link"
    assert still.wrench.force.x == pytest.approx(9.0 + 40.0 * 0.65)  # slow: pushes harder
    assert still.wrench.force.y == 0.0
    pushing = harness(2_000_000_000, 4.0, speed_mps=0.65)
    assert pushing.wrench.force.x == pytest.approx(9.0)  # at pace: feed-forward only
    assert pushing.wrench.force.y == pytest.approx(30.0)
    assert pushing.wrench.torque.z == pytest.approx(2.0)
    hands_off = harness(3_000_000_000, 7.0, speed_mps=0.65)
    assert hands_off.wrench.force.y == 0.0


def test_an_operator_that_fell_behind_answers_the_newest_pose_not_a_backlog(rclpy_context,
                                                                            tmp_path):
    """Realtime: poses that queued while the node could not run (a stall) get one answer,
    stamped with the newest, instead of a run of answers stamped ever older than the clock."""
    from rclpy.duration import Duration

    harness, joys, truth = _operator_probe(rclpy_context, _scenario_file(tmp_path, "wheelchair"),
                                           "wheelchair", probe_name="operator_backlog_probe")
    try:
        for k in range(1, 31):  # 0.3 s of poses at 100 Hz, the node not spinning
            truth.publish(_truth(1_000_000_000 + k * 10_000_000, 1.0 + 0.01 * k))
        assert truth.wait_for_all_acked(Duration(seconds=10))
        assert harness.spin_until(lambda: len(joys) > 0)
        harness.spin_until(lambda: False, timeout_s=0.2, period_s=0.05)  # anything more?
        assert [ns_from_stamp(j.header.stamp) for j in joys] == [1_300_000_000]
    finally:
        harness.close()


RECORDED = Path(__file__).resolve().parents[1] / "fixtures" / "pre_contract_bags"


def test_a_recorded_handle_stream_is_played_sample_for_step(rclpy_context, tmp_path):
    """recorded_input_bag: each ground-truth stamp gets the recorded wrench of that stamp,
    not the script's (the script here would push 9 N + pace); hands off past the end."""
    from epc_ros.bag.recorded_input import read_recorded_input
    from epc_ros.core.vehicle import VehicleKind

    bag = RECORDED / "scooter_line_obstacle_5s" / "bag"
    recording = read_recorded_input(bag, VehicleKind.SCOOTER)
    harness, outputs, truth = _operator_probe(rclpy_context, _scenario_file(tmp_path, "scooter"),
                                              "scooter", recorded_input_bag=bag)
    try:
        for index in (0, 100, 250, len(recording.stamps_ns) - 1):
            stamp_ns = recording.stamps_ns[index]
            truth.publish(_truth(stamp_ns))
            assert harness.spin_until(lambda stamp_ns=stamp_ns: outputs and ns_from_stamp(
                outputs[-1].header.stamp) == stamp_ns)
            wrench = outputs[-1].wrench
            assert (wrench.force.x, wrench.force.y, wrench.torque.z) == pytest.approx(
                recording.samples[index])
        truth.publish(_truth(recording.end_ns))
        assert harness.spin_until(lambda: ns_from_stamp(outputs[-1].header.stamp)
                                  == recording.end_ns)
        assert outputs[-1].wrench.force.x == 0.0  # past the recording: hands off
    finally:
        harness.close()


def test_a_recording_without_the_vehicles_input_is_refused_at_start_up(rclpy_context,
                                                                       tmp_path):
    from epc_ros.nodes.operator import OperatorNode

    file = _scenario_file(tmp_path, "wheelchair")
    bag = RECORDED / "scooter_line_obstacle_5s" / "bag"  # a Scooter run: no joystick
    with pytest.raises(ValueError, match=r"recorded_input_bag: .*no /joy to replay"):
        OperatorNode(context=rclpy_context, parameter_overrides=[
            Parameter("scenario_file", value=str(file)),
            Parameter("recorded_input_bag", value=str(bag))])
