"""The Scooter scenario as `epc-ros sim --composed` runs it: the whole graph in one process."""

import pytest

from epc_ros.core.sim.scenario import load_scenario
from epc_ros.tools.sim import resolve_scenario, run_scenario

from helpers.stops import assert_stops_within_deceleration

pytestmark = pytest.mark.timeout(600)


def test_scooter_passes_the_obstacle_and_returns_to_the_path(tmp_path):
    scenario_file = resolve_scenario("scooter_line_obstacle")
    summary = run_scenario(scenario_file, tmp_path, plot=False, composed=True)
    assert summary["plant_exit_code"] == 0, summary
    # The end-of-path stop (and every other) within 1.1 x a_max on the ground truth: was
    # 4.6 m/s^2 with the splay all at once while the person walked on behind.
    assert_stops_within_deceleration(summary, load_scenario(scenario_file))
    assert summary["elastic_ticks"] > 0, summary
    assert not summary["hit_obstacle"], summary
    assert summary["min_footprint_clearance_m"] > 0.0, summary
    assert summary["max_abs_lateral_3m_after_release_m"] < 0.05, summary
    assert abs(summary["final_lateral_m"]) < 0.01, summary
