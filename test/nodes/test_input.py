"""input node, in-process on sim time: one UserIntent per sample, rejections, neutral, params."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from epc_ros_msgs.msg import UserIntent  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Joy  # noqa: E402

from epc_ros.nodes.input import InputNode  # noqa: E402
from epc_ros.ros_io.conversions import ns_from_stamp, ns_to_stamp  # noqa: E402
from epc_ros.ros_io.qos import STREAM  # noqa: E402

from helpers.node_harness import NodeHarness  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
NS = 1_000_000_000
STEP_NS = NS // 20  # 20 Hz samples, 0.05 s apart


class Harness(NodeHarness):
    """The node under test plus a probe node that drives /clock and the input topic."""

    def __init__(self, context, overrides):
        super().__init__(context, InputNode(context=context, parameter_overrides=[
            Parameter("use_sim_time", value=True), *overrides]), "input_probe")
        self.clock = self.probe.create_publisher(Clock, "/clock", 10)
        self.joy = self.probe.create_publisher(Joy, "joy", STREAM)
        self.wrench = self.probe.create_publisher(WrenchStamped, "ft_sensor/wrench", STREAM)
        self.intents: list[UserIntent] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.probe.create_subscription(UserIntent, "user_intent", self.intents.append, STREAM)
        self.probe.create_subscription(DiagnosticArray, "/diagnostics",
                                       self.diagnostics.append, 10)
        self.time_ns = NS
        self.wait_for(lambda: self.joy.get_subscription_count() > 0
                      or self.wrench.get_subscription_count() > 0)
        self.wait_for(lambda: self.probe.count_publishers("user_intent") > 0)

    def set_time(self, time_ns):
        self.time_ns = time_ns
        stamp = ns_to_stamp(time_ns)
        while self.node.get_clock().now().nanoseconds != time_ns:
            self.clock.publish(Clock(clock=stamp))
            self.wait_for(lambda: True)
            for _ in range(5):
                self.executor.spin_once(timeout_sec=0.005)

    def send(self, message, publisher, *, stamp_ns=None):
        """Advance the clock one step, publish one sample, return its one UserIntent."""
        self.set_time(self.time_ns + STEP_NS)
        message.header.stamp = ns_to_stamp(self.time_ns if stamp_ns is None else stamp_ns)
        count = len(self.intents)
        publisher.publish(message)
        self.wait_for(lambda: len(self.intents) > count)
        for _ in range(3):
            self.executor.spin_once(timeout_sec=0.01)
        assert len(self.intents) == count + 1, "exactly one UserIntent per sample"
        intent = self.intents[-1]
        assert ns_from_stamp(intent.header.stamp) == ns_from_stamp(message.header.stamp)
        assert intent.header.frame_id == "base_link"
        return intent

    def send_joy(self, forward, lateral=0.0, buttons=(), **kwargs):
        return self.send(Joy(axes=[lateral, forward], buttons=list(buttons)), self.joy, **kwargs)

    def send_wrench(self, force_x, force_y=0.0, torque_z=0.0, frame_id="ft_sensor", **kwargs):
        message = WrenchStamped()
        message.header.frame_id = frame_id
        message.wrench.force.x, message.wrench.force.y = force_x, force_y
        message.wrench.torque.z = torque_z
        return self.send(message, self.wrench, **kwargs)

    def latest_status(self):
        count = len(self.diagnostics)
        self.wait_for(lambda: len(self.diagnostics) > count, timeout_s=3.0)
        status = self.diagnostics[-1].status[0]
        return status, {value.key: value.value for value in status.values}


@pytest.fixture
def joystick(rclpy_context):
    harness = Harness(rclpy_context, [])
    yield harness
    harness.close()


@pytest.fixture
def scooter(rclpy_context):
    harness = Harness(rclpy_context, [Parameter("vehicle", value="scooter")])
    yield harness
    harness.close()


def _assert_safe(intent):
    assert not intent.enabled
    assert (intent.speed_demand, intent.force_x, intent.force_y, intent.torque_z) == (0, 0, 0, 0)


def test_deflected_at_start_does_nothing_until_neutral(joystick):
    for _ in range(15):  # 0.75 s pushed forward from the start
        intent = joystick.send_joy(0.8)
        _assert_safe(intent)
        assert intent.source == UserIntent.JOYSTICK
    for _ in range(11):  # neutral for neutral_hold_s (0.5 s)
        intent = joystick.send_joy(0.0)
    assert intent.enabled and intent.speed_demand == 0.0
    for _ in range(10):
        intent = joystick.send_joy(0.8, 0.9)
    assert intent.enabled
    assert 0.0 < intent.speed_demand <= 1.0 and intent.speed_demand == intent.force_x
    assert intent.force_y > 0.0 and intent.elastic_requested


@pytest.mark.parametrize("case", ["nan", "inf", "stale", "future"])
def test_bad_samples_are_rejected_counted_and_answered_disabled(joystick, case):
    for _ in range(11):
        intent = joystick.send_joy(0.0)
    assert intent.enabled
    if case == "nan":
        intent = joystick.send_joy(math.nan)
    elif case == "inf":
        intent = joystick.send_joy(0.0, math.inf)
    elif case == "stale":
        intent = joystick.send_joy(0.5, stamp_ns=joystick.time_ns - NS)
    else:
        intent = joystick.send_joy(0.5, stamp_ns=joystick.time_ns + NS)
    _assert_safe(intent)
    kind = {"nan": "non_finite", "inf": "non_finite"}.get(case, case)
    status, values = joystick.latest_status()
    assert values[f"rejected_{kind}"] == "1" and values["rejected"] == "1"
    assert status.name == "epc_ros/input" and values["device"] == "joystick"
    # after a loss the input must be neutral again before it drives
    _assert_safe(joystick.send_joy(0.8))
    for _ in range(11):
        intent = joystick.send_joy(0.0)
    assert intent.enabled


def test_enable_button_gates_motion(rclpy_context):
    harness = Harness(rclpy_context, [Parameter("joystick.require_enable_button", value=True),
                                      Parameter("joystick.enable_button", value=0)])
    try:
        for _ in range(11):
            intent = harness.send_joy(0.0, buttons=[1])
        assert intent.enabled
        _assert_safe(harness.send_joy(0.5, buttons=[0]))  # released while deflected
        _assert_safe(harness.send_joy(0.5, buttons=[1]))  # pressed again while deflected
        _assert_safe(harness.send_joy(0.5, buttons=[]))  # no such button: malformed
        status, values = harness.latest_status()
        assert values["rejected_malformed"] == "1"
    finally:
        harness.close()


def test_force_torque_tares_hands_off_then_drives_and_rejects_wrong_frame(scooter):
    bias = (3.0, -1.0, 0.1)
    for _ in range(12):  # hands off (sensor bias only) for hands_off_hold_s
        intent = scooter.send_wrench(*bias)
    assert intent.enabled and intent.source == UserIntent.FORCE_TORQUE
    assert abs(intent.force_x) < 1e-9
    for _ in range(20):
        intent = scooter.send_wrench(bias[0] + 30.0, bias[1], bias[2])
    assert intent.enabled
    assert intent.force_x == pytest.approx(30.0, abs=0.5)  # outside the per-axis deadband
    assert intent.speed_demand == intent.force_x
    _assert_safe(scooter.send_wrench(*bias, frame_id="base_link"))
    _assert_safe(scooter.send_wrench(math.nan, 0.0, 0.0))
    status, values = scooter.latest_status()
    assert status.name == "epc_ros/input" and values["device"] == "force_torque"
    assert values["rejected_wrong_frame"] == "1" and values["rejected_non_finite"] == "1"
    assert values["tared"] == "True"


def _set_parameter(harness, name, value, kind):
    client = harness.probe.create_client(SetParameters, "/input/set_parameters")
    assert client.wait_for_service(timeout_sec=5.0)
    field = {ParameterType.PARAMETER_DOUBLE: "double_value",
             ParameterType.PARAMETER_STRING: "string_value",
             ParameterType.PARAMETER_BOOL: "bool_value"}[kind]
    value_msg = ParameterValue(type=kind, **{field: value})
    future = client.call_async(SetParameters.Request(
        parameters=[ParameterMsg(name=name, value=value_msg)]))
    harness.wait_for(future.done)
    return future.result().results[0]


@pytest.mark.parametrize("name, value, kind, words", [
    ("joystick.deadzone", 2.0, ParameterType.PARAMETER_DOUBLE, "joystick.deadzone"),
    ("joystick.filter_cutoff_hz", 0.0, ParameterType.PARAMETER_DOUBLE,
     "joystick.filter_cutoff_hz"),
    ("joystick.require_enable_button", True, ParameterType.PARAMETER_BOOL,
     "joystick.enable_button"),
    ("vehicle", "scooter", ParameterType.PARAMETER_STRING, "read-only"),
])
def test_bad_runtime_parameter_is_refused_with_the_reason(joystick, name, value, kind, words):
    result = _set_parameter(joystick, name, value, kind)
    assert not result.successful
    assert words in result.reason


def test_good_runtime_parameter_is_accepted(joystick):
    result = _set_parameter(joystick, "joystick.deadzone", 0.2, ParameterType.PARAMETER_DOUBLE)
    assert result.successful
    assert joystick.node.get_parameter("joystick.deadzone").value == 0.2


@pytest.mark.parametrize("argument, words", [
    ("joystick.deadzone:=-1.0", "joystick.deadzone"),
    ("joystick.require_enable_button:=true", "joystick.enable_button"),
    ("vehicle:=tricycle", "vehicle"),
])
def test_bad_startup_parameter_exits_non_zero_naming_it(argument, words):
    result = subprocess.run(
        [sys.executable, "-m", "epc_ros.nodes.input", "--ros-args", "-p", argument],
        cwd=REPO, capture_output=True, text=True, timeout=30)
    assert result.returncode != 0
    assert words in result.stdout + result.stderr
