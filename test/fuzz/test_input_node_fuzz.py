"""Fuzz of the input node's callbacks (joy, ft_sensor/wrench), called in-process.

Each message is answered with exactly one UserIntent; an invalid one (missing axis,
NaN/inf, wrong frame_id, stale, future or repeated stamp) raises ``rejected`` in the
diagnostics by exactly one and is answered disabled with zeros; a valid one raises nothing.
No callback fails internally (``internal_errors`` stays 0).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from sensor_msgs.msg import Joy  # noqa: E402

from epc_ros.core.input.input_shaping import (  # noqa: E402
    JOY_AXIS_PLAUSIBLE_LIMIT,
    JoystickShaperParameters,
    WrenchShaperParameters,
)
from epc_ros.nodes.input import InputNode  # noqa: E402
from epc_ros.ros_io.conversions import ns_from_stamp, ns_to_stamp  # noqa: E402

FUZZ = settings.get_profile("epc_ros_fuzz")
MS = 1_000_000
S = 1_000_000_000

float32s = st.one_of(st.floats(width=32), st.floats(-1.5, 1.5, width=32),
                     st.sampled_from([math.nan, math.inf, -math.inf, 3.4e38, 0.0]))
float64s = st.one_of(st.floats(), st.floats(-50.0, 50.0),
                     st.sampled_from([math.nan, math.inf, -math.inf, 1e300, 0.0]))
# A stamp relative to now (ns), or an absolute one anywhere builtin_interfaces/Time reaches
# (int32 seconds, uint32 nanoseconds: also the malformed nanosec >= 1e9).
relative_stamps = st.one_of(st.integers(-300 * MS, 100 * MS), st.just(0),
                            st.integers(-100 * S, 100 * S))
absolute_stamps = st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(0, 2**32 - 1))
stamps = st.one_of(relative_stamps, relative_stamps, relative_stamps, absolute_stamps)
frames = st.one_of(st.just("ft_sensor"), st.just("ft_sensor"), st.just(""),
                   st.text(max_size=30), st.just("ft_sensor" * 1000))


def set_stamp(message, stamp, now_ns: int) -> int:
    if isinstance(stamp, tuple):
        message.header.stamp.sec, message.header.stamp.nanosec = stamp
    else:
        message.header.stamp = ns_to_stamp(now_ns + stamp)
    return ns_from_stamp(message.header.stamp)


class StampModel:
    """The documented stamp contract: not older than max_age_s, not further ahead than
    future_tolerance_s, after the last accepted stamp."""

    def __init__(self, max_age_s: float, future_tolerance_s: float) -> None:
        self.max_age_s, self.future_tolerance_s = max_age_s, future_tolerance_s
        self.last_ns: int | None = None

    def is_valid(self, stamp_ns: int, now_ns: int) -> bool:
        age_s = (now_ns - stamp_ns) / S
        return (age_s <= self.max_age_s and -age_s <= self.future_tolerance_s
                and (self.last_ns is None or stamp_ns > self.last_ns))


def rejected(harness) -> tuple[int, int, int]:
    values = harness.diagnostics(harness.node.diagnostics.publish)
    kinds = sum(int(value) for key, value in values.items()
                if key.startswith("rejected_"))
    return int(values["rejected"]), kinds, int(values["internal_errors"])


def assert_one_safe_or_bounded_intent(harness, stamp_ns: int, is_valid: bool):
    intents = harness.take("user_intent")
    assert len(intents) == 1, intents
    intent = intents[0]
    assert ns_from_stamp(intent.header.stamp) == max(stamp_ns, 0)
    assert intent.header.frame_id == "base_link"
    fields = (intent.speed_demand, intent.force_x, intent.force_y, intent.torque_z)
    assert all(math.isfinite(value) for value in fields), intent
    if not is_valid:
        assert not intent.enabled and fields == (0.0, 0.0, 0.0, 0.0), intent
    return intent


@pytest.fixture
def joystick(node_under_fuzz):
    return node_under_fuzz(InputNode)


@FUZZ
@given(st.lists(st.tuples(st.lists(float32s, max_size=4), st.lists(st.integers(0, 1),
                                                                   max_size=3),
                          stamps, st.integers(0, 100 * MS)), min_size=1, max_size=12))
def test_joy_rejections_are_counted_once_and_answered_disabled(joystick, samples):
    params = JoystickShaperParameters()
    model = StampModel(params.max_age_s, params.future_tolerance_s)
    now_ns = joystick.begin_example()
    before, _, _ = rejected(joystick)
    for axes, buttons, stamp, advance_ns in samples:
        now_ns = joystick.advance(advance_ns)
        message = Joy(axes=axes, buttons=buttons)
        stamp_ns = set_stamp(message, stamp, now_ns)
        is_valid = (len(axes) >= 2 and all(math.isfinite(value) for value in axes[:2])
                    and all(abs(value) <= JOY_AXIS_PLAUSIBLE_LIMIT for value in axes[:2])
                    and model.is_valid(stamp_ns, now_ns))

        joystick.node.on_joy(message)

        intent = assert_one_safe_or_bounded_intent(joystick, stamp_ns, is_valid)
        assert abs(intent.force_x) <= 1.0 and abs(intent.force_y) <= 1.0
        after, kinds, errors = rejected(joystick)
        assert after - before == (0 if is_valid else 1), (message, now_ns)
        assert kinds == after and errors == 0
        event("valid" if is_valid else "rejected")
        before = after
        if is_valid:
            model.last_ns = stamp_ns


@pytest.fixture
def force_torque(node_under_fuzz):
    return node_under_fuzz(InputNode, vehicle="scooter")


@FUZZ
@given(st.lists(st.tuples(st.tuples(float64s, float64s, float64s), frames, stamps,
                          st.integers(0, 50 * MS)), min_size=1, max_size=12))
def test_wrench_rejections_are_counted_once_and_answered_disabled(force_torque, samples):
    params = WrenchShaperParameters()
    model = StampModel(params.max_age_s, params.future_tolerance_s)
    now_ns = force_torque.begin_example()
    before, _, _ = rejected(force_torque)
    for (force_x, force_y, torque_z), frame_id, stamp, advance_ns in samples:
        now_ns = force_torque.advance(advance_ns)
        message = WrenchStamped()
        message.header.frame_id = frame_id
        message.wrench.force.x, message.wrench.force.y = force_x, force_y
        message.wrench.torque.z = torque_z
        message.wrench.force.z = math.nan  # not a planar component: never read
        stamp_ns = set_stamp(message, stamp, now_ns)
        is_valid = (frame_id == "ft_sensor" and model.is_valid(stamp_ns, now_ns)
                    and all(math.isfinite(value) for value in (force_x, force_y, torque_z)))

        force_torque.node.on_wrench(message)

        intent = assert_one_safe_or_bounded_intent(force_torque, stamp_ns, is_valid)
        # Nothing beyond the sensor's range reaches the controller.
        assert math.hypot(intent.force_x, intent.force_y) <= (
            1.1 * math.sqrt(2.0) * params.sensor_force_range_n)  # + the filter overshoot
        after, kinds, errors = rejected(force_torque)
        assert after - before == (0 if is_valid else 1), (message, now_ns)
        assert kinds == after and errors == 0
        event("valid" if is_valid else "rejected")
        before = after
        if is_valid:
            model.last_ns = stamp_ns
