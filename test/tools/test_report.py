"""`epc-ros report` on synthetic trial bags with known answers: ours (MCAP), rosbags' sqlite3,
a truncated one; a learning set (decreasing tremor) and a hidden-path set (4 directions x 3)."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from epc_ros.bag.typestore import typestore
from epc_ros.bag.writer import BagWriter
from epc_ros.tools.cli import main as cli

STATE, TRUTH, WRENCH = "/epc/state", "/sim/ground_truth", "/ft_sensor/wrench"
DEFINITION, OBSTACLES = "/epc/path_definition", "/sim/obstacles"
TYPES = {STATE: "epc_ros_msgs/msg/ElasticState", TRUTH: "nav_msgs/msg/Odometry",
         WRENCH: "geometry_msgs/msg/WrenchStamped", DEFINITION: "std_msgs/msg/String",
         OBSTACLES: "visualization_msgs/msg/MarkerArray"}
_NUMPY = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8, "int8": np.int8,
          "uint16": np.uint16, "int16": np.int16, "uint32": np.uint32, "int32": np.int32,
          "uint64": np.uint64, "int64": np.int64}
LINE = {"kind": "line", "start_xy": [0.0, 0.0], "heading_rad": 0.0, "length_m": 16.0}


def build(store, msgtype: str, **values):
    """A rosbags message with every field zero/empty except ``values``."""
    fields = {}
    for name, (kind, spec) in store.fielddefs[msgtype][1]:
        if name in values:
            fields[name] = values[name]
            continue
        kind = int(kind)
        if kind == 1:
            base = spec[0]
            fields[name] = "" if base == "string" else (False if base == "bool" else (
                0.0 if base.startswith("float") else 0))
        elif kind == 2:
            fields[name] = build(store, spec)
        else:
            sub, length = spec
            count = length if kind == 3 else 0
            if int(sub[0]) == 1 and sub[1][0] in _NUMPY:
                fields[name] = np.zeros(count, dtype=_NUMPY[sub[1][0]])
            else:
                fields[name] = [build(store, sub[1]) for _ in range(count)]
    return store.types[msgtype](**fields)


def header(store, t_s: float, frame: str = "odom"):
    stamp = store.types["builtin_interfaces/msg/Time"](sec=int(t_s), nanosec=int(
        round((t_s - int(t_s)) * 1e9)))
    return build(store, "std_msgs/msg/Header", stamp=stamp, frame_id=frame)


def trial_messages(*, tremor_n: float = 0.0, bump_m: float = 0.4, turn_slope: float = 0.0,
                   drop_s: float = 5.5, duration_s: float = 16.0, seed: int = 0,
                   with_wrench: bool = True):
    """(topic, t_s, message) of a Scooter-like trial on a line: wait 1 s, 0.6 m/s, a detour
    around x = 1.8-4.2 m while pushing, released at drop_s after onset; raw wrench at 100 Hz."""
    store = typestore()
    rng = np.random.default_rng(seed)
    messages = [(DEFINITION, 0.0, build(store, "std_msgs/msg/String",
                                        data=yaml.safe_dump(LINE))),
                (OBSTACLES, 0.0, build(store, TYPES[OBSTACLES], markers=[build(
                    store, "visualization_msgs/msg/Marker", header=header(store, 0.0),
                    ns="obstacles", type=3, action=0,
                    pose=build(store, "geometry_msgs/msg/Pose", position=build(
                        store, "geometry_msgs/msg/Point", x=3.0, y=-1.2, z=0.5)),
                    scale=build(store, "geometry_msgs/msg/Vector3", x=0.3, y=0.3, z=1.0))]))]
    t = np.arange(0.0, duration_s, 0.01)
    moving = np.clip(t - 1.0, 0.0, None)
    x = 0.6 * moving
    y = bump_m * np.where((moving > 3) & (moving < 7), np.sin(np.pi * (moving - 3) / 4), 0.0)
    y = y + turn_slope * np.clip(moving - 8.0, 0.0, None) ** 2
    rise = np.clip(moving - 1.0, 0.0, 1.0)
    fall = np.clip(drop_s + 1.0 - moving, 0.0, 1.0)
    push = 25.0 * (0.5 - 0.5 * np.cos(np.pi * np.minimum(rise, fall)))
    elastic = push > 5.0
    for k, t_s in enumerate(t):
        pose = build(store, "geometry_msgs/msg/Pose", position=build(
            store, "geometry_msgs/msg/Point", x=x[k], y=y[k]))
        pose.orientation.w = 1.0
        messages.append((TRUTH, t_s, build(store, TYPES[TRUTH], header=header(store, t_s),
                                           child_frame_id="base_link", pose=build(
                                               store, "geometry_msgs/msg/PoseWithCovariance",
                                               pose=pose))))
        messages.append((STATE, t_s, build(
            store, TYPES[STATE], header=header(store, t_s), s=x[k], y=y[k],
            speed=0.6 if moving[k] > 0 else 0.0, normal_input=push[k],
            alpha_translation=0.5 if elastic[k] else 0.0, mode=1 if elastic[k] else 0)))
        if not with_wrench:
            continue
        force_y = push[k] + tremor_n * math.sin(2 * math.pi * 11.0 * t_s) + rng.normal(0, 0.05)
        messages.append((WRENCH, t_s, build(store, TYPES[WRENCH], header=header(
            store, t_s, "ft_sensor"), wrench=build(
            store, "geometry_msgs/msg/Wrench", force=build(
                store, "geometry_msgs/msg/Vector3", x=9.0, y=force_y)))))
    return messages


def write_ours(path: Path, messages) -> Path:
    store = typestore()
    with BagWriter(path) as writer:
        for topic, msgtype in TYPES.items():
            writer.add_topic(topic, msgtype)
        for topic, t_s, message in messages:
            writer.write(topic, bytes(store.serialize_cdr(message, TYPES[topic])),
                         int(round(t_s * 1e9)))
    return path


def write_sqlite(path: Path, messages) -> Path:
    """A bag written by another tool: rosbags' writer, sqlite3 storage."""
    store = typestore()
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        connections = {topic: writer.add_connection(topic, msgtype, typestore=store)
                       for topic, msgtype in TYPES.items()}
        for topic, t_s, message in messages:
            writer.write(connections[topic], int(round(t_s * 1e9)),
                         bytes(store.serialize_cdr(message, TYPES[topic])))
    return path


def report(source: Path, out: Path, *extra: str) -> dict:
    assert cli(["report", str(source), "--out", str(out), *extra]) == 0
    return json.loads((out / "report.json").read_text())


def test_one_bag_gives_a_table_and_the_run_plot(tmp_path):
    bag = write_ours(tmp_path / "trial", trial_messages(tremor_n=1.0))
    result = report(bag, tmp_path / "out")
    (row,) = result["trials"]
    assert row["hit_obstacle"] is False
    # the obstacle at (3, -1.2), r = 0.15, below a detour to the left
    assert 0.3 < row["min_footprint_clearance_m"] < 1.2
    assert row["returned_to_path"] is True and row["success"] is True
    assert row["path_length_m"] == pytest.approx(0.6 * 15.0 + 0.5, abs=0.5)
    assert row["time_s"] == pytest.approx(15.0, abs=0.1)
    # tremor 1 N at 11 Hz against the push: by default the thesis's amplitude share of the
    # 10-50 Hz band; its power share (an option) is far smaller, as squares weigh the push
    assert row["hf_measure"] == "fourier-amplitude" and 0.02 < row["hf_ratio"] < 0.15
    (power,) = report(bag, tmp_path / "power", "--hf-measure", "welch-power")["trials"]
    assert 0.001 < power["hf_ratio"] < 0.05 and power["hf_ratio"] < row["hf_ratio"] / 2
    for name in ("trials.md", "trials.csv", "run.png", "high_frequency.png"):
        assert (tmp_path / "out" / name).stat().st_size > 200, name
    with open(tmp_path / "out" / "trials.csv") as stream:
        (csv_row,) = list(csv.DictReader(stream))
    assert float(csv_row["hf_ratio"]) == pytest.approx(row["hf_ratio"])
    page = (tmp_path / "out" / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page)
    assert "run.png" in links and all((tmp_path / "out" / link).is_file() for link in links)
    assert page.startswith((tmp_path / "out" / "trials.md").read_text())


def test_a_sqlite3_bag_from_another_tool_reads_the_same(tmp_path):
    messages = trial_messages(tremor_n=1.0)
    ours = report(write_ours(tmp_path / "ours", messages), tmp_path / "a")["trials"][0]
    theirs = report(write_sqlite(tmp_path / "theirs", messages), tmp_path / "b")["trials"][0]
    for key in ("hf_ratio", "min_footprint_clearance_m", "path_length_m", "time_s"):
        assert theirs[key] == pytest.approx(ours[key], rel=1e-12), key


def test_a_truncated_bag_is_reported_and_its_readable_part_used(tmp_path, capsys):
    bag = write_ours(tmp_path / "trial", trial_messages(tremor_n=1.0))
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    result = report(bag, tmp_path / "out")
    (row,) = result["trials"]
    assert "truncated" in row["damage"]
    assert "damaged" in capsys.readouterr().err
    assert 1.0 < row["path_length_m"] < 9.4  # part of the 9.5 m drive


def test_a_bag_with_nothing_readable_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "broken.mcap").write_bytes(b"\x00" * 64)
    assert cli(["report", str(tmp_path / "broken.mcap"), "--out", str(tmp_path / "o")]) == 1
    assert "broken.mcap" in capsys.readouterr().err
    assert cli(["report", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2


def test_learning_set_trend_and_first_five_vs_last_five(tmp_path):
    trials = tmp_path / "learning"
    for number in range(1, 13):
        write_ours(trials / f"trial{number}", trial_messages(
            tremor_n=3.0 * 0.8 ** number, duration_s=12.0, seed=number))
    result = report(trials, tmp_path / "out")
    assert [row["trial"] for row in result["trials"]] == [f"trial{k}" for k in range(1, 13)]
    ratios = [row["hf_ratio"] for row in result["trials"]]
    assert ratios == sorted(ratios, reverse=True)
    assert result["learning_trend"]["slope_per_trial"] < 0
    assert result["learning_trend"]["p_value"] < 0.01
    comparison = result["first_vs_last"]
    assert comparison["mean_difference"] == pytest.approx(np.mean(ratios[:5]) -
                                                          np.mean(ratios[-5:]))
    assert comparison["p_value"] < 0.05 and comparison["count"] == 5
    assert "hidden_paths" not in result
    for name in ("trajectories.png", "series.png", "high_frequency.png"):
        assert (tmp_path / "out" / name).stat().st_size > 10_000, name
    assert "first 5 vs last 5" in (tmp_path / "out" / "trials.md").read_text()


def test_hidden_path_set_divergence_drop_and_statistics(tmp_path):
    trials = tmp_path / "hidden"
    slopes = {"left_45": 0.05, "left_90": 0.15, "right_45": -0.05, "right_90": -0.15}
    for direction, slope in slopes.items():
        for k in range(1, 4):
            write_ours(trials / f"{direction}_trial{k}", trial_messages(
                bump_m=0.35 + 0.05 * k, turn_slope=slope, drop_s=5.0 + 0.2 * k, seed=k,
                with_wrench=False))
    result = report(trials, tmp_path / "out")
    hidden = result["hidden_paths"]
    assert hidden["trials"] == 12
    # back on the line from 7 s after onset, diverging from 8 s
    assert 8.0 < hidden["divergence_time_s"] < 10.5
    assert hidden["divergence_x_m"] == pytest.approx(0.6 * hidden["divergence_time_s"],
                                                     abs=0.05)
    for row in result["trials"]:
        k = int(row["trial"][-1])
        assert row["direction"] == row["trial"].rsplit("_", 1)[0]
        assert row["drop_x_m"] == pytest.approx(0.6 * (5.0 + 0.2 * k), abs=0.1)
        assert row["divergence_minus_drop_x_m"] > 0
    assert hidden["differences_p_value_greater_than_0"] < 1e-6
    assert hidden["anova_p_value"] > 0.99   # the drops do not depend on the direction
    assert [d["direction"] for d in hidden["by_direction"]] == sorted(slopes)
    assert (tmp_path / "out" / "hidden_paths.png").stat().st_size > 20_000
    assert "## Hidden paths" in (tmp_path / "out" / "trials.md").read_text()


def test_run_directories_are_found_recursively(tmp_path):
    root = tmp_path / "runs"
    for name in ("b_trial2", "b_trial10", "a_trial1"):
        run = root / "set" / name
        write_ours(run / "bag", trial_messages(duration_s=6.0, with_wrench=False))
        (run / "summary.json").write_text(json.dumps({"scenario_file": "/nonexistent.yaml"}))
    shutil.copytree(root / "set" / "a_trial1" / "bag", root / "loose_bag")
    result = report(root, tmp_path / "out", "--hidden-paths", "no")
    assert [row["trial"] for row in result["trials"]] == [
        "loose_bag", "a_trial1", "b_trial2", "b_trial10"]
