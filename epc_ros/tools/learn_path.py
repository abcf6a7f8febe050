"""`epc-ros learn-path <bag> --out path.yaml`: the trajectory a person drove, as a guiding path.

Reads the base pose from ``--topic`` (nav_msgs/Odometry, geometry_msgs/PoseStamped or
PoseWithCovarianceStamped) or, without it, from the bag's ground truth (``sim/ground_truth``)
or its odometry (``odom``), in stamp order, limited to ``--start``/``--end`` (seconds of bag
time from the bag's first message), and hands it to
:func:`epc_ros.core.geometry.path_learning.learn_path`
(cut where the drive reverses, the longest forward-driven segment kept, standstill dropped,
smoothed, waypoints every ``--spacing`` m, a C4 quintic WaypointPath). When the drive was cut,
one line says which segment was learned, as ``--start``/``--end`` that pick it. ``--spacing``
and ``--smoothing`` given are used as given (the path's length in equal parts) or the drive is
refused with the reason; left out, they grow from their defaults until a smooth path fits,
and the output says so. The YAML written is a path file (`load_path_file`, the controller's
``node.path_file``); it is read back before the command reports success. A damaged bag is read
up to its damage.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from epc_ros.bag.reader import BagReadError
from epc_ros.bag.run_series import POSE_TYPES, find_topic, read_run
from epc_ros.core.files.path_files import load_path_file, path_to_yaml
from epc_ros.core.geometry.path_learning import LearnedPath, PathLearningParameters, learn_path
from epc_ros.core.units import NS_PER_S
from epc_ros.graph import names

__all__ = ["POSE_TYPES", "Trajectory", "read_trajectory", "main"]

TRAJECTORY_TOPICS = (names.GROUND_TRUTH, names.ODOM)
"""Looked for, in this order, when no --topic is given (relative names; any namespace)."""


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A base trajectory read from a bag, in stamp order.

    Attributes:
        topic, msgtype: where it was read from.
        stamp_ns, log_time_ns: header stamps and bag (log) times of the samples (ns).
        x_m, y_m: positions (m, the messages' frame).
        heading_rad: the base's yaw (rad), or None when the poses carry no orientation
            (every quaternion zero).
        bag_start_ns: the bag's first log time (ns): --start/--end count from it.
        damage: what stopped the reading early, if anything.
    """

    topic: str
    msgtype: str
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray | None
    bag_start_ns: int
    damage: list[str]


def _choose_topic(source: Path, topics, topic: str | None) -> str:
    usable = sorted(name for name, info in topics.items() if info.msgtype in POSE_TYPES)
    hint = (f"give --topic, one of: {', '.join(usable)}" if usable
            else "the bag has no " + " or ".join(POSE_TYPES) + " topic")
    if topic is not None:
        name = topic if topic.startswith("/") else "/" + topic
        if name not in topics:
            raise BagReadError(f"{source}: no topic {name} in the bag; {hint}")
        if topics[name].msgtype not in POSE_TYPES:
            raise BagReadError(f"{source}: {name} is {topics[name].msgtype}, not "
                               f"{' or '.join(POSE_TYPES)}; {hint}")
        return name
    for suffix in TRAJECTORY_TOPICS:
        found = find_topic(topics, suffix)
        if found is not None and topics[found].msgtype == "nav_msgs/msg/Odometry":
            return found
    raise BagReadError(f"{source}: no nav_msgs/msg/Odometry on "
                       f"{' or '.join('/' + t for t in TRAJECTORY_TOPICS)}; {hint}")


def read_trajectory(bag: Path, *, topic: str | None = None, start_s: float | None = None,
                    end_s: float | None = None) -> Trajectory:
    """The bag's base trajectory (see :class:`Trajectory`).

    Args:
        bag: a bag, or an `epc-ros sim` run directory.
        topic: the pose topic (None: ground truth, else odometry).
        start_s, end_s: only samples logged in [start_s, end_s) s after the bag's first
            message (None: from the beginning, to the end).

    Raises:
        BagReadError: the bag cannot be read, holds no usable topic, or no sample of it in
            the window.
    """
    source = bag / "bag" if (bag / "bag").is_dir() and (bag / "summary.json").is_file() else bag
    # One pass over the asked-for topic, or the candidates: the choice needs the topic list.
    candidates = (topic if topic.startswith("/") else "/" + topic,) if topic is not None \
        else TRAJECTORY_TOPICS
    recording = read_run(source, pose_topics=candidates, state=False, window_s=(start_s, end_s))
    name = _choose_topic(source, recording.topics, topic)
    msgtype = recording.topics[name].msgtype
    poses = recording.poses.get(name)
    if poses is None or not len(poses.stamps_ns):
        if recording.damage:
            raise BagReadError("; ".join(recording.damage))
        window = ("" if start_s is None and end_s is None else
                  f" between --start {start_s if start_s is not None else 0:g} s and --end "
                  f"{'the end' if end_s is None else f'{end_s:g} s'}")
        raise BagReadError(f"{source}: no {msgtype} message on {name}{window}")
    has_heading = bool(np.all(np.linalg.norm(poses.quaternion, axis=1) > 0.0))
    return Trajectory(name, msgtype, poses.stamps_ns, poses.log_ns, poses.x_m, poses.y_m,
                      poses.yaw_rad if has_heading else None, recording.start_ns,
                      recording.damage)


def _header(bag: Path, trajectory: Trajectory, learned: LearnedPath) -> str:
    path = learned.path
    return (f"# Learned by `epc-ros learn-path` from {bag} ({trajectory.topic}):\n"
            f"# {learned.samples_used} moving samples, waypoints every "
            f"{learned.actual_waypoint_spacing_m:.4g} m, smoothing knots every "
            f"{learned.actual_knot_spacing_m:.4g} m; length {path.length_m:.3f} m, max "
            f"|curvature| {path.max_abs_curvature_per_m:.3f} 1/m; deviation from the drive: "
            f"max {learned.max_deviation_m:.4f} m, rms {learned.rms_deviation_m:.4f} m.\n")


def _bag_time_ns(trajectory: Trajectory, index: int) -> int:
    """The sample's log time, in ns after the bag's first message (as --start/--end count)."""
    return int(trajectory.log_time_ns[index]) - trajectory.bag_start_ns


def segment_line(trajectory: Trajectory, learned: LearnedPath) -> str:
    """One line: which part of a cut drive was learned, and the options that pick it."""
    segment = learned.segment
    forward = sum(s.forward for s in learned.segments)
    first_ns = _bag_time_ns(trajectory, segment.first_index)
    last_ns = _bag_time_ns(trajectory, segment.last_index)
    # Whole milliseconds around the segment: --start at or before its first sample, --end
    # (exclusive) after its last.
    start_ms, end_ms = first_ns // 1_000_000, last_ns // 1_000_000 + 1
    reason = ("reverses or turns on the spot" if forward == len(learned.segments)
              else "is driven backward in parts")
    return (f"the drive {reason} ({len(learned.segments)} segments, {forward} forward): "
            f"learned the longest forward-driven one, {segment.length_m:.3f} m logged from "
            f"{first_ns / NS_PER_S:.3f} s to {last_ns / NS_PER_S:.3f} s "
            f"(--start {start_ms / 1000:.3f} --end {end_ms / 1000:.3f} picks it)")


def _nonnegative(text: str) -> float:
    value = float(text)
    if not (value >= 0.0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds >= 0, got {text}")
    return value


def main(argv: list[str], prog: str = "epc-ros learn-path") -> int:
    defaults = PathLearningParameters()
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="a bag (or an `epc-ros sim` run directory)")
    parser.add_argument("--out", type=Path, required=True, help="path YAML to write")
    parser.add_argument("--topic", help="pose topic: nav_msgs/Odometry, geometry_msgs/"
                        "PoseStamped or PoseWithCovarianceStamped (default: /sim/ground_truth, "
                        "else /odom)")
    parser.add_argument("--start", type=_nonnegative, metavar="S",
                        help="use samples logged from S s after the bag's first message")
    parser.add_argument("--end", type=_nonnegative, metavar="S",
                        help="use samples logged before S s after the bag's first message")
    parser.add_argument("--spacing", type=float, default=None,
                        help=f"waypoint spacing in m, used as given or refused (default "
                             f"{defaults.waypoint_spacing_m:g}, grown if no smooth path fits)")
    parser.add_argument("--smoothing", type=float, default=None,
                        help="smoothing spline knot spacing in m: larger is smoother; used as "
                             f"given or refused (default {defaults.knot_spacing_m:g}, grown if "
                             "no smooth path fits)")
    parser.add_argument("--min-step", type=float, default=defaults.min_step_m,
                        help=f"standstill threshold in m (default {defaults.min_step_m:g})")
    options = parser.parse_args(argv)
    if options.start is not None and options.end is not None and options.end <= options.start:
        print(f"{prog}: --end {options.end:g} s is not after --start {options.start:g} s",
              file=sys.stderr)
        return 1
    asked = options.spacing is not None or options.smoothing is not None
    try:
        parameters = PathLearningParameters(
            waypoint_spacing_m=(defaults.waypoint_spacing_m if options.spacing is None
                                else options.spacing),
            knot_spacing_m=(defaults.knot_spacing_m if options.smoothing is None
                            else options.smoothing),
            min_step_m=options.min_step,
            # Spacings given are the user's: one attempt, no growth behind their back.
            max_attempts=1 if asked else defaults.max_attempts)
        trajectory = read_trajectory(options.bag, topic=options.topic, start_s=options.start,
                                     end_s=options.end)
        for entry in trajectory.damage:
            print(f"{prog}: damaged bag, using what precedes the damage: {entry}",
                  file=sys.stderr)
        learned = learn_path(trajectory.x_m, trajectory.y_m, heading_rad=trajectory.heading_rad,
                             parameters=parameters)
    except (BagReadError, ValueError) as err:
        given = " ".join(f"--{name} {value:g}" for name, value in
                         (("spacing", options.spacing), ("smoothing", options.smoothing))
                         if value is not None)
        advice = (f" ({given} used as given: a larger --smoothing or --spacing, or neither "
                  "to let them grow, may fit)" if asked and "no smooth path" in str(err)
                  else "")
        print(f"{prog}: {err}{advice}", file=sys.stderr)
        return 1
    if len(learned.segments) > 1:
        print(segment_line(trajectory, learned))
    if learned.attempts > 1:
        print(f"spacings grown from the defaults ({defaults.waypoint_spacing_m:g} m, "
              f"{defaults.knot_spacing_m:g} m) in {learned.attempts - 1} steps: the first fit "
              f"was refused ({learned.first_refusal})")
    options.out.parent.mkdir(parents=True, exist_ok=True)
    options.out.write_text(_header(options.bag, trajectory, learned)
                           + path_to_yaml(learned.path))
    reloaded = load_path_file(options.out)
    if not math.isclose(reloaded.length_m, learned.path.length_m, rel_tol=1e-9):
        print(f"{prog}: {options.out} does not read back as the learned path", file=sys.stderr)
        return 1
    print(_header(options.bag, trajectory, learned).replace("# ", "").rstrip())
    print(f"written: {options.out} ({len(learned.path.points_xy)} waypoints)")
    return 0
