"""`epc-ros learn-path`: learn from an elastic obstacle run, then follow the path guided."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from epc_ros.core.files.path_files import load_path_file
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.tools.cli import main as cli
from epc_ros.tools.sim import resolve_scenario, run_scenario

pytestmark = pytest.mark.timeout(400)


@pytest.fixture(scope="session")
def default_run(default_scenario_run) -> Path:
    """The default scenario (wheelchair, elastic, a lateral push past an obstacle)."""
    run_dir, summary = default_scenario_run
    assert summary["plant_exit_code"] == 0 and summary["elastic_ticks"] > 0, summary
    return run_dir


@pytest.fixture(scope="session")
def learned(default_run, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("learned") / "learned_path.yaml"
    assert cli(["learn-path", str(default_run / "bag"), "--out", str(out)]) == 0
    return out


def guided_scenario(learned: Path, directory: Path) -> Path:
    """The default scenario's vehicle, start and obstacle on the learned path; forward only."""
    default = load_scenario(resolve_scenario("default"))
    x, y, yaw = default.start_pose
    document = {
        "name": "wheelchair_learned_path_guided",
        "description": "the path learned from the default run, followed with no lateral input",
        "vehicle": "wheelchair",
        "path_file": str(learned),
        "start": {"x_m": x, "y_m": y, "yaw_rad": yaw},
        "obstacles": [{"x_m": o.x_m, "y_m": o.y_m, "radius_m": o.radius_m}
                      for o in default.obstacles],
        "operator": {"forward_input": 1.0, "start_delay_s": 1.0},
        "duration_s": 20.0,  # past the obstacle (at s = 11 m) and settled
        "step_s": 0.01,
        "parameters": {"controller": dict(default.parameters_for("controller"))},
    }
    path = directory / "learned_guided.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def test_the_learned_path_clears_the_obstacle_with_no_input(default_run, learned, tmp_path):
    path = load_path_file(learned)  # loadable by the controller's path loader
    assert path.spec()["kind"] == "waypoints"
    scenario_file = guided_scenario(learned, tmp_path)
    run_dir = tmp_path / "guided"
    summary = run_scenario(scenario_file, run_dir, plot=False, composed=True)
    assert summary["plant_exit_code"] == 0, summary
    assert summary["elastic_ticks"] == 0          # guided all the way: no lateral input
    assert summary["min_footprint_clearance_m"] > 0.0, summary
    assert not summary["hit_obstacle"]
    assert summary["max_abs_lateral_m"] < 0.05, summary   # tracks the learned path
    assert summary["distance_travelled_m"] > 14.0          # well past the obstacle

    # The report reads the run directory written by `epc-ros sim` and agrees.
    out = tmp_path / "report"
    assert cli(["report", str(run_dir), "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    (row,) = report["trials"]
    assert row["hit_obstacle"] is False and row["returned_to_path"] is True
    assert row["min_footprint_clearance_m"] == pytest.approx(
        summary["min_footprint_clearance_m"], abs=1e-9)
    assert (out / "run.png").stat().st_size > 10_000


def test_the_learned_path_lies_on_the_drive(default_run, learned):
    from epc_ros.tools.learn_path import read_trajectory

    trajectory = read_trajectory(default_run / "bag")
    assert trajectory.topic == "/sim/ground_truth" and trajectory.damage == []
    assert trajectory.heading_rad is not None
    path = load_path_file(learned)
    offset = np.asarray(path.project(trajectory.x_m, trajectory.y_m).lateral_m)
    assert np.max(np.abs(offset)) < 0.03
    s = np.linspace(0.0, path.length_m, 3000)
    sample = path.sample(s)
    curvature = np.asarray(sample.curvature_per_m)
    rate = float(np.max(np.abs(sample.curvature_rate_per_m2)))
    # continuous: between neighbouring samples it changes by no more than its bounded rate
    assert np.max(np.abs(np.diff(curvature))) <= 1.05 * rate * (s[1] - s[0])
    assert rate < 10.0


def test_a_truncated_bag_learns_from_its_readable_part(default_run, learned, tmp_path, capsys):
    bag = tmp_path / "truncated"
    shutil.copytree(default_run / "bag", bag)
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.6)])
    out = tmp_path / "part.yaml"
    assert cli(["learn-path", str(bag), "--out", str(out)]) == 0
    assert "damaged bag" in capsys.readouterr().err
    assert 2.0 < load_path_file(out).length_m < load_path_file(learned).length_m - 2.0


def test_a_copy_written_by_another_tool_learns_the_same_path(default_run, learned, tmp_path):
    from helpers.foreign_bags import copy_as_sqlite3

    foreign = copy_as_sqlite3(default_run / "bag", tmp_path / "sqlite3_copy")
    out = tmp_path / "from_sqlite3.yaml"
    assert cli(["learn-path", str(foreign), "--out", str(out)]) == 0
    assert load_path_file(out).spec() == load_path_file(learned).spec()


def test_unusable_input_is_a_clear_error(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cli(["learn-path", str(empty), "--out", str(tmp_path / "x.yaml")]) == 1
    assert "no storage file in the bag" in capsys.readouterr().err
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not a bag at all")
    assert cli(["learn-path", str(garbage), "--out", str(tmp_path / "x.yaml")]) == 1
    assert "garbage.mcap" in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()
