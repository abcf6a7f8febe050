"""The Scooter's free mode in the graph: `epc-ros sim scooter_free/combined`, from its bag.

The core test (test/core/test_scooter_free_mode.py) runs the pure twist, the pure push and
both in process; this is the one graph run, of both at once: the person walks the Scooter
forward, pushes left and twists, and it turns about the free body's ICR, on the line
through the handle normal to the push. `epc-ros rerun` of the bag gives the recorded
commands (the free mode reads nothing the offline re-run lacks).
"""

import math

import numpy as np
import pytest

from epc_ros.core.control.free_mode import FreeModeParameters
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry
from epc_ros.tools import rerun as rerun_tool
from epc_ros.tools.sim import resolve_scenario, run_scenario

from helpers import free_mode as measure

pytestmark = pytest.mark.timeout(600)

FREE = FreeModeParameters()
HANDLE = np.asarray(FREE.handle_position_m)


def test_a_push_and_a_twist_turn_the_scooter_about_the_free_body_icr_in_the_graph(tmp_path):
    summary = run_scenario(resolve_scenario("scooter_free/combined"), tmp_path, plot=False,
                           composed=True)
    assert summary["plant_exit_code"] == 0, summary
    run = measure.from_bag(tmp_path / "bag")
    onset = measure.onset_index(run, FREE)
    reach = measure.reach_index(run, FREE, math.radians(0.5))
    reach_s = float(run.time_s[reach] - run.time_s[onset])
    assert reach_s < math.pi / ScooterGeometry().steering_rate_limit_rad_per_s, reach_s
    assert float(np.max(measure.inconsistency(run)[onset:])) < 1e-9
    settled = reach + 10  # the true motion follows the wheels within 0.1 s
    errors, distances = [], []
    for k in range(settled, len(run.time_s)):
        expected = measure.expected_icr(run.intent[k - 1], FREE)
        assert np.linalg.norm(measure.wheel_icr(run.steering_rad[k]) - expected) < 0.02
        errors.append(float(np.linalg.norm(measure.true_icr(run, k) - expected)))
        distances.append(float(np.linalg.norm(expected - HANDLE)))
    assert len(errors) > 100 and max(errors) < 0.05, max(errors)
    assert 0.1 < min(distances) and max(distances) < 2.0
    assert run.yaw_rad[-1] - run.yaw_rad[onset] > math.radians(20.0)
    rerun = rerun_tool.rerun(tmp_path / "bag")
    assert rerun.ticks >= len(run.time_s) and rerun.mode_mismatches == 0
    assert rerun.max_command_difference <= 1e-9, rerun.max_command_difference
