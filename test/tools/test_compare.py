"""`epc-ros compare`: a Markdown table side by side and an overlay PNG, from synthetic bags."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from epc_ros.bag.typestore import typestore  # noqa: E402
from epc_ros.bag.writer import BagWriter  # noqa: E402
from epc_ros.tools import compare  # noqa: E402
from epc_ros.tools.rerun import STATE_FIELDS  # noqa: E402

PATH_YAML = "kind: line\nstart_xy: [0.0, 0.0]\nheading_rad: 0.0\nlength_m: 10.0\n"


def write_run(bag: Path, *, amplitude_m: float, turn_gain: float, with_state: bool = True):
    """100 ticks along a line with a bump of ``amplitude_m`` in y."""
    store = typestore()
    types = store.types

    def header(ns, frame):
        return types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](
            sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame)

    vector, point = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Point"]
    with BagWriter(bag) as writer:
        writer.add_topic("/epc/path_definition", "std_msgs/msg/String")
        writer.add_topic("/odom", "nav_msgs/msg/Odometry")
        if with_state:
            writer.add_topic("/epc/state", "epc_ros_msgs/msg/ElasticState")
        writer.write("/epc/path_definition", bytes(store.serialize_cdr(
            types["std_msgs/msg/String"](data=PATH_YAML), "std_msgs/msg/String")), 0)
        for tick in range(100):
            ns = tick * 10_000_000
            x, y = tick * 0.05, amplitude_m * math.sin(math.pi * tick / 99)
            fields = dict.fromkeys(STATE_FIELDS, 0.0)
            fields.update(s=x, y=y, speed=0.5, turn_rate=turn_gain * y)
            if with_state:
                state = types["epc_ros_msgs/msg/ElasticState"](
                    header=header(ns, "odom"), normal_input_method=3, mode=0, fault_reason="",
                    reason_code=0, limits_engaged=0, end_of_path=False,
                    input_stamp=header(ns, "").stamp, **fields)
                writer.write("/epc/state", bytes(store.serialize_cdr(
                    state, "epc_ros_msgs/msg/ElasticState")), ns)
            pose = types["geometry_msgs/msg/Pose"](
                position=point(x=x, y=y, z=0.0),
                orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
            import numpy as np
            odometry = types["nav_msgs/msg/Odometry"](
                header=header(ns, "odom"), child_frame_id="base_link",
                pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose,
                                                                    covariance=np.zeros(36)),
                twist=types["geometry_msgs/msg/TwistWithCovariance"](
                    twist=types["geometry_msgs/msg/Twist"](linear=vector(x=0.5, y=0.0, z=0.0),
                                                           angular=vector(x=0.0, y=0.0, z=0.0)),
                    covariance=np.zeros(36)))
            writer.write("/odom", bytes(store.serialize_cdr(
                odometry, "nav_msgs/msg/Odometry")), ns)


def test_table_and_overlay(tmp_path, capsys):
    write_run(tmp_path / "a", amplitude_m=0.2, turn_gain=1.0)
    write_run(tmp_path / "b", amplitude_m=0.3, turn_gain=2.0)
    out = tmp_path / "out"
    assert compare.main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "| metric | a | b |" in table
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in table.splitlines() if line.startswith("| ")}
    assert rows["max abs y [m]"] == ["0.2000", "0.3000"]
    assert rows["max abs command - first run"][0] == "0"
    assert float(rows["max abs command - first run"][1]) == pytest.approx(0.4, abs=1e-3)
    assert rows["trajectory from"] == ["odometry (recorded)"] * 2
    assert "min footprint clearance [m]" not in rows  # no scenario: no obstacles to clear
    assert (out / "compare.md").read_text() == table.split("\nplot:")[0]
    assert (out / "compare.png").stat().st_size > 10_000


def test_a_bag_written_by_another_tool_compares_the_same(tmp_path, capsys):
    from helpers.foreign_bags import copy_as_sqlite3

    write_run(tmp_path / "a", amplitude_m=0.2, turn_gain=1.0)
    copy_as_sqlite3(tmp_path / "a", tmp_path / "a_sqlite3")
    assert compare.main([str(tmp_path / "a"), str(tmp_path / "a_sqlite3"),
                         "--out", str(tmp_path / "out")]) == 0
    table = capsys.readouterr().out
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in table.splitlines() if line.startswith("| ")}
    assert rows["max abs y [m]"] == ["0.2000", "0.2000"]
    assert rows["max abs command - first run"] == ["0", "0"]


def test_truncated_bag_compares_its_readable_part(tmp_path, capsys):
    write_run(tmp_path / "a", amplitude_m=0.2, turn_gain=1.0)
    source = next((tmp_path / "a").glob("*.mcap"))
    data = source.read_bytes()
    source.write_bytes(data[: len(data) - 300])
    assert compare.main([str(tmp_path / "a"), "--out", str(tmp_path / "out")]) == 0
    assert "truncated" in capsys.readouterr().out


def test_bag_without_controller_state_is_a_clear_error(tmp_path, capsys):
    write_run(tmp_path / "a", amplitude_m=0.2, turn_gain=1.0, with_state=False)
    assert compare.main([str(tmp_path / "a"), "--out", str(tmp_path / "out")]) == 1
    assert "no /epc/state" in capsys.readouterr().err
