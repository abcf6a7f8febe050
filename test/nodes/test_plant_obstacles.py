"""The plant's run-time obstacles: requests on sim/obstacle_request change the latched
sim/obstacles and the clearance logic; bad ones are refused, counted, and change nothing."""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import Marker, MarkerArray

from epc_ros.core.sim.obstacles import (
    MAX_OBSTACLES,
    AddObstacle,
    RemoveObstacle,
    obstacle_request_text,
)
from epc_ros.core.sim.scenario import Obstacle
from epc_ros.graph import names
from epc_ros.ros_io.qos import COMMAND, LATCHED, LOCKSTEP_CHAIN, STREAM

from helpers.node_harness import NodeHarness

# The wheelchair at the origin, heading +x; its footprint reaches 0.8 m ahead, 0.3 m behind
# and 0.34 m to each side. The scenario's obstacle: 10 m ahead, radius 0.2 m.
SCENARIO = """\
name: plant_obstacles
vehicle: wheelchair
path: {kind: line, length_m: 20.0}
obstacles:
  - {s_m: 10.0, lateral_m: 0.0, radius_m: 0.2}
duration_s: 5.0
step_s: 0.01
"""
SCENARIO_CLEARANCE_M = 10.0 - 0.8 - 0.2


class Probe(NodeHarness):
    """The rest of the graph: commands in, ground truth, obstacles and diagnostics out."""

    def __init__(self, context, plant):
        super().__init__(context, plant, "plant_obstacle_probe")
        self.truth = self.collect(Odometry, names.GROUND_TRUTH, STREAM)
        self.joints = self.collect(JointState, names.JOINT_STATES, STREAM)  # (step 0 waits)
        self.obstacles = self.collect(MarkerArray, names.OBSTACLES, LATCHED)
        self.status: dict[str, str] = {}
        self.collect(DiagnosticArray, names.DIAGNOSTICS, STREAM, into=self.on_diagnostics)
        self.commands = self.probe.create_publisher(
            Float64MultiArray, names.WHEEL_COMMANDS, LOCKSTEP_CHAIN)
        self.requests = self.probe.create_publisher(String, names.OBSTACLE_REQUEST, COMMAND)

    def on_diagnostics(self, message):
        for status in message.status:
            if status.name == "epc_ros/plant":
                self.status = {kv.key: kv.value for kv in status.values}

    def request(self, text: str) -> None:
        self.requests.publish(String(data=text))

    def world(self) -> dict[int, tuple[float, float, float]]:
        """The newest sim/obstacles: {marker id: (x_m, y_m, radius_m)}."""
        markers = self.obstacles[-1].markers
        assert markers[0].action == Marker.DELETEALL, "a set must replace the one before"
        return {m.id: (m.pose.position.x, m.pose.position.y, 0.5 * m.scale.x)
                for m in markers if m.action == Marker.ADD}

    def wait_for_status(self, condition, timeout_s: float = 4.0) -> None:
        """Diagnostics come once a wall second: wait for one that satisfies ``condition``."""
        assert self.spin_until(lambda: bool(self.status) and condition(self.status),
                               timeout_s), self.status


@pytest.fixture
def probe(rclpy_context, tmp_path):
    from epc_ros.nodes.plant import PlantNode

    file = tmp_path / "scenario.yaml"
    file.write_text(SCENARIO)
    plant = PlantNode(context=rclpy_context, parameter_overrides=[
        Parameter("scenario_file", value=str(file)), Parameter("graph_topics", value=""),
        Parameter("graph_settle_s", value=0.2),
        # The probe answers steps only when a test says so, seconds apart at times.
        Parameter("lockstep_watchdog_s", value=600.0)])
    harness = Probe(rclpy_context, plant)
    # Step 0 out (the graph is complete without a request publisher) and the plant listening.
    assert harness.spin_until(lambda: len(harness.truth) == 1), "step 0 never came"
    assert harness.spin_until(lambda: harness.requests.get_subscription_count() > 0)
    assert harness.spin_until(lambda: len(harness.obstacles) >= 1)
    try:
        yield harness
    finally:
        harness.close()


def test_added_and_removed_obstacles_are_on_the_latched_topic(probe):
    assert probe.world() == {0: (10.0, 0.0, 0.2)}  # the scenario's, id 0 as ever
    probe.request(obstacle_request_text(AddObstacle(Obstacle(5.0, 1.0, 0.3))))
    probe.wait_for(lambda: len(probe.world()) == 2)
    probe.request("add: {id: 7, x_m: 6.5, y_m: -1.25, radius_m: 0.4}")
    probe.wait_for(lambda: 7 in probe.world())
    probe.request(obstacle_request_text(RemoveObstacle(0)))  # the scenario's own goes too
    probe.wait_for(lambda: 0 not in probe.world())
    assert probe.world() == {1: (5.0, 1.0, 0.3), 7: (6.5, -1.25, 0.4)}
    frames = {m.header.frame_id for m in probe.obstacles[-1].markers if m.action == Marker.ADD}
    assert frames == {"odom"}
    probe.wait_for_status(lambda s: s["obstacle_requests"] == "3")
    assert probe.status["obstacle_ids"] == "1,7" and probe.status["obstacles"] == "2"

    # A late joiner (the recorder, the studio page) gets the current world, not the history.
    late = []
    probe.probe.create_subscription(MarkerArray, names.OBSTACLES, late.append, LATCHED)
    probe.wait_for(lambda: bool(late))
    assert len(late) == 1 and {m.id for m in late[0].markers if m.action == Marker.ADD} == {
        1, 7}


def test_bad_requests_are_refused_counted_and_change_nothing(probe):
    published = len(probe.obstacles)
    for text in ("add: {x_m: [1", "add: {x_m: .nan, y_m: 0, radius_m: 1}",
                 '{"add": {"x_m": 0, "y_m": 0, "radius_m": -1}}', "remove: 42",
                 "add: {id: 0, x_m: 1, y_m: 1, radius_m: 1}"):
        probe.request(text)
    probe.wait_for_status(lambda s: s["rejected_obstacle_requests"] == "5")
    assert probe.status["last_rejected_obstacle_request"].startswith("id_in_use: ")
    assert probe.status["obstacle_requests"] == "0" and probe.status["obstacle_ids"] == "0"
    assert len(probe.obstacles) == published, "a refused request republished the world"

    # Too many: the set fills up to the limit, the next add is refused.
    for index in range(MAX_OBSTACLES - 1):
        probe.request(obstacle_request_text(AddObstacle(Obstacle(float(index), 5.0, 0.1))))
    probe.wait_for(lambda: len(probe.world()) == MAX_OBSTACLES)
    probe.request(obstacle_request_text(AddObstacle(Obstacle(0.0, -5.0, 0.1))))
    probe.wait_for_status(lambda s: s["rejected_obstacle_requests"] == "6")
    assert probe.status["last_rejected_obstacle_request"].startswith("too_many: ")
    assert len(probe.world()) == MAX_OBSTACLES

    # The plant still steps.
    probe.commands.publish(Float64MultiArray(data=[1.0, 1.0]))
    probe.wait_for(lambda: len(probe.truth) == 2)


def test_the_clearance_is_measured_against_the_obstacles_of_the_moment(probe):
    probe.wait_for_status(lambda s: float(s["footprint_clearance_m"]) == pytest.approx(
        SCENARIO_CLEARANCE_M, abs=1e-3))
    assert probe.status["obstacle_contact_steps"] == "0"
    # Dropped onto the vehicle: in contact at once, and for the step that follows.
    probe.request("add: {id: 3, x_m: 0.2, y_m: 0.0, radius_m: 0.1}")
    probe.wait_for(lambda: 3 in probe.world())
    probe.commands.publish(Float64MultiArray(data=[0.0, 0.0]))
    probe.wait_for(lambda: len(probe.truth) == 2)
    probe.wait_for_status(lambda s: s["obstacle_contact_steps"] == "1")
    assert float(probe.status["footprint_clearance_m"]) == pytest.approx(-(0.34 + 0.1),
                                                                         abs=1e-3)
    probe.request("remove: 3")
    probe.wait_for(lambda: 3 not in probe.world())
    probe.wait_for_status(lambda s: float(s["footprint_clearance_m"]) > 0.0)
    assert float(probe.status["footprint_clearance_m"]) == pytest.approx(
        SCENARIO_CLEARANCE_M, abs=1e-3)
    assert float(probe.status["min_footprint_clearance_m"]) == pytest.approx(
        -(0.34 + 0.1), abs=1e-3)
    assert not math.isinf(float(probe.status["min_footprint_clearance_m"]))
