"""Feeling the path: the feedback intensity's formula, its limits and its rate limit."""

from __future__ import annotations

import pytest

from epc_ros.core.control.controller import CONTROLLER_SCHEMAS
from epc_ros.core.control.path_feedback import (
    PathFeedback,
    PathFeedbackParameters,
    restoring_intensity,
)

PARAMS = PathFeedbackParameters(enabled=True, gain=1.0, dead_band_m=0.05, max_rate_per_s=2.0)


@pytest.mark.parametrize("lateral, alpha, expected", [
    (0.0, 0.0, 0.0),                          # on the path: silent
    (0.049, 0.0, 0.0),                        # inside the dead band
    (-0.049, 0.5, 0.0),
    (1.275, 0.0, 0.5),                        # (1.275 - 0.05)/(2.5 - 0.05) = 0.5
    (-1.275, 0.0, 0.5),                       # either side
    (1.275, 0.6, 0.2),                        # the spring's share (1 - alpha)
    (2.5, 0.0, 1.0),                          # at the saturation
    (7.0, 0.0, 1.0),                          # beyond it the spring stops growing
    (2.5, 1.0, 0.0),                          # fully elastic: no pull
])
def test_intensity_is_the_normalised_restoring_effort(lateral, alpha, expected):
    assert restoring_intensity(lateral, alpha, saturation_m=2.5, params=PARAMS) == (
        pytest.approx(expected, abs=1e-12))


def test_gain_scales_it_and_it_never_leaves_0_to_1():
    loud = PathFeedbackParameters(gain=4.0)
    assert restoring_intensity(0.6625, 0.0, saturation_m=2.5, params=loud) == pytest.approx(1.0)
    assert restoring_intensity(0.3, 0.0, saturation_m=2.5, params=loud) == pytest.approx(
        4.0 * 0.25 / 2.45)
    assert restoring_intensity(float("nan"), 0.0, saturation_m=2.5, params=loud) == 0.0
    assert restoring_intensity(1.0, -0.5, saturation_m=2.5, params=PARAMS) <= 1.0
    with pytest.raises(ValueError, match="dead_band_m"):
        restoring_intensity(1.0, 0.0, saturation_m=0.05, params=PARAMS)


def test_the_intensity_is_rate_limited_both_ways_and_zero_when_stopped():
    feedback = PathFeedback(PARAMS)
    step_ns = 10_000_000
    # A step of y to the saturation: the intensity rises 0.02 per 10 ms tick, to 1 in 0.5 s.
    values = [feedback.update_from_tick(k * step_ns, is_moving=True, lateral_m=2.5, alpha=0.0,
                                        saturation_m=2.5) for k in range(60)]
    assert values[0] == 0.0
    assert values[1] == pytest.approx(0.02)
    assert values[50] == pytest.approx(1.0) and max(values) == 1.0
    # A STOPPED or FAULT tick: back toward 0 at the same rate.
    stopped = [feedback.update_from_tick((60 + k) * step_ns, is_moving=False, lateral_m=2.5,
                                         alpha=0.0, saturation_m=2.5) for k in range(60)]
    assert stopped[0] == pytest.approx(0.98)
    assert stopped[-1] == 0.0
    # Time going back (a new run) restarts from 0.
    assert feedback.update(0, 1.0) == 0.0


def test_the_parameters_are_bounded_and_declared_with_the_controller():
    assert CONTROLLER_SCHEMAS["feedback"] is PathFeedbackParameters
    assert PathFeedbackParameters().enabled is False  # off unless asked for
    for bad in ({"gain": -1.0}, {"dead_band_m": -0.1}, {"max_rate_per_s": 0.0}):
        with pytest.raises(ValueError):
            PathFeedbackParameters(**bad)
