"""Thesis chapter 6 analyses of trials: high-frequency force content, learning, hidden paths.

Pure numpy/scipy over arrays a bag reader produces. Times are seconds (``*_s``) or integer
nanoseconds (``*_ns``); positions are of the base frame in the path (world) frame.

Choices the thesis leaves open, made here once:

- Normal force for the spectrum (section 6.1): the raw sensor force is rotated into the base
  frame by the sensor's mounting yaw and projected onto the path normal with method 3,
  ``F_perp = f_y_base * cos(theta)``, theta being the heading error of the controller tick
  nearest in time to each sensor sample. Only samples inside the ticks' time span are kept.
- High-frequency share, by default as thesis 6.1.1 defines it: F_perp over the whole trial
  on a uniform 100 Hz grid (the sensor's samples are put on a grid at their median rate and,
  when that rate differs, Fourier-resampled to 100 Hz, so the band ends at 50 Hz), mean
  removed, one rectangular window; the ratio is of one-sided Fourier *amplitudes*,
  ``sum |X(f)|, cutoff <= f <= 50 Hz`` over ``sum |X(f)|, 0 < f <= 50 Hz`` (a lower band top
  leaves the full content up to the Nyquist frequency). The power
  ratios (Welch's estimate, or one periodogram, ``sum P`` over ``[cutoff, max]`` by ``sum P``
  over ``[0, Nyquist]`` at the sensor's own rate) stay as options; they weigh a few strong
  bins far more than the amplitude sum does (0.0135 against 0.306 on one Scooter run).
- Hidden paths (section 6.2): trials are aligned in time from their motion onset (the thesis
  plots the deviation over time; aligning by x fails on paths that turn 90 degrees, where x
  stops growing). The across-trial deviation is the standard deviation of the world y
  position, which on the common straight part is the distance normal to the guiding path.
  Its *final divergence* starts at the last local minimum of the deviation that lies well
  (20 %) below the deviation's maximum before it; the
  *radius* is the deviation's maximum before that minimum; the *divergence point* is the time
  after the minimum from which the deviation stays above the radius to the end.
- Force-dropping point: the normal force is smoothed (moving average) and its release is the
  last sample where ``|F|`` exceeds a threshold; walking back from the release, the last
  extremum is the running maximum of ``|F|``, and the dropping point is the latest sample
  within a small tolerance of that extremum's value (on a held push: the end of the plateau).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from epc_ros.core.units import NS_PER_S

__all__ = [
    "HighFrequencyMeasure",
    "SpectrumMethod",
    "Spectrum",
    "AmplitudeSpectrum",
    "HighFrequencyContent",
    "LearningTrend",
    "GroupComparison",
    "HiddenPathTrial",
    "AcrossTrialDeviation",
    "DivergencePoint",
    "ForceDrop",
    "DirectionStatistics",
    "HiddenPathAnalysis",
    "normal_force_from_wrench",
    "resample_uniform",
    "power_spectrum",
    "band_power_ratio",
    "amplitude_spectrum",
    "band_amplitude_ratio",
    "band_ratio",
    "fourier_resample",
    "high_frequency_content",
    "learning_trend",
    "first_vs_last",
    "motion_onset_index",
    "across_trial_deviation",
    "divergence_point",
    "force_drop_point",
    "hidden_path_analysis",
]

FloatArray = npt.NDArray[np.float64]

THESIS_RATE_HZ = 100.0
"""The rate the thesis's spectrum was taken at (its band ends at 50 Hz, the Nyquist)."""


def _array(values: npt.ArrayLike, name: str) -> FloatArray:
    array = np.asarray(values, dtype=float).reshape(-1)
    if not np.all(np.isfinite(array)):
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise ValueError(f"{name} must be finite, got {array[bad]!r} at index {bad}")
    return array


def _same_length(**arrays: FloatArray) -> None:
    lengths = {name: len(array) for name, array in arrays.items()}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"arrays must have equal lengths, got {lengths}")


# --- high-frequency content of the normal force (section 6.1) -------------------------------
class HighFrequencyMeasure(enum.Enum):
    """Which ratio the high-frequency share is."""

    FOURIER_AMPLITUDE = "fourier-amplitude"   # thesis 6.1.1: one-sided |X(f)| at 100 Hz
    WELCH_POWER = "welch-power"               # Welch power spectral density
    PERIODOGRAM_POWER = "periodogram-power"   # one rectangular-window periodogram


class SpectrumMethod(enum.Enum):
    """How the power spectrum is estimated."""

    WELCH = "welch"              # averaged Hann-windowed segments: low variance
    PERIODOGRAM = "periodogram"  # one rectangular window over the whole trial: finest bins


@dataclasses.dataclass(frozen=True, slots=True)
class Spectrum:
    """A one-sided power spectral density: frequencies (Hz) and power (unit^2/Hz)."""

    frequency_hz: FloatArray
    power: FloatArray


@dataclasses.dataclass(frozen=True, slots=True)
class AmplitudeSpectrum:
    """A one-sided Fourier amplitude spectrum: frequencies (Hz) and amplitudes (unit).

    A sinusoid of amplitude A on a bin shows as A at that bin.
    """

    frequency_hz: FloatArray
    amplitude: FloatArray


@dataclasses.dataclass(frozen=True, slots=True)
class HighFrequencyContent:
    """The high-frequency share of a trial's normal force.

    Attributes:
        ratio: the band's share (0..1), of amplitudes or powers as ``measure`` says.
        cutoff_hz, max_hz: the band used (max_hz clipped to the Nyquist frequency).
        rate_hz: the uniform rate the spectrum was taken at.
        spectrum: the spectrum the ratio was taken from.
        measure: which ratio.
        sensor_rate_hz: the median rate of the samples given.
    """

    ratio: float
    cutoff_hz: float
    max_hz: float
    rate_hz: float
    spectrum: Spectrum | AmplitudeSpectrum
    measure: HighFrequencyMeasure = HighFrequencyMeasure.FOURIER_AMPLITUDE
    sensor_rate_hz: float = math.nan


def normal_force_from_wrench(
    wrench_time_ns: npt.ArrayLike,
    force_x_n: npt.ArrayLike,
    force_y_n: npt.ArrayLike,
    state_time_ns: npt.ArrayLike,
    heading_error_rad: npt.ArrayLike,
    *,
    sensor_yaw_rad: float = 0.0,
) -> tuple[npt.NDArray[np.int64], FloatArray]:
    """Project raw sensor forces onto the path normal (method 3, F_perp = f_y cos(theta)).

    Args:
        wrench_time_ns: sensor sample stamps (ns), increasing.
        force_x_n, force_y_n: raw force in the sensor frame (N).
        state_time_ns: controller tick stamps (ns), increasing.
        heading_error_rad: heading error theta of each tick (rad).
        sensor_yaw_rad: yaw of the sensor frame in the base frame (rad).

    Returns:
        ``(time_ns, normal_force_n)`` of the sensor samples inside the ticks' time span.

    Raises:
        ValueError: unequal lengths, non-finite values, or no tick to pair samples with.
    """
    wrench_t = np.asarray(wrench_time_ns, dtype=np.int64).reshape(-1)
    fx = _array(force_x_n, "force_x_n")
    fy = _array(force_y_n, "force_y_n")
    state_t = np.asarray(state_time_ns, dtype=np.int64).reshape(-1)
    theta = _array(heading_error_rad, "heading_error_rad")
    _same_length(wrench_time_ns=wrench_t.astype(float), force_x_n=fx, force_y_n=fy)
    _same_length(state_time_ns=state_t.astype(float), heading_error_rad=theta)
    if len(state_t) == 0:
        raise ValueError("no controller ticks (heading error) to project the force with")
    inside = (wrench_t >= state_t[0]) & (wrench_t <= state_t[-1])
    wrench_t, fx, fy = wrench_t[inside], fx[inside], fy[inside]
    # The nearest tick: compare the neighbours on either side of each sample.
    right = np.clip(np.searchsorted(state_t, wrench_t), 0, len(state_t) - 1)
    left = np.clip(right - 1, 0, len(state_t) - 1)
    nearest = np.where(np.abs(state_t[left] - wrench_t) <= np.abs(state_t[right] - wrench_t),
                       left, right)
    lateral_in_base = math.sin(sensor_yaw_rad) * fx + math.cos(sensor_yaw_rad) * fy
    return wrench_t, lateral_in_base * np.cos(theta[nearest])


def resample_uniform(time_s: npt.ArrayLike, values: npt.ArrayLike, *,
                     rate_hz: float | None = None) -> tuple[FloatArray, FloatArray, float]:
    """Linear interpolation of a sampled signal onto a uniform grid.

    Args:
        time_s: sample times (s), increasing.
        values: the samples.
        rate_hz: grid rate (Hz); None: the median rate of the samples.

    Returns:
        ``(grid_time_s, grid_values, rate_hz)``.

    Raises:
        ValueError: fewer than 2 samples, times not increasing, or a bad rate.
    """
    t = _array(time_s, "time_s")
    v = _array(values, "values")
    _same_length(time_s=t, values=v)
    if len(t) < 2:
        raise ValueError(f"need at least 2 samples to resample, got {len(t)}")
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        raise ValueError("time_s must be strictly increasing")
    if rate_hz is None:
        rate_hz = 1.0 / float(np.median(steps))
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
    count = int(math.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1
    grid = t[0] + np.arange(count) / rate_hz
    return grid, np.interp(grid, t, v), float(rate_hz)


def power_spectrum(values: npt.ArrayLike, rate_hz: float, *,
                   method: SpectrumMethod = SpectrumMethod.WELCH,
                   segment_s: float = 4.0) -> Spectrum:
    """One-sided power spectral density of a uniformly sampled signal, mean removed.

    Args:
        values: the samples.
        rate_hz: their rate (Hz).
        method: Welch (Hann segments of ``segment_s``, half overlapping) or one periodogram.
        segment_s: Welch segment length (s); shortened to the signal's length.

    Raises:
        ValueError: fewer than 8 samples, or a bad rate or segment length.
    """
    from scipy import signal

    x = _array(values, "values")
    if len(x) < 8:
        raise ValueError(f"need at least 8 samples for a spectrum, got {len(x)}")
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
    if method is SpectrumMethod.WELCH:
        if not (math.isfinite(segment_s) and segment_s > 0.0):
            raise ValueError(f"segment_s must be > 0, got {segment_s!r}")
        segment = int(min(len(x), max(8, round(segment_s * rate_hz))))
        frequency, power = signal.welch(x, fs=rate_hz, window="hann", nperseg=segment,
                                        detrend="constant", scaling="density")
    else:
        frequency, power = signal.periodogram(x, fs=rate_hz, window="boxcar",
                                              detrend="constant", scaling="density")
    return Spectrum(np.asarray(frequency, dtype=float), np.asarray(power, dtype=float))


def band_power_ratio(spectrum: Spectrum, *, cutoff_hz: float = 10.0,
                     max_hz: float = 50.0) -> float:
    """Share of the power in [cutoff_hz, max_hz] (thesis 6.1.1's "high frequency area").

    Raises:
        ValueError: a band that is empty or not inside the spectrum, or a spectrum with no
            power at all.
    """
    if not (0.0 <= cutoff_hz < max_hz):
        raise ValueError(f"need 0 <= cutoff_hz < max_hz, got {cutoff_hz!r} and {max_hz!r}")
    f, p = spectrum.frequency_hz, spectrum.power
    total = float(np.sum(p))
    if not total > 0.0:
        raise ValueError("the signal has no power (constant after removing its mean)")
    band = (f >= cutoff_hz) & (f <= max_hz)
    if not np.any(band):
        raise ValueError(f"no spectrum bin in [{cutoff_hz:g}, {max_hz:g}] Hz (bins up to "
                         f"{f[-1]:g} Hz)")
    return float(np.sum(p[band]) / total)


def amplitude_spectrum(values: npt.ArrayLike, rate_hz: float) -> AmplitudeSpectrum:
    """One-sided Fourier amplitude spectrum, mean removed, one rectangular window.

    Amplitudes are ``2 |X_k| / N`` for 0 < k < N/2 and ``|X_k| / N`` at 0 and at the Nyquist
    bin (even N), so a sinusoid on a bin reads as its amplitude.

    Raises:
        ValueError: fewer than 8 samples, or a bad rate.
    """
    x = _array(values, "values")
    if len(x) < 8:
        raise ValueError(f"need at least 8 samples for a spectrum, got {len(x)}")
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
    transform = np.abs(np.fft.rfft(x - np.mean(x))) / len(x)
    transform[1: (len(x) + 1) // 2] *= 2.0  # the bins that stand for +f and -f
    return AmplitudeSpectrum(np.fft.rfftfreq(len(x), 1.0 / rate_hz), transform)


def band_amplitude_ratio(spectrum: AmplitudeSpectrum, *, cutoff_hz: float = 10.0,
                         max_hz: float = 50.0) -> float:
    """``sum A(f), cutoff_hz <= f <= max_hz`` over ``sum A(f), 0 < f <= Nyquist`` (6.1.1).

    The full content runs over the whole spectrum (at the thesis's 100 Hz its top is the
    band's 50 Hz); the constant (f = 0) is not content.

    Raises:
        ValueError: a bad or empty band, or a spectrum with no content above 0 Hz.
    """
    if not (0.0 <= cutoff_hz < max_hz):
        raise ValueError(f"need 0 <= cutoff_hz < max_hz, got {cutoff_hz!r} and {max_hz!r}")
    f, a = spectrum.frequency_hz, spectrum.amplitude
    total = float(np.sum(a[f > 0.0]))
    if not total > 0.0:
        raise ValueError("the signal has no content (constant after removing its mean)")
    band = (f >= cutoff_hz - 1e-9) & (f <= max_hz + 1e-9)
    if not np.any(band):
        raise ValueError(f"no spectrum bin in [{cutoff_hz:g}, {max_hz:g}] Hz (bins up to "
                         f"{f[-1]:g} Hz)")
    return float(np.sum(a[band]) / total)


def band_ratio(spectrum: Spectrum | AmplitudeSpectrum, *, cutoff_hz: float,
               max_hz: float) -> float:
    """The band share of either kind of spectrum (amplitude or power), e.g. for a sweep."""
    if isinstance(spectrum, AmplitudeSpectrum):
        return band_amplitude_ratio(spectrum, cutoff_hz=cutoff_hz, max_hz=max_hz)
    return band_power_ratio(spectrum, cutoff_hz=cutoff_hz, max_hz=max_hz)


def fourier_resample(values: npt.ArrayLike, rate_hz: float, target_rate_hz: float
                     ) -> tuple[FloatArray, float]:
    """Band-limited (Fourier) resampling of a uniform signal to about ``target_rate_hz``.

    Content above the new Nyquist frequency is dropped, not folded into the band as linear
    interpolation would. The sample count is rounded, so the rate returned can differ from
    the target by less than one sample over the signal's length.

    Returns:
        ``(values, rate_hz)`` at the new rate.
    """
    from scipy import signal

    x = _array(values, "values")
    count = max(2, int(round(len(x) * target_rate_hz / rate_hz)))
    return np.asarray(signal.resample(x, count), dtype=float), rate_hz * count / len(x)


def high_frequency_content(time_ns: npt.ArrayLike, normal_force: npt.ArrayLike, *,
                           cutoff_hz: float = 10.0, max_hz: float = 50.0,
                           measure: HighFrequencyMeasure = HighFrequencyMeasure.FOURIER_AMPLITUDE,
                           rate_hz: float | None = None,
                           segment_s: float = 4.0) -> HighFrequencyContent:
    """The high-frequency share of one trial's normal force (thesis 6.1.1).

    Args:
        time_ns: sample stamps (ns), increasing (repeated stamps are dropped).
        normal_force: F_perp per sample (N, or input units), the whole trial.
        cutoff_hz: lower edge of the high band (Hz).
        max_hz: upper edge (Hz); clipped to the Nyquist frequency of the spectrum's rate.
        measure: the thesis's amplitude ratio (default) or a power ratio.
        rate_hz: the spectrum's rate (Hz); None: 100 Hz for the amplitude ratio (the
            thesis's), the samples' median rate for the power ratios.
        segment_s: Welch segment length (s), for ``WELCH_POWER`` only.

    Raises:
        ValueError: too few samples, or a cut-off at or above the Nyquist frequency of the
            sensor or of ``rate_hz`` (the sensor is too slow for the band: the message names
            both).
    """
    t_ns = np.asarray(time_ns, dtype=np.int64).reshape(-1)
    force = _array(normal_force, "normal_force")
    _same_length(time_ns=t_ns.astype(float), normal_force=force)
    keep = np.concatenate([[True], np.diff(t_ns) > 0]) if len(t_ns) else np.zeros(0, bool)
    t_s = (t_ns[keep] - (t_ns[0] if len(t_ns) else 0)) / NS_PER_S
    _, grid_values, sensor_rate = resample_uniform(t_s, force[keep])
    amplitude = measure is HighFrequencyMeasure.FOURIER_AMPLITUDE
    rate = float(rate_hz) if rate_hz is not None else (
        THESIS_RATE_HZ if amplitude else sensor_rate)
    nyquist = 0.5 * min(rate, sensor_rate)
    if cutoff_hz >= nyquist:
        raise ValueError(f"cutoff_hz {cutoff_hz:g} Hz is at or above the Nyquist frequency "
                         f"{nyquist:g} Hz of a signal sampled at {min(rate, sensor_rate):g} Hz")
    if not math.isclose(rate, sensor_rate, rel_tol=1e-6):
        if amplitude:
            grid_values, rate = fourier_resample(grid_values, sensor_rate, rate)
        else:
            _, grid_values, rate = resample_uniform(t_s, force[keep], rate_hz=rate)
    top = min(max_hz, 0.5 * rate)
    spectrum: Spectrum | AmplitudeSpectrum
    if amplitude:
        spectrum = amplitude_spectrum(grid_values, rate)
        ratio = band_amplitude_ratio(spectrum, cutoff_hz=cutoff_hz, max_hz=top)
    else:
        method = (SpectrumMethod.WELCH if measure is HighFrequencyMeasure.WELCH_POWER
                  else SpectrumMethod.PERIODOGRAM)
        spectrum = power_spectrum(grid_values, rate, method=method, segment_s=segment_s)
        ratio = band_power_ratio(spectrum, cutoff_hz=cutoff_hz, max_hz=top)
    return HighFrequencyContent(ratio, float(cutoff_hz), float(top), float(rate), spectrum,
                                measure, float(sensor_rate))


# --- learning over trials --------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, slots=True)
class LearningTrend:
    """Least-squares line of a per-trial figure against the trial number.

    Attributes:
        slope_per_trial: change per trial (< 0: decreasing with learning).
        intercept: the line's value at trial 0.
        r_value: correlation coefficient.
        p_value: two-sided p of the slope being 0 (Wald test, t distribution).
        slope_stderr: standard error of the slope.
    """

    slope_per_trial: float
    intercept: float
    r_value: float
    p_value: float
    slope_stderr: float


@dataclasses.dataclass(frozen=True, slots=True)
class GroupComparison:
    """Two-sample t-test of the first trials against the last ones.

    Attributes:
        statistic, p_value: of scipy.stats.ttest_ind.
        mean_difference: mean(first) - mean(last) (> 0: decreased with learning).
        first_mean, last_mean: the group means.
        count: trials in each group.
        alternative: the test's alternative hypothesis ("two-sided", "greater", "less").
    """

    statistic: float
    p_value: float
    mean_difference: float
    first_mean: float
    last_mean: float
    count: int
    alternative: str


def learning_trend(values: npt.ArrayLike, trial_numbers: npt.ArrayLike | None = None
                   ) -> LearningTrend:
    """Linear regression of a per-trial figure on the trial number (1, 2, ... by default).

    Raises:
        ValueError: fewer than 3 trials, or unequal lengths.
    """
    from scipy import stats

    y = _array(values, "values")
    x = (np.arange(1, len(y) + 1, dtype=float) if trial_numbers is None
         else _array(trial_numbers, "trial_numbers"))
    _same_length(values=y, trial_numbers=x)
    if len(y) < 3:
        raise ValueError(f"a learning trend needs at least 3 trials, got {len(y)}")
    fit = stats.linregress(x, y)
    return LearningTrend(float(fit.slope), float(fit.intercept), float(fit.rvalue),
                         float(fit.pvalue), float(fit.stderr))


def first_vs_last(values: npt.ArrayLike, *, count: int = 5, equal_var: bool = True,
                  alternative: str = "two-sided") -> GroupComparison:
    """The thesis's t-test of the first ``count`` trials against the last ``count`` (6.1.1).

    Args:
        values: per-trial figures in trial order.
        count: trials per group (the groups must not overlap).
        equal_var: Student's t-test (True) or Welch's.
        alternative: "two-sided", or "greater" (first > last) or "less".

    Raises:
        ValueError: fewer than ``2 * count`` trials, count < 2, or a bad alternative.
    """
    from scipy import stats

    y = _array(values, "values")
    if count < 2:
        raise ValueError(f"count must be >= 2, got {count!r}")
    if len(y) < 2 * count:
        raise ValueError(f"first-{count} vs last-{count} needs at least {2 * count} trials, "
                         f"got {len(y)}")
    if alternative not in ("two-sided", "greater", "less"):
        raise ValueError(f"alternative must be 'two-sided', 'greater' or 'less', got "
                         f"{alternative!r}")
    first, last = y[:count], y[-count:]
    result = stats.ttest_ind(first, last, equal_var=equal_var, alternative=alternative)
    return GroupComparison(float(result.statistic), float(result.pvalue),
                           float(np.mean(first) - np.mean(last)), float(np.mean(first)),
                           float(np.mean(last)), count, alternative)


# --- hidden paths (section 6.2) --------------------------------------------------------------
@dataclasses.dataclass(frozen=True, slots=True)
class HiddenPathTrial:
    """One trial of the hidden-path experiment.

    Attributes:
        name: the trial's name (e.g. its bag).
        direction: the hidden path's final direction (the ANOVA's groups).
        time_s, x_m, y_m: the trajectory (world frame), times increasing.
        force_time_s, normal_force: F_perp over time (N or input units), same clock.
    """

    name: str
    direction: str
    time_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    force_time_s: FloatArray
    normal_force: FloatArray


@dataclasses.dataclass(frozen=True, slots=True)
class AcrossTrialDeviation:
    """The standard deviation of y across trials on a common time grid (from motion onset).

    Attributes:
        time_s: grid (s after each trial's motion onset).
        std_m: sample standard deviation (ddof=1) of y across trials (m).
        mean_x_m: mean x across trials (m), to place a time on the x axis.
        y_m: (trials, grid) resampled y, rows in the order the trials were given.
        onset_s: each trial's motion onset on its own clock (s).
    """

    time_s: FloatArray
    std_m: FloatArray
    mean_x_m: FloatArray
    y_m: FloatArray
    onset_s: FloatArray


@dataclasses.dataclass(frozen=True, slots=True)
class DivergencePoint:
    """Where the trials diverge for good.

    Attributes:
        index: grid index of the divergence.
        time_s: its time after motion onset (s); x_m the mean x of the trials there (m).
        radius_m: the threshold: the deviation's maximum before the final divergence (m).
        final_rise_index: grid index of the minimum the final rise starts from.
    """

    index: int
    time_s: float
    x_m: float
    radius_m: float
    final_rise_index: int


@dataclasses.dataclass(frozen=True, slots=True)
class ForceDrop:
    """Where one trial's normal force drops after its last extremum.

    Attributes:
        time_s: on the trial's clock (s); x_m the trial's x there (m).
        extremum: the smoothed force at its last extremum (signed).
        release_time_s: after this the smoothed |F| stays below the release threshold (s).
    """

    time_s: float
    x_m: float
    extremum: float
    release_time_s: float


@dataclasses.dataclass(frozen=True, slots=True)
class DirectionStatistics:
    """Divergence-minus-drop differences of the trials of one direction."""

    direction: str
    differences_m: tuple[float, ...]
    mean_m: float
    std_m: float


@dataclasses.dataclass(frozen=True, slots=True)
class HiddenPathAnalysis:
    """Thesis 6.2.2-6.2.3 for one subject's set of trials.

    Attributes:
        deviation: the across-trial deviation of y.
        divergence: the common divergence point.
        drops: each trial's force-dropping point (None: the force never returns to ~0).
        differences_m: divergence x - drop x per trial (nan where there is no drop).
        by_direction: per-direction means.
        t_statistic, t_p_value: one-sample t-test of the differences > 0 (one-sided).
        anova_f, anova_p_value: one-way ANOVA of the differences across directions (nan when
            fewer than two directions have two or more trials).
    """

    deviation: AcrossTrialDeviation
    divergence: DivergencePoint
    drops: tuple[ForceDrop | None, ...]
    differences_m: tuple[float, ...]
    by_direction: tuple[DirectionStatistics, ...]
    t_statistic: float
    t_p_value: float
    anova_f: float
    anova_p_value: float


def motion_onset_index(x_m: npt.ArrayLike, y_m: npt.ArrayLike, *,
                       onset_distance_m: float = 0.02) -> int:
    """First sample farther than ``onset_distance_m`` from the first (0 if it never moves)."""
    x = _array(x_m, "x_m")
    y = _array(y_m, "y_m")
    _same_length(x_m=x, y_m=y)
    if len(x) == 0:
        raise ValueError("an empty trajectory has no motion onset")
    moved = np.flatnonzero(np.hypot(x - x[0], y - y[0]) > onset_distance_m)
    return int(moved[0]) if len(moved) else 0


def across_trial_deviation(trials: Sequence[HiddenPathTrial], *, grid_step_s: float = 0.05,
                           onset_distance_m: float = 0.02) -> AcrossTrialDeviation:
    """Standard deviation of y across trials over time, each trial timed from its onset.

    The grid runs from 0 to the shortest trial's span after its onset.

    Raises:
        ValueError: fewer than 2 trials, a bad step, or no common time span.
    """
    if len(trials) < 2:
        raise ValueError(f"a deviation across trials needs at least 2 trials, got {len(trials)}")
    if not (math.isfinite(grid_step_s) and grid_step_s > 0.0):
        raise ValueError(f"grid_step_s must be > 0, got {grid_step_s!r}")
    onsets, spans = [], []
    for trial in trials:
        t = _array(trial.time_s, f"{trial.name}: time_s")
        onset = t[motion_onset_index(trial.x_m, trial.y_m, onset_distance_m=onset_distance_m)]
        onsets.append(float(onset))
        spans.append(float(t[-1] - onset))
    span = min(spans)
    if span <= grid_step_s:
        raise ValueError(f"the trials share no time span after their motion onsets "
                         f"(shortest: {span:.3g} s)")
    grid = np.arange(0.0, span + 1e-9, grid_step_s)
    ys = np.array([np.interp(grid + onset, trial.time_s, trial.y_m)
                   for trial, onset in zip(trials, onsets)])
    xs = np.array([np.interp(grid + onset, trial.time_s, trial.x_m)
                   for trial, onset in zip(trials, onsets)])
    return AcrossTrialDeviation(grid, np.std(ys, axis=0, ddof=1), np.mean(xs, axis=0), ys,
                                np.array(onsets))


def divergence_point(time_s: npt.ArrayLike, std_m: npt.ArrayLike, *,
                     mean_x_m: npt.ArrayLike | None = None,
                     min_depth_fraction: float = 0.2,
                     min_radius_m: float = 0.0) -> DivergencePoint:
    """The divergence point of the across-trial deviation (thesis 6.2.2, made precise).

    The final divergence starts at the last local minimum of ``std`` that lies at least
    ``min_depth_fraction`` below the maximum of ``std`` before it (the trials came back
    together after the common part, e.g. past the obstacle); the radius is the maximum of
    ``std`` up to that minimum (at least ``min_radius_m``); the divergence point is the sample
    after the minimum from which ``std`` stays above the radius to the end. Without such a
    minimum (the trials spread from the start) the minimum is the first sample.

    Args:
        time_s: the grid (s); std_m: the deviation on it (m).
        mean_x_m: mean x on the grid (m), to report the divergence's x (nan without).
        min_depth_fraction: a minimum counts when this share below the maximum before it
            (wiggles of the deviation are ignored).
        min_radius_m: floor of the radius (m).

    Raises:
        ValueError: unequal lengths, or the deviation does not end above the radius.
    """
    from scipy import signal

    t = _array(time_s, "time_s")
    std = _array(std_m, "std_m")
    _same_length(time_s=t, std_m=std)
    x = np.full_like(t, math.nan) if mean_x_m is None else _array(mean_x_m, "mean_x_m")
    _same_length(time_s=t, mean_x_m=x)
    if len(std) < 3:
        raise ValueError(f"need at least 3 grid samples, got {len(std)}")
    minima, _ = signal.find_peaks(-std)
    running_max = np.maximum.accumulate(std)
    deep = [int(i) for i in minima
            if running_max[i] - std[i] >= min_depth_fraction * running_max[i] > 0.0]
    start = deep[-1] if deep else 0
    radius = max(float(np.max(std[: start + 1])), min_radius_m)
    below = np.flatnonzero(std[start:] <= radius)
    index = start + int(below[-1]) + 1
    if index >= len(std):
        raise ValueError(f"the deviation does not stay above the radius {radius:.3g} m to the "
                         f"end after t = {t[start]:.3g} s: the trials do not diverge")
    return DivergencePoint(index, float(t[index]), float(x[index]), radius, start)


def _moving_average(values: FloatArray, window: int) -> FloatArray:
    if window <= 1:
        return values.copy()
    kernel = np.ones(window) / window
    padded = np.pad(values, (window // 2, window - 1 - window // 2), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def force_drop_point(time_s: npt.ArrayLike, normal_force: npt.ArrayLike,
                     trajectory_time_s: npt.ArrayLike, x_m: npt.ArrayLike, *,
                     smoothing_s: float = 0.2, release_fraction: float = 0.1,
                     release_floor: float = 0.0,
                     extremum_tolerance_fraction: float = 0.05) -> ForceDrop | None:
    """The force-dropping point of one trial: where F_perp leaves its last extremum.

    Args:
        time_s, normal_force: the force over time (uniformly sampled or nearly so).
        trajectory_time_s, x_m: the trial's x over time (same clock), to place the point.
        smoothing_s: moving-average window (s) against tremor (10 Hz: 0.1 s or a multiple).
        release_fraction: |F| below this share of max |F| counts as ~0.
        release_floor: ... and below this absolute value (input units).
        extremum_tolerance_fraction: how close to the extremum's |F| still counts as at it.

    Returns:
        The drop point, or None when the force never returns to ~0 (or is ~0 throughout).

    Raises:
        ValueError: unequal lengths or fewer than 3 samples.
    """
    t = _array(time_s, "time_s")
    force = _array(normal_force, "normal_force")
    _same_length(time_s=t, normal_force=force)
    if len(t) < 3:
        raise ValueError(f"need at least 3 force samples, got {len(t)}")
    step = float(np.median(np.diff(t)))
    smooth = _moving_average(force, max(1, int(round(smoothing_s / step))) if step > 0 else 1)
    magnitude = np.abs(smooth)
    peak = float(np.max(magnitude))
    threshold = max(release_fraction * peak, release_floor)
    if peak <= 0.0 or peak <= release_floor:
        return None
    above = np.flatnonzero(magnitude > threshold)
    release = int(above[-1])
    if release >= len(t) - 1:
        return None  # still pushing at the end: no drop observed
    # Walk back from the release: |F| rises to the last extremum, then falls (going back) by
    # more than the tolerance, or the trial's start is reached.
    tolerance = extremum_tolerance_fraction * peak
    best, best_index = magnitude[release], release
    for index in range(release, -1, -1):
        if magnitude[index] > best:
            best, best_index = magnitude[index], index
        elif magnitude[index] < best - tolerance:
            break
    at_extremum = np.flatnonzero(magnitude[best_index: release + 1] >= best - tolerance)
    drop = best_index + int(at_extremum[-1])
    drop_time = float(t[drop])
    x = float(np.interp(drop_time, _array(trajectory_time_s, "trajectory_time_s"),
                        _array(x_m, "x_m")))
    return ForceDrop(drop_time, x, float(smooth[best_index]), float(t[release]))


def hidden_path_analysis(trials: Sequence[HiddenPathTrial], *, grid_step_s: float = 0.05,
                         onset_distance_m: float = 0.02,
                         divergence_options: Mapping[str, float] | None = None,
                         drop_options: Mapping[str, float] | None = None
                         ) -> HiddenPathAnalysis:
    """Divergence point, force-dropping points and their differences (thesis 6.2.2-6.2.3).

    Args:
        trials: the subject's trials (any order; results follow it).
        grid_step_s, onset_distance_m: see :func:`across_trial_deviation`.
        divergence_options: keyword arguments of :func:`divergence_point`.
        drop_options: keyword arguments of :func:`force_drop_point`.

    Raises:
        ValueError: fewer than 2 trials, no divergence, or no trial with a force drop.
    """
    from scipy import stats

    deviation = across_trial_deviation(trials, grid_step_s=grid_step_s,
                                       onset_distance_m=onset_distance_m)
    divergence = divergence_point(deviation.time_s, deviation.std_m,
                                  mean_x_m=deviation.mean_x_m, **(divergence_options or {}))
    drops = tuple(force_drop_point(trial.force_time_s, trial.normal_force, trial.time_s,
                                   trial.x_m, **(drop_options or {})) for trial in trials)
    differences = tuple(divergence.x_m - drop.x_m if drop is not None else math.nan
                        for drop in drops)
    valid = np.array([d for d in differences if math.isfinite(d)])
    if len(valid) == 0:
        raise ValueError("no trial's normal force returns to ~0: no force-dropping point")
    groups: dict[str, list[float]] = {}
    for trial, difference in zip(trials, differences):
        if math.isfinite(difference):
            groups.setdefault(trial.direction, []).append(difference)
    by_direction = tuple(
        DirectionStatistics(name, tuple(values), float(np.mean(values)),
                            float(np.std(values, ddof=1)) if len(values) > 1 else math.nan)
        for name, values in sorted(groups.items()))
    if len(valid) >= 2:
        test = stats.ttest_1samp(valid, 0.0, alternative="greater")
        t_statistic, t_p = float(test.statistic), float(test.pvalue)
    else:
        t_statistic = t_p = math.nan
    anova_groups = [values for values in groups.values() if len(values) >= 2]
    if len(anova_groups) >= 2:
        anova = stats.f_oneway(*anova_groups)
        anova_f, anova_p = float(anova.statistic), float(anova.pvalue)
    else:
        anova_f = anova_p = math.nan
    return HiddenPathAnalysis(deviation, divergence, drops, differences, by_direction,
                              t_statistic, t_p, anova_f, anova_p)
