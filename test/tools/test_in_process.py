"""The in-process runner gives a graph run's figures: the default scenario, lockstep.

The graph run is the session's shared one (``default_scenario_run``): its summary is what
`epc-ros sim` printed from the recorded bag; the in-process run's is computed by the same
``run_report.summarize_series`` from the arrays the runner returns.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epc_ros.tools.in_process import run_in_process
from epc_ros.tools.run_report import load_run_series, summarize_series
from epc_ros.tools.sim import resolve_scenario

TOLERANCE = 1e-6


@pytest.fixture(scope="module")
def in_process_default():
    return run_in_process(resolve_scenario("default"))


def test_graph_figures_to_1e_6(default_scenario_run, in_process_default):
    _run_dir, graph = default_scenario_run
    assert graph["verdict"] == "pass"
    ours = summarize_series(in_process_default.series, in_process_default.scenario)
    compared = 0
    for key, value in ours.items():
        if key not in graph:
            continue
        expected = graph[key]
        if isinstance(value, float) and math.isnan(value):
            assert expected is None or math.isnan(float(expected)), key
        elif isinstance(value, (bool, list, str)):
            assert value == expected, key
        else:
            assert value == pytest.approx(expected, abs=TOLERANCE), key
        compared += 1
    assert compared >= 15 and ours["elastic_ticks"] > 0


def test_every_tick_matches_the_recorded_bag(default_scenario_run, in_process_default):
    run_dir, _graph = default_scenario_run
    recorded = load_run_series(run_dir / "bag")
    ours = in_process_default.series
    for key in ("s_m", "lateral_m", "heading_error_rad", "alpha_translation", "normal_input",
                "speed_mps", "x_m", "y_m", "yaw_rad"):
        assert len(ours[key]) == len(recorded[key]), key
        assert np.max(np.abs(ours[key] - recorded[key])) <= TOLERANCE, key
