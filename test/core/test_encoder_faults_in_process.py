"""A stuck or slipping glide-wheel encoder, in process: the campaign's Scooter encoder faults
(tools/faults.py SCOOTER_SCHEDULE) without DDS or a loaded machine.

The odometry's residual test excludes the wheel that disagrees with the other constraints,
so the pose stays on the ground truth and the controller neither stops nor brakes: nothing
decelerates. (In a loaded realtime campaign the same fault once peaked at 2.1-2.7 m/s^2: the
odometry node fell 0.7-1 s behind, and the stale pose's blind stop braked, which is the
realtime graph's starvation, not the encoder's.)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from epc_ros.core.analysis.run_metrics import DECELERATION_TOLERANCE, peak_deceleration
from epc_ros.core.control.controller import ControllerParameters, Mode
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.tools.in_process import run_in_process
from epc_ros.tools.sim import resolve_scenario

ONSET_NS, DURATION_NS = 5_500_000_000, 1_500_000_000  # as the campaign's schedule
SLIP_FACTOR = 3.0


def _faulted_run(kind: str, wheel: int):
    scenario_file = resolve_scenario("scooter_faults")
    scenario = dataclasses.replace(load_scenario(scenario_file), duration_s=8.0)
    onset: dict[str, float] = {}

    def fault(stamp_ns, glide):
        if ONSET_NS <= stamp_ns < ONSET_NS + DURATION_NS:
            start = onset.setdefault("position", float(glide[wheel]))
            glide[wheel] = start if kind == "stuck" else start + SLIP_FACTOR * (
                glide[wheel] - start)
        return glide

    return run_in_process(scenario_file, scenario=scenario, encoder_fault=fault)


@pytest.mark.parametrize(("kind", "wheel"), [("stuck", 0), ("slip", 2)])
def test_a_faulty_glide_encoder_neither_stops_nor_brakes_the_scooter(kind, wheel):
    run = _faulted_run(kind, wheel)
    series = run.series
    truth_s = series["truth_time_s"]
    during = (truth_s >= ONSET_NS / 1e9) & (truth_s < 8.0)
    # It rolls at walking pace when the fault comes (a wheel that does not turn shows none).
    speed = np.hypot(np.diff(series["x_m"]), np.diff(series["y_m"])) / np.diff(truth_s)
    assert speed[np.searchsorted(truth_s, ONSET_NS / 1e9)] > 0.4
    state_s = series["state_time_s"]
    ticks = state_s >= ONSET_NS / 1e9
    assert set(series["mode"][ticks].astype(int)) <= {int(Mode.GUIDED), int(Mode.ELASTIC)}
    bar = DECELERATION_TOLERANCE * ControllerParameters().max_deceleration_mps2
    assert peak_deceleration(truth_s[during], series["x_m"][during],
                             series["y_m"][during]) <= bar
    # The vehicle stayed on the line (y = 0 in the world), and so did the pose it was steered by.
    assert np.max(np.abs(series["y_m"][during])) < 0.02
    assert np.max(np.abs(series["lateral_m"][ticks])) < 0.02
