"""odometry node, in-process: a known motion from synthetic cumulative JointState, faults."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from epc_ros.core.estimation.odometry_fusion import (  # noqa: E402
    ScooterOdometry,
    WheelchairGeometry,
    pose_after_displacement,
    wheel_speeds_from_twist,
)
from epc_ros.core.kinematics.scooter_geometry import (  # noqa: E402
    ScooterGeometry,
    glide_wheel_rows,
    steering_angles_from_motion,
    twist_from_motion,
)
from epc_ros.nodes.odometry import OdometryNode  # noqa: E402
from epc_ros.ros_io.conversions import ns_from_stamp, ns_to_stamp, yaw_from_quaternion  # noqa: E402
from epc_ros.ros_io.qos import STREAM  # noqa: E402

from helpers.node_harness import NodeHarness  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
NS = 1_000_000_000
STEP_NS = NS // 50


class Harness(NodeHarness):
    def __init__(self, context, overrides=()):
        super().__init__(context, OdometryNode(context=context,
                                               parameter_overrides=list(overrides)),
                         "odometry_probe")
        self.joints = self.probe.create_publisher(JointState, "joint_states", STREAM)
        self.odom: list[Odometry] = []
        self.tf: list[TFMessage] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.probe.create_subscription(Odometry, "odom", self.odom.append, STREAM)
        self.probe.create_subscription(TFMessage, "/tf", self.tf.append, STREAM)
        self.probe.create_subscription(DiagnosticArray, "/diagnostics",
                                       self.diagnostics.append, 10)
        self.wait_for(lambda: self.joints.get_subscription_count() > 0
                      and self.probe.count_publishers("odom") > 0)

    def send(self, stamp_ns, names, positions):
        message = JointState(name=list(names), position=[float(p) for p in positions])
        message.header.stamp = ns_to_stamp(stamp_ns)
        count = len(self.odom)
        self.joints.publish(message)
        self.wait_for(lambda: len(self.odom) > count)
        odom = self.odom[-1]
        assert len(self.odom) == count + 1
        assert ns_from_stamp(odom.header.stamp) == stamp_ns
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
        return odom

    def latest_status(self):
        count = len(self.diagnostics)
        self.wait_for(lambda: len(self.diagnostics) > count, timeout_s=3.0)
        status = self.diagnostics[-1].status[0]
        return status, {value.key: value.value for value in status.values}


def _pose(odom):
    q = odom.pose.pose.orientation
    return np.array([odom.pose.pose.position.x, odom.pose.pose.position.y,
                     yaw_from_quaternion(q.x, q.y, q.z, q.w)])


def test_wheelchair_arc_is_recovered_from_cumulative_encoders(rclpy_context):
    start = (1.0, 2.0, 0.5)
    harness = Harness(rclpy_context, [Parameter("initial_x_m", value=start[0]),
                                      Parameter("initial_y_m", value=start[1]),
                                      Parameter("initial_yaw_rad", value=start[2])])
    try:
        geometry = WheelchairGeometry()
        speed, yaw_rate = 0.5, 0.2
        left_rate, right_rate = wheel_speeds_from_twist(geometry, speed, yaw_rate)
        names = ("right_wheel_joint", "caster", "left_wheel_joint")  # matched by name
        first = harness.send(0, names, (5.0, 0.0, -3.0))
        np.testing.assert_allclose(_pose(first), start, atol=1e-12)  # baseline: initial pose
        steps = 100
        for step in range(1, steps + 1):
            t = step * STEP_NS / NS
            odom = harness.send(step * STEP_NS, names,
                                (5.0 + right_rate * t, 0.0, -3.0 + left_rate * t))
        duration = steps * STEP_NS / NS
        expected = pose_after_displacement(start, (speed * duration, 0.0, yaw_rate * duration))
        np.testing.assert_allclose(_pose(odom), expected, atol=1e-9)
        twist = odom.twist.twist
        assert twist.linear.x == pytest.approx(speed) and twist.angular.z == pytest.approx(
            yaw_rate)
        assert abs(twist.linear.y) < 1e-12
        covariance = np.array(odom.pose.covariance).reshape(6, 6)
        np.testing.assert_allclose(covariance, covariance.T)
        assert covariance[0, 0] > 0.0 and covariance[5, 5] > 0.0 and covariance[2, 2] >= 1e3
        harness.wait_for(lambda: len(harness.tf) >= steps + 1)
        transform = harness.tf[-1].transforms[0]
        assert (transform.header.frame_id, transform.child_frame_id) == ("odom", "base_link")
        assert transform.transform.translation.x == pytest.approx(expected[0])

        # a message missing a joint, then a NaN: rejected, answered with the last good pose
        last = _pose(odom)
        bad = harness.send((steps + 1) * STEP_NS, ("left_wheel_joint",), (0.0,))
        np.testing.assert_allclose(_pose(bad), last)
        bad = harness.send((steps + 2) * STEP_NS, names, (math.nan, 0.0, 0.0))
        np.testing.assert_allclose(_pose(bad), last)
        status, values = harness.latest_status()
        assert values["rejected_missing_joint"] == "1"
        assert values["rejected_non_finite"] == "1"
        assert status.name == "epc_ros/odometry"
    finally:
        harness.close()


def _scooter_samples(geometry, phi, sigma, speed, steps, *, first_step=0, stuck_wheel=None):
    """Cumulative glide angles and measured steering for a steady motion, 50 Hz."""
    rows = glide_wheel_rows(geometry.glide_wheel_positions(), geometry.glide_wheel_angles())
    twist = twist_from_motion(phi, sigma, speed)
    rates = rows @ twist / geometry.glide_wheel_radius_m
    steering = steering_angles_from_motion(phi, sigma, geometry.steering_wheel_positions(),
                                           np.zeros(3))
    for step in range(first_step, first_step + steps + 1):
        glide = rates * (step * STEP_NS / NS)
        if stuck_wheel is not None:  # stops turning at first_step
            glide[stuck_wheel] = rates[stuck_wheel] * (first_step * STEP_NS / NS)
        yield step * STEP_NS, np.concatenate([glide, steering])


SCOOTER_NAMES = ("glide_wheel_0", "glide_wheel_1", "glide_wheel_2",
                 "steering_0", "steering_1", "steering_2")


# The report's message ages on the node's wall clock: a 2 s stall of a loaded machine turns
# it into 'no joint_states' (seen with two workers at load 40).
@pytest.mark.realtime
def test_scooter_motion_and_a_stuck_glide_wheel_is_flagged(rclpy_context):
    harness = Harness(rclpy_context, [Parameter("vehicle", value="scooter")])
    try:
        geometry = ScooterGeometry()
        phi, sigma, speed = 0.3, 0.4, 0.6
        for stamp_ns, positions in _scooter_samples(geometry, phi, sigma, speed, 50):
            odom = harness.send(stamp_ns, SCOOTER_NAMES, positions)
        twist = odom.twist.twist
        assert twist.linear.x == pytest.approx(speed * math.cos(phi), abs=1e-6)
        assert twist.linear.y == pytest.approx(speed * math.sin(phi), abs=1e-6)
        assert twist.angular.z == pytest.approx(speed * sigma, abs=1e-6)
        status, values = harness.latest_status()
        assert values["wheel_fault"] == "False" and status.level == b"\x00"

        # The fault is declared on the sample the core's own fusion (same defaults, same
        # samples) first declares it; the node reports it with that sample, not on its next
        # once-a-second health message.
        reference = ScooterOdometry(geometry)
        samples = [*_scooter_samples(geometry, phi, sigma, speed, 50),
                   *_scooter_samples(geometry, phi, sigma, speed, 100, first_step=51,
                                     stuck_wheel=2)]
        declared_at = next(count for count, (stamp_ns, positions) in enumerate(samples, 1)
                           if reference.update(stamp_ns, positions[:3],
                                               positions[3:]).is_fault_detected)
        assert declared_at > 52  # (the persistence: not on the first stuck sample)
        for stamp_ns, positions in samples[51:declared_at + 3]:
            harness.send(stamp_ns, SCOOTER_NAMES, positions)

        def first_fault_report():
            return next((array.status[0] for array in harness.diagnostics
                         if {v.key: v.value for v in array.status[0].values}.get(
                             "wheel_fault") == "True"), None)

        harness.wait_for(lambda: first_fault_report() is not None, timeout_s=3.0)
        status = first_fault_report()
        values = {value.key: value.value for value in status.values}
        assert values["samples"] == str(declared_at)
        assert values["suspect_wheel"] == "2"
        assert "wheel fault" in status.message and status.level == b"\x02"
    finally:
        harness.close()


def _set_parameter(harness, parameter):
    client = harness.probe.create_client(SetParameters, "/odometry/set_parameters")
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(SetParameters.Request(parameters=[parameter.to_parameter_msg()]))
    harness.wait_for(future.done)
    return future.result().results[0]


@pytest.mark.parametrize("parameter, words", [
    (Parameter("wheelchair_geometry.track_width_m", value=-0.5),
     "wheelchair_geometry.track_width_m"),
    (Parameter("odometry.fault_persistence_samples", value=0), "odometry.fault_persistence"),
    (Parameter("vehicle", value="scooter"), "read-only"),
])
def test_bad_runtime_parameter_is_refused_with_the_reason(rclpy_context, parameter, words):
    harness = Harness(rclpy_context)
    try:
        result = _set_parameter(harness, parameter)
        assert not result.successful and words in result.reason
    finally:
        harness.close()


def test_bad_startup_parameter_exits_non_zero_naming_it():
    result = subprocess.run(
        [sys.executable, "-m", "epc_ros.nodes.odometry", "--ros-args", "-p",
         "odometry.encoder_increment_std_rad:=0.0"],
        cwd=REPO, capture_output=True, text=True, timeout=30)
    assert result.returncode != 0
    assert "odometry.encoder_increment_std_rad" in result.stdout + result.stderr


def test_a_new_initial_pose_at_run_time_restarts_the_pose_there(rclpy_context):
    """The studio's Reset: set initial_x_m, initial_y_m, initial_yaw_rad in one call; the
    next sample re-baselines the encoders at the new pose, later motion adds to it."""
    harness = Harness(rclpy_context)
    try:
        names = ("left_wheel_joint", "right_wheel_joint")
        harness.send(0, names, (0.0, 0.0))
        moved = harness.send(STEP_NS, names, (0.1, 0.1))
        assert _pose(moved)[0] > 0.01
        client = harness.probe.create_client(SetParameters, "/odometry/set_parameters")
        assert client.wait_for_service(timeout_sec=5.0)
        reset = (-2.0, 1.5, 0.75)
        future = client.call_async(SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in zip(
                ("initial_x_m", "initial_y_m", "initial_yaw_rad"), reset)]))
        harness.wait_for(future.done)
        assert all(result.successful for result in future.result().results)
        # Encoders carry on from where they were: the first sample after the reset is the
        # new baseline (the reset pose), the next one's increment moves on from it.
        np.testing.assert_allclose(_pose(harness.send(2 * STEP_NS, names, (0.1, 0.1))), reset,
                                   atol=1e-12)
        after = _pose(harness.send(3 * STEP_NS, names, (0.15, 0.15)))
        radius = WheelchairGeometry().wheel_radius_m
        expected = pose_after_displacement(reset, (0.05 * radius, 0.0, 0.0))
        np.testing.assert_allclose(after, expected, atol=1e-9)
    finally:
        harness.close()


def test_a_node_that_fell_behind_answers_the_newest_sample_not_a_backlog(rclpy_context):
    """Realtime: samples that queued up while the node could not run (a stall) are not
    worked through one by one behind the vehicle: the node answers the newest, and its pose
    spans the skipped intervals (the angles are absolute: the drive is not lost)."""
    from rclpy.duration import Duration

    harness = Harness(rclpy_context)
    try:
        names = ("left_wheel_joint", "right_wheel_joint")
        harness.send(0, names, (0.0, 0.0))  # the baseline
        radius = WheelchairGeometry().wheel_radius_m
        # 50 samples of a straight drive at 1 rad/s per wheel, published while the node's
        # executor does not run: every one is in DDS's hands (acknowledged) before it does.
        for k in range(1, 51):
            message = JointState(name=list(names), position=[k * 0.02, k * 0.02])
            message.header.stamp = ns_to_stamp(k * STEP_NS)
            harness.joints.publish(message)
        assert harness.joints.wait_for_all_acked(Duration(seconds=10))
        count = len(harness.odom)
        harness.wait_for(lambda: len(harness.odom) > count)
        harness.spin_until(lambda: False, timeout_s=0.2, period_s=0.05)  # anything more?
        answered = harness.odom[count:]
        assert len(answered) == 1
        assert ns_from_stamp(answered[0].header.stamp) == 50 * STEP_NS
        assert answered[0].pose.pose.position.x == pytest.approx(50 * 0.02 * radius, rel=1e-6)
    finally:
        harness.close()
