"""The plant node: one step per command in lockstep, the watchdog, realtime command timeout."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from epc_ros.ros_io.conversions import ns_from_stamp
from epc_ros.ros_io.qos import LOCKSTEP_CHAIN, STREAM

from helpers.node_harness import NodeHarness
from helpers.processes import NodeProcess

ROOT = Path(__file__).resolve().parents[2]
STEP_NS = 10_000_000

SCENARIO = """\
name: plant_test
vehicle: wheelchair
path: {kind: line, length_m: 20.0}
duration_s: DURATION
step_s: 0.01
"""


def scenario_file(tmp_path, duration_s):
    file = tmp_path / "scenario.yaml"
    file.write_text(SCENARIO.replace("DURATION", str(duration_s)))
    return file


class Probe(NodeHarness):
    """The rest of the graph, played by the test: records outputs, publishes commands."""

    def __init__(self, context, plant=None):
        super().__init__(context, plant, "plant_probe")
        self.diagnostics = []
        self.truth = self.collect(Odometry, "sim/ground_truth", STREAM)
        self.joints = self.collect(JointState, "joint_states", STREAM)
        self.collect(DiagnosticArray, "/diagnostics", STREAM, into=self.on_diagnostics)
        self.commands = self.probe.create_publisher(
            Float64MultiArray, "wheel_controller/commands", LOCKSTEP_CHAIN)  # lockstep plant

    def on_diagnostics(self, message):
        self.diagnostics.extend(s for s in message.status if s.name == "epc_ros/plant")

    def command(self, left, right):
        self.commands.publish(Float64MultiArray(data=[float(left), float(right)]))

    def close(self):  # the plant is the test's to destroy
        self.executor.shutdown()
        self.probe.destroy_node()


def make_plant(context, file, **parameters):
    from epc_ros.nodes.plant import PlantNode

    overrides = [Parameter("scenario_file", value=str(file)), Parameter("graph_topics", value=""),
                 Parameter("graph_settle_s", value=0.2)]
    overrides += [Parameter(name, value=value) for name, value in parameters.items()]
    return PlantNode(context=context, parameter_overrides=overrides)


def test_lockstep_steps_once_per_command_and_finishes(rclpy_context, tmp_path):
    plant = make_plant(rclpy_context, scenario_file(tmp_path, 0.1))
    probe = Probe(rclpy_context, plant)
    try:
        assert probe.spin_until(lambda: len(probe.truth) == 1), "step 0 never came"
        for step in range(1, 11):
            # Without a command the plant must not move on.
            probe.spin_until(lambda: False, timeout_s=0.05 if step > 2 else 0.3)
            assert len(probe.truth) == step
            probe.command(3.0, 3.0)
            assert probe.spin_until(lambda s=step: len(probe.truth) == s + 1), probe.diagnostics
        stamps = [ns_from_stamp(m.header.stamp) for m in probe.truth]
        assert stamps == [k * STEP_NS for k in range(11)]
        assert probe.spin_until(lambda: len(probe.joints) == 11)
        assert [ns_from_stamp(m.header.stamp) for m in probe.joints] == stamps
        assert probe.truth[-1].pose.pose.position.x > 0.0
        assert probe.joints[-1].name == ["left_wheel_joint", "right_wheel_joint"]
        probe.command(3.0, 3.0)  # the last step's command ends the run
        assert probe.spin_until(lambda: any(s.message == "finished" for s in probe.diagnostics))
        probe.command(3.0, 3.0)
        probe.spin_until(lambda: False, timeout_s=0.2)
        assert len(probe.truth) == 11, "stepped after the end"
    finally:
        probe.close()
        plant.destroy_node()


def test_bad_commands_are_counted_and_still_answer_their_step(rclpy_context, tmp_path):
    plant = make_plant(rclpy_context, scenario_file(tmp_path, 1.0))
    probe = Probe(rclpy_context, plant)
    try:
        assert probe.spin_until(lambda: len(probe.truth) == 1)
        probe.commands.publish(Float64MultiArray(data=[float("nan"), 1.0]))
        probe.commands.publish(Float64MultiArray(data=[1.0]))
        assert probe.spin_until(lambda: len(probe.truth) == 3)
        assert probe.spin_until(lambda: any(
            {kv.key: kv.value for kv in s.values}.get("rejected_commands") == "2"
            for s in probe.diagnostics), timeout_s=3.0)
        assert probe.truth[-1].twist.twist.linear.x == 0.0
    finally:
        probe.close()
        plant.destroy_node()


@pytest.mark.realtime
def test_watchdog_ends_a_stalled_run_with_an_error(rclpy_context, tmp_path):
    file = scenario_file(tmp_path, 5.0)
    argv = [sys.executable, "-c", "import sys; from epc_ros.nodes.plant import main; "
            "sys.exit(main())", "--ros-args", "-p", f"scenario_file:={file}",
            "-p", "graph_topics:=none", "-p", "graph_settle_s:=0.2",
            "-p", "lockstep_watchdog_s:=0.5"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")])}
    probe = Probe(rclpy_context)
    try:
        with NodeProcess(argv, env=env, cwd=ROOT, log_path=tmp_path / "plant.log") as process:
            assert probe.spin_until(lambda: len(probe.truth) == 1, timeout_s=20.0), (
                process.output())
            probe.command(1.0, 1.0)
            assert probe.spin_until(lambda: len(probe.truth) == 2), process.output()
            assert probe.spin_until(lambda: not process.is_running(), timeout_s=10.0)
            assert process.process.returncode == 1, process.output()
            errors = [s for s in probe.diagnostics if s.level == DiagnosticStatus.ERROR]
            assert errors and "watchdog" in errors[0].message and "step 1" in errors[0].message
            assert "watchdog" in process.output()
    finally:
        probe.close()


@pytest.mark.realtime
def test_realtime_base_stops_by_its_own_timeout(rclpy_context, tmp_path):
    plant = make_plant(rclpy_context, scenario_file(tmp_path, 30.0), lockstep=False)
    probe = Probe(rclpy_context, plant)
    try:
        assert probe.spin_until(lambda: len(probe.truth) > 0)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:  # commands at ~50 Hz for a second
            probe.command(5.0, 5.0)
            probe.spin_until(lambda: False, timeout_s=0.02)
        moving = probe.truth[-1].twist.twist.linear.x
        assert moving > 0.3
        stopped_at = len(probe.truth)
        # timeout 0.25 s + v/a = 5/6 s of braking, in sim time; allow wall-clock slack.
        assert probe.spin_until(lambda: probe.truth[-1].twist.twist.linear.x == 0.0,
                                timeout_s=3.0)
        braking = probe.truth[stopped_at:]
        first_zero = next(m for m in braking if m.twist.twist.linear.x == 0.0)
        elapsed_s = (ns_from_stamp(first_zero.header.stamp)
                     - ns_from_stamp(braking[0].header.stamp)) / 1e9
        assert elapsed_s <= 0.25 + 5.0 / 6.0 + 0.05
        stamps = [ns_from_stamp(m.header.stamp) for m in probe.truth]
        assert all(b - a == STEP_NS for a, b in zip(stamps, stamps[1:]))
    finally:
        probe.close()
        plant.destroy_node()


def test_bad_scenario_exits_with_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENARIO.replace("DURATION", ".nan"))
    import subprocess

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")])}
    result = subprocess.run(
        [sys.executable, "-c", "import sys; from epc_ros.nodes.plant import main; "
         "sys.exit(main())", "--ros-args", "-p", f"scenario_file:={bad}"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    lines = (result.stdout + result.stderr).strip().splitlines()
    assert len(lines) == 1 and f"{bad}:4: duration_s must be finite" in lines[0], lines


@pytest.fixture(autouse=True)
def _no_leftover_processes():
    yield
    from helpers.processes import kill_all
    kill_all()
