"""A run's recorded series: the one reader of a run's bag for every tool that analyses it.

:func:`read_run` reads, in one pass through :class:`~epc_ros.bag.reader.BagReader` (damage
tolerant: a damaged bag gives its good part and says what was lost), the controller's
ElasticState ticks, the pose topics asked for (ground truth, odometry, or any Odometry,
PoseStamped or PoseWithCovarianceStamped topic), the F/T sensor's samples and the recorded
path definition, sorted by header stamp (samples of one stamp keep their log order). A tool
that needs another topic (the fault campaign's diagnostics, the report's obstacles) passes a
handler for it and is called from the same pass. :func:`state_series` gives the arrays that
``run_report.summarize_series`` and ``plot_run`` take (the in-process runner builds the same).
``epc-ros rerun`` reads the controller's inputs instead (``bag.controller_inputs``): it
re-runs ticks from what the controller received, not series.

Units: stamps in integer ns (sim or ROS time of the headers), lengths in m, angles in rad,
forces in N; times in the series dict in s.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from epc_ros.bag.reader import BagMessage, BagReader, BagReadError, TopicInfo
from epc_ros.core.units import NS_PER_S, ns_from_header, yaw_from_quaternion
from epc_ros.graph import names

__all__ = ["POSE_TYPES", "STATE_FIELDS", "PoseSeries", "RunRecording", "find_topic",
           "read_run", "state_series"]

POSE_TYPES = ("nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped",
              "geometry_msgs/msg/PoseWithCovarianceStamped")
STATE_FIELDS = {
    "s_m": "s", "lateral_m": "y", "heading_error_rad": "heading_error",
    "alpha_translation": "alpha_translation", "alpha_rotation": "alpha_rotation",
    "normal_input": "normal_input", "speed_mps": "speed", "mode": "mode",
    "limits": "limits_engaged", "orientation_error_rad": "orientation_error",
    "torque_input": "torque_input", "turn_rate_rad_s": "turn_rate",
    "front_wheel_angle_rad": "front_wheel_angle",
}
"""Series key -> ElasticState field (units in the key; mode and limits as numbers)."""

Handler = Callable[[BagMessage], None]


def find_topic(topics: Iterable[str], relative_name: str) -> str | None:
    """The recorded topic named ``relative_name``: absolute, or the shortest under a
    namespace (``/chair1/epc/state`` for ``epc/state``)."""
    found = [name for name in topics
             if name == "/" + relative_name or name.endswith("/" + relative_name)]
    return min(found, key=len) if found else None


@dataclasses.dataclass(frozen=True)
class PoseSeries:
    """One pose topic's samples in stamp order.

    stamps_ns, log_ns: header stamps and bag log times (ns). x_m, y_m: position in the
    message's frame; yaw_rad: heading (nan where a quaternion is all zeros, as a source
    that sets no orientation sends); quaternion: (x, y, z, w) rows; speed_mps: the planar
    speed of an Odometry's twist (nan for the other types).
    """

    topic: str
    msgtype: str
    stamps_ns: np.ndarray
    log_ns: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray
    quaternion: np.ndarray
    speed_mps: np.ndarray


@dataclasses.dataclass(frozen=True)
class RunRecording:
    """What :func:`read_run` read from one bag.

    state: series key (STATE_FIELDS) -> values per tick, in stamp order; state_stamps_ns
    their header stamps; fault_reasons the ticks' reason text. poses: topic -> PoseSeries
    for each pose topic found. wrench_stamps_ns, wrench_n: the F/T samples (stamp order,
    rows f_x, f_y, torque_z in the sensor frame). path_definition: the first recorded path
    spec (YAML text), if any. damage: what the reader could not read.
    """

    bag: Path
    topics: dict[str, TopicInfo]
    start_ns: int
    state_stamps_ns: np.ndarray
    state: dict[str, np.ndarray]
    fault_reasons: list[str]
    poses: dict[str, PoseSeries]
    wrench_stamps_ns: np.ndarray
    wrench_n: np.ndarray
    path_definition: str | None
    damage: list[str]

    def pose(self, relative_name: str) -> PoseSeries | None:
        """The pose series of the topic named ``relative_name`` (see :func:`find_topic`)."""
        topic = find_topic(self.poses, relative_name)
        return self.poses.get(topic) if topic else None


def _pose_row(record: BagMessage, msgtype: str) -> tuple:
    message = record.message
    pose = message.pose if msgtype == "geometry_msgs/msg/PoseStamped" else message.pose.pose
    q = pose.orientation
    speed = float("nan")
    if msgtype == "nav_msgs/msg/Odometry":
        linear = message.twist.twist.linear
        speed = float(np.hypot(linear.x, linear.y))
    quaternion = (float(q.x), float(q.y), float(q.z), float(q.w))
    yaw = yaw_from_quaternion(*quaternion) if any(quaternion) else float("nan")
    return (ns_from_header(message.header), record.log_time_ns, float(pose.position.x),
            float(pose.position.y), yaw, *quaternion, speed)


def _pose_series(topic: str, msgtype: str, rows: list[tuple]) -> PoseSeries:
    times = np.array([row[:2] for row in rows], dtype=np.int64).reshape(-1, 2)
    values = np.array([row[2:] for row in rows], dtype=float).reshape(-1, 8)
    order = np.argsort(times[:, 0], kind="stable")
    times, values = times[order], values[order]
    return PoseSeries(topic, msgtype, times[:, 0], times[:, 1], values[:, 0], values[:, 1],
                      values[:, 2], values[:, 3:7], values[:, 7])


def read_run(bag: os.PathLike | str, *, pose_topics: Iterable[str] = (names.GROUND_TRUTH,),
             state: bool = True, wrench: bool = False, path_definition: bool = False,
             window_s: tuple[float | None, float | None] = (None, None),
             handlers: Mapping[str, Handler] | None = None) -> RunRecording:
    """Read a run's bag in one pass (see the module docstring).

    Args:
        bag: the bag directory or file.
        pose_topics: pose topics to read, by relative name (``sim/ground_truth``, ``odom``)
            or absolute; those not recorded, or of another type, are left out.
        state, wrench, path_definition: whether to read /epc/state, the F/T sensor and
            the path definition (each under any namespace).
        window_s: only messages logged in [start, end) s after the bag's first message
            (None: from the beginning, to the end).
        handlers: topic (relative or absolute, as ``pose_topics``) -> called with each of its
            messages, in log order.

    Raises:
        BagReadError: the bag cannot be opened (a message that does not deserialize is
            damage: the rest is kept).
    """
    handlers = dict(handlers or {})
    with BagReader(bag) as reader:
        topics = reader.topics
        wanted: dict[str, str] = {}  # absolute topic -> what it is read as
        if state and (found := find_topic(topics, names.ELASTIC_STATE)):
            wanted[found] = "state"
        for relative in pose_topics:
            found = relative if relative in topics else find_topic(topics, relative.lstrip("/"))
            if found and topics[found].msgtype in POSE_TYPES:
                wanted[found] = "pose"
        if wrench and (found := find_topic(topics, names.FT_WRENCH)):
            wanted[found] = "wrench"
        if path_definition and (found := find_topic(topics, names.PATH_DEFINITION)):
            wanted[found] = "path"
        called: dict[str, Handler] = {}
        for relative, handler in handlers.items():
            found = relative if relative in topics else find_topic(topics, relative.lstrip("/"))
            if found:
                called[found] = handler
                wanted.setdefault(found, "handler")
        start_ns = reader.start_ns if reader.message_count else 0
        begin_s, end_s = window_s
        state_rows: list[tuple] = []
        reasons: list[tuple[int, str]] = []
        pose_rows: dict[str, list[tuple]] = {t: [] for t, kind in wanted.items() if kind == "pose"}
        wrench_rows: list[tuple] = []
        definition: str | None = None
        damage: list[str] = []
        try:
            for record in reader.messages(
                    list(wanted),
                    start_ns=None if begin_s is None else start_ns + round(begin_s * NS_PER_S),
                    stop_ns=None if end_s is None else start_ns + round(end_s * NS_PER_S)):
                kind, message = wanted[record.topic], record.message
                if record.topic in called:
                    called[record.topic](record)
                if kind == "state":
                    stamp = ns_from_header(message.header)
                    state_rows.append((stamp, *(float(getattr(message, field))
                                                for field in STATE_FIELDS.values())))
                    reasons.append((stamp, str(message.fault_reason)))
                elif kind == "pose":
                    pose_rows[record.topic].append(
                        _pose_row(record, topics[record.topic].msgtype))
                elif kind == "wrench":
                    force, torque = message.wrench.force, message.wrench.torque
                    wrench_rows.append((ns_from_header(message.header), float(force.x),
                                        float(force.y), float(torque.z)))
                elif kind == "path" and definition is None:
                    definition = message.data
        except BagReadError as err:  # a message that does not deserialize: keep the rest
            damage.append(str(err))
        damage = [str(d) for d in reader.damage] + damage
    state_array = np.array(state_rows, dtype=float).reshape(-1, 1 + len(STATE_FIELDS))
    state_ns = np.array([row[0] for row in state_rows], dtype=np.int64)
    order = np.argsort(state_ns, kind="stable")
    wrench_ns = np.array([row[0] for row in wrench_rows], dtype=np.int64)
    wrench_order = np.argsort(wrench_ns, kind="stable")
    return RunRecording(
        bag=Path(bag), topics=dict(topics), start_ns=start_ns,
        state_stamps_ns=state_ns[order],
        state={key: state_array[order, 1 + index] for index, key in enumerate(STATE_FIELDS)},
        fault_reasons=[reasons[index][1] for index in order],
        poses={topic: _pose_series(topic, topics[topic].msgtype, rows)
               for topic, rows in pose_rows.items()},
        wrench_stamps_ns=wrench_ns[wrench_order],
        wrench_n=np.array([row[1:] for row in wrench_rows], dtype=float).reshape(-1, 3)[
            wrench_order],
        path_definition=definition, damage=damage)


def state_series(recording: RunRecording, trajectory: PoseSeries | None, *,
                 from_first_stamp: bool = False) -> dict[str, Any]:
    """The arrays ``run_report.summarize_series`` and ``plot_run`` read: the state's series
    with ``state_time_s``, and the trajectory's ``truth_time_s``, ``x_m``, ``y_m``,
    ``yaw_rad`` (empty without one).

    Args:
        from_first_stamp: times from each series' first stamp (a robot's bag, stamped in
            ROS time); else the stamps themselves (sim time starts at 0 with the plant).
    """
    def seconds(stamps_ns: np.ndarray) -> np.ndarray:
        origin = stamps_ns[0] if from_first_stamp and len(stamps_ns) else 0
        return (stamps_ns - origin) / NS_PER_S

    empty = np.zeros(0)
    series: dict[str, Any] = {"state_time_s": seconds(recording.state_stamps_ns),
                              **recording.state}
    if trajectory is None:
        series.update(truth_time_s=empty, x_m=empty, y_m=empty, yaw_rad=empty)
    else:
        series.update(truth_time_s=seconds(trajectory.stamps_ns), x_m=trajectory.x_m,
                      y_m=trajectory.y_m, yaw_rad=trajectory.yaw_rad)
    return series

