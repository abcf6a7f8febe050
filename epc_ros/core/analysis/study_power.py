"""Power of the thesis's across-subject paired test, and synthetic studies that check it.

The test (6.1.2, ``subject_statistics.paired_first_vs_last``): per subject, the mean
high-frequency share of the first ``count`` trials minus that of the last ``count``, then a
one-sample t-test of those differences against 0 across the subjects. The effect size is
``d = mean / SD`` of the per-subject difference (the thesis's 0.0541 / 0.0309 = 1.75). With
differences drawn normally, the t statistic over ``n`` subjects follows a noncentral t with
``n - 1`` degrees of freedom and noncentrality ``d * sqrt(n)``: the power is its mass beyond
the critical values of the central t.

Synthetic studies draw per-trial values whose per-subject first-minus-last difference has
exactly that d, so the fraction of studies the test rejects estimates the power without a
simulation. They are vectorized over studies: thousands run in well under a second.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

__all__ = [
    "THESIS_EFFECT_SIZE",
    "PowerTable",
    "paired_t_power",
    "power_table",
    "synthetic_trial_values",
    "first_last_differences",
    "paired_t_p_values",
]

THESIS_EFFECT_SIZE = 0.0541 / 0.0309
"""d of the thesis's six learners: mean / SD of first-five minus last-five (about 1.75)."""


def _check_alpha(alpha: float) -> None:
    if not (0.0 < alpha < 1.0):
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")


def paired_t_power(subjects: int, effect_size: float, *, alpha: float = 0.05,
                   two_sided: bool = True) -> float:
    """Probability that the across-subject paired t-test rejects at level ``alpha``.

    Args:
        subjects: number of subjects n (>= 2), each giving one difference.
        effect_size: d = mean / SD of the per-subject difference (dimensionless).
        alpha: the test's level. two_sided: as the thesis's test (else "greater").
    """
    from scipy import stats

    _check_alpha(alpha)
    if subjects < 2:
        raise ValueError(f"a t-test needs at least 2 subjects, got {subjects!r}")
    df = subjects - 1
    noncentrality = effect_size * math.sqrt(subjects)
    if two_sided:
        critical = stats.t.ppf(1.0 - alpha / 2.0, df)
        return float(stats.nct.sf(critical, df, noncentrality)
                     + stats.nct.cdf(-critical, df, noncentrality))
    return float(stats.nct.sf(stats.t.ppf(1.0 - alpha, df), df, noncentrality))


@dataclasses.dataclass(frozen=True, slots=True)
class PowerTable:
    """Power (0..1) per subject count (rows) and effect size (columns)."""

    subject_counts: tuple[int, ...]
    effect_sizes: tuple[float, ...]
    power: tuple[tuple[float, ...], ...]
    alpha: float

    def markdown(self) -> str:
        """The table in Markdown, power in percent."""
        header = "| subjects | " + " | ".join(f"d = {d:g}" for d in self.effect_sizes) + " |"
        rule = "|---|" + "---|" * len(self.effect_sizes)
        rows = [f"| {n} | " + " | ".join(f"{100 * p:.0f} %" for p in row) + " |"
                for n, row in zip(self.subject_counts, self.power)]
        return "\n".join([header, rule, *rows])


def power_table(subject_counts: Sequence[int] = tuple(range(3, 13)),
                effect_sizes: Sequence[float] = (0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0), *,
                alpha: float = 0.05) -> PowerTable:
    """:func:`paired_t_power` (two-sided) over a grid of subject counts and effect sizes."""
    power = tuple(tuple(paired_t_power(n, d, alpha=alpha) for d in effect_sizes)
                  for n in subject_counts)
    return PowerTable(tuple(subject_counts), tuple(float(d) for d in effect_sizes), power,
                      alpha)


def synthetic_trial_values(rng: np.random.Generator, *, studies: int, subjects: int,
                           effect_size: float, count: int = 5, baseline: float = 0.3,
                           trial_sd: float = 0.03, subject_sd: float = 0.01
                           ) -> npt.NDArray[np.float64]:
    """Per-trial high-frequency shares of synthetic studies, ``(studies, subjects, 2 count)``.

    Each subject has a learning effect drawn from N(mu, subject_sd^2), taken off the last
    ``count`` trials; every trial adds N(0, trial_sd^2). The per-subject first-minus-last
    difference is then normal with SD ``s = sqrt(subject_sd^2 + 2 trial_sd^2 / count)``, and
    mu = effect_size * s plants exactly that d.
    """
    spread = math.sqrt(subject_sd**2 + 2.0 * trial_sd**2 / count)
    learning = rng.normal(effect_size * spread, subject_sd, size=(studies, subjects, 1))
    values = baseline + rng.normal(0.0, trial_sd, size=(studies, subjects, 2 * count))
    values[:, :, count:] -= learning
    return values


def first_last_differences(values: npt.ArrayLike, *, count: int = 5
                           ) -> npt.NDArray[np.float64]:
    """mean(first ``count``) - mean(last ``count``) along the last axis (trials in order):
    ``subject_statistics.first_last_difference`` over arrays of subjects at once."""
    array = np.asarray(values, dtype=float)
    if array.shape[-1] < 2 * count:
        raise ValueError(f"{array.shape[-1]} trials; first-{count} vs last-{count} needs "
                         f"at least {2 * count}")
    return array[..., :count].mean(axis=-1) - array[..., -count:].mean(axis=-1)


def paired_t_p_values(differences: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Two-sided p of the one-sample t-test against 0 along the last axis (subjects): the
    test ``subject_statistics.one_sample_t_test`` runs, for many studies at once."""
    from scipy import stats

    return np.asarray(stats.ttest_1samp(np.asarray(differences, dtype=float), 0.0,
                                        axis=-1).pvalue, dtype=float)
