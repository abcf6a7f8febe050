"""Messages of the simulated world: ground truth, encoders, the handle sensor, obstacles, clock."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from epc_ros.core.sim.scenario import Obstacle
from epc_ros.ros_io.conversions import ns_to_stamp, quaternion_from_yaw, yaw_from_quaternion

__all__ = [
    "scooter_joint_names",
    "clock_message",
    "ground_truth_message",
    "joint_state_message",
    "wrench_message",
    "obstacle_markers",
    "command_values",
    "wrench_values",
    "scenario_search_dirs",
    "bundled_path_file",
    "planar_pose",
    "pose_message",
    "MAX_RESET_COORDINATE_M",
]

OBSTACLE_HEIGHT_M = 0.5


def scooter_joint_names(glide_count: int, steering_count: int) -> tuple[str, ...]:
    """``glide_wheel_0..`` then ``steering_0..`` (steering_0 = the front wheel)."""
    return tuple(f"glide_wheel_{i}" for i in range(glide_count)) + tuple(
        f"steering_{i}" for i in range(steering_count))


def clock_message(time_ns: int) -> Clock:
    """/clock at the plant time."""
    return Clock(clock=ns_to_stamp(time_ns))


def ground_truth_message(time_ns: int, pose: Sequence[float], twist: Sequence[float], *,
                         frame_id: str, child_frame_id: str) -> Odometry:
    """The true pose of base_link in the odom frame and its twist in base_link."""
    message = Odometry()
    message.header.stamp = ns_to_stamp(time_ns)
    message.header.frame_id = frame_id
    message.child_frame_id = child_frame_id
    message.pose.pose.position.x = float(pose[0])
    message.pose.pose.position.y = float(pose[1])
    qx, qy, qz, qw = quaternion_from_yaw(float(pose[2]))
    orientation = message.pose.pose.orientation
    orientation.x, orientation.y, orientation.z, orientation.w = qx, qy, qz, qw
    message.twist.twist.linear.x = float(twist[0])
    message.twist.twist.linear.y = float(twist[1])
    message.twist.twist.angular.z = float(twist[2])
    return message


def joint_state_message(time_ns: int, names: Sequence[str], positions: Sequence[float],
                        velocities: Sequence[float] | None = None) -> JointState:
    """A JointState; ``velocities`` None leaves the velocity list empty (not measured)."""
    message = JointState()
    message.header.stamp = ns_to_stamp(time_ns)
    message.name = list(names)
    message.position = [float(v) for v in positions]
    if velocities is not None:
        message.velocity = [float(v) for v in velocities]
    return message


def wrench_message(time_ns: int, wrench: Sequence[float], *, frame_id: str) -> WrenchStamped:
    """A planar wrench ``(f_x_n, f_y_n, torque_z_nm)`` as WrenchStamped."""
    message = WrenchStamped()
    message.header.stamp = ns_to_stamp(time_ns)
    message.header.frame_id = frame_id
    message.wrench.force.x = float(wrench[0])
    message.wrench.force.y = float(wrench[1])
    message.wrench.torque.z = float(wrench[2])
    return message


def obstacle_markers(obstacles: Sequence[Obstacle], *, frame_id: str,
                     ids: Sequence[int] | None = None) -> MarkerArray:
    """One cylinder per obstacle (namespace ``obstacles``), after a DELETEALL: the whole
    world in every message, so the latched last one is all a late joiner needs.

    ``ids``: each obstacle's id, its marker id (None: 0 .. n-1, the scenario's)."""
    markers = [Marker(action=Marker.DELETEALL, ns="obstacles")]
    for index, obstacle in enumerate(obstacles):
        marker = Marker()
        marker.header.frame_id = frame_id
        marker.ns = "obstacles"
        marker.id = index if ids is None else int(ids[index])
        marker.type = Marker.CYLINDER
        marker.action = Marker.ADD
        marker.pose.position.x = obstacle.x_m
        marker.pose.position.y = obstacle.y_m
        marker.pose.position.z = 0.5 * OBSTACLE_HEIGHT_M
        marker.pose.orientation.w = 1.0
        marker.scale.x = marker.scale.y = 2.0 * obstacle.radius_m
        marker.scale.z = OBSTACLE_HEIGHT_M
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = 0.85, 0.2, 0.15, 0.9
        markers.append(marker)
    return MarkerArray(markers=markers)


def command_values(data: Sequence[float], count: int) -> np.ndarray | None:
    """A Float64MultiArray's data as ``count`` finite floats, or None when it is not that."""
    if len(data) != count:
        return None
    values = np.asarray(data, dtype=float)
    return values if np.all(np.isfinite(values)) else None


MAX_HANDLE_WRENCH = 1e4
"""Largest |f_x|, |f_y| (N) and |t_z| (N*m) taken as a person's push on the handle: beyond
it a value is corrupt, and it would fling the simulated vehicle beyond float range."""


def wrench_values(message: WrenchStamped) -> tuple[float, float, float] | None:
    """The planar part ``(f_x, f_y, t_z)`` of a WrenchStamped, or None if not finite or
    beyond :data:`MAX_HANDLE_WRENCH`."""
    values = (message.wrench.force.x, message.wrench.force.y, message.wrench.torque.z)
    return values if all(abs(v) <= MAX_HANDLE_WRENCH for v in values) else None


MAX_RESET_COORDINATE_M = 1e4
"""Largest |x|, |y| (m) a reset may put the simulated vehicle at."""


def planar_pose(message: PoseStamped) -> tuple[float, float, float] | None:
    """``(x_m, y_m, yaw_rad)`` of a PoseStamped (yaw from its quaternion), or None if not
    finite, beyond :data:`MAX_RESET_COORDINATE_M`, or its quaternion is not a rotation."""
    position, orientation = message.pose.position, message.pose.orientation
    quaternion = (orientation.x, orientation.y, orientation.z, orientation.w)
    norm = math.sqrt(sum(q * q for q in quaternion))
    values = (position.x, position.y, *quaternion)
    if not all(math.isfinite(v) for v in values) or abs(norm - 1.0) > 1e-3:
        return None
    if max(abs(position.x), abs(position.y)) > MAX_RESET_COORDINATE_M:
        return None
    return (position.x, position.y, yaw_from_quaternion(*quaternion))


def pose_message(time_ns: int, pose: Sequence[float], *, frame_id: str) -> PoseStamped:
    """A PoseStamped of ``(x_m, y_m, yaw_rad)`` in ``frame_id``."""
    message = PoseStamped()
    message.header.stamp = ns_to_stamp(time_ns)
    message.header.frame_id = frame_id
    message.pose.position.x, message.pose.position.y = float(pose[0]), float(pose[1])
    (message.pose.orientation.x, message.pose.orientation.y, message.pose.orientation.z,
     message.pose.orientation.w) = quaternion_from_yaw(float(pose[2]))
    return message


def scenario_search_dirs() -> list[Path]:
    """Where bundled scenarios are looked up: the source tree's, then the installed share."""
    return _config_dirs("scenarios")


def bundled_path_file(name: str) -> Path:
    """config/paths/<name>.yaml (source tree first, then the installed share).

    Raises:
        FileNotFoundError: no such bundled path (the message says where it looked).
    """
    dirs = _config_dirs("paths")
    for directory in dirs:
        file = directory / f"{name}.yaml"
        if file.is_file():
            return file
    looked = ", ".join(str(d) for d in dirs) or "no directories"
    raise FileNotFoundError(f"no bundled path {name!r} in {looked}")


def _config_dirs(kind: str) -> list[Path]:
    """config/<kind> of the source tree, then of the installed share, where they exist."""
    dirs = []
    source = Path(__file__).resolve().parents[2] / "config" / kind
    if source.is_dir():
        dirs.append(source)
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
        try:
            share = Path(get_package_share_directory("epc_ros")) / "config" / kind
        except PackageNotFoundError:
            share = None
        if share is not None and share.is_dir() and share not in dirs:
            dirs.append(share)
    except ImportError:  # pragma: no cover - ament_index is part of every ROS install
        pass
    return dirs
