"""Thesis chapter 6 statistics across subjects: learning figures, paired and one-sample tests.

The thesis's statistics are over subjects, one figure per subject: a subject's first-five
minus last-five high-frequency difference, its mean divergence-minus-drop difference, its
per-direction means. This module takes those per-subject figures (from
:mod:`epc_ros.core.analysis.trial_analysis`, or typed in from a table) and runs the tests
across subjects. Every result carries the name of its scope, so a within-subject test is
never mistaken for the thesis's.

Choices made here once:

- Standard deviations are sample ones (ddof = 1), as the thesis's figures are.
- "Trials before five consecutive successes" (6.1.2) is the number of the last trial that
  hit the obstacle: Table 6.1 gives 8.67 (SD 5.68) only that way. The literal reading, the
  trials before the first run of five successes, is kept beside it (7.67 on Table 6.1).
- Subjects who never hit the obstacle learnt nothing and are left out of the learning
  figures and the first-vs-last test (the thesis drops its seventh subject so).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

__all__ = [
    "SampleScope",
    "Alternative",
    "SubjectLearning",
    "Summary",
    "LearningStatistics",
    "OneSampleTest",
    "SubjectDifference",
    "PairedFirstVsLast",
    "AnovaResult",
    "HiddenPathsAcrossSubjects",
    "summarize",
    "trials_before_first_success_run",
    "learning_statistics",
    "one_sample_t_test",
    "first_last_difference",
    "paired_first_vs_last",
    "hidden_paths_across_subjects",
]


class SampleScope(enum.Enum):
    """Over what the sample of a test runs."""


    ACROSS_SUBJECTS = "across subjects (one value per subject)"
    ALL_DIFFERENCES = "all trials' differences pooled over subjects"
    WITHIN_SUBJECT = "within one subject (its trials)"


class Alternative(enum.Enum):
    """The alternative hypothesis of a test, as scipy spells it."""

    TWO_SIDED = "two-sided"
    GREATER = "greater"
    LESS = "less"


@dataclasses.dataclass(frozen=True, slots=True)
class SubjectLearning:
    """One subject's row of Table 6.1: trials performed and the trials that hit the obstacle.

    Raises:
        ValueError: fewer than 1 trial, or a hit outside 1..trials or repeated.
    """

    subject: str
    trials: int
    hits: tuple[int, ...]

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ValueError(f"{self.subject}: trials must be >= 1, got {self.trials!r}")
        if any(not 1 <= hit <= self.trials for hit in self.hits):
            raise ValueError(f"{self.subject}: hits must lie in 1..{self.trials}, got "
                             f"{self.hits!r}")
        if len(set(self.hits)) != len(self.hits):
            raise ValueError(f"{self.subject}: a hit is listed twice in {self.hits!r}")

    @property
    def last_hit_trial(self) -> int:
        """The number of the last trial that hit (0: none did)."""
        return max(self.hits, default=0)

    @property
    def is_learner(self) -> bool:
        """Whether the subject needed learning (hit the obstacle at least once)."""
        return bool(self.hits)


@dataclasses.dataclass(frozen=True, slots=True)
class Summary:
    """Mean, sample standard deviation (ddof=1; nan for one value), extremes and count."""

    mean: float
    std: float
    minimum: float
    maximum: float
    count: int


@dataclasses.dataclass(frozen=True, slots=True)
class LearningStatistics:
    """Thesis 6.1.2's learning figures over the subjects who learnt.

    Attributes:
        subjects: the learners the figures are over.
        excluded: subjects left out (no hit: no learning).
        trials: trials performed (thesis: 17, min 13, max 25, SD 4.24).
        last_hit_trial: the last trial that hit (thesis "trials before five consecutive
            successes": 8.67, SD 5.68).
        trials_before_first_success_run: the literal reading of that phrase (7.67 on Table
            6.1); nan entries are subjects who never had such a run.
    """

    subjects: tuple[str, ...]
    excluded: tuple[str, ...]
    trials: Summary
    last_hit_trial: Summary
    trials_before_first_success_run: Summary


@dataclasses.dataclass(frozen=True, slots=True)
class OneSampleTest:
    """A one-sample t-test of values against 0 (a paired test when they are differences).

    Attributes:
        name: what was tested, for tables.
        scope: over what the sample runs.
        statistic, p_value, df: the t statistic, its p and degrees of freedom.
        mean, std: of the values (std: ddof=1).
        count: number of values.
        alternative: the alternative hypothesis.
    """

    name: str
    scope: SampleScope
    statistic: float
    p_value: float
    df: int
    mean: float
    std: float
    count: int
    alternative: Alternative


@dataclasses.dataclass(frozen=True, slots=True)
class SubjectDifference:
    """One subject's first-``count`` mean minus its last-``count`` mean."""

    subject: str
    first_mean: float
    last_mean: float
    difference: float
    count: int


@dataclasses.dataclass(frozen=True, slots=True)
class PairedFirstVsLast:
    """Thesis 6.1.2's test: per subject first minus last, then a t-test across subjects.

    Attributes:
        differences: per subject, in the order given.
        test: one-sample t-test of the differences against 0 (paired first vs last).
        skipped: one line per subject left out, naming why.
    """

    differences: tuple[SubjectDifference, ...]
    test: OneSampleTest
    skipped: tuple[str, ...]


@dataclasses.dataclass(frozen=True, slots=True)
class AnovaResult:
    """One-way ANOVA; ``groups`` and ``group_sizes`` name its groups."""

    name: str
    statistic: float
    p_value: float
    groups: tuple[str, ...]
    group_sizes: tuple[int, ...]


@dataclasses.dataclass(frozen=True, slots=True)
class HiddenPathsAcrossSubjects:
    """Thesis 6.2.3 over subjects.

    Attributes:
        subject_means_m: each subject's mean divergence-minus-drop difference (m).
        direction_means_m: per subject, per direction, the mean difference (m).
        across_subjects: t-test of the subject means against 0 (the default reading).
        all_differences: t-test of every trial's difference against 0 (the other reading
            of "over all subjects"); None when fewer than 2 differences.
        anova: one-way ANOVA over directions of the subject x direction means (None: fewer
            than 2 directions with 2 or more subjects).
        skipped: one line per subject or direction left out, naming why.
    """

    subject_means_m: Mapping[str, float]
    direction_means_m: Mapping[str, Mapping[str, float]]
    across_subjects: OneSampleTest | None
    all_differences: OneSampleTest | None
    anova: AnovaResult | None
    skipped: tuple[str, ...]


def _finite(values: npt.ArrayLike, name: str) -> npt.NDArray[np.float64]:
    array = np.asarray(values, dtype=float).reshape(-1)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()!r}")
    return array


def summarize(values: npt.ArrayLike) -> Summary:
    """Mean, sample SD, min, max and count of the finite values (all nan when none)."""
    array = np.asarray(values, dtype=float).reshape(-1)
    array = array[np.isfinite(array)]
    if len(array) == 0:
        return Summary(math.nan, math.nan, math.nan, math.nan, 0)
    std = float(np.std(array, ddof=1)) if len(array) > 1 else math.nan
    return Summary(float(np.mean(array)), std, float(np.min(array)), float(np.max(array)),
                   len(array))


def trials_before_first_success_run(record: SubjectLearning, *, run_length: int = 5
                                    ) -> int | None:
    """Trials before the first ``run_length`` consecutive successes (None: no such run)."""
    if run_length < 1:
        raise ValueError(f"run_length must be >= 1, got {run_length!r}")
    hits = set(record.hits)
    streak = 0
    for trial in range(1, record.trials + 1):
        streak = 0 if trial in hits else streak + 1
        if streak == run_length:
            return trial - run_length
    return None


def learning_statistics(records: Sequence[SubjectLearning], *, run_length: int = 5
                        ) -> LearningStatistics:
    """Thesis 6.1.2's learning figures from Table 6.1-like records (see LearningStatistics).

    Raises:
        ValueError: no subject hit the obstacle (no learners).
    """
    learners = [r for r in records if r.is_learner]
    if not learners:
        raise ValueError(f"no subject hit the obstacle: no learning to describe "
                         f"({len(records)} subjects)")
    literal = [trials_before_first_success_run(r, run_length=run_length) for r in learners]
    return LearningStatistics(
        tuple(r.subject for r in learners),
        tuple(r.subject for r in records if not r.is_learner),
        summarize([r.trials for r in learners]),
        summarize([r.last_hit_trial for r in learners]),
        summarize([math.nan if n is None else n for n in literal]))


def one_sample_t_test(values: npt.ArrayLike, *, name: str, scope: SampleScope,
                      alternative: Alternative = Alternative.TWO_SIDED) -> OneSampleTest:
    """t-test of the values' mean against 0.

    Raises:
        ValueError: fewer than 2 values, or non-finite ones.
    """
    from scipy import stats

    array = _finite(values, name)
    if len(array) < 2:
        raise ValueError(f"{name}: a t-test needs at least 2 values, got {len(array)}")
    result = stats.ttest_1samp(array, 0.0, alternative=alternative.value)
    return OneSampleTest(name, scope, float(result.statistic), float(result.pvalue),
                         len(array) - 1, float(np.mean(array)), float(np.std(array, ddof=1)),
                         len(array), alternative)


def first_last_difference(subject: str, values: npt.ArrayLike, *, count: int = 5
                          ) -> SubjectDifference:
    """mean(first ``count``) - mean(last ``count``) of one subject's per-trial values.

    Raises:
        ValueError: fewer than ``2 * count`` values (the message names the subject).
    """
    array = _finite(values, f"{subject}: values")
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count!r}")
    if len(array) < 2 * count:
        raise ValueError(f"{subject}: {len(array)} trials with a value; first-{count} vs "
                         f"last-{count} needs at least {2 * count}")
    first, last = float(np.mean(array[:count])), float(np.mean(array[-count:]))
    return SubjectDifference(subject, first, last, first - last, count)


def paired_first_vs_last(per_subject: Mapping[str, npt.ArrayLike], *, count: int = 5,
                         alternative: Alternative = Alternative.TWO_SIDED,
                         name: str = "first minus last high-frequency share"
                         ) -> PairedFirstVsLast:
    """Per subject first-``count`` minus last-``count`` mean, then a t-test across subjects.

    Args:
        per_subject: each subject's per-trial values in trial order.
        count: trials in each group.
        alternative: of the test ("greater": decreased with learning).

    Raises:
        ValueError: fewer than 2 subjects with enough trials (the message lists why each
            other subject was left out).
    """
    differences, skipped = [], []
    for subject, values in per_subject.items():
        try:
            differences.append(first_last_difference(subject, values, count=count))
        except ValueError as err:
            skipped.append(str(err))
    if len(differences) < 2:
        raise ValueError(f"a test across subjects needs at least 2 subjects with "
                         f"{2 * count} trials, got {len(differences)}"
                         + (f" ({'; '.join(skipped)})" if skipped else ""))
    test = one_sample_t_test([d.difference for d in differences], name=name,
                             scope=SampleScope.ACROSS_SUBJECTS, alternative=alternative)
    return PairedFirstVsLast(tuple(differences), test, tuple(skipped))


def hidden_paths_across_subjects(
        per_subject: Mapping[str, Sequence[tuple[str, float]]], *,
        alternative: Alternative = Alternative.GREATER) -> HiddenPathsAcrossSubjects:
    """Thesis 6.2.3's tests from each subject's (direction, divergence x - drop x) per trial.

    Non-finite differences (a trial without a force drop) are left out. The t-tests run over
    the subject means (across subjects) and over all differences (pooled); the ANOVA runs
    over directions, each group holding the subjects' means in that direction.

    Raises:
        ValueError: no subject has a finite difference.
    """
    from scipy import stats

    skipped: list[str] = []
    subject_means: dict[str, float] = {}
    direction_means: dict[str, dict[str, float]] = {}
    pooled: list[float] = []
    for subject, trials in per_subject.items():
        finite = [(d, v) for d, v in trials if math.isfinite(v)]
        if len(finite) < len(trials):
            skipped.append(f"{subject}: {len(trials) - len(finite)} of {len(trials)} trials "
                           f"have no force-dropping point (left out)")
        if not finite:
            skipped.append(f"{subject}: no trial with a divergence-minus-drop difference")
            continue
        pooled += [v for _, v in finite]
        subject_means[subject] = float(np.mean([v for _, v in finite]))
        groups: dict[str, list[float]] = {}
        for direction, value in finite:
            groups.setdefault(direction, []).append(value)
        direction_means[subject] = {d: float(np.mean(v)) for d, v in sorted(groups.items())}
    if not subject_means:
        raise ValueError("no subject has a divergence-minus-drop difference")
    across = all_differences = None
    try:
        across = one_sample_t_test(list(subject_means.values()),
                                   name="divergence x - drop x, subject means",
                                   scope=SampleScope.ACROSS_SUBJECTS, alternative=alternative)
    except ValueError as err:
        skipped.append(str(err))
    try:
        all_differences = one_sample_t_test(pooled, name="divergence x - drop x, all trials",
                                            scope=SampleScope.ALL_DIFFERENCES,
                                            alternative=alternative)
    except ValueError as err:
        skipped.append(str(err))
    by_direction: dict[str, list[float]] = {}
    for means in direction_means.values():
        for direction, value in means.items():
            by_direction.setdefault(direction, []).append(value)
    groups_used = {d: v for d, v in sorted(by_direction.items()) if len(v) >= 2}
    skipped += [f"direction {d}: only {len(v)} subject mean, left out of the ANOVA"
                for d, v in sorted(by_direction.items()) if len(v) < 2]
    anova = None
    if len(groups_used) >= 2:
        result = stats.f_oneway(*groups_used.values())
        anova = AnovaResult("subject x direction means across directions",
                            float(result.statistic), float(result.pvalue),
                            tuple(groups_used), tuple(len(v) for v in groups_used.values()))
    else:
        skipped.append(f"ANOVA: needs 2 directions with 2 or more subjects, got "
                       f"{len(groups_used)}")
    return HiddenPathsAcrossSubjects(subject_means, direction_means, across, all_differences,
                                     anova, tuple(skipped))
