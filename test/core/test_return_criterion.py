"""Success criteria from a run's own gains: the designed return after the release."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from epc_ros.core.analysis import run_metrics as rm
from epc_ros.core.sim.simulation import second_order_response


def test_critically_damped_settle_distance_solves_the_envelope():
    # k_p = k_v^2 / 4: y(s) = (y0 + (y0' + 2 y0) s) exp(-2 s), monotone from y0 = 1, y0' = 0.
    expected = brentq(lambda s: (1 + 2 * s) * math.exp(-2 * s) - 0.02, 0.5, 10.0)
    settle = rm.designed_settle_distance(1.0, 0.0, k_p=4.0, k_v=4.0, tolerance_m=0.02)
    assert settle == pytest.approx(expected, abs=0.006)


@pytest.mark.parametrize("k_p, k_v", [(4.0, 4.0), (4.0, 1.0), (1.0, 2.0), (1.0, 5.0)])
@pytest.mark.parametrize("y0, slope", [(1.0, 0.0), (-0.4, 0.3), (0.2, -0.5)])
def test_the_response_stays_inside_after_the_settle_distance_and_not_before(k_p, k_v, y0,
                                                                           slope):
    tolerance = 0.02
    settle = rm.designed_settle_distance(y0, slope, k_p=k_p, k_v=k_v, tolerance_m=tolerance)
    after = second_order_response(np.linspace(settle, settle + 40.0, 20001), y0, slope, k_p, k_v)
    assert np.max(np.abs(after)) <= tolerance * 1.001
    if settle > 0:
        assert abs(second_order_response(settle - 0.006, y0, slope, k_p, k_v)) > tolerance


def test_a_start_inside_the_band_settles_at_once():
    assert rm.designed_settle_distance(0.01, 0.0, k_p=4.0, k_v=4.0, tolerance_m=0.02) == 0.0


@pytest.mark.parametrize("field, kwargs", [
    ("k_p", {"k_p": 0.0, "k_v": 1.0, "tolerance_m": 0.02}),
    ("k_v", {"k_p": 1.0, "k_v": -1.0, "tolerance_m": 0.02}),
    ("tolerance_m", {"k_p": 1.0, "k_v": 1.0, "tolerance_m": 0.0})])
def test_bad_gains_or_tolerance_name_the_field(field, kwargs):
    with pytest.raises(ValueError, match=field):
        rm.designed_settle_distance(1.0, 0.0, **kwargs)


@pytest.mark.parametrize("steady, expected", [(0.0, 0.02), (0.004, 0.02), (0.015, 0.03)])
def test_tolerance_is_twice_the_steady_error_at_least_two_cm(steady, expected):
    assert rm.return_tolerance(steady) == pytest.approx(expected)


def synthetic_run(*, k_p=4.0, k_v=4.0, wobble_m=0.0, lag_m=0.3, release_s_m=6.0):
    """y over s: guided with a wobble, a push to 1 m from 3 m, released at release_s_m, then
    the designed response delayed by ``lag_m``; alpha > 0 while pushing."""
    s = np.arange(0.0, 16.0, 0.01)
    y = wobble_m * np.sin(2 * np.pi * s / 0.8)
    alpha = ((s >= 3.0) & (s < release_s_m)).astype(float) * 0.8
    push = (s >= 3.0) & (s < release_s_m + lag_m)
    y[push] = np.minimum(1.0, s[push] - 3.0)
    after = s >= release_s_m + lag_m
    y[after] = second_order_response(s[after] - s[after][0], 1.0, 0.0, k_p, k_v)
    return s, y, alpha


def test_return_criterion_of_a_synthetic_run():
    s, y, alpha = synthetic_run(wobble_m=0.015)
    release = rm.release_index(alpha)
    criterion = rm.return_criterion(y, s, alpha, release, k_p=4.0, k_v=4.0)
    assert criterion.steady_error_m == pytest.approx(0.015, abs=1e-4)
    assert criterion.tolerance_m == pytest.approx(0.03, abs=2e-4)
    assert criterion.release_lateral_m == pytest.approx(1.0)
    assert criterion.release_slope == pytest.approx(0.0, abs=1e-9)
    designed = rm.designed_settle_distance(1.0, 0.0, k_p=4.0, k_v=4.0,
                                           tolerance_m=criterion.tolerance_m)
    assert criterion.settle_m == pytest.approx(designed + 1.0)
    # the run's own lag (0.3 m) is inside the 1 m margin: it has returned when judged so
    assert rm.max_abs_after(y, s, release, criterion.settle_m) <= criterion.tolerance_m
    # the old fixed rule (2 m, 5 cm) calls the same run not returned
    assert rm.max_abs_after(y, s, release, 2.0) > 0.05


def test_softer_gains_give_a_longer_settle_distance():
    s, y, alpha = synthetic_run()
    release = rm.release_index(alpha)
    stiff = rm.return_criterion(y, s, alpha, release, k_p=4.0, k_v=4.0)
    soft = rm.return_criterion(y, s, alpha, release, k_p=1.0, k_v=2.0)
    assert soft.settle_m > stiff.settle_m + 1.5
    assert_allclose([stiff.k_p, stiff.k_v, soft.k_p, soft.k_v], [4.0, 4.0, 1.0, 2.0])
