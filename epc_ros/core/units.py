"""Time stamps and planar angles: the one home of the conversions every layer uses.

Pure (no rclpy): a stamp is anything with ``sec`` and ``nanosec`` (an rclpy message, a message
rosbags decoded), a quaternion anything with ``x, y, z, w``, so nodes, bag readers and tools
share one spelling. Times are integer nanoseconds wherever they are compared or stored.
"""

from __future__ import annotations

import math
from typing import Protocol

__all__ = [
    "NS_PER_S",
    "ns_from_stamp",
    "ns_from_header",
    "s_from_stamp",
    "yaw_from_quaternion",
    "yaw_of",
    "quaternion_from_yaw",
]

NS_PER_S = 1_000_000_000
"""Nanoseconds per second (stamps are integer ns)."""


class _Stamp(Protocol):
    sec: int
    nanosec: int


class _Header(Protocol):
    stamp: _Stamp


class _Quaternion(Protocol):
    x: float
    y: float
    z: float
    w: float


def ns_from_stamp(stamp: _Stamp) -> int:
    """A builtin_interfaces/Time (``sec``, ``nanosec``) as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_from_header(header: _Header) -> int:
    """A std_msgs/Header's stamp as integer nanoseconds."""
    return ns_from_stamp(header.stamp)


def s_from_stamp(stamp: _Stamp) -> float:
    """A builtin_interfaces/Time in seconds (for plots and figures, never for comparison)."""
    return int(stamp.sec) + int(stamp.nanosec) * 1e-9


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rad) of a quaternion about +z (roll and pitch ignored), in (-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_of(quaternion: _Quaternion) -> float:
    """Yaw (rad) of a geometry_msgs/Quaternion about +z."""
    return yaw_from_quaternion(quaternion.x, quaternion.y, quaternion.z, quaternion.w)


def quaternion_from_yaw(yaw_rad: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``yaw_rad`` about +z."""
    return (0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad))
