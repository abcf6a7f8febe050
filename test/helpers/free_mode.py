"""What the Scooter's free-mode tests read off a run, in process or from a graph run's bag.

The figures are computed here from the closed forms of ``epc_ros.core.control.free_mode``'s
docstring, written out again (not by calling the law), so a wrong equation in the core
shows as a disagreement: the ICR of the free body, P = H + (d_r/d_t) (z x F') / tau' with
F' and tau' the inputs after their thresholds, and the twist at M it implies. Every array
is indexed by the plant's step k: the intent and command of the tick at stamp k, the
steering angles and the ground truth the plant published at stamp k (after the step from
k - 1, so the wheels at k + 1 are where the command of tick k took them).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from epc_ros.core.control.free_mode import FreeModeParameters
from epc_ros.core.kinematics.joints import STEERING_JOINTS
from epc_ros.core.kinematics.scooter_geometry import (
    ScooterGeometry,
    icr_from_steering,
    icr_from_twist,
    motion_from_steering,
    rigid_motion_inconsistency,
    steering_angles_from_twist,
)

POSITIONS = ScooterGeometry().steering_wheel_positions()


@dataclasses.dataclass(frozen=True)
class FreeModeRun:
    """A free-mode run on the plant's steps (see the module docstring).

    time_s (N,); intent (N, 3): force_x, force_y (N), torque_z (N*m) the controller read;
    command (N, 2): the commanded (front_wheel_angle_rad, curvature_per_m); steering_rad
    (N, 3): the wheels' angles; truth_twist (N, 3): the true twist at M (base frame);
    yaw_rad, x_m, y_m (N,): the true pose of M; wheel_command (N, 3) or None (not in a
    bag: Float64MultiArray has no stamp): the angles the driver sent the motors at tick k.
    """

    time_s: np.ndarray
    intent: np.ndarray
    command: np.ndarray
    steering_rad: np.ndarray
    truth_twist: np.ndarray
    yaw_rad: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    wheel_command: np.ndarray | None = None


def from_in_process(run) -> FreeModeRun:
    """The arrays of an ``epc_ros.tools.in_process`` run (one tick per plant step)."""
    series = run.series
    assert np.array_equal(run.state_time_ns, run.truth_time_ns)
    return FreeModeRun(run.state_time_ns / 1e9, run.intent, run.steering_command,
                       run.steering_rad, run.truth_twist, series["yaw_rad"], series["x_m"],
                       series["y_m"], run.wheel_command_rad)


def from_bag(bag: Path) -> FreeModeRun:
    """The arrays of a graph run's bag, joined on the stamps all four topics carry."""
    from epc_ros.bag.reader import read_messages
    from epc_ros.core.units import ns_from_header, yaw_of
    from epc_ros.graph import names

    rows: dict[str, dict[int, tuple]] = {"intent": {}, "state": {}, "joints": {}, "truth": {}}
    topics = {names.resolved(names.USER_INTENT): "intent",
              names.resolved(names.ELASTIC_STATE): "state",
              names.resolved(names.JOINT_STATES): "joints",
              names.resolved(names.GROUND_TRUTH): "truth"}
    for record in read_messages(bag, list(topics)):
        message, kind = record.message, topics[record.topic]
        stamp = ns_from_header(message.header)
        if kind == "intent":
            rows[kind][stamp] = (message.force_x, message.force_y, message.torque_z)
        elif kind == "state":
            rows[kind][stamp] = (message.front_wheel_angle, message.curvature_command)
        elif kind == "joints":
            positions = dict(zip(message.name, message.position))
            rows[kind][stamp] = tuple(positions[name] for name in STEERING_JOINTS)
        else:
            pose, twist = message.pose.pose, message.twist.twist
            rows[kind][stamp] = (pose.position.x, pose.position.y, yaw_of(pose.orientation),
                                 twist.linear.x, twist.linear.y, twist.angular.z)
    stamps = sorted(set.intersection(*(set(table) for table in rows.values())))
    assert stamps, "the bag holds no step with intent, state, joints and ground truth"

    def column(kind: str) -> np.ndarray:
        return np.array([rows[kind][key] for key in stamps], dtype=float)

    truth = column("truth")
    return FreeModeRun(np.array(stamps) / 1e9, column("intent"), column("state"),
                       column("joints"), truth[:, 3:6], truth[:, 2], truth[:, 0], truth[:, 1])


def effective_wrench(intent, params: FreeModeParameters) -> tuple[float, float, float]:
    """(F'_x, F'_y, tau'): each input's magnitude reduced by its threshold, not below 0."""
    force_x, force_y, torque = (float(value) for value in intent)
    force = math.hypot(force_x, force_y)
    share = max(force - params.force_threshold_n, 0.0) / force if force > 0.0 else 0.0
    torque_left = max(abs(torque) - params.torque_threshold_nm, 0.0)
    return share * force_x, share * force_y, math.copysign(torque_left, torque)


def expected_icr(intent, params: FreeModeParameters) -> np.ndarray | None:
    """P = H + (d_r/d_t) (z x F') / tau' (m, base frame); None without a torque."""
    force_x, force_y, torque = effective_wrench(intent, params)
    if torque == 0.0:
        return None
    ratio = params.rotational_damping_n_m_s_per_rad / params.translational_damping_n_s_per_m
    handle = np.asarray(params.handle_position_m, dtype=float)
    return handle + ratio * np.array([-force_y, force_x]) / torque


def expected_twist(intent, params: FreeModeParameters) -> np.ndarray:
    """The free body's twist at M: v_M = v_H + omega (h_y, -h_x), omega = tau'/d_r."""
    force_x, force_y, torque = effective_wrench(intent, params)
    omega = torque / params.rotational_damping_n_m_s_per_rad
    hx, hy = params.handle_position_m
    return np.array([force_x / params.translational_damping_n_s_per_m + omega * hy,
                     force_y / params.translational_damping_n_s_per_m - omega * hx, omega])


def axle_error_rad(angles, wanted) -> float:
    """The largest difference between two sets of wheel axles (rad, modulo pi)."""
    difference = np.asarray(angles, dtype=float) - np.asarray(wanted, dtype=float)
    return float(np.max(np.abs((difference + 0.5 * math.pi) % math.pi - 0.5 * math.pi)))


def onset_index(run: FreeModeRun, params: FreeModeParameters) -> int:
    """The first tick whose intent is beyond a threshold (the wheels have a direction)."""
    for index, intent in enumerate(run.intent):
        if any(effective_wrench(intent, params)):
            return index
    raise AssertionError("the intent never passed a threshold")


def wheels_off_target_rad(run: FreeModeRun, params: FreeModeParameters) -> np.ndarray:
    """Per tick k, how far the wheels at k + 1 are from the axles of the intent of tick k
    (rad; nan where the intent is within its thresholds or at the last step)."""
    error = np.full(len(run.time_s), math.nan)
    for index in range(len(run.time_s) - 1):
        twist = expected_twist(run.intent[index], params)
        if not np.any(twist):
            continue
        after = run.steering_rad[index + 1]
        error[index] = axle_error_rad(after, steering_angles_from_twist(twist, POSITIONS,
                                                                        after))
    return error


def reach_index(run: FreeModeRun, params: FreeModeParameters, tolerance_rad: float) -> int:
    """The first tick from which on the wheels stay within ``tolerance_rad`` of the intent's
    axles (they move there at the step after it)."""
    error = wheels_off_target_rad(run, params)
    onset = onset_index(run, params)
    off = np.flatnonzero(~(error[onset:-1] <= tolerance_rad))
    return onset if off.size == 0 else onset + int(off[-1]) + 1


def inconsistency(run: FreeModeRun) -> np.ndarray:
    """Per step, how far the wheels are from admitting one rigid motion (dimensionless)."""
    return np.array([rigid_motion_inconsistency(angles, POSITIONS)
                     for angles in run.steering_rad])


def wheel_icr(angles) -> np.ndarray | None:
    """Where the wheels' axles meet (m, base frame); None when they are parallel."""
    return icr_from_steering(angles, POSITIONS).point_m


def true_icr(run: FreeModeRun, index: int) -> np.ndarray | None:
    """The ICR of the true motion at a step (m, base frame); None for a translation."""
    return icr_from_twist(run.truth_twist[index])


def wheel_curvature_per_m(run: FreeModeRun, index: int) -> float:
    """sigma of the motion the wheels allow at a step (1/m)."""
    return motion_from_steering(run.steering_rad[index], POSITIONS).curvature_per_m


def motor_steps_rad(run: FreeModeRun, start: int) -> tuple[float, float]:
    """From tick ``start`` on: the largest change of a wheel's commanded angle from one
    tick to the next, and the largest distance of a wheel from its command one step later
    (rad): 0 when the motors, limited to their rate, reached every command."""
    assert run.wheel_command is not None
    command = run.wheel_command[start:-1]
    return (float(np.max(np.abs(np.diff(command, axis=0)))),
            float(np.max(np.abs(run.steering_rad[start + 1:] - command))))
