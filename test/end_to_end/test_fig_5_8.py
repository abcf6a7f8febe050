"""Thesis Fig. 5.8 as the thesis ran it (section 5.3), in the graph.

The method-2 run (`fig_5_8/method2`: from -45 deg on a line, the person pushing to deviate
and stay off the path) is recorded; its joystick stream is then played into methods 1 and 3
(`epc-ros sim fig_5_8/methodN --input-from <method-2 bag>`: the simulated person plays the
recording sample for step). Method 1 reads the forward push's normal component as a push
off the path, so the deviation feeds itself: it is still growing when the run ends, far
beyond method 2's; method 3 (the vehicle-normal input projected on the path normal) deviates
no more than method 2.
"""

from __future__ import annotations

import numpy as np
import pytest

from epc_ros.bag.recorded_input import read_recorded_input
from epc_ros.core.vehicle import VehicleKind
from epc_ros.tools.run_report import load_run_series
from epc_ros.tools.sim import resolve_scenario, run_scenario

pytestmark = pytest.mark.timeout(900)


def test_the_method_2_stream_replayed_into_methods_1_and_3_gives_fig_5_8(tmp_path):
    runs = {}
    for method in (2, 1, 3):
        run_dir = tmp_path / f"method{method}"
        summary = run_scenario(
            resolve_scenario(f"fig_5_8/method{method}"), run_dir, plot=False, composed=True,
            input_bag=None if method == 2 else tmp_path / "method2" / "bag")
        assert summary["plant_exit_code"] == 0, summary
        assert summary["fault_ticks"] == 0, summary
        runs[method] = run_dir / "bag"
    # The same stream in all three runs, stamp for stamp.
    recorded = read_recorded_input(runs[2], VehicleKind.WHEELCHAIR)
    assert recorded.hold_ns > 0 and len(recorded.stamps_ns) > 1000
    assert max(sample[1] for sample in recorded.samples) == pytest.approx(1.0)
    for method in (1, 3):
        assert read_recorded_input(runs[method], VehicleKind.WHEELCHAIR) == recorded

    y = {method: np.abs(load_run_series(bag)["lateral_m"]) for method, bag in runs.items()}
    peak_2 = float(y[2].max())
    assert peak_2 > 1.0  # method 2 deviates and stays off the path
    # Method 1: still increasing at the end (over its last second), and past twice method
    # 2's peak.
    last_second = y[1][-101:]
    assert np.all(np.diff(last_second) > 0.0)
    assert y[1][-1] > 2.0 * peak_2
    # Method 3: its peak at most method 2's.
    assert float(y[3].max()) <= peak_2
