"""Fuzz of the driver node's callbacks (cmd_vel; steering_command, joint_states), in-process.

Every command is answered with exactly one motor command, finite and within the limits; a
non-finite one is counted once in ``rejected`` and answered with the safe step (wheelchair:
braking toward zero; Scooter: the previous angles repeated). Measured steering that is not
finite is counted too; joint_states without the steering joints are not the driver's and
are ignored (not counted). ``internal_errors`` stays 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from epc_ros_msgs.msg import SteeringCommand  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from epc_ros.core.control.driver_logic import DriverParameters  # noqa: E402
from epc_ros.core.estimation.odometry_fusion import (  # noqa: E402
    WheelchairGeometry,
    wheel_speeds_from_twist,
)
from epc_ros.core.kinematics.joints import STEERING_JOINTS  # noqa: E402
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry  # noqa: E402
from epc_ros.nodes.driver import DriverNode  # noqa: E402
from epc_ros.ros_io.conversions import ns_to_stamp  # noqa: E402

FUZZ = settings.get_profile("epc_ros_fuzz")
MS = 1_000_000
S = 1_000_000_000
TOLERANCE = 1e-9

numbers = st.one_of(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(),
                    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 5e-324,
                                     1.7e308]))
stamp_offsets = st.one_of(st.integers(0, 50 * MS), st.integers(-S, S),
                          st.sampled_from([None, -(2**31) * S, (2**31 - 1) * S]))


def counters(harness) -> tuple[int, int]:
    values = harness.diagnostics(harness.node.diagnostics.publish)
    return int(values["rejected"]), int(values["internal_errors"])


def stamped(message, now_ns: int, offset):
    """Stamp ``message`` at now + offset; None leaves the stamp zero (unset)."""
    if offset is not None:
        message.header.stamp = ns_to_stamp(max(now_ns + offset, -(2**31) * S))
    return message


@pytest.fixture
def wheels(node_under_fuzz):
    return node_under_fuzz(DriverNode)


@FUZZ
@given(st.lists(st.tuples(numbers, numbers, stamp_offsets, st.integers(0, 100 * MS)),
                min_size=1, max_size=12))
def test_cmd_vel_is_limited_and_a_bad_one_brakes(wheels, commands):
    params = DriverParameters()
    now_ns = wheels.begin_example()
    before, _ = counters(wheels)
    previous = None
    for speed, yaw_rate, offset, advance_ns in commands:
        now_ns = wheels.advance(advance_ns)
        message = stamped(TwistStamped(), now_ns, offset)
        message.twist.linear.x, message.twist.angular.z = speed, yaw_rate
        # Refused: a non-finite twist, or one whose wheel speeds overflow (|v| near 1e308).
        is_bad = not all(math.isfinite(value) for value in (
            speed, yaw_rate, *wheel_speeds_from_twist(WheelchairGeometry(), speed, yaw_rate)))

        wheels.node.on_cmd_vel(message)

        outputs = wheels.take("wheel_controller/commands")
        assert len(outputs) == 1
        output = np.asarray(outputs[0].data)
        assert output.shape == (2,) and np.all(np.isfinite(output)), (message, output)
        assert np.all(np.abs(output) <= params.max_wheel_speed_rad_per_s + TOLERANCE)
        if is_bad and previous is not None:  # braking: toward zero, never faster
            assert np.all(np.abs(output) <= np.abs(previous) + TOLERANCE), (previous, output)
            assert np.all(output * previous >= 0.0)
        after, errors = counters(wheels)
        assert after - before == int(is_bad) and errors == 0, message
        event("rejected" if is_bad else "accepted")
        before, previous = after, output


@pytest.fixture
def steering(node_under_fuzz):
    return node_under_fuzz(DriverNode, vehicle="scooter")


@st.composite
def steering_inputs(draw):
    """A SteeringCommand's fields, or a joint_states with (some of) the steering joints."""
    if draw(st.booleans()):
        fraction = draw(st.one_of(st.just(0.0), st.floats(0.0, 1.0), numbers))
        return ("command", draw(numbers), draw(numbers), draw(st.booleans()),
                draw(stamp_offsets), fraction)
    names = draw(st.one_of(st.just(list(STEERING_JOINTS)),
                           st.permutations([*STEERING_JOINTS, "glide_wheel_0"]),
                           st.lists(st.sampled_from([*STEERING_JOINTS, "x"]), max_size=4)))
    positions = draw(st.lists(numbers, min_size=0, max_size=len(names) + 1))
    return ("joints", names, positions)


@FUZZ
@given(st.lists(st.tuples(steering_inputs(), st.integers(0, 100 * MS)),
                min_size=1, max_size=12))
def test_steering_is_limited_and_a_bad_command_holds(steering, inputs):
    limit = ScooterGeometry().max_steering_angle_rad
    now_ns = steering.begin_example()
    before, _ = counters(steering)
    previous = None
    for fields, advance_ns in inputs:
        now_ns = steering.advance(advance_ns)
        if fields[0] == "joints":
            _, names, positions = fields
            index = {name: i for i, name in enumerate(names)}
            has_all = all(name in index and index[name] < len(positions)
                          for name in STEERING_JOINTS)
            is_bad = has_all and not all(math.isfinite(positions[index[name]])
                                         for name in STEERING_JOINTS)
            steering.node.on_joint_states(JointState(name=names, position=positions))
            assert steering.take("steering_controller/commands") == []
        else:
            _, angle, curvature, immobilize, offset, fraction = fields
            message = stamped(SteeringCommand(), now_ns, offset)
            message.front_wheel_angle, message.curvature = angle, curvature
            message.immobilize, message.splay_fraction = immobilize, fraction
            is_bad = not immobilize and not (math.isfinite(angle) and math.isfinite(curvature)
                                             and 0.0 <= fraction <= 1.0)

            steering.node.on_steering_command(message)

            outputs = steering.take("steering_controller/commands")
            assert len(outputs) == 1
            output = np.asarray(outputs[0].data)
            assert output.shape == (len(STEERING_JOINTS),), output
            assert np.all(np.isfinite(output)), (message, output)
            assert np.all(np.abs(output) <= limit + TOLERANCE), (message, output)
            if is_bad and previous is not None:
                assert np.array_equal(output, previous), (previous, output)
            previous = output
        after, errors = counters(steering)
        assert after - before == int(is_bad) and errors == 0, fields
        event(f"{fields[0]} {'rejected' if is_bad else 'accepted'}")
        before = after
