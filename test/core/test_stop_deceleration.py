"""The stop check shared by the scenario tests, `make scenarios` and `make faults`: the peak
50 ms moving average of the tracked point's deceleration against 1.1 x a_max."""

import math

import numpy as np
import pytest

from epc_ros.core.analysis.run_metrics import (
    DECELERATION_TOLERANCE,
    DecelerationCheck,
    check_deceleration,
    deceleration_limit_mps2,
    peak_deceleration,
)
from epc_ros.core.control.controller import ControllerParameters

STEP_S = 0.01


def _braking_run(speed_mps: float, deceleration_mps2: float, *, cruise_s: float = 1.0,
                 rest_s: float = 1.0):
    """Positions (m) along x at 100 Hz: cruise, brake uniformly to rest, stand."""
    brake_s = speed_mps / deceleration_mps2
    t = np.arange(0.0, cruise_s + brake_s + rest_s, STEP_S)
    braking = np.clip(t - cruise_s, 0.0, brake_s)
    x = speed_mps * np.minimum(t, cruise_s) + speed_mps * braking - 0.5 * deceleration_mps2 * (
        braking ** 2)
    return t, x, np.zeros_like(t)


def test_a_uniform_brake_peaks_at_its_deceleration():
    t, x, y = _braking_run(0.8, 1.2)
    assert peak_deceleration(t, x, y) == pytest.approx(1.2, rel=0.02)


def test_a_one_sample_jolt_is_averaged_over_the_window():
    # 0.1 m/s lost within one 10 ms step: 10 m/s^2 for a tick, 2 m/s^2 over 50 ms.
    t = np.arange(0.0, 1.0, STEP_S)
    speed = np.where(t < 0.5, 0.6, 0.5)
    x = np.concatenate([[0.0], np.cumsum(speed[:-1] * STEP_S)])
    assert peak_deceleration(t, x, np.zeros_like(t)) == pytest.approx(2.0, rel=0.05)


def test_a_run_that_never_slows_down_has_no_deceleration():
    t = np.arange(0.0, 2.0, STEP_S)
    assert peak_deceleration(t, 0.5 * t, np.zeros_like(t)) == 0.0
    assert peak_deceleration(t[:2], t[:2], t[:2]) == 0.0


def test_the_check_compares_with_1_1_times_a_max():
    t, x, y = _braking_run(0.8, 1.3)
    check = check_deceleration(t, x, y, 1.2)
    assert check.bar_mps2 == pytest.approx(DECELERATION_TOLERANCE * 1.2)
    assert check.is_within_bar
    assert check.peak_over_limit == pytest.approx(1.3 / 1.2, rel=0.02)
    assert not check_deceleration(*_braking_run(0.8, 1.4), 1.2).is_within_bar


def test_the_check_measures_only_its_stretch():
    t, x, y = _braking_run(0.8, 3.0, cruise_s=1.0)
    assert check_deceleration(t, x, y, 1.2, end_s=0.9).peak_mps2 == pytest.approx(0.0, abs=1e-9)
    assert check_deceleration(t, x, y, 1.2, start_s=0.9).peak_mps2 == pytest.approx(
        3.0, rel=0.02)


def test_a_max_is_the_scenario_override_else_the_default():
    assert deceleration_limit_mps2({}) == ControllerParameters().max_deceleration_mps2
    assert deceleration_limit_mps2({"max_deceleration_mps2": 0.7,
                                    "control_rate_hz": 50.0}) == 0.7


@pytest.mark.parametrize("limit", [0.0, -1.0, math.nan, math.inf])
def test_a_limit_that_is_not_positive_is_refused(limit):
    t, x, y = _braking_run(0.5, 1.0)
    with pytest.raises(ValueError, match="max_deceleration_mps2"):
        check_deceleration(t, x, y, limit)


def test_arrays_of_different_lengths_are_refused():
    with pytest.raises(ValueError, match="one shape"):
        check_deceleration(np.zeros(3), np.zeros(3), np.zeros(2), 1.0)


def test_a_check_is_plain_data():
    check = DecelerationCheck(1.0, 1.2)
    assert check == DecelerationCheck(1.0, 1.2)
    assert check.is_within_bar
