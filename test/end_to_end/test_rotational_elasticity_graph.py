"""Rotational elasticity in the graph: `epc-ros sim scooter_twist/torque_8nm`, from its bag.

The core test (test/core/test_rotational_elasticity.py) runs every torque level in process;
this is the one graph run of the level above the threshold that settles slowest.
"""

import math

import numpy as np
import pytest

from epc_ros.core.control.elastic import ElasticParameters, elastic_factor
from epc_ros.tools.run_report import load_run_series
from epc_ros.tools.sim import resolve_scenario, run_scenario

pytestmark = pytest.mark.timeout(600)

# config/scooter.yaml: k_tau, k_p_orientation and the elastic_rotation surface.
K_TAU, K_P_ORIENTATION = 0.05, 1.0
ROTATION = ElasticParameters(threshold=5.0, ramp=1.0, max_input=15.0, max_distance_m=3.0)
HOLD_END_S_M = 22.5


def test_a_twist_settles_at_the_formula_and_returns_in_the_graph(tmp_path):
    # (analyse=False: the bag is read once, below; the summary's figures are not checked)
    summary = run_scenario(resolve_scenario("scooter_twist/torque_8nm"), tmp_path, plot=False,
                           composed=True, analyse=False)
    assert summary["plant_exit_code"] == 0, summary
    series = load_run_series(tmp_path / "bag")
    s = series["s_m"]
    held = (s > HOLD_END_S_M - 1.0) & (s <= HOLD_END_S_M)
    torque = float(np.mean(series["torque_input"][held]))
    alpha = float(elastic_factor(torque, float(np.mean(np.abs(series["lateral_m"][held]))),
                                 ROTATION))
    expected = alpha * K_TAU * torque / ((1.0 - alpha) * K_P_ORIENTATION)
    final = float(series["orientation_error_rad"][held][-1])
    assert final == pytest.approx(expected, rel=0.05), (math.degrees(final),
                                                        math.degrees(expected))
    slope = np.polyfit(s[held], series["orientation_error_rad"][held], 1)[0]
    assert abs(slope) < 0.005
    released = np.flatnonzero(series["alpha_rotation"] > 0.0)[-1] + 1
    after = s >= s[released] + 6.0
    assert np.any(after)
    assert np.max(np.abs(series["orientation_error_rad"][after])) < math.radians(1.0)
