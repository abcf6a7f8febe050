"""Power of the across-subject paired test: the noncentral t against synthetic studies."""

from __future__ import annotations

import numpy as np
import pytest

from epc_ros.core.analysis import study_power as sp
from epc_ros.core.analysis.subject_statistics import paired_first_vs_last

STUDIES = 2000
ALPHA = 0.05


def rejection_rate(rng, *, subjects: int, effect_size: float) -> float:
    values = sp.synthetic_trial_values(rng, studies=STUDIES, subjects=subjects,
                                       effect_size=effect_size)
    p_values = sp.paired_t_p_values(sp.first_last_differences(values))
    return float(np.mean(p_values < ALPHA))


def test_thesis_effect_at_six_subjects_is_about_92_percent():
    assert sp.THESIS_EFFECT_SIZE == pytest.approx(1.75, abs=0.005)
    assert sp.paired_t_power(6, 1.75) == pytest.approx(0.92, abs=0.005)


def test_power_table_spans_3_to_12_subjects_and_rises_with_both():
    table = sp.power_table()
    assert table.subject_counts == tuple(range(3, 13))
    assert table.effect_sizes[0] == 0.5 and table.effect_sizes[-1] == 2.0
    power = np.array(table.power)
    assert np.all(np.diff(power, axis=0) > 0) and np.all(np.diff(power, axis=1) > 0)
    assert "| 6 |" in table.markdown() and "92 %" in table.markdown()


@pytest.mark.parametrize("subjects, effect_size", [(6, 1.75), (4, 1.0), (9, 0.75)])
def test_planted_effect_is_rejected_at_the_predicted_rate(subjects, effect_size):
    rng = np.random.default_rng(17 + subjects)
    rate = rejection_rate(rng, subjects=subjects, effect_size=effect_size)
    assert abs(rate - sp.paired_t_power(subjects, effect_size)) <= 0.03


def test_no_effect_is_rejected_at_alpha():
    rate = rejection_rate(np.random.default_rng(5), subjects=6, effect_size=0.0)
    assert abs(rate - ALPHA) <= 0.015


def test_vectorized_test_is_the_projects_paired_test():
    values = sp.synthetic_trial_values(np.random.default_rng(3), studies=3, subjects=5,
                                       effect_size=1.0)
    p_values = sp.paired_t_p_values(sp.first_last_differences(values))
    for study, p_value in zip(values, p_values):
        paired = paired_first_vs_last({f"S{i + 1}": row for i, row in enumerate(study)})
        assert paired.test.p_value == pytest.approx(p_value, rel=1e-12)
