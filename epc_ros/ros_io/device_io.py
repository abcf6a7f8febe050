"""Message <-> core conversions of the device nodes: Joy, wrench, joints, odometry, TF, intent.

Joint names are the graph contract's: wheelchair ``left_wheel_joint``/``right_wheel_joint``,
scooter ``glide_wheel_0..2`` (cumulative rad) and ``steering_0..2`` (measured angle rad,
steering_0 = the front wheel M). They are matched by name, never by index.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from epc_ros_msgs.msg import UserIntent
from geometry_msgs.msg import TransformStamped, Twist, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState, Joy
from std_msgs.msg import Float64MultiArray
from tf2_msgs.msg import TFMessage

from epc_ros.ros_io.conversions import ns_from_stamp, ns_to_stamp, quaternion_from_yaw

__all__ = [
    "UNOBSERVED_VARIANCE",
    "joy_sample",
    "wrench_sample",
    "joint_positions",
    "twist_command",
    "covariance_6x6",
    "odometry_message",
    "transform_message",
    "user_intent_message",
    "float64_array",
]


UNOBSERVED_VARIANCE = 1e6
"""Variance published for z, roll and pitch, which planar odometry does not estimate."""

_PLANAR_INDICES = (0, 1, 5)  # x, y, yaw in the 6x6 (x, y, z, roll, pitch, yaw) order


def joy_sample(
    message: Joy, *, forward_axis: int, lateral_axis: int, enable_button: int
) -> tuple[int, float, float, bool | None]:
    """``(stamp_ns, forward, lateral, enable_pressed)`` of a Joy message.

    ``enable_pressed`` is None when no button is mapped (``enable_button`` < 0).

    Raises:
        ValueError: when a mapped axis or button is missing from the message.
    """
    axes, buttons = message.axes, message.buttons
    for name, index in (("forward_axis", forward_axis), ("lateral_axis", lateral_axis)):
        if index >= len(axes):
            raise ValueError(f"joy has {len(axes)} axes, joystick.{name} is {index}")
    pressed: bool | None = None
    if enable_button >= 0:
        if enable_button >= len(buttons):
            raise ValueError(
                f"joy has {len(buttons)} buttons, joystick.enable_button is {enable_button}"
            )
        pressed = bool(buttons[enable_button])
    return (ns_from_stamp(message.header.stamp), float(axes[forward_axis]),
            float(axes[lateral_axis]), pressed)


def wrench_sample(message: WrenchStamped) -> tuple[int, str, tuple[float, float, float]]:
    """``(stamp_ns, frame_id, (f_x_n, f_y_n, torque_z_nm))`` of a planar handle wrench."""
    wrench = message.wrench
    return (ns_from_stamp(message.header.stamp), message.header.frame_id,
            (float(wrench.force.x), float(wrench.force.y), float(wrench.torque.z)))


def joint_positions(
    message: JointState, names: Sequence[str]
) -> tuple[npt.NDArray[np.float64] | None, list[str]]:
    """The positions of the named joints, matched by name.

    Returns:
        ``(positions, missing)``: positions in the order of ``names``, or None when any is
        missing (a name absent, or a position array shorter than the name list); the missing
        names.
    """
    index = {name: position for position, name in enumerate(message.name)}
    missing = [name for name in names if name not in index or index[name] >= len(message.position)]
    if missing:
        return None, missing
    return np.array([float(message.position[index[name]]) for name in names]), []


def twist_command(message: Twist | TwistStamped) -> tuple[int | None, float, float]:
    """``(stamp_ns or None, speed_mps, yaw_rate_rad_per_s)`` of a cmd_vel message.

    The stamp is None for a Twist and for a TwistStamped whose stamp is zero (unset).
    """
    if isinstance(message, TwistStamped):
        stamp_ns: int | None = ns_from_stamp(message.header.stamp)
        twist = message.twist
        if stamp_ns == 0:
            stamp_ns = None
    else:
        stamp_ns, twist = None, message
    return stamp_ns, float(twist.linear.x), float(twist.angular.z)


_PLANAR_IN_6X6 = np.array([6 * row + column for row in _PLANAR_INDICES
                           for column in _PLANAR_INDICES])
"""Where the 3x3's entries go in the row-major 6x6."""
_UNOBSERVED_6X6 = np.zeros(36)
_UNOBSERVED_6X6[[6 * axis + axis for axis in (2, 3, 4)]] = UNOBSERVED_VARIANCE


def covariance_6x6(planar: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """A 3x3 (x, y, yaw) covariance as ROS's row-major 6x6 (x, y, z, roll, pitch, yaw), flat
    (36 float64: what a message's covariance field holds, so assigning it copies no list).

    z, roll and pitch get :data:`UNOBSERVED_VARIANCE` on the diagonal, no correlations.
    """
    full = _UNOBSERVED_6X6.copy()
    full[_PLANAR_IN_6X6] = np.asarray(planar, dtype=float).reshape(9)
    return full


def odometry_message(
    pose: npt.ArrayLike,
    twist: npt.ArrayLike,
    pose_covariance: npt.ArrayLike,
    twist_covariance: npt.ArrayLike,
    *,
    stamp_ns: int,
    frame_id: str,
    child_frame_id: str,
) -> Odometry:
    """nav_msgs/Odometry of a planar estimate (e.g. an ``OdometryUpdate``'s fields).

    Args:
        pose: ``(x_m, y_m, yaw_rad)`` of base_link in ``frame_id``.
        twist: ``(v_x, v_y, omega)`` of base_link's origin in the base frame.
        pose_covariance, twist_covariance: 3x3 (x, y, yaw) covariances.

    The pose is base_link's origin M in the odometry frame; the twist is M's velocity and
    the yaw rate *in the base frame* (twist.linear.x = signed forward speed of M,
    twist.linear.y = its lateral speed, + = left), as REP 105 / nav_msgs specify.
    """
    message = Odometry()
    message.header.stamp = ns_to_stamp(stamp_ns)
    message.header.frame_id = frame_id
    message.child_frame_id = child_frame_id
    x, y, yaw = (float(value) for value in np.asarray(pose, dtype=float).reshape(3))
    message.pose.pose.position.x = x
    message.pose.pose.position.y = y
    qx, qy, qz, qw = quaternion_from_yaw(yaw)
    orientation = message.pose.pose.orientation
    orientation.x, orientation.y, orientation.z, orientation.w = qx, qy, qz, qw
    message.pose.covariance = covariance_6x6(pose_covariance)
    vx, vy, omega = (float(value) for value in np.asarray(twist, dtype=float).reshape(3))
    message.twist.twist.linear.x = vx
    message.twist.twist.linear.y = vy
    message.twist.twist.angular.z = omega
    message.twist.covariance = covariance_6x6(twist_covariance)
    return message


def transform_message(
    pose: npt.ArrayLike, *, stamp_ns: int, frame_id: str, child_frame_id: str
) -> TFMessage:
    """A TFMessage holding the one transform frame_id -> child_frame_id of a planar pose."""
    x, y, yaw = (float(value) for value in np.asarray(pose, dtype=float).reshape(3))
    transform = TransformStamped()
    transform.header.stamp = ns_to_stamp(stamp_ns)
    transform.header.frame_id = frame_id
    transform.child_frame_id = child_frame_id
    transform.transform.translation.x = x
    transform.transform.translation.y = y
    qx, qy, qz, qw = quaternion_from_yaw(yaw)
    rotation = transform.transform.rotation
    rotation.x, rotation.y, rotation.z, rotation.w = qx, qy, qz, qw
    return TFMessage(transforms=[transform])


def user_intent_message(
    *,
    stamp_ns: int,
    frame_id: str,
    source: int,
    speed_demand: float = 0.0,
    force_x: float = 0.0,
    force_y: float = 0.0,
    torque_z: float = 0.0,
    enabled: bool = False,
    elastic_requested: bool = False,
) -> UserIntent:
    """A UserIntent; the defaults are the safe answer (disabled, all zero)."""
    message = UserIntent()
    message.header.stamp = ns_to_stamp(max(int(stamp_ns), 0))
    message.header.frame_id = frame_id
    message.source = source
    message.speed_demand = float(speed_demand)
    message.force_x = float(force_x)
    message.force_y = float(force_y)
    message.torque_z = float(torque_z)
    message.enabled = bool(enabled)
    message.elastic_requested = bool(elastic_requested)
    return message


def float64_array(values: Sequence[float] | npt.ArrayLike) -> Float64MultiArray:
    """A std_msgs/Float64MultiArray holding ``values`` (no layout: a plain vector)."""
    return Float64MultiArray(data=[float(value) for value in np.asarray(values).reshape(-1)])

