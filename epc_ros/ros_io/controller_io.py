"""Controller messages <-> core: ElasticState, commands, the guiding path as nav_msgs/Path.

The per-tick messages can be filled into messages the caller keeps (``into=``): building
fresh ones cost the 1 kHz controller ~20 % of its tick, and rclpy serializes a message
when it is published, so reusing one is safe.
"""

from __future__ import annotations

import math

import numpy as np
from epc_ros_msgs.msg import ElasticState, SteeringCommand
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import JoyFeedback, JoyFeedbackArray
from std_msgs.msg import Header

from epc_ros.core.control.controller import (
    MAX_POSE_COORDINATE_M,
    ControllerOutput,
    IntentSample,
    PoseSample,
)
from epc_ros.ros_io.conversions import (
    ns_from_stamp,
    ns_to_stamp,
    quaternion_from_yaw,
    set_stamp,
    yaw_from_quaternion,
)

__all__ = [
    "odometry_problem",
    "intent_problem",
    "pose_from_odometry",
    "intent_from_message",
    "elastic_state_message",
    "twist_messages",
    "steering_command_message",
    "path_message",
]


UNIT_QUATERNION_TOLERANCE = 0.01
"""Largest | |q| - 1 | of an accepted odometry orientation: a zero or unnormalised quaternion
is a broken source (its yaw would be silently arbitrary)."""


def odometry_problem(message: Odometry, *, frame_id: str) -> str:
    """Why the controller cannot use this odometry ('' when it can): wrong frame_id, a
    non-finite or implausible position, a non-unit orientation, a non-finite twist."""
    if message.header.frame_id != frame_id:
        return f"odometry frame '{message.header.frame_id}' is not the path frame '{frame_id}'"
    pose, linear = message.pose.pose, message.twist.twist.linear
    q = pose.orientation
    numbers = (pose.position.x, pose.position.y, q.x, q.y, q.z, q.w, linear.x, linear.y)
    if not all(math.isfinite(value) for value in numbers):
        return "odometry not finite"
    if not (abs(pose.position.x) <= MAX_POSE_COORDINATE_M
            and abs(pose.position.y) <= MAX_POSE_COORDINATE_M):
        return (f"odometry position ({pose.position.x:.6g}, {pose.position.y:.6g}) m "
                "is implausible")
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if not abs(norm - 1.0) <= UNIT_QUATERNION_TOLERANCE:
        return f"odometry orientation is not a unit quaternion (norm {norm:.6g})"
    return ""


def intent_problem(message) -> str:
    """Why the controller cannot use this UserIntent ('' when it can): a non-finite value."""
    if not all(math.isfinite(value) for value in (
            message.speed_demand, message.force_x, message.force_y, message.torque_z)):
        return "user intent not finite"
    return ""


def pose_from_odometry(message: Odometry, *, front_wheel_angle_rad: float | None = None
                       ) -> PoseSample:
    """The tracked point's pose and signed speed from odometry of base_link.

    Wheelchair: the speed is twist.linear.x (base frame). Scooter (``front_wheel_angle_rad``
    given): the speed of M along the front wheel's rolling direction.
    """
    pose = message.pose.pose
    q = pose.orientation
    linear = message.twist.twist.linear
    if front_wheel_angle_rad is None:
        speed = linear.x
    else:
        speed = (linear.x * math.cos(front_wheel_angle_rad)
                 + linear.y * math.sin(front_wheel_angle_rad))
    return PoseSample(stamp_ns=ns_from_stamp(message.header.stamp), x_m=pose.position.x,
                      y_m=pose.position.y, yaw_rad=yaw_from_quaternion(q.x, q.y, q.z, q.w),
                      speed_mps=float(speed))


def intent_from_message(message) -> IntentSample:
    """A UserIntent message as the core's IntentSample."""
    return IntentSample(stamp_ns=ns_from_stamp(message.header.stamp),
                        speed_demand=message.speed_demand, force_x=message.force_x,
                        force_y=message.force_y, torque_z=message.torque_z,
                        enabled=bool(message.enabled))


def elastic_state_message(output: ControllerOutput, *, frame_id: str, method: int,
                          into: ElasticState | None = None) -> ElasticState:
    """One tick's ElasticState (filled into ``into`` when given)."""
    message = ElasticState() if into is None else into
    message.header.frame_id = frame_id
    set_stamp(message.header.stamp, output.stamp_ns)
    message.s = output.s_m
    message.y = output.lateral_m
    message.heading_error = output.heading_error_rad
    message.orientation_error = output.orientation_error_rad
    message.curvature = output.curvature_per_m
    message.speed = output.speed_mps
    message.alpha_translation = output.alpha_translation
    message.alpha_rotation = output.alpha_rotation
    message.normal_input = output.normal_input
    message.torque_input = output.torque_input
    message.normal_input_method = method
    message.mode = int(output.mode)
    message.fault_reason = output.fault_reason
    message.reason_code = int(output.reason_code)
    message.u_y = output.u_y
    message.u_theta = output.u_theta
    message.front_wheel_angle = output.front_wheel_angle_rad
    message.curvature_command = output.curvature_command_per_m
    message.turn_rate = output.turn_rate_rad_s
    message.limits_engaged = int(output.limits)
    message.end_of_path = bool(output.end_of_path)
    set_stamp(message.input_stamp, output.input_stamp_ns)
    return message


def twist_messages(output: ControllerOutput, *, frame_id: str,
                   into: tuple[TwistStamped, Twist] | None = None
                   ) -> tuple[TwistStamped, Twist]:
    """The wheelchair's command as (TwistStamped, Twist) (filled into ``into`` when given)."""
    stamped, twist = (TwistStamped(), Twist()) if into is None else into
    for target in (twist, stamped.twist):
        target.linear.x = output.speed_mps
        target.angular.z = output.turn_rate_rad_s
    stamped.header.frame_id = frame_id
    set_stamp(stamped.header.stamp, output.stamp_ns)
    return stamped, twist


def steering_command_message(output: ControllerOutput, *, frame_id: str,
                             into: SteeringCommand | None = None) -> SteeringCommand:
    """The Scooter's command (filled into ``into`` when given)."""
    message = SteeringCommand() if into is None else into
    message.header.frame_id = frame_id
    set_stamp(message.header.stamp, output.stamp_ns)
    message.front_wheel_angle = output.front_wheel_angle_rad
    message.curvature = output.curvature_command_per_m
    message.immobilize = bool(output.immobilize)
    message.splay_fraction = float(output.splay_fraction)
    return message


def joy_feedback_message(intensity: float) -> JoyFeedbackArray:
    """One rumble entry (id 0) carrying the path feedback intensity in [0, 1]."""
    entry = JoyFeedback(type=JoyFeedback.TYPE_RUMBLE, id=0, intensity=float(intensity))
    return JoyFeedbackArray(array=[entry])


def path_message(path, *, frame_id: str, stamp_ns: int, spacing_m: float) -> Path:
    """The guiding path sampled every ``spacing_m`` as nav_msgs/Path (for RViz; a bag keeps
    the exact definition on epc/path_definition, since Path loses c_c and g_c)."""
    count = max(2, int(math.ceil(path.length_m / spacing_m)) + 1)
    s = np.linspace(0.0, path.length_m, count)
    sample = path.sample(s)
    message = Path()
    message.header = Header(stamp=ns_to_stamp(stamp_ns), frame_id=frame_id)
    for x, y, yaw in zip(np.atleast_1d(sample.x_m), np.atleast_1d(sample.y_m),
                         np.atleast_1d(sample.tangent_rad)):
        pose = PoseStamped()
        pose.header = message.header
        pose.pose.position.x = float(x)
        pose.pose.position.y = float(y)
        qx, qy, qz, qw = quaternion_from_yaw(float(yaw))
        pose.pose.orientation.x, pose.pose.orientation.y = qx, qy
        pose.pose.orientation.z, pose.pose.orientation.w = qz, qw
        message.poses.append(pose)
    return message
