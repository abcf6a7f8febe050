"""`epc-ros learn-path <bag> --out path.yaml`: the trajectory a person drove, as a guiding path.

Reads the base pose from the bag's ground truth (``sim/ground_truth``) or, without one, its
odometry (``odom``), in stamp order, and hands it to
:func:`epc_ros.core.geometry.path_learning.learn_path`
(standstill dropped, smoothed, waypoints every ``--spacing`` m, a C4 quintic WaypointPath).
The YAML written is a path file (`load_path_file`, the controller's ``node.path_file``); it is
read back before the command reports success. A damaged bag is read up to its damage.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from epc_ros.bag.reader import BagReader, BagReadError
from epc_ros.core.files.path_files import load_path_file, path_to_yaml
from epc_ros.core.geometry.path_learning import LearnedPath, PathLearningParameters, learn_path
from epc_ros.graph import names

__all__ = ["read_trajectory", "main"]

TRAJECTORY_TOPICS = (names.GROUND_TRUTH, names.ODOM)


def _topic(topics, suffix: str) -> str | None:
    names = [name for name in topics if name == "/" + suffix or name.endswith("/" + suffix)]
    return min(names, key=len) if names else None


def read_trajectory(bag: Path) -> tuple[str, np.ndarray, list[str]]:
    """``(topic, rows of (stamp_ns, x_m, y_m), damage)`` of the bag's trajectory.

    Raises:
        BagReadError: the bag cannot be read or holds no Odometry on either topic.
    """
    source = bag / "bag" if (bag / "bag").is_dir() and (bag / "summary.json").is_file() else bag
    with BagReader(source) as reader:
        topics = reader.topics
        for suffix in TRAJECTORY_TOPICS:
            topic = _topic(topics, suffix)
            if topic is None or topics[topic].msgtype != "nav_msgs/msg/Odometry":
                continue
            rows = []
            try:
                for record in reader.messages([topic]):
                    stamp = record.message.header.stamp
                    position = record.message.pose.pose.position
                    rows.append((int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec),
                                 float(position.x), float(position.y)))
            except BagReadError as err:
                if not rows:
                    raise
                damage = [str(err)]
            else:
                damage = []
            if rows:
                rows.sort()
                return topic, np.array(rows, dtype=float), [str(d) for d in reader.damage] + (
                    damage)
        raise BagReadError(f"{source}: no nav_msgs/msg/Odometry on "
                           f"{' or '.join('/' + t for t in TRAJECTORY_TOPICS)} (topics: "
                           f"{', '.join(sorted(topics)) or 'none'})")


def _header(bag: Path, topic: str, learned: LearnedPath) -> str:
    path = learned.path
    return (f"# Learned by `epc-ros learn-path` from {bag} ({topic}):\n"
            f"# {learned.samples_used} moving samples, waypoints every "
            f"{learned.waypoint_spacing_m:.3g} m, smoothing knots every "
            f"{learned.knot_spacing_m:.3g} m; length {path.length_m:.3f} m, max |curvature| "
            f"{path.max_abs_curvature_per_m:.3f} 1/m; deviation from the drive: max "
            f"{learned.max_deviation_m:.4f} m, rms {learned.rms_deviation_m:.4f} m.\n")


def main(argv: list[str], prog: str = "epc-ros learn-path") -> int:
    defaults = PathLearningParameters()
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="a bag (or an `epc-ros sim` run directory)")
    parser.add_argument("--out", type=Path, required=True, help="path YAML to write")
    parser.add_argument("--spacing", type=float, default=defaults.waypoint_spacing_m,
                        help=f"waypoint spacing in m (default {defaults.waypoint_spacing_m:g})")
    parser.add_argument("--smoothing", type=float, default=defaults.knot_spacing_m,
                        help="smoothing spline knot spacing in m: larger is smoother "
                             f"(default {defaults.knot_spacing_m:g})")
    parser.add_argument("--min-step", type=float, default=defaults.min_step_m,
                        help=f"standstill threshold in m (default {defaults.min_step_m:g})")
    options = parser.parse_args(argv)
    try:
        parameters = PathLearningParameters(
            waypoint_spacing_m=options.spacing, knot_spacing_m=options.smoothing,
            min_step_m=options.min_step)
        topic, rows, damage = read_trajectory(options.bag)
        for entry in damage:
            print(f"{prog}: damaged bag, using what precedes the damage: {entry}",
                  file=sys.stderr)
        learned = learn_path(rows[:, 1], rows[:, 2], parameters=parameters)
    except (BagReadError, ValueError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    options.out.parent.mkdir(parents=True, exist_ok=True)
    options.out.write_text(_header(options.bag, topic, learned) + path_to_yaml(learned.path))
    reloaded = load_path_file(options.out)
    if not math.isclose(reloaded.length_m, learned.path.length_m, rel_tol=1e-9):
        print(f"{prog}: {options.out} does not read back as the learned path", file=sys.stderr)
        return 1
    print(_header(options.bag, topic, learned).replace("# ", "").rstrip())
    print(f"written: {options.out} ({len(learned.path.points_xy)} waypoints)")
    return 0
