"""A run's controller inputs from its bag, per recorded tick, as the core's samples (no rclpy).

The controller node ticks with the newest odometry, user intent and (Scooter) steering it has;
its ElasticState names that tick (header stamp = "now") and the newest input stamp
(``input_stamp``). This module reads those streams and, for each recorded tick, finds the
samples the tick used: per stream the newest sample stamped at or before ``input_stamp`` and
logged no later than the tick's state (in lockstep every stamp equals the tick's; in realtime
the streams' newest stamps differ and ``input_stamp`` is the newest of them). It also reads
the guiding path definitions (``epc/path_definition``), lock and manual switches and the
recorded commands, so ``epc-ros rerun`` can feed ``ElasticPathController.step`` exactly what the
node fed it.

Odometry is kept raw (frame, pose, base-frame velocity) because the Scooter's pose speed needs
the steering angle; :func:`pose_sample` does the conversion the node does
(``epc_ros.ros_io.controller_io.pose_from_odometry``), with the same arithmetic.
"""

from __future__ import annotations

import bisect
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from epc_ros.bag.reader import BagReader, BagReadError, DamageReport
from epc_ros.core.control.controller import IntentSample, PoseSample
from epc_ros.core.units import ns_from_header, ns_from_stamp, yaw_of
from epc_ros.graph import names

__all__ = [
    "ControllerInputs",
    "MissingPathDefinitionError",
    "OdometrySample",
    "JointSample",
    "RecordedTick",
    "TickSamples",
    "pose_sample",
    "read_controller_inputs",
    "samples_for_ticks",
    "topic_names",
    "without_unread_tail",
]


class MissingPathDefinitionError(BagReadError):
    """The bag holds no guiding path definition (epc/path_definition)."""


@dataclass(frozen=True, slots=True)
class OdometrySample:
    """nav_msgs/Odometry as the controller reads it (pose in frame_id, twist in base)."""

    stamp_ns: int
    log_time_ns: int
    frame_id: str
    x_m: float
    y_m: float
    yaw_rad: float
    velocity_x_mps: float
    velocity_y_mps: float


@dataclass(frozen=True, slots=True)
class JointSample:
    """sensor_msgs/JointState: {name: position}."""

    stamp_ns: int
    log_time_ns: int
    positions: dict[str, float]


@dataclass(frozen=True, slots=True)
class RecordedTick:
    """One recorded ElasticState: its tick stamp, input stamp, log time and the message."""

    stamp_ns: int
    input_stamp_ns: int
    log_time_ns: int
    state: Any


@dataclass(slots=True)
class ControllerInputs:
    """Everything a re-run needs, in log-time order."""

    bag: Path
    path_definitions: list[tuple[int, str]] = field(default_factory=list)
    odometry: list[OdometrySample] = field(default_factory=list)
    intents: list[tuple[int, IntentSample]] = field(default_factory=list)  # (log ns, sample)
    joints: list[JointSample] = field(default_factory=list)
    locks: list[tuple[int, bool]] = field(default_factory=list)
    manuals: list[tuple[int, bool]] = field(default_factory=list)
    ticks: list[RecordedTick] = field(default_factory=list)
    commands: dict[int, Any] = field(default_factory=dict)  # tick stamp -> recorded command
    command_topic: str = ""
    command_type: str = ""
    topics: dict[str, str] = field(default_factory=dict)  # every recorded topic -> type
    damage: list[DamageReport] = field(default_factory=list)

    @property
    def is_scooter(self) -> bool:
        """Whether the run drove a Scooter (it recorded steering commands)."""
        return self.command_type == "epc_ros_msgs/msg/SteeringCommand"


@dataclass(frozen=True, slots=True)
class TickSamples:
    """The inputs one recorded tick used (indices into ControllerInputs' lists, or None)."""

    tick: RecordedTick
    odometry: int | None
    intent: int | None
    joints: int | None


def topic_names(namespace: str = "/") -> dict[str, str]:
    """The absolute topic names of the controller's streams under ``namespace``."""
    streams = (names.ODOM, names.USER_INTENT, names.JOINT_STATES, names.ELASTIC_STATE,
               names.PATH_DEFINITION, names.LOCK, names.MANUAL, names.CMD_VEL,
               names.STEERING_COMMAND)
    return {name: names.resolved(name, namespace) for name in streams}


def read_controller_inputs(bag: os.PathLike | str, *, namespace: str = "/",
                           require_path: bool = True) -> ControllerInputs:
    """Read the controller's inputs, ticks and commands from a bag.

    Args:
        bag: bag directory, .mcap or .db3 file (a damaged MCAP is read up to its damage,
            which is listed in ``damage``).
        namespace: the controller's namespace (topic names are absolute in bags).
        require_path: raise when the bag holds no path definition.

    Raises:
        BagReadError: the bag cannot be read.
        MissingPathDefinitionError: no ``epc/path_definition`` message (with require_path).
    """
    resolved_topics = topic_names(namespace)
    inputs = ControllerInputs(Path(bag))
    with BagReader(bag) as reader:
        inputs.damage = list(reader.damage)
        inputs.topics = {name: info.msgtype for name, info in reader.topics.items()}
        present = [candidate for candidate in (resolved_topics[names.CMD_VEL],
                                               resolved_topics[names.STEERING_COMMAND])
                   if candidate in inputs.topics]
        # A topic recorded empty only had a publisher in the domain for a moment (a departing
        # participant of another graph, still known to discovery): the commands are on the
        # one that holds messages.
        holding = [name for name in present if reader.topics[name].message_count > 0]
        if present:
            inputs.command_topic = (holding or present)[-1]
            inputs.command_type = inputs.topics[inputs.command_topic]
        wanted = [n for n in resolved_topics.values() if n in inputs.topics]
        for record in reader.messages(wanted):
            message, log_ns, topic = record.message, record.log_time_ns, record.topic
            if topic == resolved_topics[names.ODOM]:
                pose, twist = message.pose.pose, message.twist.twist
                inputs.odometry.append(OdometrySample(
                    ns_from_header(message.header), log_ns, message.header.frame_id,
                    pose.position.x, pose.position.y, yaw_of(pose.orientation),
                    twist.linear.x, twist.linear.y))
            elif topic == resolved_topics[names.USER_INTENT]:
                inputs.intents.append((log_ns, IntentSample(
                    stamp_ns=ns_from_header(message.header), speed_demand=message.speed_demand,
                    force_x=message.force_x, force_y=message.force_y,
                    torque_z=message.torque_z, enabled=bool(message.enabled))))
            elif topic == resolved_topics[names.JOINT_STATES]:
                inputs.joints.append(JointSample(
                    ns_from_header(message.header), log_ns,
                    dict(zip(message.name, (float(p) for p in message.position)))))
            elif topic == resolved_topics[names.ELASTIC_STATE]:
                inputs.ticks.append(RecordedTick(
                    ns_from_header(message.header), ns_from_stamp(message.input_stamp), log_ns,
                    message))
            elif topic == resolved_topics[names.PATH_DEFINITION]:
                inputs.path_definitions.append((log_ns, message.data))
            elif topic == resolved_topics[names.LOCK]:
                inputs.locks.append((log_ns, bool(message.data)))
            elif topic == resolved_topics[names.MANUAL]:
                inputs.manuals.append((log_ns, bool(message.data)))
            elif topic == inputs.command_topic:
                header = getattr(message, "header", None)
                key = ns_from_header(header) if header is not None else len(inputs.commands)
                inputs.commands[key] = message
    if require_path and not inputs.path_definitions:
        raise MissingPathDefinitionError(
            f"{bag}: no guiding path definition in the bag (topic "
            f"{resolved_topics[names.PATH_DEFINITION]} is missing or empty; it is recorded when "
            f"the controller's latched {names.PATH_DEFINITION} is recorded); give the path with "
            "--path-file")
    return inputs


def _newest_at_or_before(stamps: Sequence[int], logs: Sequence[int], stamp_ns: int,
                         log_ns: float) -> int | None:
    """Index of the newest sample with stamp <= stamp_ns and log time <= log_ns."""
    index = bisect.bisect_right(stamps, stamp_ns) - 1
    while index >= 0 and logs[index] > log_ns:
        index -= 1
    return index if index >= 0 else None


def samples_for_ticks(inputs: ControllerInputs) -> list[TickSamples]:
    """For each recorded tick, the odometry, intent and joint samples it used.

    The rule (see the module docstring): per stream, the newest sample whose stamp is at or
    before the tick's ``input_stamp`` and that was logged no later than the tick's state (a
    tick before any input names 0, and finds none).
    """
    streams = []
    for stamps, logs in (
            ([o.stamp_ns for o in inputs.odometry], [o.log_time_ns for o in inputs.odometry]),
            ([i.stamp_ns for _, i in inputs.intents], [log for log, _ in inputs.intents]),
            ([j.stamp_ns for j in inputs.joints], [j.log_time_ns for j in inputs.joints])):
        # Stamps are non-decreasing per stream in every run; sort defensively anyway.
        order = sorted(range(len(stamps)), key=lambda k: (stamps[k], logs[k]))
        streams.append(([stamps[k] for k in order], [logs[k] for k in order], order))
    result = []
    for tick in inputs.ticks:
        chosen: list[int | None] = []
        for stamps, logs, order in streams:
            # Lockstep (input stamp = tick stamp): the stamp alone names the sample. Realtime:
            # a sample stamped before input_stamp may have arrived only after the tick.
            log_bound = (math.inf if tick.input_stamp_ns == tick.stamp_ns
                         else max(tick.log_time_ns, tick.stamp_ns))
            found = _newest_at_or_before(stamps, logs, tick.input_stamp_ns, log_bound)
            chosen.append(None if found is None else order[found])
        result.append(TickSamples(tick, *chosen))
    return result


def without_unread_tail(inputs: ControllerInputs,
                        pairs: list[TickSamples]) -> list[TickSamples]:
    """A damaged bag's ticks without the last ones whose inputs were lost with the damage.

    The recorder logs in arrival order, not causal order: the part of a truncated bag that is
    readable can hold a lockstep tick's state and command but not its intent or odometry
    (logged later, in the lost chunk), and that tick re-run on the previous sample would not be
    the tick recorded. A lockstep tick (input stamp = tick stamp) is complete when every
    recorded stream's sample it used carries its input stamp; realtime ticks are kept.
    """
    stamps = ([o.stamp_ns for o in inputs.odometry], [i.stamp_ns for _, i in inputs.intents],
              [j.stamp_ns for j in inputs.joints])

    def complete(pair: TickSamples) -> bool:
        tick = pair.tick
        if tick.input_stamp_ns != tick.stamp_ns:
            return True
        for index, stream in zip((pair.odometry, pair.intent, pair.joints), stamps):
            if stream and (index is None or stream[index] != tick.input_stamp_ns):
                return False
        return True

    end = len(pairs)
    while end and not complete(pairs[end - 1]):
        end -= 1
    return pairs[:end]


def pose_sample(odometry: OdometrySample, *, front_wheel_angle_rad: float | None = None
                ) -> PoseSample:
    """The core's PoseSample, as the node makes it (wheelchair: twist.linear.x; Scooter: the
    speed of M along the front wheel's rolling direction)."""
    if front_wheel_angle_rad is None:
        speed = odometry.velocity_x_mps
    else:
        speed = (odometry.velocity_x_mps * math.cos(front_wheel_angle_rad)
                 + odometry.velocity_y_mps * math.sin(front_wheel_angle_rad))
    return PoseSample(stamp_ns=odometry.stamp_ns, x_m=odometry.x_m, y_m=odometry.y_m,
                      yaw_rad=odometry.yaw_rad, speed_mps=float(speed))
