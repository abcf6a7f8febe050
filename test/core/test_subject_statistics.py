"""Across-subject statistics of thesis chapter 6 against the thesis's own figures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epc_ros.core.analysis import subject_statistics as ss

# Table 6.1, subjects by number (trials performed, trials that hit the obstacle).
TABLE_6_1 = [
    ss.SubjectLearning("S1", 18, (1, 2, 3, 4, 5, 7)),
    ss.SubjectLearning("S2", 13, (1, 2, 3, 5)),
    ss.SubjectLearning("S3", 25, (1, 2, 3, 4, 6, 8, 10, 14, 16, 20)),
    ss.SubjectLearning("S4", 15, (1, 2, 8)),
    ss.SubjectLearning("S5", 16, (1, 2, 3, 4, 5, 7)),
    ss.SubjectLearning("S6", 15, (1, 2, 4, 5)),
    ss.SubjectLearning("S7", 5, ()),
]


def values_with(mean: float, std: float, count: int = 6) -> np.ndarray:
    """``count`` values whose mean and sample SD are exactly ``mean`` and ``std``."""
    base = np.arange(count, dtype=float)
    base = (base - base.mean()) / base.std(ddof=1)
    return mean + std * base


def test_table_6_1_gives_the_thesis_learning_figures():
    result = ss.learning_statistics(TABLE_6_1)
    assert result.subjects == ("S1", "S2", "S3", "S4", "S5", "S6")
    assert result.excluded == ("S7",)
    trials = result.trials
    assert (round(trials.mean, 2), trials.minimum, trials.maximum, round(trials.std, 2)) == (
        17.0, 13, 25, 4.24)
    assert (round(result.last_hit_trial.mean, 2), round(result.last_hit_trial.std, 2)) == (
        8.67, 5.68)
    # The literal reading of "trials before five consecutive successes": S4's 3-7 already
    # are five successes, so it differs from the thesis's figure.
    assert round(result.trials_before_first_success_run.mean, 2) == 7.67


@pytest.mark.parametrize("record, expected", [
    (TABLE_6_1[0], 7), (TABLE_6_1[2], 20), (TABLE_6_1[3], 2), (TABLE_6_1[6], 0)])
def test_first_success_run(record, expected):
    assert ss.trials_before_first_success_run(record) == expected


def test_no_run_of_five_successes_is_none():
    assert ss.trials_before_first_success_run(ss.SubjectLearning("S", 6, (1, 3, 6))) is None


@pytest.mark.parametrize("trials, hits", [(0, ()), (5, (6,)), (5, (2, 2))])
def test_bad_table_rows_are_rejected(trials, hits):
    with pytest.raises(ValueError, match="S9"):
        ss.SubjectLearning("S9", trials, hits)


def test_no_learner_is_a_clear_error():
    with pytest.raises(ValueError, match="no subject hit"):
        ss.learning_statistics([TABLE_6_1[6]])


def test_thesis_mean_and_sd_of_six_differences_give_its_t_and_p():
    differences = values_with(0.0541, 0.0309)
    assert_allclose([differences.mean(), differences.std(ddof=1)], [0.0541, 0.0309])
    test = ss.one_sample_t_test(differences, name="hf", scope=ss.SampleScope.ACROSS_SUBJECTS)
    assert (round(test.statistic, 2), test.df, round(test.p_value, 4)) == (4.29, 5, 0.0078)
    assert test.p_value < 0.0079


def test_paired_first_vs_last_runs_across_subjects_and_names_the_skipped():
    wanted = values_with(0.0541, 0.0309)
    per_subject = {}
    for number, difference in enumerate(wanted, start=1):
        last = np.full(5, 0.1)
        middle = np.linspace(0.3, 0.1, 3 + number)
        per_subject[f"S{number}"] = np.concatenate([last + difference, middle, last])
    per_subject["S7"] = np.full(7, 0.2)  # too few trials for first 5 vs last 5
    result = ss.paired_first_vs_last(per_subject)
    assert [d.subject for d in result.differences] == [f"S{k}" for k in range(1, 7)]
    assert_allclose([d.difference for d in result.differences], wanted)
    assert result.test.scope is ss.SampleScope.ACROSS_SUBJECTS
    assert round(result.test.p_value, 4) == 0.0078
    (line,) = result.skipped
    assert "S7" in line and "7 trials" in line and "10" in line


def test_one_subject_is_too_few_for_a_test_across_subjects():
    with pytest.raises(ValueError, match="at least 2 subjects"):
        ss.paired_first_vs_last({"S1": np.arange(10.0)})


def test_hidden_paths_tests_across_subjects_pooled_and_anova():
    rng = np.random.default_rng(4)
    directions = ("left_45", "left_90", "right_45", "right_90")
    per_subject = {}
    for number in range(1, 8):
        offset = 0.1 + 0.02 * number
        per_subject[f"S{number}"] = [(d, offset + rng.normal(0, 0.05))
                                     for d in directions for _ in range(3)]
    per_subject["S3"][0] = ("left_45", math.nan)  # one trial without a drop
    result = ss.hidden_paths_across_subjects(per_subject)
    means = [np.nanmean([v for _, v in trials]) for trials in per_subject.values()]
    assert_allclose(list(result.subject_means_m.values()), means)
    assert result.across_subjects.count == 7 and result.across_subjects.df == 6
    assert result.across_subjects.scope is ss.SampleScope.ACROSS_SUBJECTS
    assert result.all_differences.count == 83
    assert result.all_differences.scope is ss.SampleScope.ALL_DIFFERENCES
    assert result.across_subjects.p_value < 1e-4 and result.all_differences.p_value < 1e-10
    assert result.anova.groups == directions and result.anova.group_sizes == (7, 7, 7, 7)
    assert result.anova.p_value > 0.05
    assert any("S3" in line and "1 of 12" in line for line in result.skipped)


def test_hidden_paths_anova_is_over_the_subject_direction_means():
    from scipy import stats

    per_subject = {"S1": [("a", 1.0), ("a", 3.0), ("b", 5.0)],
                   "S2": [("a", 2.0), ("b", 4.0), ("b", 8.0)]}
    result = ss.hidden_paths_across_subjects(per_subject)
    expected = stats.f_oneway([2.0, 2.0], [5.0, 6.0])
    assert_allclose([result.anova.statistic, result.anova.p_value],
                    [expected.statistic, expected.pvalue])
    assert result.direction_means_m == {"S1": {"a": 2.0, "b": 5.0}, "S2": {"a": 2.0, "b": 6.0}}


def test_one_subject_has_no_test_across_subjects_but_keeps_the_pooled_one():
    result = ss.hidden_paths_across_subjects({"S1": [("a", 1.0), ("b", 2.0), ("a", 1.5)]})
    assert result.across_subjects is None and result.anova is None
    assert result.all_differences.count == 3
    assert any("at least 2 values" in line for line in result.skipped)
