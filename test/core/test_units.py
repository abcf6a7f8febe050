"""Stamps and yaw: the conversions every layer shares (epc_ros/core/units.py)."""

import math
from types import SimpleNamespace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from epc_ros.core.units import (
    NS_PER_S,
    ns_from_header,
    ns_from_stamp,
    quaternion_from_yaw,
    s_from_stamp,
    yaw_from_quaternion,
    yaw_of,
)


@given(st.integers(min_value=0, max_value=2**31 - 1), st.integers(min_value=0,
                                                                   max_value=NS_PER_S - 1))
def test_a_stamp_is_exact_integer_nanoseconds(sec, nanosec):
    stamp = SimpleNamespace(sec=sec, nanosec=nanosec)
    assert ns_from_stamp(stamp) == sec * NS_PER_S + nanosec
    assert ns_from_header(SimpleNamespace(stamp=stamp)) == ns_from_stamp(stamp)
    assert s_from_stamp(stamp) == pytest.approx(sec + nanosec / NS_PER_S, abs=1e-6)


@given(st.floats(min_value=-math.pi, max_value=math.pi, exclude_min=True))
def test_yaw_survives_the_quaternion_round_trip(yaw_rad):
    x, y, z, w = quaternion_from_yaw(yaw_rad)
    assert x == y == 0.0 and math.hypot(z, w) == pytest.approx(1.0)
    assert yaw_from_quaternion(x, y, z, w) == pytest.approx(yaw_rad, abs=1e-12)
    assert yaw_of(SimpleNamespace(x=x, y=y, z=z, w=w)) == yaw_from_quaternion(x, y, z, w)


def test_yaw_ignores_roll_and_pitch_of_a_level_heading():
    # A half turn about x (roll pi) composed with yaw 0: the heading is still along +x.
    assert yaw_from_quaternion(1.0, 0.0, 0.0, 0.0) == pytest.approx(0.0)
    assert yaw_from_quaternion(0.0, 0.0, 1.0, 0.0) == pytest.approx(math.pi)
