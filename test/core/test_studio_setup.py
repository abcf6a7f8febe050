"""A studio set-up saved as a scenario: loaded back, it is the same path, start and obstacles."""

import math
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from epc_ros.core.control.path_following import frenet_state
from epc_ros.core.files.path_files import load_path_file
from epc_ros.core.geometry.path_from_poses import guiding_path_from_poses
from epc_ros.core.geometry.path_geometry import path_from_spec
from epc_ros.core.sim.obstacles import MAX_OBSTACLES
from epc_ros.core.sim.operator_behaviour import StopReaction, WalkingPace
from epc_ros.core.sim.operator_model import LateralPush, OperatorScript
from epc_ros.core.sim.scenario import Obstacle, load_scenario, load_scenario_yaml
from epc_ros.core.sim.studio_setup import (
    HANDS_OFF,
    InitialPose,
    PathFromSpec,
    PathFromWaypoints,
    SetupError,
    StudioSetup,
    initial_world_pose,
    scenario_document,
    scenario_yaml,
    setup_path,
)
from epc_ros.core.vehicle import VehicleKind

ROOT = Path(__file__).resolve().parents[2]
CLICKS = ((0.0, 0.0), (3.0, 0.2), (6.0, 1.0), (9.0, 1.2), (12.0, 0.8))
SINE = {"kind": "sine", "amplitude_m": 0.5, "wavelength_m": 8.0, "length_x_m": 24.0}


@pytest.mark.parametrize("heading_rad", [0.0, math.pi / 2, -2.5])
def test_the_initial_pose_is_left_of_and_turned_from_the_tangent(heading_rad):
    line = path_from_spec({"kind": "line", "start_xy": [1.0, 2.0], "heading_rad": heading_rad,
                           "length_m": 10.0})
    x, y, yaw = initial_world_pose(line, InitialPose(lateral_m=0.5, heading_error_rad=0.3))
    # The normal is the tangent turned +90 degrees: left of the direction of travel.
    assert_allclose([x, y], [1.0 - 0.5 * math.sin(heading_rad), 2.0 + 0.5 * math.cos(heading_rad)],
                    atol=1e-12)
    assert yaw == pytest.approx(heading_rad + 0.3, abs=1e-12)


@pytest.mark.parametrize("lateral_m, heading_error_rad", [(0.4, 0.35), (-0.7, -1.2), (0, 0)])
def test_the_controller_reads_the_initial_pose_back_as_its_y_and_heading_error(
        lateral_m, heading_error_rad):
    sine = path_from_spec(SINE)  # curved at s = 0 (the sine's steepest point)
    pose = initial_world_pose(sine, InitialPose(lateral_m, heading_error_rad))
    state = frenet_state(sine, pose[0], pose[1], pose[2], s_hint_m=0.0)
    assert state.s_m == pytest.approx(0.0, abs=1e-6)
    assert state.lateral_m == pytest.approx(lateral_m, abs=1e-6)
    assert state.heading_error_rad == pytest.approx(heading_error_rad, abs=1e-6)


def _setup(path, **fields):
    defaults = {"name": "studio_session", "vehicle": VehicleKind.WHEELCHAIR, "path": path,
                "initial_pose": InitialPose(0.3, -0.2),
                "obstacles": (Obstacle(5.0, 0.4, 0.25), Obstacle(9.5, 2.0, 0.5))}
    return StudioSetup(**{**defaults, **fields})


@pytest.mark.parametrize("source", [
    PathFromSpec(SINE, "an inline sine"),
    PathFromSpec(load_path_file(ROOT / "config" / "paths" / "corridor_waypoints.yaml").spec(),
                 "bundled corridor_waypoints"),
    PathFromWaypoints(CLICKS),
], ids=["spec", "bundled path file", "clicked waypoints"])
def test_loaded_back_the_scenario_has_the_same_path_start_and_obstacles(source, tmp_path):
    setup = _setup(source)
    path = setup_path(source)
    file = tmp_path / "saved.yaml"
    file.write_text(scenario_yaml(setup))
    scenario = load_scenario(file)
    assert scenario.path == path  # the same spec, so the identical path
    assert scenario.path_spec == path.spec()
    assert scenario.start_pose == initial_world_pose(path, setup.initial_pose)  # bit for bit
    assert scenario.obstacles == setup.obstacles
    assert scenario.vehicle is VehicleKind.WHEELCHAIR and scenario.name == "studio_session"
    assert not scenario.realtime and scenario.duration_s == 30.0 and scenario.step_s == 0.01
    assert scenario.operator == HANDS_OFF and scenario.parameters == {}


def test_clicked_waypoints_become_the_path_the_controller_makes_of_them():
    drawn = setup_path(PathFromWaypoints(CLICKS))
    # What the controller's epc/path handler builds from the same poses.
    expected = guiding_path_from_poses([p[0] for p in CLICKS], [p[1] for p in CLICKS]).path
    assert drawn == expected
    assert max(abs(drawn.project(x, y).lateral_m) for x, y in CLICKS) <= 0.02
    assert drawn.spec()["kind"] == "waypoints"


def test_the_script_parameters_and_pace_survive_the_round_trip():
    operator = OperatorScript(
        forward_input=30.0, start_delay_s=0.5, stop_time_s=12.0, tremor_amplitude=0.4,
        tremor_frequency_hz=9.0, seed=3,
        pushes=(LateralPush(2.0, 6.0, 12.0, ramp_m=1.0, torque=1.5),),
        stop_reaction=StopReaction(notice_s=0.4, hold_s=1.2, stopped_speed_mps=0.03))
    pace = WalkingPace(speed_mps=0.8, gain_n_per_mps=30.0, max_force_n=45.0)
    setup = _setup(PathFromSpec(SINE), vehicle=VehicleKind.SCOOTER, operator=operator,
                   pace=pace, duration_s=12.5, step_s=0.02,
                   parameters={"controller": {"scooter.k_f": 0.03, "normal_input_method": 2}})
    scenario = load_scenario_yaml(scenario_yaml(setup))
    assert scenario.operator == operator and scenario.pace == pace
    assert scenario.duration_s == 12.5 and scenario.step_s == 0.02
    assert scenario.parameters_for("controller") == {"scooter.k_f": 0.03,
                                                     "normal_input_method": 2}


def test_the_document_says_where_the_path_came_from():
    assert "bundled sine_slalom" in scenario_document(
        _setup(PathFromSpec(SINE, "bundled sine_slalom")))["description"]
    assert "5 clicked waypoints" in scenario_document(
        _setup(PathFromWaypoints(CLICKS)))["description"]


@pytest.mark.parametrize("build, words", [
    (lambda: PathFromWaypoints(((0.0, 0.0), (1.0, 0.0))), "3 to 500 waypoints"),
    (lambda: PathFromWaypoints(((0.0, 0.0), (1.0, math.nan), (2.0, 0.0))), "waypoint 1 y_m"),
    (lambda: InitialPose(lateral_m=math.inf), "lateral_m"),
    (lambda: InitialPose(heading_error_rad=3.5), "heading_error_rad"),
    (lambda: _setup(PathFromSpec(SINE), name=""), "name"),
    (lambda: _setup(PathFromSpec(SINE), obstacles=(Obstacle(0.0, 0.0, 0.0),)), "radius_m"),
    (lambda: _setup(PathFromSpec(SINE), obstacles=(Obstacle(math.nan, 0.0, 1.0),)), "x_m"),
    (lambda: _setup(PathFromSpec(SINE), obstacles=(Obstacle(0.0, 0.0, 0.1),) * (
        MAX_OBSTACLES + 1)), "at most 64"),
    (lambda: _setup(PathFromSpec(SINE), pace=WalkingPace()), "scooter only"),
    (lambda: _setup(PathFromSpec(SINE), duration_s=0.001), "duration_s"),
    (lambda: _setup(PathFromSpec(SINE), step_s=0.0), "step_s"),
])
def test_an_invalid_set_up_is_refused_naming_the_field(build, words):
    with pytest.raises(SetupError, match=words):
        build()


@pytest.mark.parametrize("source, words", [
    (PathFromWaypoints(((0.0, 0.0), (1.0, 0.0), (0.2, 0.1))), "the drawn path: a cusp"),
    (PathFromSpec({"kind": "spiral"}, "a typo"), "the path a typo"),
    (PathFromSpec({"kind": "line", "length_m": -1.0}), "the path spec"),
])
def test_a_path_that_cannot_be_built_is_refused_with_the_reason(source, words):
    with pytest.raises(SetupError, match=words):
        setup_path(source)
    with pytest.raises(SetupError, match=words):
        scenario_yaml(_setup(source))
