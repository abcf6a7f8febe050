"""The Scooter's orientation modes in the graph: `epc-ros sim scooter_orientation/<mode>`.

The core proves each mode in closed loop (test/core/test_orientation_modes.py,
test_waypoint_headings.py); these are the one graph run of each (composed lockstep, the
realistic plant with its steering motors), judged on the plant's ground truth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from epc_ros.core.control.controller import Mode
from epc_ros.core.geometry.path_geometry import path_from_spec
from epc_ros.core.sim.simulation import second_order_response
from epc_ros.tools.run_report import load_run_series
from epc_ros.tools.sim import resolve_scenario, run_scenario

pytestmark = pytest.mark.timeout(600)

# config/scooter.yaml's orientation loop.
K_P_ORIENTATION, K_V_ORIENTATION = 1.0, 2.0


def run(name: str, tmp_path) -> dict[str, np.ndarray]:
    # analyse=False: the bag is read once, here (the summary's fault_ticks is this count).
    summary = run_scenario(resolve_scenario(f"scooter_orientation/{name}"), tmp_path,
                           plot=False, composed=True, analyse=False)
    assert summary["plant_exit_code"] == 0, summary
    series = load_run_series(tmp_path / "bag")
    fault_ticks = int(np.count_nonzero(series["mode"] == int(Mode.FAULT)))
    assert fault_ticks == 0, (fault_ticks, summary)
    moving = series["mode"] != float(Mode.STOPPED.value)
    assert moving.sum() > 1000
    return {key: value[moving] for key, value in series.items()}


def test_world_fixed_turns_the_body_to_the_heading_as_the_linear_loop_predicts(tmp_path):
    heading = 0.5
    series = run("world_fixed", tmp_path)
    theta = series["orientation_error_rad"]
    # theta~ is the body's world error, measured by the controller on the odometry's pose.
    np.testing.assert_allclose(theta, series["yaw_rad"] - heading, atol=0.01)
    # On a line c_d = g_d = 0: theta~'' + k_v theta~' + k_p theta~ = 0 in path length, from
    # theta~ = -0.5, theta~' = 0 (measured 0.46 mrad from it on the lagging drive).
    eta = series["s_m"] - series["s_m"][0]
    expected = second_order_response(eta, theta[0], 0.0, K_P_ORIENTATION, K_V_ORIENTATION)
    assert np.max(np.abs(theta - expected)) < 0.005
    assert abs(series["yaw_rad"][-1] - heading) < 0.005
    assert np.max(np.abs(series["lateral_m"])) < 0.01


def test_free_keeps_its_angle_without_torque_and_a_twist_turns_it(tmp_path):
    series = run("free", tmp_path)
    s, yaw = series["s_m"], series["yaw_rad"]
    before = (s > 1.0) & (s < 2.8)
    after = s > 7.0
    assert np.ptp(yaw[before]) < 0.02 and abs(np.mean(yaw[before]) - 0.3) < 0.02
    assert np.ptp(yaw[after]) < 0.005  # no spring: it keeps the angle the twist gave it
    assert np.mean(yaw[after]) - np.mean(yaw[before]) > math.radians(15.0)
    assert np.max(np.abs(series["lateral_m"])) < 0.02


def test_waypoint_headings_turn_the_body_along_the_paths_spline(tmp_path):
    scenario = yaml.safe_load(resolve_scenario(
        "scooter_orientation/waypoint_headings").read_text())
    headings = path_from_spec(scenario["path"]).heading_profile
    series = run("waypoint_headings", tmp_path)
    wanted = headings.evaluate(series["s_m"])[0]
    np.testing.assert_allclose(series["orientation_error_rad"], series["yaw_rad"] - wanted,
                               atol=0.01)
    # From 5.5 m on (the start's 0.15 rad error has decayed to 4 mrad by then, as
    # theta~'' + 2 theta~' + theta~ = 0 predicts):
    late = series["s_m"] > 5.5
    assert np.ptp(wanted[late]) > 0.3  # the wanted heading swings...
    assert np.max(np.abs(series["yaw_rad"] - wanted)[late]) < 0.01  # ...and the body follows
    assert np.max(np.abs(series["lateral_m"])) < 0.01
