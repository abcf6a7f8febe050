"""The elastic feel as the graph runs it: two steady points per vehicle on the core curve.

One lockstep `epc-ros sim --composed` run per vehicle (deployed config): a line, two held
lateral inputs one after the other; the ground-truth deviation over each plateau's last metres
must be ``steady_deviation`` of the deployed surface within 2 % (test/core/test_elastic_feel.py
checks the same curve in process).
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from epc_ros.core.control.elastic import ElasticParameters, steady_deviation
from epc_ros.graph.nodes import node_block
from epc_ros.tools.run_report import load_run_series
from epc_ros.tools.sim import run_scenario

pytestmark = pytest.mark.timeout(900)

CONFIG = Path(__file__).resolve().parents[2] / "config"
# The plateaus (path length, m): each window starts where the deviation has settled to within
# 1 % of its steady value (measured: 7 m after the first push on the Scooter, 5 m on the
# wheelchair; 3 m after the second, from the first plateau) and ends before the push ramps
# down (its last ramp_m), on a 24 m line (a 40 m line and 52 s before: the suite's two
# longest graph runs).
SECOND_PUSH_S_M = 11.0
FIRST_WINDOW_M = (8.0, 10.0)
SECOND_WINDOW_M = (15.5, 18.5)

# vehicle: (first input, second input, operator block extras, k_p's name, run length s).
# Each run ends about 2 m past the second window (measured in process: it ends at 25.7 s on
# the wheelchair, 29.9 s on the Scooter; at 28 s and 33 s they are at s = 20.4 m and 20.6 m).
CASES = {
    "wheelchair": (0.4, 0.8, {"forward_input": 1.0}, "k_p", 28.0),
    "scooter": (12.0, 24.0, {"forward_input": 9.0,
                             "pace": {"speed_mps": 0.65, "gain_n_per_mps": 40.0,
                                      "max_force_n": 40.0}}, "k_p_lateral", 33.0),
}


def _scenario(vehicle, first, second, extras, duration_s):
    operator = {"start_delay_s": 1.0, **extras, "pushes": [
        {"start_s_m": 1.0, "end_s_m": SECOND_PUSH_S_M, "magnitude": first, "ramp_m": 1.0},
        {"start_s_m": SECOND_PUSH_S_M, "end_s_m": 100.0, "magnitude": second, "ramp_m": 1.0}]}
    return {"name": f"{vehicle}_elastic_feel", "description": "two held lateral inputs",
            "vehicle": vehicle,
            "path": {"kind": "line", "start_xy": [0.0, 0.0], "heading_rad": 0.0,
                     "length_m": 24.0},
            "start": {"s_m": 0.0, "lateral_m": 0.0, "heading_error_rad": 0.0},
            "operator": operator, "duration_s": duration_s, "step_s": 0.01}


@pytest.mark.parametrize("vehicle", sorted(CASES))
def test_two_steady_points_of_the_graph_lie_on_the_core_curve(vehicle, tmp_path):
    first, second, extras, k_p_name, duration_s = CASES[vehicle]
    scenario_file = tmp_path / "scenario.yaml"
    scenario_file.write_text(yaml.safe_dump(_scenario(vehicle, first, second, extras,
                                                      duration_s)))
    # (analyse=False: the bag is read once, below; the summary's figures are not checked)
    summary = run_scenario(scenario_file, tmp_path / "run", plot=False, composed=True,
                           analyse=False)
    assert summary["plant_exit_code"] == 0, summary
    series = load_run_series(tmp_path / "run" / "bag")
    block = node_block(yaml.safe_load((CONFIG / f"{vehicle}.yaml").read_text()), "controller")
    surface = ElasticParameters(**block["elastic_translation"])
    law = block[vehicle]
    s, lateral = series["s_m"], series["lateral_m"]
    for value, (low, high) in ((first, FIRST_WINDOW_M), (second, SECOND_WINDOW_M)):
        window = (s >= low) & (s < high)
        assert np.count_nonzero(window) > 50, (value, s.max())
        measured = float(np.mean(lateral[window]))
        predicted = steady_deviation(value, surface, k_p=law[k_p_name], k_f=law["k_f"],
                                     saturation_m=law["max_restoring_deviation_m"])
        assert measured == pytest.approx(predicted, rel=0.02), (vehicle, value, measured)
