"""Fuzz of the odometry node's joint_states callback, called in-process.

Messages are built around the encoder state the node has (good ones continue it) and then
corrupted: a joint missing or renamed, a position list too short, NaN/inf positions or
steering angles, repeated or older stamps, absurd jumps. Each message is answered with one
finite odom stamped like it; ``rejected`` rises by exactly one for each message the contract
refuses and not for the others; ``internal_errors`` stays 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from sensor_msgs.msg import JointState  # noqa: E402

from epc_ros.core.estimation.odometry_fusion import OdometryParameters  # noqa: E402
from epc_ros.core.kinematics.joints import (  # noqa: E402
    GLIDE_WHEEL_JOINTS,
    STEERING_JOINTS,
    WHEELCHAIR_JOINTS,
)
from epc_ros.nodes.odometry import FUTURE_TOLERANCE_NS, OdometryNode  # noqa: E402
from epc_ros.ros_io.conversions import ns_from_stamp, ns_to_stamp  # noqa: E402

FUZZ = settings.get_profile("epc_ros_fuzz")
MS = 1_000_000
S = 1_000_000_000
PARAMS = OdometryParameters()
CORRUPTIONS = ("none", "none", "none", "drop_joint", "rename_joint", "short_positions",
               "non_finite_wheel", "non_finite_steering", "repeat_stamp", "older_stamp",
               "jump", "absurd_stamp", "future_stamp")
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])


@dataclass
class EncoderModel:
    """What the node has accepted: the baseline stamp and positions, the rejection streak."""

    stamp_ns: int | None = None
    wheels: np.ndarray | None = None
    streak: int = 0

    def expect(self, wheels, steering, names_ok: bool, stamp_ns: int, now_ns: int) -> bool:
        """Whether the contract rejects this sample; updates the model as the node does."""
        if not names_ok or stamp_ns - now_ns > FUTURE_TOLERANCE_NS:
            return True
        if not np.all(np.isfinite(wheels)) or (
                steering is not None and not np.all(np.isfinite(steering))):
            return True
        if self.stamp_ns is None:
            self.stamp_ns, self.wheels, self.streak = stamp_ns, wheels, 0
            return False
        dt_s = (stamp_ns - self.stamp_ns) / S
        if stamp_ns > self.stamp_ns and not np.max(
                np.abs(wheels - self.wheels) / dt_s) > PARAMS.max_wheel_speed_rad_per_s:
            self.stamp_ns, self.wheels, self.streak = stamp_ns, wheels, 0
            return False
        self.streak += 1  # repeated/older stamp or implausible speed: re-baseline after N
        if self.streak >= PARAMS.rebaseline_after_rejections:
            self.stamp_ns, self.wheels, self.streak = stamp_ns, wheels, 0
        return True


def joint_message(data, harness, model: EncoderModel, wheel_names, steering_names):
    """(message, wheels, steering, names_ok, stamp_ns) of one sample, maybe corrupted."""
    corruption = data.draw(st.sampled_from(CORRUPTIONS))
    if corruption == "non_finite_steering" and not steering_names:
        corruption = "none"
    dt_ns = data.draw(st.integers(1 * MS, 50 * MS))
    now_ns = harness.advance(dt_ns)
    last = model.wheels if model.wheels is not None else np.zeros(len(wheel_names))
    # Good motion: at most half the speed limit over the interval since the baseline.
    since_s = (now_ns - model.stamp_ns) / S if model.stamp_ns is not None else 1.0
    step = 0.5 * PARAMS.max_wheel_speed_rad_per_s * min(max(since_s, 0.0), 1.0)
    wheels = last + step * np.array(data.draw(st.lists(st.floats(-1.0, 1.0), min_size=len(
        wheel_names), max_size=len(wheel_names))))
    steering = np.array(data.draw(st.lists(st.floats(-1.5, 1.5), min_size=len(
        steering_names), max_size=len(steering_names)))) if steering_names else None
    stamp_ns = now_ns
    if corruption == "non_finite_wheel":
        wheels[data.draw(st.integers(0, len(wheels) - 1))] = data.draw(non_finite)
    elif corruption == "non_finite_steering":
        steering[data.draw(st.integers(0, len(steering) - 1))] = data.draw(non_finite)
    elif corruption == "jump":
        wheels[0] += data.draw(st.sampled_from([1e3, -1e6, 1e300]))
    elif corruption == "repeat_stamp" and model.stamp_ns is not None:
        stamp_ns = model.stamp_ns
    elif corruption == "older_stamp":
        stamp_ns = now_ns - data.draw(st.integers(60 * MS, 100 * S))
    elif corruption == "absurd_stamp":
        stamp_ns = data.draw(st.sampled_from([-(2**31) * S, 0, (2**31 - 1) * S]))
    elif corruption == "future_stamp":
        stamp_ns = now_ns + data.draw(st.integers(FUTURE_TOLERANCE_NS + 1, 100 * S))

    names = list(wheel_names) + list(steering_names)
    positions = [*wheels.tolist(), *([] if steering is None else steering.tolist())]
    extra = data.draw(st.lists(st.tuples(st.text(max_size=12), st.floats()), max_size=3))
    for name, value in extra:  # joints the node does not use, with any value
        if name not in names:
            names.append(name)
            positions.append(value)
    order = data.draw(st.permutations(range(len(names))))
    names = [names[i] for i in order]
    positions = [positions[i] for i in order]
    names_ok = True
    if corruption in ("drop_joint", "rename_joint"):
        wanted = data.draw(st.sampled_from(list(wheel_names) + list(steering_names)))
        index = names.index(wanted)
        if corruption == "drop_joint":
            del names[index], positions[index]
        else:
            names[index] = wanted.upper()
        names_ok = False
    elif corruption == "short_positions":
        # Cut the positions before the last joint the node needs (names stay complete).
        needed = max(names.index(name) for name in (*wheel_names, *steering_names))
        positions = positions[:data.draw(st.integers(0, needed))]
        names_ok = False
    message = JointState(name=names, position=positions,
                         velocity=data.draw(st.lists(st.floats(), max_size=4)))
    message.header.stamp = ns_to_stamp(stamp_ns)
    event(corruption)
    return message, wheels, steering, names_ok, stamp_ns


def counters(harness) -> tuple[int, int]:
    values = harness.diagnostics(harness.node.diagnostics.publish)
    assert int(values["rejected"]) == sum(
        int(value) for key, value in values.items() if key.startswith("rejected_"))
    return int(values["rejected"]), int(values["internal_errors"])


@pytest.fixture(params=["wheelchair", "scooter"])
def odometry(request, node_under_fuzz):
    harness = node_under_fuzz(OdometryNode, vehicle=request.param)
    if request.param == "wheelchair":
        harness.joints = (WHEELCHAIR_JOINTS, ())
    else:
        harness.joints = (GLIDE_WHEEL_JOINTS, STEERING_JOINTS)
    return harness


def restart_encoders(harness, wheel_names, steering_names) -> EncoderModel:
    """Samples at rest until the node's baseline is the last of them, whatever came before
    (accepted at once, or re-baselined after rebaseline_after_rejections rejections)."""
    names = [*wheel_names, *steering_names]
    for _ in range(PARAMS.rebaseline_after_rejections):
        now_ns = harness.advance(MS)
        message = JointState(name=names, position=[0.0] * len(names))
        message.header.stamp = ns_to_stamp(now_ns)
        harness.node.on_joint_states(message)
    harness.take("odom")
    return EncoderModel(stamp_ns=now_ns, wheels=np.zeros(len(wheel_names)))


@FUZZ
@given(st.data())
def test_joint_states_rejections_are_counted_once_and_answered(odometry, data):
    odometry.begin_example()
    model = restart_encoders(odometry, *odometry.joints)
    before, _ = counters(odometry)
    for _ in range(data.draw(st.integers(1, 8))):
        message, wheels, steering, names_ok, stamp_ns = joint_message(
            data, odometry, model, *odometry.joints)
        is_rejected = model.expect(wheels, steering, names_ok, stamp_ns, odometry.now_ns)

        odometry.node.on_joint_states(message)

        answers = odometry.take("odom")
        assert len(answers) == 1
        assert ns_from_stamp(answers[0].header.stamp) == stamp_ns
        pose, twist = answers[0].pose.pose, answers[0].twist.twist
        assert all(math.isfinite(value) for value in (
            pose.position.x, pose.position.y, pose.orientation.z, pose.orientation.w,
            twist.linear.x, twist.linear.y, twist.angular.z)), answers[0]
        assert all(math.isfinite(value) for value in answers[0].pose.covariance)
        after, errors = counters(odometry)
        assert after - before == int(is_rejected), (message, model)
        assert errors == 0
        before = after
