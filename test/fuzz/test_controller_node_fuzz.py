"""Fuzz of the controller node's callbacks, each followed by a control tick, in-process.

odom (wrong frame, NaN/inf, 1e300, zero or unnormalised quaternions, any stamp), user_intent
(NaN/inf, absurd magnitudes), joint_states (Scooter: missing, renamed, non-finite steering),
epc/path_request (malformed YAML, huge strings, absurd paths), epc/lock and epc/manual: no
exception escapes; ``rejected_messages`` rises by exactly one for each message refused by
its content and not for the others; a refused odometry or intent makes the tick a FAULT; the
command after every tick is finite and within the vehicle's limits.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from epc_ros_msgs.msg import UserIntent  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool, String  # noqa: E402

from epc_ros.core.control.controller import (  # noqa: E402
    MAX_BRAKE_PERIOD_S,
    ControllerParameters,
    Mode,
)
from epc_ros.core.control.scooter_control import ScooterControlParameters  # noqa: E402
from epc_ros.core.control.wheelchair_control import WheelchairControlParameters  # noqa: E402
from epc_ros.core.files.path_files import load_path_yaml  # noqa: E402
from epc_ros.core.kinematics.joints import STEERING_JOINTS  # noqa: E402
from epc_ros.nodes.controller import ControllerNode  # noqa: E402
from epc_ros.ros_io.conversions import ns_to_stamp, quaternion_from_yaw  # noqa: E402

FUZZ = settings.get_profile("epc_ros_fuzz")
MS = 1_000_000
S = 1_000_000_000
TOLERANCE = 1e-9
LINE = "kind: line\nstart_xy: [0.0, 0.0]\nheading_rad: 0.0\nlength_m: 20.0\n"

absurd = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e154, 1e8])
near = st.floats(-3.0, 3.0)
values = st.one_of(near, near, near, near, absurd, st.floats())
corrupt = st.one_of(absurd, absurd, st.floats())
quaternions = st.one_of(
    st.floats(-math.pi, math.pi).map(quaternion_from_yaw),
    st.floats(-math.pi, math.pi).map(quaternion_from_yaw),
    st.tuples(values, values, values, values),
    st.just((0.0, 0.0, 0.0, 0.0)), st.just((0.0, 0.0, 0.0, 2.0)))
frames = st.one_of(st.just("odom"), st.just("odom"), st.just("odom"), st.just("map"),
                   st.just(""), st.text(max_size=20))
stamp_offsets = st.one_of(st.just(0), st.just(0), st.integers(-S, S),
                          st.sampled_from([-(2**31) * S, (2**31 - 1) * S]))
path_requests = st.one_of(
    st.just(LINE), st.just("kind: circle\nradius_m: 3.0\n"),
    st.text(max_size=60), st.just("kind: sine\namplitude_m: 1.0\nwavelength_m: 1.0e-9\n"
                                  "length_x_m: 1.0e+5\n"),
    st.just("kind: line\nlength_m: 1.0e+300\n"), st.just("kind: line\nlength_m: .nan\n"),
    st.just("kind: waypoints\npoints: [[0.0, 0.0], [0.0, 0.0]]\n"), st.just("[1, 2"),
    st.just("\x00"), st.integers(300_000, 2_000_000).map(lambda size: "#" * size))


def expected_odometry_refusal(fields) -> bool:
    """The contract: path frame, finite, within 1e7 m, unit quaternion."""
    frame, x, y, quaternion, speed, lateral = fields[1:]
    numbers = (x, y, *quaternion, speed, lateral)
    if frame != "odom" or not all(math.isfinite(value) for value in numbers):
        return True
    if max(abs(x), abs(y)) > 1e7:
        return True
    return abs(math.sqrt(sum(value * value for value in quaternion)) - 1.0) > 0.01


@st.composite
def events(draw, is_scooter: bool):
    kind = draw(st.sampled_from(
        ["odom"] * 4 + ["intent"] * 4 + ["path", "lock", "manual"]
        + (["joints"] * 3 if is_scooter else [])))
    # Odometry and intent: plausible (near the path, a unit quaternion, a joystick's range),
    # then, half the time, one field corrupted.
    if kind == "odom":
        fields = [kind, "odom", draw(st.floats(-1.0, 50.0)), draw(st.floats(-2.0, 2.0)),
                  quaternion_from_yaw(draw(st.floats(-math.pi, math.pi))),
                  draw(st.floats(-1.0, 1.0)), draw(st.floats(-0.2, 0.2))]
        if draw(st.booleans()):
            index = draw(st.integers(1, 6))
            fields[index] = draw({1: frames, 4: quaternions}.get(index, corrupt))
        return tuple(fields)
    if kind == "intent":
        fields = [kind, draw(st.sampled_from([0.0, 0.0, 0.5, 1.0, -1.0])),
                  draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0)),
                  draw(st.floats(-1.0, 1.0)), draw(st.booleans())]
        if draw(st.booleans()):
            fields[draw(st.integers(1, 4))] = draw(corrupt)
        return tuple(fields)
    if kind == "path":
        return (kind, draw(path_requests))
    if kind == "joints":
        names = draw(st.one_of(st.just(list(STEERING_JOINTS)),
                               st.lists(st.sampled_from([*STEERING_JOINTS, "x"]), max_size=4)))
        angles = draw(st.lists(st.one_of(st.floats(-0.5, 0.5), values),
                               min_size=len(names), max_size=len(names)))
        return (kind, names, angles)
    return (kind, draw(st.booleans()))


def message_of(fields, now_ns: int, offset: int):
    kind = fields[0]
    stamp = ns_to_stamp(min(max(now_ns + offset, -(2**31) * S), (2**31 - 1) * S))
    if kind == "odom":
        _, frame, x, y, quaternion, speed, lateral = fields
        message = Odometry()
        message.header.stamp, message.header.frame_id = stamp, frame
        message.pose.pose.position.x, message.pose.pose.position.y = x, y
        orientation = message.pose.pose.orientation
        orientation.x, orientation.y, orientation.z, orientation.w = quaternion
        message.twist.twist.linear.x, message.twist.twist.linear.y = speed, lateral
        return message
    if kind == "intent":
        _, demand, force_x, force_y, torque, enabled = fields
        message = UserIntent(speed_demand=demand, force_x=force_x, force_y=force_y,
                             torque_z=torque, enabled=enabled)
        message.header.stamp, message.header.frame_id = stamp, "base_link"
        return message
    if kind == "path":
        return String(data=fields[1])
    if kind == "joints":
        message = JointState(name=fields[1], position=fields[2])
        message.header.stamp = stamp
        return message
    return Bool(data=fields[1])


def is_refused(fields) -> bool:
    kind = fields[0]
    if kind == "odom":
        return expected_odometry_refusal(fields)
    if kind == "intent":
        return not all(math.isfinite(value) for value in fields[1:5])
    if kind == "path":
        try:
            load_path_yaml(fields[1])
        except ValueError:
            return True
        return False
    if kind == "joints":
        positions = dict(zip(fields[1], fields[2]))
        return not all(name in positions for name in STEERING_JOINTS) or not all(
            math.isfinite(positions[name]) for name in STEERING_JOINTS)
    return False


@pytest.fixture(params=["wheelchair", "scooter"])
def controller(request, node_under_fuzz, tmp_path):
    path_file = tmp_path / "line.yaml"
    path_file.write_text(LINE)
    harness = node_under_fuzz(ControllerNode, **{
        "vehicle": request.param, "node.path_file": str(path_file),
        "elastic_translation.threshold": 0.15, "elastic_translation.max_input": 1.0})
    harness.is_scooter = request.param == "scooter"
    harness.callbacks = {"odom": harness.node.on_odometry, "intent": harness.node.on_intent,
                         "path": harness.node.on_path_request, "lock": harness.node.on_lock,
                         "manual": harness.node.on_manual,
                         "joints": getattr(harness.node, "on_joint_states", None)}
    return harness


def drive(harness, *, forward: float, lateral: float) -> float:
    """Neutral, then a push, 20 ticks of 10 ms on the line from x = 1 m: the last speed."""
    twist = None
    for tick in range(20):
        now_ns = harness.advance(10 * MS)
        demand = 0.0 if tick < 3 else forward
        harness.node.on_odometry(message_of(
            ("odom", "odom", 1.0 + 0.01 * tick, 0.0, (0.0, 0.0, 0.0, 1.0), 0.0, 0.0), now_ns, 0))
        harness.node.on_intent(message_of(
            ("intent", demand, demand, 0.0 if tick < 3 else lateral, 0.0, True), now_ns, 0))
        if harness.is_scooter:
            harness.node.on_joint_states(message_of(
                ("joints", list(STEERING_JOINTS), [0.0, 0.0, 0.0]), now_ns, 0))
        harness.node.on_control_tick()
        twist = harness.take("cmd_vel")
    return twist[-1].twist.linear.x if twist else 0.0


def rejected(harness) -> int:
    return int(harness.diagnostics(harness.node.diagnostics.publish)["rejected_messages"])


@settings(FUZZ, max_examples=max(1, FUZZ.max_examples // 2))  # ~20 ticks an example
@given(st.data())
def test_callbacks_count_refusals_and_the_command_stays_safe(controller, data):
    params = ControllerParameters()
    wheelchair, scooter = WheelchairControlParameters(), ScooterControlParameters()
    now_ns = controller.begin_example()
    # What one example leaves behind is undone: unlocked, automatic, the line again (which
    # disarms), and the 1000 s gap makes every input stale: a FAULT tick, braking from the
    # speed last commanded (read here: the ramp goes on across examples, as it would).
    controller.node.on_lock(Bool(data=False))
    controller.node.on_manual(Bool(data=False))
    if controller.node.core.path != load_path_yaml(LINE):
        controller.node.on_path_request(String(data=LINE))
    controller.node.on_control_tick()
    twists = controller.take("cmd_vel")
    speed_mps = twists[-1].twist.linear.x if twists else 0.0
    if data.draw(st.booleans()):  # start from driving along the path, not from a stop
        speed_mps = drive(controller, forward=data.draw(st.sampled_from([0.5, 1.0])),
                          lateral=data.draw(st.floats(-1.0, 1.0)))
    controller.take("")
    before = rejected(controller)
    refused_kinds = {"odom": False, "intent": False}
    for _ in range(data.draw(st.integers(1, 10))):
        fields = data.draw(events(controller.is_scooter))
        advance_ns = data.draw(st.sampled_from([10 * MS] * 4 + [0, S]))
        now_ns = controller.advance(advance_ns)
        message = message_of(fields, now_ns, data.draw(stamp_offsets))
        is_bad = is_refused(fields)
        if fields[0] in refused_kinds:
            refused_kinds[fields[0]] = is_bad

        controller.callbacks[fields[0]](message)
        controller.node.on_control_tick()

        states = controller.take("epc/state")
        assert len(states) == 1
        state = states[0]
        assert all(math.isfinite(value) for value in (
            state.s, state.y, state.heading_error, state.curvature, state.speed,
            state.alpha_translation, state.normal_input, state.turn_rate,
            state.front_wheel_angle, state.curvature_command)), state
        if any(refused_kinds.values()):
            assert state.mode == Mode.FAULT, (fields, state)
        if controller.is_scooter:
            commands = controller.take("steering_command")
            assert len(commands) == 1
            command = commands[0]
            assert math.isfinite(command.front_wheel_angle) and math.isfinite(
                command.curvature), command
            if state.mode in (Mode.GUIDED, Mode.ELASTIC):
                assert abs(command.front_wheel_angle) <= (
                    scooter.max_front_wheel_angle_rad + TOLERANCE)
                assert abs(command.curvature) <= scooter.max_curvature_per_m + TOLERANCE
        else:
            commands = controller.take("cmd_vel")
            assert len(commands) == 1
            twist = commands[0].twist
            assert math.isfinite(twist.linear.x) and math.isfinite(twist.angular.z), twist
            assert -params.max_reverse_speed_mps - TOLERANCE <= twist.linear.x
            assert twist.linear.x <= params.max_speed_mps + TOLERANCE
            assert abs(twist.angular.z) <= max(wheelchair.max_turn_rate_rad_s,
                                               params.manual_max_turn_rate_rad_s) + TOLERANCE
            # Speed changes at most a_max per tick; a safe stop brakes by the time elapsed
            # since the last tick, capped at MAX_BRAKE_PERIOD_S.
            step_limit = max(params.max_acceleration_mps2, params.max_deceleration_mps2)
            step_s = max(1.0 / params.control_rate_hz, min(advance_ns / S, MAX_BRAKE_PERIOD_S))
            assert abs(twist.linear.x - speed_mps) <= (
                step_limit * step_s + TOLERANCE), (speed_mps, twist)
            speed_mps = twist.linear.x
        after = rejected(controller)
        assert after - before == int(is_bad), (fields, after - before)
        event(f"{fields[0]} {'refused' if is_bad else 'accepted'}")
        event(f"mode {Mode(state.mode).name}")
        before = after
    controller.take("")
