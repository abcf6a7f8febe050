"""Tests for joystick and force/torque input shaping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from epc_ros.core.input.input_shaping import (
    DeadzoneShape,
    FilterKind,
    JoystickShaper,
    JoystickShaperParameters,
    LowPassFilter,
    MotionDirection,
    NeutralDetector,
    WrenchShaper,
    WrenchShaperParameters,
    apply_deadzone,
    joystick_motion,
    wrench_to_base,
)

MS = 1_000_000
unit = st.floats(-1.0, 1.0)


# Deadzone ---------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [DeadzoneShape.RADIAL, DeadzoneShape.PER_AXIS])
@settings(max_examples=100, deadline=None)
@given(a=st.tuples(unit, unit), b=st.tuples(unit, unit), deadzone=st.floats(0.0, 0.5))
def test_deadzone_is_continuous_with_the_rescaled_slope(shape, a, b, deadzone):
    out_a = np.array(apply_deadzone(*a, deadzone=deadzone, shape=shape))
    out_b = np.array(apply_deadzone(*b, deadzone=deadzone, shape=shape))
    lipschitz = 1.0 / (1.0 - deadzone)
    assert np.linalg.norm(out_a - out_b) <= lipschitz * np.linalg.norm(np.subtract(a, b)) + 1e-12


@pytest.mark.parametrize(
    ("shape", "axes", "expected"),
    [
        (DeadzoneShape.RADIAL, (0.05, 0.05), (0.0, 0.0)),
        (DeadzoneShape.RADIAL, (0.1, 0.0), (0.0, 0.0)),
        (DeadzoneShape.RADIAL, (1.0, 0.0), (1.0, 0.0)),
        (DeadzoneShape.RADIAL, (0.6, 0.8), (0.6, 0.8)),
        (DeadzoneShape.RADIAL, (0.55, 0.0), (0.5, 0.0)),
        (DeadzoneShape.RADIAL, (2.0, 0.0), (1.0, 0.0)),
        (DeadzoneShape.PER_AXIS, (0.55, 0.05), (0.5, 0.0)),
        (DeadzoneShape.PER_AXIS, (-1.0, 0.2), (-1.0, 1.0 / 9.0)),
    ],
)
def test_deadzone_values(shape, axes, expected):
    assert_allclose(apply_deadzone(*axes, deadzone=0.1, shape=shape), expected, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(a=st.tuples(unit, unit), deadzone=st.floats(0.0, 0.5))
def test_per_axis_pass_zeroes_inside_and_passes_each_axis_unchanged(a, deadzone):
    # Not continuous (a step of d at the edge): the controller's thresholds, which lie
    # beyond the deadzone, act on the deflection itself.
    out = apply_deadzone(*a, deadzone=deadzone, shape=DeadzoneShape.PER_AXIS_PASS)
    for value, shaped in zip(a, out):
        assert shaped == (0.0 if abs(value) <= deadzone else value)


def test_deadzone_rejects_bad_arguments():
    with pytest.raises(ValueError, match="deadzone"):
        apply_deadzone(0.0, 0.0, deadzone=1.0)
    with pytest.raises(ValueError, match="finite"):
        apply_deadzone(float("nan"), 0.0, deadzone=0.1)


# Table 5.1 --------------------------------------------------------------------------------

# Rows a-i of the thesis' joystick table: lateral X, forward Y, movement, elastic mode.
TABLE_5_1 = [
    ("a", +0.5, +0.5, MotionDirection.FORWARD, True),
    ("b", -0.5, +0.5, MotionDirection.FORWARD, True),
    ("c", -0.5, -0.5, MotionDirection.BACKWARD, True),
    ("d", +0.5, -0.5, MotionDirection.BACKWARD, True),
    ("e", +0.5, 0.0, MotionDirection.STOP, True),
    ("f", -0.5, 0.0, MotionDirection.STOP, True),
    ("g", 0.0, +0.5, MotionDirection.FORWARD, False),
    ("h", 0.0, -0.5, MotionDirection.BACKWARD, False),
    ("i", 0.0, 0.0, MotionDirection.STOP, False),
]


@pytest.mark.parametrize("threshold", [0.0, 0.2])
@pytest.mark.parametrize(("row", "lateral", "forward", "direction", "elastic"), TABLE_5_1)
def test_table_5_1(row, lateral, forward, direction, elastic, threshold):
    motion = joystick_motion(forward, lateral, elastic_threshold=threshold)
    assert motion.direction is direction, row
    assert motion.is_elastic is elastic, row


def test_elastic_threshold_must_be_exceeded():
    assert not joystick_motion(0.5, 0.2, elastic_threshold=0.2).is_elastic
    assert joystick_motion(0.5, -0.2001, elastic_threshold=0.2).is_elastic
    with pytest.raises(ValueError, match="elastic_threshold"):
        joystick_motion(0.5, 0.0, elastic_threshold=-0.1)


# Low-pass filter --------------------------------------------------------------------------


def _step_response(kind: FilterKind, omega: float, t: np.ndarray) -> np.ndarray:
    if kind is FilterKind.FIRST_ORDER:
        return 1.0 - np.exp(-omega * t)
    sigma = omega / math.sqrt(2.0)
    return 1.0 - np.exp(-sigma * t) * (np.cos(sigma * t) + np.sin(sigma * t))


@pytest.mark.parametrize("kind", [FilterKind.FIRST_ORDER, FilterKind.BUTTERWORTH_2])
@settings(max_examples=30, deadline=None)
@given(steps_ms=st.lists(st.integers(1, 60), min_size=1, max_size=40))
def test_step_response_matches_the_continuous_filter_at_irregular_stamps(kind, steps_ms):
    cutoff = 2.0
    lowpass = LowPassFilter(kind, cutoff)
    lowpass.update(0, 0.0)
    stamps = np.cumsum(steps_ms) * MS
    outputs = [float(lowpass.update(int(stamp), 1.0)[0]) for stamp in stamps]
    assert_allclose(outputs, _step_response(kind, 2 * math.pi * cutoff, stamps / 1e9), atol=1e-12)


@pytest.mark.parametrize("kind", [FilterKind.FIRST_ORDER, FilterKind.BUTTERWORTH_2])
def test_gain_at_the_cutoff_is_minus_3_db(kind):
    cutoff, rate = 2.0, 2000
    lowpass = LowPassFilter(kind, cutoff)
    times = np.arange(0, 5 * rate) / rate
    outputs = np.array([lowpass.update(round(t * 1e9), math.sin(2 * math.pi * cutoff * t))[0]
                        for t in times])
    steady = outputs[len(outputs) // 2:]
    assert np.max(np.abs(steady)) == pytest.approx(1 / math.sqrt(2), rel=0.01)


def test_butterworth_attenuates_tremor_more_than_first_order():
    gains = {}
    for kind in (FilterKind.FIRST_ORDER, FilterKind.BUTTERWORTH_2):
        lowpass = LowPassFilter(kind, 3.0)
        times = np.arange(0, 2000) / 1000
        outputs = [lowpass.update(round(t * 1e9), math.sin(2 * math.pi * 10 * t))[0]
                   for t in times]
        gains[kind] = np.max(np.abs(outputs[1000:]))
    assert gains[FilterKind.BUTTERWORTH_2] < 0.1 < gains[FilterKind.FIRST_ORDER] < 0.35


def test_filter_holds_its_state_on_old_stamps_and_starts_without_a_transient():
    lowpass = LowPassFilter(FilterKind.BUTTERWORTH_2, 1.0, size=2)
    assert_allclose(lowpass.update(100, [0.4, -0.2]), [0.4, -0.2])
    moved = lowpass.update(200 * MS, [1.0, 1.0])
    assert_allclose(lowpass.update(200 * MS, [9.0, 9.0]), moved)
    assert_allclose(lowpass.update(100 * MS, [9.0, 9.0]), moved)
    with pytest.raises(ValueError, match="cutoff_hz"):
        LowPassFilter(FilterKind.FIRST_ORDER, 0.0)


def test_neutral_detector_needs_an_unbroken_hold():
    detector = NeutralDetector(0.5)
    assert not detector.update(0, True)
    assert not detector.update(499 * MS, True)
    assert detector.update(500 * MS, True)
    assert not detector.update(600 * MS, False)
    assert not detector.update(700 * MS, True)
    assert detector.update(1200 * MS, True)


# Joystick shaper --------------------------------------------------------------------------


def _feed(shaper, samples, start_ns=0, period_ns=10 * MS, **kwargs):
    results = []
    for index, (forward, lateral) in enumerate(samples):
        stamp = start_ns + index * period_ns
        results.append(shaper.update(forward, lateral, stamp_ns=stamp, now_ns=stamp, **kwargs))
    return results


def test_released_joystick_reaches_a_true_stop():
    shaper = JoystickShaper()
    results = _feed(shaper, [(0.8, 0.0)] * 100 + [(0.0, 0.0)] * 100)
    assert results[99].motion.direction is MotionDirection.FORWARD
    stops = [r.motion.direction is MotionDirection.STOP for r in results[100:]]
    first = stops.index(True)
    assert first < 40  # about 0.3 s with a 3 Hz Butterworth
    assert all(stops[first:])
    assert results[-1].forward == 0.0


def test_tremor_is_filtered_out_of_the_shaped_axes():
    shaper = JoystickShaper()
    samples = [(0.6 + 0.2 * math.sin(2 * math.pi * 10 * k / 100), 0.0) for k in range(400)]
    forward = np.array([r.forward for r in _feed(shaper, samples)][200:])
    assert np.ptp(forward) < 0.05
    assert np.mean(forward) == pytest.approx(0.6, abs=0.01)  # per_axis_pass: unchanged


def test_lateral_deflection_asks_for_elastic_mode():
    params = JoystickShaperParameters(filter_kind=FilterKind.NONE.value)
    result = _feed(JoystickShaper(params), [(0.5, 0.6)])[0]
    assert result.ok
    assert result.motion.direction is MotionDirection.FORWARD
    assert result.motion.is_elastic


def test_enable_button_gates_motion():
    params = JoystickShaperParameters(require_enable_button=True,
                                      filter_kind=FilterKind.NONE.value)
    shaper = JoystickShaper(params)
    released = _feed(shaper, [(0.9, 0.5)], enable_pressed=False)[0]
    assert released.ok and not released.is_enabled
    assert released.motion.direction is MotionDirection.STOP and released.forward == 0.0
    assert "enable" in released.reason
    pressed = _feed(shaper, [(0.9, 0.5)], start_ns=20 * MS, enable_pressed=True)[0]
    assert pressed.is_enabled and pressed.motion.direction is MotionDirection.FORWARD


def test_joystick_neutral_needs_the_hold_time_inside_the_deadzone():
    shaper = JoystickShaper(JoystickShaperParameters(neutral_hold_s=0.5))
    results = _feed(shaper, [(0.05, -0.05)] * 60)
    assert not results[49].is_neutral
    assert results[50].is_neutral
    moved = _feed(shaper, [(0.3, 0.0)], start_ns=600 * MS)[0]
    assert not moved.is_neutral


@pytest.mark.parametrize(
    ("axes", "stamp_ns", "now_ns", "reason"),
    [
        ((float("nan"), 0.0), 100 * MS, 100 * MS, "non-finite"),
        ((0.0, float("inf")), 100 * MS, 100 * MS, "non-finite"),
        ((0.0, 0.0), 100 * MS, 400 * MS, "stale"),
        ((0.0, 0.0), 200 * MS, 100 * MS, "future"),
        ((0.0, 0.0), 0, 10 * MS, "out of order"),
        ((0.0, 0.0), 100.0, 100 * MS, "integer"),
        (("x", 0.0), 100 * MS, 100 * MS, "numbers"),
    ],
)
def test_bad_joystick_samples_are_rejected_with_a_reason(axes, stamp_ns, now_ns, reason):
    shaper = JoystickShaper()
    shaper.update(0.0, 0.0, stamp_ns=0, now_ns=0)
    result = shaper.update(*axes, stamp_ns=stamp_ns, now_ns=now_ns)
    assert not result.ok
    assert reason in result.reason
    assert result.motion.direction is MotionDirection.STOP and not result.is_neutral


def test_bad_joystick_parameters_are_rejected():
    with pytest.raises(ValueError, match="deadzone_shape"):
        JoystickShaperParameters(deadzone_shape="square")
    with pytest.raises(ValueError, match="filter_cutoff_hz"):
        JoystickShaperParameters(filter_cutoff_hz=0.0)


# Wrench shaper ----------------------------------------------------------------------------


def test_wrench_to_base_rotates_and_adds_r_cross_f():
    base = wrench_to_base([10.0, 0.0, 0.5], sensor_yaw_rad=math.pi / 2,
                          sensor_position_m=(-1.1, 0.2))
    assert_allclose(base, [0.0, 10.0, 0.5 - 1.1 * 10.0], atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-5, 5), st.floats(-3.2, 3.2),
       st.floats(-2, 2), st.floats(-2, 2))
def test_wrench_to_base_keeps_the_torque_about_any_point_consistent(fx, fy, tz, yaw, px, py):
    base = wrench_to_base([fx, fy, tz], sensor_yaw_rad=yaw, sensor_position_m=(px, py))
    assert math.hypot(base[0], base[1]) == pytest.approx(math.hypot(fx, fy), abs=1e-9)
    # Moving the result back to the sensor origin recovers the sensor torque.
    assert base[2] - (px * base[1] - py * base[0]) == pytest.approx(tz, abs=1e-9)


PLAIN = WrenchShaperParameters(filter_kind=FilterKind.NONE.value, force_deadband_n=0.0,
                               torque_deadband_nm=0.0)


def _feed_wrench(shaper, samples, start_ns=0, period_ns=10 * MS):
    results = []
    for index, sample in enumerate(samples):
        stamp = start_ns + index * period_ns
        results.append(shaper.update(sample, stamp_ns=stamp, now_ns=stamp))
    return results


def test_tare_is_the_mean_over_the_hands_off_window():
    rng = np.random.default_rng(3)
    bias = np.array([1.5, -1.0, 0.2])
    samples = bias + rng.normal(scale=[0.3, 0.3, 0.03], size=(51, 3))
    shaper = WrenchShaper(PLAIN)
    results = _feed_wrench(shaper, samples)
    assert not results[49].is_tared and not results[49].ok
    assert "not tared" in results[49].reason
    assert results[50].is_tared and results[50].ok and results[50].is_neutral
    assert_allclose(shaper.bias_in_sensor, samples.mean(axis=0), atol=1e-12)


def test_tare_is_never_updated_under_load():
    shaper = WrenchShaper(PLAIN)
    _feed_wrench(shaper, [[1.0, 1.0, 0.1]] * 60)
    tare = shaper.bias_in_sensor
    results = _feed_wrench(shaper, [[21.0, 1.0, 0.1]] * 500, start_ns=600 * MS)
    assert_allclose(shaper.bias_in_sensor, tare)
    assert_allclose(results[-1].wrench_in_base[:2], [20.0, 0.0], atol=1e-12)
    assert not results[-1].is_hands_off and not results[-1].is_neutral
    # Released: new hands-off windows tare the drifted bias, moving it no faster than the
    # drift bound (0.05 N/s) since the last tare at 0.59 s.
    _feed_wrench(shaper, [[1.5, 1.0, 0.1]] * 60, start_ns=6000 * MS)
    assert_allclose(shaper.bias_in_sensor, [1.0 + 0.05 * (6.59 - 0.59), 1.0, 0.1], atol=1e-12)
    _feed_wrench(shaper, [[1.5, 1.0, 0.1]] * 400, start_ns=6600 * MS)
    assert_allclose(shaper.bias_in_sensor, [1.5, 1.0, 0.1], atol=1e-12)


def test_push_onset_does_not_leak_into_the_tare():
    shaper = WrenchShaper()  # filtered: the output lags the push onset
    _feed_wrench(shaper, [[1.0, 0.0, 0.0]] * 60)
    _feed_wrench(shaper, [[31.0, 0.0, 0.0]] * 50, start_ns=600 * MS)
    assert_allclose(shaper.bias_in_sensor, [1.0, 0.0, 0.0], atol=1e-12)


def test_low_pass_and_deadband_shape_the_step():
    params = WrenchShaperParameters(sensor_position_m=(0.0, 0.0))
    shaper = WrenchShaper(params)
    _feed_wrench(shaper, [[0.0, 0.0, 0.0]] * 60)
    results = _feed_wrench(shaper, [[30.0, 0.0, 0.0]] * 100, start_ns=600 * MS)
    forces = np.array([r.wrench_in_base[0] for r in results])
    omega = 2 * math.pi * params.filter_cutoff_hz
    t = (np.arange(100) + 1) * 0.01  # each sample stands for the interval ending at it
    filtered = 30.0 * (1 - np.exp(-omega / math.sqrt(2) * t) * (
        np.cos(omega / math.sqrt(2) * t) + np.sin(omega / math.sqrt(2) * t)))
    # Per axis, passed unchanged beyond the deadband (the default shape).
    expected = np.where(filtered > params.force_deadband_n, filtered, 0.0)
    assert_allclose(forces, expected, atol=1e-9)
    small = _feed_wrench(shaper, [[1.5, 0.0, 0.1]] * 100, start_ns=2000 * MS)
    assert_allclose(small[-1].wrench_in_base, 0.0)


@pytest.mark.parametrize(
    ("sample", "stamp_ns", "now_ns", "reason"),
    [
        ([float("nan"), 0.0, 0.0], 700 * MS, 700 * MS, "non-finite"),
        ([0.0, 0.0, float("-inf")], 700 * MS, 700 * MS, "non-finite"),
        ([0.0, 0.0, 0.0], 700 * MS, 900 * MS, "stale"),
        ([0.0, 0.0, 0.0], 800 * MS, 700 * MS, "future"),
        ([0.0, 0.0, 0.0], 590 * MS, 590 * MS, "out of order"),
        ([0.0, 0.0, 0.0], 500 * MS, 550 * MS, "out of order"),
        ([0.0, 0.0], 700 * MS, 700 * MS, "three numbers"),
        ([0.0, 0.0, 0.0], None, 700 * MS, "integer"),
    ],
)
def test_bad_wrench_samples_are_rejected_and_change_nothing(sample, stamp_ns, now_ns, reason):
    shaper = WrenchShaper(PLAIN)
    _feed_wrench(shaper, [[1.0, 0.0, 0.0]] * 60)
    tare = shaper.bias_in_sensor
    result = shaper.update(sample, stamp_ns=stamp_ns, now_ns=now_ns)
    assert not result.ok
    assert reason in result.reason
    assert_allclose(result.wrench_in_base, 0.0)
    assert_allclose(shaper.bias_in_sensor, tare)
    assert shaper.update([1.0, 0.0, 0.0], stamp_ns=700 * MS, now_ns=700 * MS).ok


def test_future_within_tolerance_is_accepted():
    shaper = WrenchShaper(PLAIN)
    _feed_wrench(shaper, [[0.0, 0.0, 0.0]] * 60)
    assert shaper.update([0.0, 0.0, 0.0], stamp_ns=700 * MS, now_ns=690 * MS).ok


def test_saturated_reading_is_flagged_and_never_tared():
    shaper = WrenchShaper(PLAIN)
    _feed_wrench(shaper, [[0.0, 0.0, 0.0]] * 60)
    result = _feed_wrench(shaper, [[0.0, -150.0, 0.0]], start_ns=600 * MS)[0]
    assert not result.ok and result.is_saturated and "f_y" in result.reason
    assert not result.is_hands_off


def test_bad_wrench_parameters_are_rejected():
    with pytest.raises(ValueError, match="sensor_position_m"):
        WrenchShaperParameters(sensor_position_m=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="hands_off_hold_s"):
        WrenchShaperParameters(hands_off_hold_s=0.0)
