"""Message <-> core conversions: stamps, angles, poses (the only place that knows both)."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time

__all__ = ["stamp_to_ns", "ns_to_stamp", "set_stamp", "yaw_to_quaternion", "quaternion_to_yaw"]

NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Time) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(time_ns: int) -> Time:
    """Integer nanoseconds as a builtin_interfaces/Time."""
    seconds, nanoseconds = divmod(int(time_ns), NS_PER_S)
    return Time(sec=seconds, nanosec=nanoseconds)


def set_stamp(stamp: Time, time_ns: int) -> Time:
    """Set a builtin_interfaces/Time in place to integer nanoseconds (no new message)."""
    stamp.sec, stamp.nanosec = divmod(int(time_ns), NS_PER_S)
    return stamp


def yaw_to_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by yaw about +z."""
    return (0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rad) of a quaternion, about +z (roll and pitch ignored)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
