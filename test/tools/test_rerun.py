"""`epc-ros rerun`: a real lockstep sim bag re-run offline reproduces its commands to 1e-9; changed
parameters change them; a truncated bag says so; a bag lacking inputs names all in one line."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from epc_ros.bag.reader import BagReader  # noqa: E402
from epc_ros.bag.typestore import typestore  # noqa: E402
from epc_ros.bag.writer import BagWriter  # noqa: E402
from epc_ros.tools import rerun as rerun_tool  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory) -> Path:
    """One lockstep run of the whole node graph, recorded (the bag every test re-runs)."""
    from epc_ros.tools.sim import resolve_scenario, run_scenario

    directory = tmp_path_factory.mktemp("rerun")
    summary = run_scenario(resolve_scenario("wheelchair_short_elastic"), directory / "run",
                           plot=False, composed=True)
    assert summary["plant_exit_code"] == 0, summary
    assert summary["elastic_ticks"] > 0, summary
    return directory / "run"


def recorded_commands(bag: Path) -> dict[int, tuple[float, float]]:
    with BagReader(bag) as reader:
        return {m.message.header.stamp.sec * 10**9 + m.message.header.stamp.nanosec:
                (m.message.twist.linear.x, m.message.twist.angular.z)
                for m in reader.messages(["/cmd_vel"])}


def test_same_parameters_reproduce_the_recorded_commands(sim_run, tmp_path):
    out = tmp_path / "rerun"
    result = rerun_tool.rerun(sim_run / "bag", out=out)
    assert result.max_state_difference <= 1e-9
    assert result.max_command_difference <= 1e-9
    assert result.mode_mismatches == 0
    assert result.ticks_per_s > 50
    # And independently, through the written bag:
    recorded, rerun = recorded_commands(sim_run / "bag"), recorded_commands(out)
    assert len(recorded) > 500 and recorded.keys() == rerun.keys()
    difference = max(abs(a - b) for stamp in recorded
                     for a, b in zip(recorded[stamp], rerun[stamp]))
    assert difference <= 1e-9
    speeds = np.array([v[0] for v in recorded.values()])
    assert speeds.max() > 0.3  # the run moved: the proof is not about a standing vehicle
    with BagReader(out) as reader:
        assert {"/epc/state", "/cmd_vel", "/odom", "/user_intent",
                "/epc/path_definition"} <= set(reader.topics)
        modes = {int(m.message.mode) for m in reader.messages(["/epc/state"])}
    assert 1 in modes  # ELASTIC ticks were re-run too


def test_a_copy_written_by_another_tool_reruns_identically(sim_run, tmp_path):
    """rosbags' writer, sqlite3 storage: the same inputs, so the same commands."""
    from helpers.foreign_bags import copy_as_sqlite3

    foreign = copy_as_sqlite3(sim_run / "bag", tmp_path / "sqlite3_copy")
    result = rerun_tool.rerun(foreign, path_file=sim_run / "path.yaml",
                              params_file=sim_run / "params.yaml")
    assert result.max_command_difference <= 1e-9
    assert result.mode_mismatches == 0


def test_changed_parameters_change_the_commands(sim_run):
    result = rerun_tool.rerun(sim_run / "bag", sets=["wheelchair.k_p=4.0"])
    assert result.max_command_difference > 1e-3
    with pytest.raises(ValueError, match="not a controller parameter"):
        rerun_tool.rerun(sim_run / "bag", sets=["wheelchair.k_q=4.0"])
    with pytest.raises(ValueError, match="k_p"):
        rerun_tool.rerun(sim_run / "bag", sets=["wheelchair.k_p=-1"])


def test_truncated_bag_reruns_its_readable_part(sim_run, tmp_path, capsys):
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    source = next((sim_run / "bag").glob("*.mcap"))
    data = source.read_bytes()
    (damaged / source.name).write_bytes(data[: len(data) * 2 // 3])
    shutil.copy(sim_run / "params.yaml", tmp_path / "params.yaml")
    assert rerun_tool.main([str(damaged)]) == 0
    captured = capsys.readouterr()
    assert "bag damaged" in captured.err and "truncated" in captured.err
    figures = dict(line.strip().split(": ", 1) for line in captured.out.splitlines())
    assert int(figures["ticks"]) > 100
    assert float(figures["max |command - recorded|"]) <= 1e-9
    assert float(figures["speed [ticks/s]"]) > 50


def state_only_bag(bag: Path) -> Path:
    """A bag holding one recorded controller tick (/epc/state) and nothing else."""
    store = typestore()
    types = store.types
    state = types["epc_ros_msgs/msg/ElasticState"]
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="odom")
    fields = {name: 0.0 for name in rerun_tool.STATE_FIELDS}
    message = state(header=header, normal_input_method=3, mode=2, fault_reason="", reason_code=0,
                    limits_engaged=0, end_of_path=False, input_stamp=header.stamp, **fields)
    with BagWriter(bag) as writer:
        writer.add_topic("/epc/state", "epc_ros_msgs/msg/ElasticState")
        writer.write("/epc/state", bytes(store.serialize_cdr(
            message, "epc_ros_msgs/msg/ElasticState")), 0)
    return bag


def one_line_error(capsys) -> str:
    error = capsys.readouterr().err
    assert error.endswith("\n") and error.count("\n") == 1, error
    return error


def test_bag_without_path_definition_says_everything_it_lacks_at_once(tmp_path, capsys):
    bag = state_only_bag(tmp_path / "no_path")
    assert rerun_tool.main([str(bag)]) == 1
    error = one_line_error(capsys)
    assert "/epc/path_definition (the guiding path, or give --path-file)" in error
    assert "/odom (odometry)" in error and "/user_intent (user intent)" in error
    assert "/epc/state" not in error  # it is there
    # The hint followed: the remaining gaps, the same as before, and no new one.
    path_file = REPO / "test/fixtures/pre_contract_bags/wheelchair_short_elastic/path.yaml"
    assert rerun_tool.main([str(bag), "--path-file", str(path_file)]) == 1
    error = one_line_error(capsys)
    assert "--path-file" not in error
    assert error.split("lacks ")[1].strip() == "/odom (odometry); /user_intent (user intent)"


def test_a_bag_of_no_controller_run_names_every_input(tmp_path, capsys):
    store = typestore()
    bag = tmp_path / "chatter"
    with BagWriter(bag) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String")
        writer.write("/chatter", bytes(store.serialize_cdr(
            store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String")), 1)
    assert rerun_tool.main([str(bag), "--set", "vehicle=scooter"]) == 1
    error = one_line_error(capsys)
    named = error.split("lacks ")[1].strip().split("; ")
    assert [entry.split(" ")[0] for entry in named] == [
        "/epc/state", "/epc/path_definition", "/odom", "/user_intent", "/joint_states"]


def test_unreadable_bag_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk_0.mcap").write_bytes(b"not an mcap file at all")
    assert rerun_tool.main([str(tmp_path / "junk")]) == 1
    assert "epc-ros rerun" in capsys.readouterr().err


def test_rerun_reads_the_same_schemas_the_node_declares():
    from epc_ros.graph.nodes import NODES

    for slots in NODES["controller"].parameters.values():
        assert {slot.prefix: slot.schema for slot in slots} == rerun_tool.CONTROLLER_SCHEMAS


def test_a_damaged_bags_last_ticks_whose_inputs_were_lost_are_not_re_run():
    # The recorder logs in arrival order: the readable part of a truncated bag can hold a
    # lockstep tick's state but not its intent (in the lost chunk); re-run on the previous
    # intent, that tick would not be the one recorded (seen once: 8.55e-5 off).
    from types import SimpleNamespace

    from epc_ros.bag.controller_inputs import TickSamples, without_unread_tail

    def tick(stamp):
        return SimpleNamespace(stamp_ns=stamp, input_stamp_ns=stamp, log_time_ns=stamp + 1)

    inputs = SimpleNamespace(
        odometry=[SimpleNamespace(stamp_ns=s) for s in (10, 20, 30)],
        intents=[(11, SimpleNamespace(stamp_ns=10)), (21, SimpleNamespace(stamp_ns=20))],
        joints=[])
    pairs = [TickSamples(tick(10), 0, 0, None), TickSamples(tick(20), 1, 1, None),
             TickSamples(tick(30), 2, 1, None)]  # tick 30 found only intent 20
    assert [pair.tick.stamp_ns for pair in without_unread_tail(inputs, pairs)] == [10, 20]
    realtime = TickSamples(SimpleNamespace(stamp_ns=35, input_stamp_ns=30, log_time_ns=36),
                           2, 1, None)
    assert without_unread_tail(inputs, [*pairs[:2], realtime])[-1] is realtime


def test_the_commands_are_read_from_the_topic_that_holds_them(tmp_path):
    """A topic recorded empty (another graph's publisher that discovery still knew of) does not
    decide the vehicle: the one holding messages does (seen with two busy loops beside
    `make test`: the re-run refused a wheelchair bag as a Scooter's)."""
    from epc_ros.bag.controller_inputs import read_controller_inputs

    store = typestore()
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
    command = types["geometry_msgs/msg/TwistStamped"](
        header=types["std_msgs/msg/Header"](stamp=stamp, frame_id="base_link"),
        twist=types["geometry_msgs/msg/Twist"](
            linear=types["geometry_msgs/msg/Vector3"](x=0.5, y=0.0, z=0.0),
            angular=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)))
    bag = tmp_path / "bag"
    with BagWriter(bag) as writer:
        writer.add_topic("/cmd_vel", "geometry_msgs/msg/TwistStamped")
        writer.add_topic("/steering_command", "epc_ros_msgs/msg/SteeringCommand")
        writer.write("/cmd_vel", bytes(store.serialize_cdr(
            command, "geometry_msgs/msg/TwistStamped")), 0)
    inputs = read_controller_inputs(bag, require_path=False)
    assert inputs.command_topic == "/cmd_vel" and not inputs.is_scooter
