"""Scenario files: every bundled one loads; bad ones give one message with file and line."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from epc_ros.core.sim.operator_behaviour import WalkingPace, forward_push_force_n
from epc_ros.core.sim.scenario import (
    PlantNodeParameters,
    ScenarioError,
    bundled_scenario_files,
    load_scenario,
    load_scenario_yaml,
    resolve_scenario_file,
)
from epc_ros.core.vehicle import VehicleKind

SCENARIOS = Path(__file__).resolve().parents[2] / "config" / "scenarios"
BUNDLED = bundled_scenario_files(SCENARIOS)

MINIMAL = """\
name: minimal
vehicle: wheelchair
path: {kind: line, length_m: 10.0}
duration_s: 5.0
"""


@pytest.mark.parametrize("file", BUNDLED, ids=lambda f: str(f.relative_to(SCENARIOS)))
def test_every_bundled_scenario_loads(file):
    scenario = load_scenario(file)
    assert scenario.name
    assert scenario.step_count >= 1
    assert scenario.vehicle in VehicleKind
    assert (scenario.pace is not None) == (scenario.vehicle is VehicleKind.SCOOTER)


def test_the_bundled_set_is_complete():
    names = {load_scenario(f).name for f in BUNDLED}
    assert "wheelchair_sine_obstacle" in names
    assert load_scenario(SCENARIOS / "default.yaml").name == "wheelchair_sine_obstacle"
    assert {"wheelchair_line_guided", "wheelchair_sine_guided", "scooter_line_obstacle"} <= names
    assert {f"wheelchair_methods_method{m}" for m in (1, 2, 3)} <= names
    hidden = [f for f in BUNDLED if f.parent.name == "scooter_hidden_paths"]
    assert len(hidden) == 12
    methods = [load_scenario(SCENARIOS / f"wheelchair_methods_method{m}.yaml")
               for m in (1, 2, 3)]
    assert [s.parameters_for("controller")["normal_input_method"] for s in methods] == [1, 2, 3]
    assert len({s.operator for s in methods}) == 1, "the three methods get the same input"


@pytest.mark.parametrize("name", ["wheelchair_line_guided", "wheelchair_sine_guided"])
def test_guided_runs_start_45_degrees_off_the_path(name):
    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    tangent = float(scenario.path.sample(0.0).tangent_rad)
    assert_allclose(scenario.start_pose[2] - tangent, math.pi / 4)
    assert scenario.operator.pushes == ()


def test_path_relative_positions_resolve_to_the_world():
    text = MINIMAL.replace("path: {kind: line, length_m: 10.0}",
                           "path: {kind: line, length_m: 10.0, heading_rad: 1.5707963267948966}")
    text += ("start: {s_m: 2.0, lateral_m: 0.5, heading_error_rad: 0.1}\n"
             "obstacles: [{s_m: 4.0, lateral_m: -1.0, radius_m: 0.3}, "
             "{x_m: 1.0, y_m: 2.0, radius_m: 0.2}]\n")
    scenario = load_scenario_yaml(text)
    assert_allclose(scenario.start_pose, (-0.5, 2.0, math.pi / 2 + 0.1), atol=1e-9)
    assert_allclose([scenario.obstacles[0].x_m, scenario.obstacles[0].y_m], [1.0, 4.0],
                    atol=1e-9)
    assert scenario.obstacles[1].radius_m == 0.2


def test_path_file_is_relative_to_the_scenario(tmp_path):
    (tmp_path / "paths").mkdir()
    (tmp_path / "paths" / "p.yaml").write_text("kind: line\nlength_m: 7.0\n")
    file = tmp_path / "s.yaml"
    file.write_text(MINIMAL.replace("path: {kind: line, length_m: 10.0}",
                                    "path_file: paths/p.yaml"))
    assert load_scenario(file).path.length_m == pytest.approx(7.0)


def test_defaults():
    scenario = load_scenario_yaml(MINIMAL)
    assert scenario.step_s == 0.01 and scenario.step_ns == 10_000_000
    assert scenario.step_count == 500
    assert scenario.realtime is False
    assert scenario.start_pose == (0.0, 0.0, 0.0)
    assert scenario.parameters_for("controller") == {}


BAD = [
    # (what, text to append or replace, line, words in the message)
    ("unknown top key", MINIMAL + "colour: red\n", 5, "unknown key 'colour'"),
    ("NaN", MINIMAL.replace("duration_s: 5.0", "duration_s: .nan"), 4, "finite"),
    ("negative radius", MINIMAL + "obstacles:\n  - {x_m: 1.0, y_m: 0.0, radius_m: -0.2}\n", 6,
     "radius_m must be > 0"),
    ("malformed YAML", MINIMAL + "operator: {forward_input: 1.0\n", 6, "invalid YAML"),
    ("unknown operator key", MINIMAL + "operator:\n  forward_input: 1.0\n  speed: 2\n", 7,
     "unknown key 'speed'"),
    ("unknown push key", MINIMAL + "operator:\n  pushes:\n    - start_s_m: 1.0\n"
     "      end_s_m: 5.0\n      magnitude: 0.5\n      force: 1\n", 10, "unknown key 'force'"),
    ("bad path field", MINIMAL.replace("length_m: 10.0", "length_m: -1.0"), 3, "path"),
    ("two path sources", MINIMAL + "path_file: x.yaml\n", 1, "exactly one"),
    ("joystick out of range", MINIMAL + "operator:\n  forward_input: 1.5\n", 6, "<= 1"),
    ("pace on a wheelchair", MINIMAL + "operator:\n  pace: {speed_mps: 1.0}\n", 6,
     "scooter only"),
    ("unknown vehicle", MINIMAL.replace("vehicle: wheelchair", "vehicle: bicycle"), 2,
     "vehicle must be one of"),
    ("start off the path", MINIMAL + "start: {s_m: 20.0}\n", 5, "must lie on the path"),
    ("mixed start", MINIMAL + "start: {s_m: 1.0, x_m: 0.0}\n", 5, "not a mix"),
    ("bad expectation", MINIMAL + "expect: {fast: 1.0}\n", 5, "unknown key 'fast'"),
    ("bad parameter value", MINIMAL + "parameters:\n  controller:\n    k: {a: 1}\n", 7,
     "parameters.controller.k"),
    ("string number", MINIMAL.replace("duration_s: 5.0", "duration_s: 1e3"), 4, "1.0e3"),
    ("empty", "", 1, "empty"),
]


@pytest.mark.parametrize("what, text, line, words", BAD, ids=[case[0] for case in BAD])
def test_bad_scenarios_name_file_and_line(tmp_path, what, text, line, words):
    file = tmp_path / "bad.yaml"
    file.write_text(text)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(file)
    message = str(caught.value)
    assert message.startswith(f"{file}:{line}: "), message
    assert words in message
    assert "\n" not in message


def test_a_broken_path_file_is_reported_at_its_own_line(tmp_path):
    (tmp_path / "p.yaml").write_text("kind: line\nlength_m: .nan\n")
    file = tmp_path / "s.yaml"
    file.write_text(MINIMAL.replace("path: {kind: line, length_m: 10.0}", "path_file: p.yaml"))
    with pytest.raises(ScenarioError, match=r"p\.yaml:2: .*path_file of"):
        load_scenario(file)


def test_resolve_scenario_file_by_name_or_path(tmp_path):
    assert resolve_scenario_file("", [SCENARIOS]) == SCENARIOS / "default.yaml"
    assert resolve_scenario_file("wheelchair_line_guided", [SCENARIOS]).name == (
        "wheelchair_line_guided.yaml")
    assert resolve_scenario_file("scooter_hidden_paths/left_90_trial1", [SCENARIOS]).is_file()
    own = tmp_path / "mine.yaml"
    own.write_text(MINIMAL)
    assert resolve_scenario_file(str(own), [SCENARIOS]) == own
    with pytest.raises(FileNotFoundError, match="nothing_here"):
        resolve_scenario_file("nothing_here", [SCENARIOS])


def test_plant_parameters_chain_topics():
    assert PlantNodeParameters().chain_topics(VehicleKind.WHEELCHAIR)[-1] == "cmd_vel"
    assert PlantNodeParameters(graph_topics="").chain_topics(VehicleKind.SCOOTER) == ()
    assert PlantNodeParameters(graph_topics="none").chain_topics(VehicleKind.SCOOTER) == ()
    assert PlantNodeParameters(graph_topics="a, b").chain_topics(VehicleKind.SCOOTER) == (
        "a", "b")
    with pytest.raises(ValueError, match="lockstep_watchdog_s"):
        PlantNodeParameters(lockstep_watchdog_s=0.0)


@pytest.mark.parametrize("scripted, speed, expected", [
    (0.0, 0.0, 0.0),          # hands off: no push at all
    (9.0, 0.65, 9.0),         # at pace: the feed-forward only
    (9.0, 0.0, 35.0),         # slow: pushes harder
    (9.0, 3.0, 0.0),          # far too fast: lets it roll, never pulls
    (30.0, 0.0, 40.0),        # capped
])
def test_forward_push_regulates_walking_speed(scripted, speed, expected):
    pace = WalkingPace(speed_mps=0.65, gain_n_per_mps=40.0, max_force_n=40.0)
    assert forward_push_force_n(pace, scripted, speed) == pytest.approx(expected)


def test_walking_pace_rejects_bad_values():
    with pytest.raises(ValueError, match="speed_mps"):
        WalkingPace(speed_mps=float("nan"))
    with pytest.raises(ValueError, match="finite"):
        forward_push_force_n(WalkingPace(), 9.0, float("inf"))
