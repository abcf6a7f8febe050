"""Issue 20 (5): a studio set-up saved as a scenario runs in `epc-ros sim` (lockstep, composed),
and its bag holds the set-up's path, start pose (ground truth's first sample) and obstacles."""

import math

import pytest
from numpy.testing import assert_allclose
from visualization_msgs.msg import Marker

from epc_ros.bag.run_series import read_run
from epc_ros.core.files.path_files import load_path_yaml
from epc_ros.core.sim.operator_model import OperatorScript
from epc_ros.core.sim.scenario import Obstacle
from epc_ros.core.sim.studio_setup import (
    InitialPose,
    PathFromWaypoints,
    StudioSetup,
    initial_world_pose,
    scenario_yaml,
    setup_path,
)
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.tools.sim import run_scenario

pytestmark = pytest.mark.timeout(600)

# Waypoints as a person clicks them: a gentle left bend.
CLICKS = ((0.0, 0.0), (2.5, 0.1), (5.0, 0.6), (7.5, 1.4), (10.0, 1.8))


def test_a_saved_set_up_runs_with_its_path_start_pose_and_obstacles(tmp_path):
    setup = StudioSetup(
        name="studio_saved", vehicle=VehicleKind.WHEELCHAIR, path=PathFromWaypoints(CLICKS),
        initial_pose=InitialPose(lateral_m=0.3, heading_error_rad=-0.25),
        obstacles=(Obstacle(4.0, 1.9, 0.3), Obstacle(8.0, -0.4, 0.25)),
        # Hands off for 1 s first, as the bundled scenarios: the input arms only once the
        # stick has been neutral for its hold time.
        operator=OperatorScript(forward_input=0.8, start_delay_s=1.0), duration_s=4.0)
    path = setup_path(setup.path)
    scenario_file = tmp_path / "studio_saved.yaml"
    scenario_file.write_text(scenario_yaml(setup, path=path))

    summary = run_scenario(scenario_file, tmp_path / "run", plot=False, composed=True)
    assert summary["plant_exit_code"] == 0 and summary["verdict"] == "pass", summary

    obstacle_messages = []
    recording = read_run(tmp_path / "run" / "bag", path_definition=True, handlers={
        names.OBSTACLES: lambda record: obstacle_messages.append(record.message)})
    # The path: the controller loaded, and recorded, the set-up's smoothed path.
    assert recording.path_definition is not None
    assert load_path_yaml(recording.path_definition) == path
    # The start: ground truth's first sample, at stamp 0, is the set-up's initial pose.
    truth = recording.pose(names.GROUND_TRUTH)
    assert truth is not None and truth.stamps_ns[0] == 0
    x_m, y_m, yaw_rad = initial_world_pose(path, setup.initial_pose)
    assert_allclose([truth.x_m[0], truth.y_m[0]], [x_m, y_m], rtol=0, atol=1e-12)
    assert abs(math.remainder(truth.yaw_rad[0] - yaw_rad, math.tau)) < 1e-12
    assert truth.x_m[-1] > x_m + 1.0, "the scripted person never drove"
    # The obstacles: the latched world, ids 0 and 1, as the set-up placed them.
    assert len(obstacle_messages) == 1
    world = {(m.id, m.pose.position.x, m.pose.position.y, 0.5 * m.scale.x)
             for m in obstacle_messages[0].markers if m.action == Marker.ADD}
    assert world == {(0, 4.0, 1.9, 0.3), (1, 8.0, -0.4, 0.25)}
    assert math.isfinite(summary["min_footprint_clearance_m"])
