"""`epc-ros study`: a 3-subject protocol end to end (short trials), its page, bad input."""

from __future__ import annotations

import csv
import json
import re
import shutil
from pathlib import Path

import pytest

from epc_ros.tools import study

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "studies"
REPO = Path(__file__).resolve().parents[2]

# Nine 5.5 s trials: about 20 s of CPU; the wall time is the shared machine's.
pytestmark = pytest.mark.timeout(900)


@pytest.fixture(scope="module")
def three_subjects(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    document = study.run_study(FIXTURES / "three_subjects.yaml", out, jobs=2)
    return out, document


def test_every_subject_and_trial_is_written(three_subjects):
    out, document = three_subjects
    assert document["study"]["trials"] == 9
    for subject in ("S1", "S2", "S3"):
        rows = document["subjects"][subject]["trials"]
        assert [row["trial"] for row in rows] == ["obstacle_01", "obstacle_02", "obstacle_03"]
        assert all(row["hf_ratio"] is not None and row["hit_obstacle"] is not None
                   for row in rows)
        assert (out / subject / "trials.csv").is_file()
        for row in rows:
            trial = out / "trials" / subject / row["trial"]
            assert all((trial / name).is_file() for name in (
                "scenario.yaml", "params.yaml", "state.csv", "ground_truth.csv",
                "ft_wrench.csv"))


def test_subjects_differ_by_their_seeded_parameters(three_subjects):
    out, _document = three_subjects
    pushes = {(out / "trials" / s / "obstacle_01" / "scenario.yaml").read_text()
              for s in ("S1", "S2", "S3")}
    assert len(pushes) == 3


def test_unknown_experiment_and_too_few_trials_are_one_line_each(three_subjects):
    _out, document = three_subjects
    notes = document["across_subjects"]["notes"]
    unknown = [note for note in notes if "unknown experiment 'balance_beam'" in note]
    assert len(unknown) == 1 and "\n" not in unknown[0]
    for subject in ("S1", "S2", "S3"):
        assert any(f"{subject}: 3 trials with a value; first-5 vs last-5 needs at least 10"
                   in note for note in notes)


def test_page_links_existing_figures_and_shows_the_json_numbers(three_subjects):
    out, document = three_subjects
    page = (out / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page)
    assert len(links) >= 6 and all((out / link).is_file() for link in links)
    assert "not evidence about people" in page
    for subject, entry in document["subjects"].items():
        row = f"| {subject} | {len(entry['trials'])} | {entry['hits']} | {entry['successes']} " \
              f"| {entry['hf_trials']} |"
        assert row in page
    six = document["power_table"]["power"][document["power_table"]["subject_counts"].index(6)]
    assert "| 6 | " + " | ".join(f"{100 * p:.0f} %" for p in six) + " |" in page
    with open(out / "trials.csv") as stream:
        table = list(csv.DictReader(stream))
    recorded = {(row["subject"], row["trial"]): row["hf_ratio"] for row in
                (r for entry in document["subjects"].values() for r in entry["trials"])}
    assert len(table) == 9
    for row in table:
        assert float(row["hf_ratio"]) == pytest.approx(
            recorded[(row["subject"], row["trial"])], rel=1e-12)


def test_a_trial_without_its_force_sensor_is_named_and_the_rest_still_written(
        three_subjects, tmp_path):
    out, _document = three_subjects
    copy = tmp_path / "study"
    shutil.copytree(out, copy)
    (copy / "trials" / "S2" / "obstacle_02" / study.WRENCH_FILE).unlink()
    document = study.analyse_study(copy)
    notes = [note for note in document["across_subjects"]["notes"] if "S2/obstacle_02" in note]
    assert len(notes) == 1 and "ft_sensor/wrench" in notes[0]
    rows = {s: document["subjects"][s]["trials"] for s in ("S1", "S2", "S3")}
    assert [row["hf_ratio"] is None for row in rows["S2"]] == [False, True, False]
    assert all(row["hf_ratio"] is not None for s in ("S1", "S3") for row in rows[s])


def test_protocol_without_a_known_experiment_is_refused(tmp_path):
    protocol = tmp_path / "p.yaml"
    protocol.write_text(json.dumps({"subjects": 2, "experiments": [{"kind": "juggling"}]}))
    with pytest.raises(study.ProtocolError, match="juggling"):
        study.load_protocol(protocol)


def test_bundled_protocol_plans_seven_subjects_and_both_experiments():
    protocol, notes = study.load_protocol(REPO / "config" / "studies" / "thesis_seven.yaml")
    planned, _ = study.plan_trials(protocol, REPO / "config" / "studies")
    assert not notes
    subjects = {trial["subject"] for trial in planned}
    assert subjects == {f"S{i}" for i in range(1, 8)}
    hidden = [t for t in planned if t["subject"] == "S1" and "trial" in t["trial"]]
    assert len(hidden) == 12 and len({t["trial"].rsplit("_", 1)[0] for t in hidden}) == 4


def test_a_subjects_hidden_path_section_without_its_within_subject_tests_is_written():
    # The study asks for the across-subject tests only: the per-subject hidden-path summary
    # loses its t-test and ANOVA (report._within_only), and its page must still be written
    # (make study died here with a KeyError after simulating every trial).
    from epc_ros.tools import report

    hidden = {"trials": 12, "divergence_time_s": 4.0, "divergence_x_m": 2.5, "radius_m": 0.3,
              "final_rise_time_s": 3.5, "mean_drop_x_m": 1.2,
              "differences_t_statistic": 3.0, "differences_p_value_greater_than_0": 0.01,
              "anova_f": 0.5, "anova_p_value": 0.7,
              "by_direction": [{"direction": "left_45", "differences_m": [1.0, 1.2, 1.4],
                                "mean_m": 1.2, "std_m": 0.2}]}
    across_only = report._within_only({"hidden_paths": hidden}, "across")
    lines = report._analysis_lines(across_only)
    assert "- within-subject tests not run (see the across-subject tests)" in lines
    assert not any("ANOVA" in line for line in lines)
    assert "| left_45 | 3 | 1.2 | 0.2 |" in lines
    both = report._analysis_lines(report._within_only({"hidden_paths": hidden}, "both"))
    assert any(line.startswith("- within-subject test, divergence x - drop x > 0: t = 3")
               for line in both)
