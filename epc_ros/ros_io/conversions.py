"""Message <-> core conversions: stamps, angles, poses (the only place that knows both).

The arithmetic lives in :mod:`epc_ros.core.units`; here it meets the message classes.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time

from epc_ros.core.units import NS_PER_S, ns_from_stamp, quaternion_from_yaw, yaw_from_quaternion

# The core's stamp and yaw conversions, re-exported beside the message-building ones.
__all__ = ["ns_from_stamp", "ns_to_stamp", "set_stamp", "quaternion_from_yaw",
           "yaw_from_quaternion"]


def ns_to_stamp(time_ns: int) -> Time:
    """Integer nanoseconds as a builtin_interfaces/Time."""
    seconds, nanoseconds = divmod(int(time_ns), NS_PER_S)
    return Time(sec=seconds, nanosec=nanoseconds)


def set_stamp(stamp: Time, time_ns: int) -> Time:
    """Set a builtin_interfaces/Time in place to integer nanoseconds (no new message)."""
    stamp.sec, stamp.nanosec = divmod(int(time_ns), NS_PER_S)
    return stamp

