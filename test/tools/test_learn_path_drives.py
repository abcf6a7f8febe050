"""`epc-ros learn-path` on drives as robots record them: a pose topic of any name (Odometry or
PoseStamped), a time window, a drive that backs up (the longest forward-driven segment learned,
said in one line), and --spacing/--smoothing used as given or refused with the reason."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from epc_ros.bag.typestore import typestore
from epc_ros.bag.writer import BagWriter
from epc_ros.core.files.path_files import load_path_file
from epc_ros.tools.cli import main as cli
from epc_ros.tools.learn_path import read_trajectory

MS = 1_000_000
STEP_NS = 20 * MS  # 50 Hz odometry
SPEED_MPS = 1.0
BAG_START_NS = 1_700_000_000 * 1_000_000_000  # the bag's first message: a real clock's time


def centre_line(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """y(x) and the heading along it (rad) of a gentle S-bend."""
    y = 0.3 * np.sin(2 * math.pi * x / 10.0)
    return y, np.arctan(0.3 * 2 * math.pi / 10.0 * np.cos(2 * math.pi * x / 10.0))


def backing_drive() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """1 s at rest, 10 m forward, 3 m backed up along the same line (facing as before), 4 m
    forward again: (x_m, y_m, heading_rad) every STEP_NS at SPEED_MPS."""
    step = SPEED_MPS * STEP_NS / 1e9
    x = np.concatenate([np.zeros(50), np.arange(0.0, 10.0, step), np.arange(10.0, 7.0, -step),
                        np.arange(7.0, 11.0 + step / 2, step)])
    y, heading = centre_line(x)
    return x, y, heading


def quaternion(types, yaw: float):
    return types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                 w=math.cos(yaw / 2))


def write_drive(bag: Path, topic: str, msgtype: str, x, y, heading) -> Path:
    """The drive on `topic` (Odometry or PoseStamped), stamped and logged on a real clock, with
    an unrelated topic beside it."""
    store = typestore()
    types = store.types
    with BagWriter(bag, store=store) as writer:
        writer.add_topic(topic, msgtype)
        writer.add_topic("/chatter", "std_msgs/msg/String")
        for index, (px, py, yaw) in enumerate(zip(x, y, heading)):
            ns = BAG_START_NS + index * STEP_NS
            seconds, nanoseconds = divmod(ns, 1_000_000_000)
            header = types["std_msgs/msg/Header"](
                stamp=types["builtin_interfaces/msg/Time"](sec=seconds, nanosec=nanoseconds),
                frame_id="odom")
            pose = types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=float(px), y=float(py), z=0.0),
                orientation=quaternion(types, float(yaw)))
            if msgtype == "geometry_msgs/msg/PoseStamped":
                message = types[msgtype](header=header, pose=pose)
            else:
                vector = types["geometry_msgs/msg/Vector3"]
                message = types[msgtype](
                    header=header, child_frame_id="base_footprint",
                    pose=types["geometry_msgs/msg/PoseWithCovariance"](
                        pose=pose, covariance=np.zeros(36)),
                    twist=types["geometry_msgs/msg/TwistWithCovariance"](
                        twist=types["geometry_msgs/msg/Twist"](
                            linear=vector(x=0.0, y=0.0, z=0.0),
                            angular=vector(x=0.0, y=0.0, z=0.0)),
                        covariance=np.zeros(36)))
            writer.write(topic, bytes(store.serialize_cdr(message, msgtype)), ns)
            if index % 50 == 0:
                writer.write("/chatter", bytes(store.serialize_cdr(
                    types["std_msgs/msg/String"](data="tick"), "std_msgs/msg/String")), ns)
    return bag


@pytest.fixture(scope="module")
def backing_bag(tmp_path_factory) -> Path:
    x, y, heading = backing_drive()
    return write_drive(tmp_path_factory.mktemp("drives") / "turtle", "/tb3/wheel_odom",
                       "nav_msgs/msg/Odometry", x, y, heading)


def test_a_drive_that_backs_up_learns_its_longest_forward_segment(backing_bag, tmp_path,
                                                                    capsys):
    out = tmp_path / "learned.yaml"
    assert cli(["learn-path", str(backing_bag), "--topic", "/tb3/wheel_odom",
                "--out", str(out)]) == 0
    output = capsys.readouterr().out
    lines = [line for line in output.splitlines() if line.startswith("the drive ")]
    assert len(lines) == 1, output
    line = lines[0]
    assert "is driven backward in parts (3 segments, 2 forward)" in line
    # The first forward leg: from the first sample (t = 0, at rest) to the turn at x = 10 m
    # (sample 550, logged 11 s after the bag's first message).
    assert "logged from 0.000 s to 11.000 s (--start 0.000 --end 11.001 picks it)" in line
    path = load_path_file(out)
    assert path.points_xy[0] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert path.points_xy[-1] == pytest.approx([10.0, 0.0], abs=1e-9)
    x, y, _heading = backing_drive()
    forward = slice(50, 551)
    offset = np.asarray(path.project(x[forward], y[forward]).lateral_m)
    assert np.max(np.abs(offset)) < 0.01

    # The window the line names learns the same path, as one segment (no line then).
    again = tmp_path / "again.yaml"
    start, end = re.search(r"--start (\S+) --end (\S+)", line).groups()
    assert cli(["learn-path", str(backing_bag), "--topic", "tb3/wheel_odom", "--start", start,
                "--end", end, "--out", str(again)]) == 0
    assert "the drive " not in capsys.readouterr().out
    assert load_path_file(again).spec() == path.spec()


def test_a_window_picks_the_part_learned(backing_bag, tmp_path, capsys):
    """--start/--end in s of bag time: 2 s to 6 s is 4 m of the first leg."""
    trajectory = read_trajectory(backing_bag, topic="/tb3/wheel_odom", start_s=2.0, end_s=6.0)
    assert (trajectory.log_time_ns[0] - BAG_START_NS, trajectory.log_time_ns[-1] - BAG_START_NS
            ) == (2_000 * MS, 6_000 * MS - STEP_NS)
    assert trajectory.heading_rad is not None
    out = tmp_path / "window.yaml"
    assert cli(["learn-path", str(backing_bag), "--topic", "/tb3/wheel_odom", "--start", "2",
                "--end", "6", "--out", str(out)]) == 0
    assert "the drive " not in capsys.readouterr().out
    assert load_path_file(out).length_m == pytest.approx(4.0, abs=0.1)  # x 1 to 4.98 m
    assert cli(["learn-path", str(backing_bag), "--topic", "/tb3/wheel_odom", "--start", "60",
                "--out", str(tmp_path / "none.yaml")]) == 1
    assert "no nav_msgs/msg/Odometry message on /tb3/wheel_odom between --start 60 s" in (
        capsys.readouterr().err)
    assert cli(["learn-path", str(backing_bag), "--start", "6", "--end", "2",
                "--out", str(tmp_path / "none.yaml")]) == 1
    assert "--end 2 s is not after --start 6 s" in capsys.readouterr().err
    assert not (tmp_path / "none.yaml").exists()


def test_a_pose_stamped_topic_is_read(tmp_path, capsys):
    x = np.concatenate([np.zeros(20), np.arange(0.0, 8.0, 0.02)])
    y, heading = centre_line(x)
    bag = write_drive(tmp_path / "poses", "/mocap/base_pose", "geometry_msgs/msg/PoseStamped",
                      x, y, heading)
    out = tmp_path / "poses.yaml"
    assert cli(["learn-path", str(bag), "--topic", "/mocap/base_pose", "--out", str(out)]) == 0
    assert "(/mocap/base_pose)" in capsys.readouterr().out
    assert load_path_file(out).length_m == pytest.approx(8.05, abs=0.1)  # x 0 to 7.98 m


def test_no_default_topic_and_wrong_topics_name_the_usable_ones(backing_bag, tmp_path, capsys):
    out = str(tmp_path / "x.yaml")
    assert cli(["learn-path", str(backing_bag), "--out", out]) == 1
    error = capsys.readouterr().err
    assert "no nav_msgs/msg/Odometry on /sim/ground_truth or /odom" in error
    assert "give --topic, one of: /tb3/wheel_odom" in error and error.count("\n") == 1
    assert cli(["learn-path", str(backing_bag), "--topic", "/chatter", "--out", out]) == 1
    error = capsys.readouterr().err
    assert "/chatter is std_msgs/msg/String, not nav_msgs/msg/Odometry or" in error
    assert cli(["learn-path", str(backing_bag), "--topic", "/absent", "--out", out]) == 1
    assert "no topic /absent in the bag; give --topic, one of: /tb3/wheel_odom" in (
        capsys.readouterr().err)


def test_spacing_and_smoothing_are_used_as_given(backing_bag, tmp_path, capsys):
    out = tmp_path / "given.yaml"
    assert cli(["learn-path", str(backing_bag), "--topic", "/tb3/wheel_odom", "--end", "11.001",
                "--spacing", "0.25", "--smoothing", "1.5", "--out", str(out)]) == 0
    output = capsys.readouterr().out
    assert "spacings grown" not in output
    path = load_path_file(out)
    # ~10.09 m in equal parts: waypoints no farther apart than 0.25 m, knots no closer than 1.5
    spacing = np.diff(path.waypoint_arc_lengths_m)
    assert 0.24 < np.mean(spacing) <= 0.2501
    assert np.max(np.abs(spacing / np.mean(spacing) - 1.0)) < 0.02
    assert re.search(r"waypoints every 0\.24\d* m, smoothing knots every 1\.6\d* m", output)


def test_spacings_that_cannot_be_honoured_are_refused_with_the_reason(backing_bag, tmp_path,
                                                                       capsys):
    out = tmp_path / "refused.yaml"
    # knots 5 mm apart, samples 20 mm apart: no spline has data in every knot interval
    assert cli(["learn-path", str(backing_bag), "--topic", "/tb3/wheel_odom", "--end", "11.001",
                "--smoothing", "0.005", "--out", str(out)]) == 1
    error = capsys.readouterr().err
    assert "cannot fit a smoothing spline with knots every 0.005 m" in error
    assert error.count("\n") == 1
    assert cli(["learn-path", str(backing_bag), "--topic", "/tb3/wheel_odom", "--end", "11.001",
                "--spacing", "6", "--out", str(out)]) == 1
    assert "need at least two waypoint spacings (12 m)" in capsys.readouterr().err
    assert not out.exists()
