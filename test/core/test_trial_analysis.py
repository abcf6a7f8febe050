"""Chapter 6 analyses on synthetic trials whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epc_ros.core.analysis import trial_analysis as ta

RATE_HZ = 100.0


def stamps_ns(duration_s: float, rate_hz: float = RATE_HZ) -> np.ndarray:
    return np.round(np.arange(0.0, duration_s, 1.0 / rate_hz) * 1e9).astype(np.int64)


POWER_MEASURES = [ta.HighFrequencyMeasure.WELCH_POWER, ta.HighFrequencyMeasure.PERIODOGRAM_POWER]


@pytest.mark.parametrize("measure", POWER_MEASURES)
@pytest.mark.parametrize("low_amplitude, high_amplitude", [(3.0, 1.0), (1.0, 1.0), (2.0, 0.5)])
def test_two_sines_give_the_ratio_of_their_powers(measure, low_amplitude, high_amplitude):
    t_ns = stamps_ns(40.0)
    t = t_ns / 1e9
    force = 5.0 + low_amplitude * np.sin(2 * np.pi * 3.0 * t) + high_amplitude * np.sin(
        2 * np.pi * 20.0 * t + 0.3)
    content = ta.high_frequency_content(t_ns, force, measure=measure)
    expected = high_amplitude ** 2 / (low_amplitude ** 2 + high_amplitude ** 2)
    assert_allclose(content.ratio, expected, rtol=1e-3)  # the 5 N offset is not content
    assert_allclose([content.cutoff_hz, content.max_hz, content.rate_hz], [10.0, 50.0, RATE_HZ])


def test_band_edges_are_parameters():
    t_ns = stamps_ns(40.0)
    t = t_ns / 1e9
    force = np.sin(2 * np.pi * 3.0 * t) + np.sin(2 * np.pi * 20.0 * t) + np.sin(
        2 * np.pi * 40.0 * t)
    assert_allclose(ta.high_frequency_content(t_ns, force, cutoff_hz=10.0, max_hz=30.0).ratio,
                    1 / 3, rtol=1e-3)
    assert_allclose(ta.high_frequency_content(t_ns, force, cutoff_hz=2.0).ratio, 1.0, rtol=1e-6)


@pytest.mark.parametrize("amplitudes", [(3.0, 1.0, 0.0), (1.0, 1.0, 1.0), (2.0, 0.5, 0.25)])
def test_thesis_measure_is_the_ratio_of_fourier_amplitudes(amplitudes):
    # 3, 20 and 40 Hz are FFT bins of a 40 s trial at 100 Hz: the ratio is exact.
    t_ns = stamps_ns(40.0)
    t = t_ns / 1e9
    low, high, higher = amplitudes
    force = (7.0 + low * np.sin(2 * np.pi * 3.0 * t) + high * np.cos(2 * np.pi * 20.0 * t)
             + higher * np.sin(2 * np.pi * 40.0 * t + 1.0))
    content = ta.high_frequency_content(t_ns, force)
    assert content.measure is ta.HighFrequencyMeasure.FOURIER_AMPLITUDE
    assert_allclose(content.ratio, (high + higher) / (low + high + higher), rtol=1e-9)
    assert_allclose([content.cutoff_hz, content.max_hz, content.rate_hz], [10.0, 50.0, 100.0])
    spectrum = content.spectrum
    assert_allclose(spectrum.amplitude[np.isclose(spectrum.frequency_hz, 3.0)], [low])


def test_the_nyquist_bin_counts_once_and_belongs_to_the_band():
    t_ns = stamps_ns(4.0)
    force = 2.0 * np.sin(2 * np.pi * 5.0 * t_ns / 1e9) + 1.0 * (-1.0) ** np.arange(len(t_ns))
    assert_allclose(ta.high_frequency_content(t_ns, force).ratio, 1.0 / 3.0, rtol=1e-9)


def test_amplitude_and_power_ratios_differ_as_squares_do():
    t_ns = stamps_ns(40.0)
    t = t_ns / 1e9
    force = 4.0 * np.sin(2 * np.pi * 2.0 * t) + 1.0 * np.sin(2 * np.pi * 12.0 * t)
    amplitude = ta.high_frequency_content(t_ns, force).ratio
    power = ta.high_frequency_content(
        t_ns, force, measure=ta.HighFrequencyMeasure.PERIODOGRAM_POWER).ratio
    assert_allclose([amplitude, power], [1 / 5, 1 / 17], rtol=1e-9)


def test_a_faster_sensor_is_resampled_to_100_hz_without_folding_into_the_band():
    # 200 Hz sensor: 70 Hz lies above the 50 Hz band; linear resampling would fold it to 30 Hz.
    t_ns = stamps_ns(20.0, rate_hz=200.0)
    t = t_ns / 1e9
    force = 2.0 * np.sin(2 * np.pi * 3.0 * t) + np.sin(2 * np.pi * 20.0 * t) + 5.0 * np.sin(
        2 * np.pi * 70.0 * t)
    content = ta.high_frequency_content(t_ns, force)
    assert content.sensor_rate_hz == pytest.approx(200.0)
    assert content.rate_hz == pytest.approx(100.0) and content.max_hz == pytest.approx(50.0)
    assert_allclose(content.ratio, 1.0 / 3.0, rtol=1e-6)


def test_band_ratio_sweeps_cutoffs_on_one_spectrum():
    t_ns = stamps_ns(40.0)
    t = t_ns / 1e9
    force = sum(np.sin(2 * np.pi * f * t) for f in (2.0, 6.0, 12.0, 18.0))
    spectrum = ta.high_frequency_content(t_ns, force).spectrum
    ratios = [ta.band_ratio(spectrum, cutoff_hz=c, max_hz=50.0) for c in (1, 4, 8, 14, 20)]
    assert_allclose(ratios, [1.0, 0.75, 0.5, 0.25, 0.0], atol=1e-9)


def test_irregular_stamps_are_resampled_and_max_clips_to_nyquist():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.004, 0.006, 8000))  # ~200 Hz, jittered
    force = 2.0 * np.sin(2 * np.pi * 2.0 * t) + 1.0 * np.sin(2 * np.pi * 15.0 * t)
    content = ta.high_frequency_content((t * 1e9).astype(np.int64), force, max_hz=500.0,
                                        measure=ta.HighFrequencyMeasure.WELCH_POWER)
    assert content.max_hz == pytest.approx(content.rate_hz / 2)
    assert_allclose(content.ratio, 1 / 5, rtol=0.05)  # linear interpolation damps 15 Hz a little


def test_a_sensor_too_slow_for_the_cutoff_is_a_clear_error():
    t_ns = stamps_ns(20.0, rate_hz=15.0)
    with pytest.raises(ValueError, match="Nyquist"):
        ta.high_frequency_content(t_ns, np.sin(t_ns / 1e9))


def test_normal_force_uses_the_nearest_tick_and_the_sensor_yaw():
    wrench_t = np.array([0, 10, 20, 30, 40], dtype=np.int64)
    state_t = np.array([5, 24, 40], dtype=np.int64)   # sample 0 lies before the first tick
    theta = np.array([0.0, math.pi / 3, 0.0])
    fx = np.array([9.0, 0.0, 1.0, 2.0, 0.0])
    fy = np.array([9.0, 4.0, 4.0, 4.0, 4.0])
    t_ns, force = ta.normal_force_from_wrench(wrench_t, fx, fy, state_t, theta)
    assert t_ns.tolist() == [10, 20, 30, 40]
    # nearest ticks: 10 -> 5 (theta 0), 20 -> 24, 30 -> 24 (pi/3), 40 -> 40
    assert_allclose(force, [4.0, 2.0, 2.0, 4.0])
    _, rotated = ta.normal_force_from_wrench(wrench_t, fx, fy, state_t, theta,
                                             sensor_yaw_rad=math.pi / 2)
    assert_allclose(rotated, [0.0, 0.5, 1.0, 0.0], atol=1e-12)  # f_y,base = f_x,sensor


def test_decreasing_tremor_is_a_negative_trend_and_a_significant_t_test():
    rng = np.random.default_rng(7)
    t_ns = stamps_ns(30.0)
    t = t_ns / 1e9
    ratios = []
    for trial in range(14):
        tremor = 2.0 * 0.8 ** trial
        push = 20.0 * np.exp(-((t - 12.0) / 3.0) ** 2)
        force = push + tremor * np.sin(2 * np.pi * 11.0 * t) + rng.normal(0, 0.05, len(t))
        ratios.append(ta.high_frequency_content(t_ns, force).ratio)
    trend = ta.learning_trend(ratios)
    assert trend.slope_per_trial < 0 and trend.p_value < 0.01
    comparison = ta.first_vs_last(ratios)
    assert comparison.mean_difference > 0 and comparison.p_value < 0.01
    assert comparison.count == 5
    assert_allclose(comparison.mean_difference,
                    np.mean(ratios[:5]) - np.mean(ratios[-5:]))
    one_sided = ta.first_vs_last(ratios, alternative="greater")
    assert_allclose(one_sided.p_value, comparison.p_value / 2)


def test_learning_trend_recovers_a_known_line():
    trend = ta.learning_trend([0.5 - 0.02 * k for k in range(1, 11)])
    assert_allclose([trend.slope_per_trial, trend.intercept, trend.r_value],
                    [-0.02, 0.5, -1.0], atol=1e-12)


@pytest.mark.parametrize("values, count, match", [
    ([0.1] * 9, 5, "at least 10"), ([0.1] * 10, 1, "count"), ([0.1, 0.2], 5, "at least")])
def test_first_vs_last_rejects_too_few_trials(values, count, match):
    with pytest.raises(ValueError, match=match):
        ta.first_vs_last(values, count=count)


# --- hidden paths ----------------------------------------------------------------------------
def hidden_trial(name: str, direction: str, *, bump_m: float, turn_after_s: float,
                 turn_slope: float, drop_s: float, delay_s: float = 1.0,
                 speed: float = 0.6) -> ta.HiddenPathTrial:
    """Stand still for delay_s, then x = speed * t; a bump of y around the obstacle (t 2-6 s),
    back on the line, then y diverges with turn_slope from turn_after_s; the force plateaus
    and drops from drop_s over 1 s."""
    t = np.arange(0.0, 16.0, 0.01)
    moving = np.clip(t - delay_s, 0.0, None)
    x = speed * moving
    bump = bump_m * np.where((moving > 2) & (moving < 6), np.sin(np.pi * (moving - 2) / 4), 0.0)
    y = bump + turn_slope * np.clip(moving - turn_after_s, 0.0, None) ** 2
    rise = np.clip((moving - 1.0) / 1.0, 0.0, 1.0)
    fall = np.clip((drop_s + 1.0 - moving) / 1.0, 0.0, 1.0)
    envelope = 0.5 - 0.5 * np.cos(np.pi * np.minimum(rise, fall))
    tremor = 0.3 * np.sin(2 * np.pi * 10.0 * t + len(name))
    return ta.HiddenPathTrial(name, direction, t, x, y, t, 25.0 * envelope + tremor)


DIRECTIONS = {"left_45": 0.05, "left_90": 0.15, "right_45": -0.05, "right_90": -0.15}


def hidden_set() -> list[ta.HiddenPathTrial]:
    trials = []
    for number, (direction, slope) in enumerate(DIRECTIONS.items()):
        for k in range(3):
            trials.append(hidden_trial(f"{direction}_trial{k + 1}", direction,
                                       bump_m=0.4 + 0.05 * k + 0.02 * number,
                                       turn_after_s=8.0, turn_slope=slope,
                                       drop_s=5.5 + 0.2 * k, delay_s=1.0 + 0.1 * k))
    return trials


def test_deviation_is_aligned_at_motion_onset():
    trials = hidden_set()
    deviation = ta.across_trial_deviation(trials, grid_step_s=0.05)
    # onset: 0.02 m moved at 0.6 m/s after the delay
    assert_allclose(deviation.onset_s, [1.0 + 0.1 * (i % 3) + 0.02 / 0.6 for i in range(12)],
                    atol=0.011)
    # before the bump all trials coincide once aligned at their onset
    early = deviation.time_s < 1.9
    assert np.max(deviation.std_m[early]) < 0.01


def test_divergence_point_on_a_known_deviation_curve():
    t = np.arange(0.0, 12.0, 0.05)
    bump = 0.1 * np.exp(-((t - 4.0) / 1.0) ** 2)            # common part: max 0.1 at t = 4
    final = 0.05 * np.clip(t - 8.0, 0.0, None) ** 2          # from t = 8
    std = 0.01 + bump + final
    x = 0.5 * t
    point = ta.divergence_point(t, std, mean_x_m=x)
    assert_allclose(point.radius_m, 0.11, atol=1e-3)
    # 0.01 + 0.05 (t - 8)^2 = 0.11 (the bump's tail is ~0 there) -> t = 8 + sqrt(2)
    assert point.time_s == pytest.approx(8.0 + math.sqrt(2.0), abs=0.06)
    assert point.x_m == pytest.approx(0.5 * point.time_s)
    assert 6.0 < t[point.final_rise_index] < 8.1


def test_no_divergence_is_a_clear_error():
    t = np.arange(0.0, 10.0, 0.05)
    with pytest.raises(ValueError, match="do not diverge"):
        ta.divergence_point(t, 0.01 + 0.1 * np.exp(-((t - 4.0) / 1.0) ** 2))


def test_force_drop_is_the_end_of_the_last_plateau():
    trial = hidden_trial("a", "left_45", bump_m=0.4, turn_after_s=8.0, turn_slope=0.1,
                         drop_s=5.5)
    drop = ta.force_drop_point(trial.force_time_s, trial.normal_force, trial.time_s, trial.x_m)
    # the plateau ends 5.5 s after motion onset (1 s): t = 6.5, x = 0.6 * 5.5
    assert drop.time_s == pytest.approx(6.5, abs=0.2)
    assert drop.x_m == pytest.approx(3.3, abs=0.12)
    assert drop.extremum == pytest.approx(25.0, rel=0.03)
    assert drop.release_time_s > drop.time_s


def test_force_drop_after_a_sharp_last_peak_and_none_while_still_pushing():
    t = np.arange(0.0, 10.0, 0.01)
    force = 10 * np.exp(-((t - 2.0) / 0.5) ** 2) - 15 * np.exp(-((t - 5.0) / 0.5) ** 2)
    drop = ta.force_drop_point(t, force, t, 2.0 * t)
    assert drop.extremum < 0 and drop.time_s == pytest.approx(5.0, abs=0.15)
    assert ta.force_drop_point(t, np.clip(t - 3.0, 0.0, None), t, t) is None


def test_hidden_path_analysis_differences_t_test_and_anova():
    trials = hidden_set()
    analysis = ta.hidden_path_analysis(trials)
    divergence = analysis.divergence
    # every trial is back on the line at 6 s after onset and turns at 8 s
    assert 8.0 < divergence.time_s < 10.5
    assert divergence.radius_m == pytest.approx(
        np.max(analysis.deviation.std_m[: divergence.final_rise_index + 1]))
    for trial, drop, difference in zip(trials, analysis.drops, analysis.differences_m):
        k = int(trial.name[-1]) - 1
        assert drop.x_m == pytest.approx(0.6 * (5.5 + 0.2 * k), abs=0.12)
        assert difference == pytest.approx(divergence.x_m - drop.x_m)
    assert analysis.t_p_value < 1e-6 and analysis.t_statistic > 0
    # the drops do not depend on the direction: identical groups -> F = 0, p = 1
    assert [d.direction for d in analysis.by_direction] == sorted(DIRECTIONS)
    assert analysis.anova_p_value == pytest.approx(1.0, abs=1e-6)
    assert all(len(d.differences_m) == 3 for d in analysis.by_direction)


def test_anova_sees_direction_dependent_drops():
    trials = []
    for number, (direction, slope) in enumerate(DIRECTIONS.items()):
        for k in range(3):
            trials.append(hidden_trial(f"{direction}_trial{k + 1}", direction, bump_m=0.4,
                                       turn_after_s=8.0, turn_slope=slope,
                                       drop_s=3.0 + 1.0 * number + 0.1 * k))
    analysis = ta.hidden_path_analysis(trials)
    assert analysis.anova_p_value < 1e-4
