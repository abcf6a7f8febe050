"""driver node, in-process on sim time: wheel limits, timeout braking, lockstep, steering."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from epc_ros_msgs.msg import SteeringCommand  # noqa: E402
from geometry_msgs.msg import Twist, TwistStamped  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from epc_ros.core.control.driver_logic import DriverParameters  # noqa: E402
from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry, wheel_speeds_from_twist  # noqa: E402
from epc_ros.core.kinematics.scooter_geometry import (  # noqa: E402
    ScooterGeometry,
    is_immobilising,
    rigid_motion_inconsistency,
)
from epc_ros.nodes.driver import DriverNode  # noqa: E402
from epc_ros.ros_io.conversions import ns_to_stamp  # noqa: E402
from epc_ros.ros_io.qos import COMMAND, LOCKSTEP_CHAIN, STREAM  # noqa: E402

from helpers.node_harness import NodeHarness  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
NS = 1_000_000_000
STEP_NS = NS // 50
PARAMS = DriverParameters()


class Harness(NodeHarness):
    def __init__(self, context, overrides=()):
        super().__init__(context, DriverNode(context=context, parameter_overrides=[
            Parameter("use_sim_time", value=True), *overrides]), "driver_probe")
        self.clock = self.probe.create_publisher(Clock, "/clock", 10)
        self.commands: list[list[float]] = []
        self.diagnostics: list[DiagnosticArray] = []
        is_scooter = self.node.get_parameter("vehicle").value == "scooter"
        topic = "steering_controller/commands" if is_scooter else "wheel_controller/commands"
        self.probe.create_subscription(Float64MultiArray, topic,
                                       lambda m: self.commands.append(list(m.data)), COMMAND)
        self.probe.create_subscription(DiagnosticArray, "/diagnostics",
                                       self.diagnostics.append, 10)
        self.time_ns = 0
        self.wait_for(lambda: self.probe.count_subscribers("cmd_vel")
                      + self.probe.count_subscribers("steering_command") > 0
                      and self.probe.count_publishers(topic) > 0)

    def set_time(self, time_ns):
        self.time_ns = time_ns
        while self.node.get_clock().now().nanoseconds != time_ns:
            self.clock.publish(Clock(clock=ns_to_stamp(time_ns)))
            for _ in range(5):
                self.executor.spin_once(timeout_sec=0.005)
        for _ in range(5):  # let timers due at this time run
            self.executor.spin_once(timeout_sec=0.002)

    def send(self, publisher, message):
        """Publish one command at the present time; return the one command it produced."""
        count = len(self.commands)
        publisher.publish(message)
        self.wait_for(lambda: len(self.commands) > count)
        for _ in range(3):
            self.executor.spin_once(timeout_sec=0.005)
        assert len(self.commands) == count + 1, "exactly one motor command per command"
        return self.commands[-1]

    def latest_status(self):
        count = len(self.diagnostics)
        self.wait_for(lambda: len(self.diagnostics) > count, timeout_s=3.0)
        status = self.diagnostics[-1].status[0]
        return status, {value.key: value.value for value in status.values}


def _twist(speed, yaw_rate, stamp_ns):
    message = TwistStamped()
    message.header.stamp = ns_to_stamp(stamp_ns)
    message.twist.linear.x, message.twist.angular.z = speed, yaw_rate
    return message


def test_wheel_commands_are_limited_and_brake_after_the_timeout(rclpy_context):
    harness = Harness(rclpy_context)
    try:
        cmd_vel = harness.probe.create_publisher(TwistStamped, "cmd_vel", COMMAND)
        harness.wait_for(lambda: cmd_vel.get_subscription_count() > 0)
        target = wheel_speeds_from_twist(WheelchairGeometry(), 0.5, 0.3)
        previous = np.zeros(2)
        for step in range(1, 51):  # 1 s at 50 Hz
            harness.set_time(step * STEP_NS)
            command = np.array(harness.send(cmd_vel, _twist(0.5, 0.3, harness.time_ns)))
            change = np.abs(command - previous).max()
            assert change <= PARAMS.max_wheel_acceleration_rad_per_s2 * 0.02 + 1e-9
            if command.any():  # the curvature of the target on the way up
                assert command[0] * target[1] == pytest.approx(command[1] * target[0])
            previous = command
        np.testing.assert_allclose(previous, target)
        last_ns = harness.time_ns

        # cmd_vel stops: nothing until the timeout, then braking at the deceleration limit:
        # the wheel's own limit or a_max / wheel radius, whichever is gentler
        count = len(harness.commands)
        timeout_ns = last_ns + round(PARAMS.command_timeout_s * NS)
        braking = min(PARAMS.max_wheel_deceleration_rad_per_s2,
                      PARAMS.max_deceleration_mps2 / WheelchairGeometry().wheel_radius_m)
        stop_ns = timeout_ns + round(max(target) / braking * NS)
        while harness.time_ns + STEP_NS <= timeout_ns:
            harness.set_time(harness.time_ns + STEP_NS)
        assert len(harness.commands) == count
        while harness.time_ns < stop_ns + 3 * STEP_NS:
            harness.set_time(harness.time_ns + STEP_NS)
            if harness.time_ns > timeout_ns + STEP_NS:
                assert len(harness.commands) > count, "braking commands on the timer"
            if len(harness.commands) > count:
                elapsed_s = (harness.time_ns - timeout_ns) / NS
                newest = np.array(harness.commands[-1])
                allowed = max(0.0, max(target) - braking * elapsed_s)
                assert np.abs(newest).max() <= allowed + 0.02 * braking + 1e-9
        assert harness.commands[-1] == [0.0, 0.0]
        status, values = harness.latest_status()
        assert values["timed_out"] == "True" and values["timeouts"] == "1"

        # a NaN twist: one braking command, counted
        harness.set_time(harness.time_ns + STEP_NS)
        assert harness.send(cmd_vel, _twist(math.nan, 0.0, harness.time_ns)) == [0.0, 0.0]
        status, values = harness.latest_status()
        assert values["rejected_non_finite"] == "1"
    finally:
        harness.close()


def test_lockstep_is_event_driven_and_twist_can_be_unstamped(rclpy_context):
    harness = Harness(rclpy_context, [Parameter("lockstep", value=True),
                                      Parameter("use_stamped_twist", value=False)])
    try:
        cmd_vel = harness.probe.create_publisher(Twist, "cmd_vel", LOCKSTEP_CHAIN)
        harness.wait_for(lambda: cmd_vel.get_subscription_count() > 0)
        for step in range(1, 4):
            harness.set_time(step * STEP_NS)
            twist = Twist()
            twist.linear.x = 0.2
            harness.send(cmd_vel, twist)
        harness.set_time(harness.time_ns + 2 * NS)  # far past the timeout: no timer output
        assert len(harness.commands) == 3
    finally:
        harness.close()


def _steering(phi, sigma, stamp_ns, immobilize=False):
    message = SteeringCommand(front_wheel_angle=phi, curvature=sigma, immobilize=immobilize)
    message.header.stamp = ns_to_stamp(stamp_ns)
    return message


def test_scooter_angles_meet_at_the_icr_near_the_measured_angles_and_splay(rclpy_context):
    harness = Harness(rclpy_context, [Parameter("vehicle", value="scooter")])
    try:
        positions = ScooterGeometry().steering_wheel_positions()
        steering = harness.probe.create_publisher(SteeringCommand, "steering_command", COMMAND)
        joints = harness.probe.create_publisher(JointState, "joint_states", STREAM)
        harness.wait_for(lambda: steering.get_subscription_count() > 0
                         and joints.get_subscription_count() > 0)
        measured = [math.pi, math.pi, math.pi]  # rolling "backwards": pi is as good as 0
        joints.publish(JointState(name=["steering_2", "steering_0", "steering_1"],
                                  position=measured))
        harness.wait_for(lambda: harness.node._steering.measured_rad is not None)
        angles = harness.send(steering, _steering(0.1, 0.2, 0))
        np.testing.assert_allclose(angles, measured)  # no time to move yet
        angles = harness.send(steering, _steering(0.1, 0.2, 5 * NS))
        assert rigid_motion_inconsistency(angles, positions) < 1e-9
        assert angles[0] == pytest.approx(0.1 + math.pi)
        angles = harness.send(steering, _steering(0.0, 0.0, 10 * NS, immobilize=True))
        assert is_immobilising(angles, positions)
        hold = harness.send(steering, _steering(math.nan, 0.0, 11 * NS))
        assert hold == angles
        status, values = harness.latest_status()
        assert values["rejected"] == "1"
    finally:
        harness.close()


def test_bad_runtime_parameter_is_refused_with_the_reason(rclpy_context):
    harness = Harness(rclpy_context)
    try:
        client = harness.probe.create_client(SetParameters, "/driver/set_parameters")
        assert client.wait_for_service(timeout_sec=5.0)
        for parameter, words in [
            (Parameter("command_timeout_s", value=-1.0), "command_timeout_s"),
            (Parameter("max_wheel_acceleration_rad_per_s2", value=0.0),
             "max_wheel_acceleration_rad_per_s2"),
            (Parameter("wheelchair_geometry.wheel_radius_m", value=0.0),
             "wheelchair_geometry.wheel_radius_m"),
            (Parameter("lockstep", value=True), "read-only"),
        ]:
            future = client.call_async(
                SetParameters.Request(parameters=[parameter.to_parameter_msg()]))
            harness.wait_for(future.done)
            result = future.result().results[0]
            assert not result.successful and words in result.reason, result.reason
    finally:
        harness.close()


def test_bad_startup_parameter_exits_non_zero_naming_it():
    result = subprocess.run(
        [sys.executable, "-m", "epc_ros.nodes.driver", "--ros-args", "-p",
         "max_wheel_speed_rad_per_s:=0.0"],
        cwd=REPO, capture_output=True, text=True, timeout=30)
    assert result.returncode != 0
    assert "max_wheel_speed_rad_per_s" in result.stdout + result.stderr
