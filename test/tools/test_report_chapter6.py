"""`epc-ros report` as thesis chapter 6 ran it: subjects, tests across them, success judged
from the run's own gains (on the Scooter chain's own obstacle runs)."""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from epc_ros.core.analysis import trial_analysis as ta
from epc_ros.tools import report as rp
from epc_ros.tools.cli import main as cli

from helpers.scooter_chain import XDIST_GROUP, line_obstacle_run, run_chain

HERE = Path(__file__).resolve().parent
# The designed and no-push runs are test/core/test_scooter_closed_loop.py's own, made once
# for both modules (one xdist worker: this group).
pytestmark = XDIST_GROUP


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(f"_ch6_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bags = _module(HERE / "test_report.py")  # its synthetic trial bags


def report(source: Path, out: Path, *extra: str) -> dict:
    assert cli(["report", str(source), "--out", str(out), *extra]) == 0
    return json.loads((out / "report.json").read_text())


def touch_bag(path: Path) -> Path:
    path.mkdir(parents=True)
    (path / "metadata.yaml").write_text("{}\n")
    return path


# --- subjects ----------------------------------------------------------------------------
def test_a_directory_per_subject_groups_the_trials(tmp_path):
    for subject in ("S2", "S10", "S1"):
        for k in (1, 2):
            touch_bag(tmp_path / subject / f"trial{k}")
    groups = rp.group_by_subject(tmp_path, rp.find_trials(tmp_path))
    assert list(groups) == ["S1", "S2", "S10"]
    assert [p.name for p in groups["S10"]] == ["trial1", "trial2"]
    assert list(rp.group_by_subject(tmp_path, rp.find_trials(tmp_path), "none")) == [""]


def test_loose_trials_make_one_subject_and_a_manifest_names_subjects(tmp_path):
    touch_bag(tmp_path / "a" / "trial1")
    touch_bag(tmp_path / "loose")
    assert list(rp.group_by_subject(tmp_path, rp.find_trials(tmp_path))) == [""]
    (tmp_path / "subjects.yaml").write_text(yaml.safe_dump({"S1": ["a"], "S2": ["loose"]}))
    groups = rp.group_by_subject(tmp_path, rp.find_trials(tmp_path))
    assert {k: [p.name for p in v] for k, v in groups.items()} == {
        "S1": ["trial1"], "S2": ["loose"]}
    (tmp_path / "subjects.yaml").write_text(yaml.safe_dump({"S3": ["missing"]}))
    with pytest.raises(ValueError, match="S3"):
        rp.group_by_subject(tmp_path, rp.find_trials(tmp_path))


TABLE_6_1 = {"S1": (18, (1, 2, 3, 4, 5, 7)), "S2": (13, (1, 2, 3, 5)),
             "S3": (25, (1, 2, 3, 4, 6, 8, 10, 14, 16, 20)), "S4": (15, (1, 2, 8)),
             "S5": (16, (1, 2, 3, 4, 5, 7)), "S6": (15, (1, 2, 4, 5)), "S7": (5, ())}


def options(**changes) -> argparse.Namespace:
    defaults = rp.build_parser("report").parse_args(["in", "--out", "out"])
    return argparse.Namespace(**{**vars(defaults), **changes})


def test_across_subjects_from_table_6_1_and_the_thesis_differences(tmp_path):
    base = np.arange(6.0)
    wanted = 0.0541 + 0.0309 * (base - base.mean()) / base.std(ddof=1)
    subjects = {}
    for index, (subject, (count, hits)) in enumerate(TABLE_6_1.items()):
        difference = wanted[index] if index < 6 else 0.0
        ratios = np.full(count, 0.2)
        ratios[:5] += difference
        rows = [{"trial": f"trial{k + 1}", "hf_ratio": float(r), "hit_obstacle": k + 1 in hits}
                for k, r in enumerate(ratios)]
        if subject == "S2":
            rows[6]["hf_ratio"] = None   # no wrench in one trial: still 12 with a share
        spectra = [SimpleNamespace(spectrum=None) for _ in rows]
        subjects[subject] = (spectra, rows)
    result = rp.across_subjects(subjects, options())
    learning = result["learning"]
    assert learning["subjects"] == ["S1", "S2", "S3", "S4", "S5", "S6"]
    assert round(learning["trials"]["mean"], 2) == 17.0
    assert round(learning["trials"]["std"], 2) == 4.24
    assert round(learning["last_hit_trial"]["mean"], 2) == 8.67
    assert round(learning["last_hit_trial"]["std"], 2) == 5.68
    test = result["first_vs_last"]["test"]
    assert (test["count"], round(test["statistic"], 2), round(test["p_value"], 4)) == (
        6, 4.29, 0.0078)
    assert test["scope"].startswith("across subjects")
    assert any("S7" in note and "never hit" in note for note in result["notes"])


def test_hidden_paths_and_missing_data_across_subjects():
    subjects = {}
    for number in range(1, 4):
        rows = [{"trial": f"{d}_trial{k}", "hf_ratio": None, "hit_obstacle": False,
                 "direction": d, "divergence_minus_drop_x_m": 0.3 + 0.01 * number + 0.01 * k}
                for d in ("left", "right") for k in range(1, 4)]
        subjects[f"S{number}"] = ([SimpleNamespace(spectrum=None)] * len(rows), rows)
    subjects["S3"][1][0]["divergence_minus_drop_x_m"] = None
    result = rp.across_subjects(subjects, options())
    hidden = result["hidden_paths"]
    assert hidden["across_subjects"]["count"] == 3
    assert hidden["all_differences"]["count"] == 17
    assert hidden["anova"]["groups"] == ["left", "right"]
    notes = result["notes"]
    assert any(n.startswith("S3:") and "no force-dropping point" in n for n in notes)
    assert any("no learning trial" in n for n in notes)   # every trial names a direction
    assert any(n.startswith("first vs last across subjects") for n in notes)


def test_two_subjects_from_bags_give_the_across_subject_report(tmp_path, capsys):
    root = tmp_path / "study"
    for subject, scale in (("S1", 3.0), ("S2", 2.0)):
        for number in range(1, 11):
            bags.write_ours(root / subject / f"trial{number}", bags.trial_messages(
                tremor_n=scale * 0.8 ** number, duration_s=5.0, seed=number,
                with_wrench=not (subject == "S2" and number == 4)))
    result = report(root, tmp_path / "out")
    assert result["tests"] == "across"
    assert set(result["subjects"]) == {"S1", "S2"}
    # S2 lost trial 4's wrench: 9 shares, too few for first 5 vs last 5
    err = capsys.readouterr().err
    assert "S2: 9 trials with a value" in err and "trial4: no high-frequency share" in err
    assert "learning_trend" not in result["subjects"]["S1"]   # within-subject: an option
    for subject in ("S1", "S2"):
        assert (tmp_path / "out" / subject / "high_frequency.png").stat().st_size > 10_000
    markdown = (tmp_path / "out" / "trials.md").read_text()
    assert "2 subjects, 20 trials" in markdown and "## Left out" in markdown
    # The same tests within each subject too; --no-figures: the numbers alone (the figures
    # were half of this test's time).
    within = report(root, tmp_path / "within", "--tests", "both", "--no-figures")
    assert within["subjects"]["S1"]["first_vs_last"]["scope"].startswith("within")
    assert within["across_subjects"] == result["across_subjects"]   # as without it
    assert not list((tmp_path / "within").rglob("*.png"))
    assert "2 subjects, 20 trials" in (tmp_path / "within" / "trials.md").read_text()


def test_the_cutoff_sweep_figure_for_one_subject(tmp_path):
    root = tmp_path / "learning"
    for number in range(1, 11):
        bags.write_ours(root / f"trial{number}", bags.trial_messages(
            tremor_n=3.0 * 0.7 ** number, duration_s=5.0, seed=number))
    result = report(root, tmp_path / "out")
    sweep = {entry["cutoff_hz"]: entry for entry in result["cutoff_sweep"]}
    assert set(sweep) == {2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 20.0}
    assert sweep[10.0]["mean_difference"] > 0 and sweep[10.0]["scope"].startswith("within")
    assert (tmp_path / "out" / "cutoff_sweep.png").stat().st_size > 10_000


# --- success from the run's own gains, on the Scooter chain's obstacle run ------------------


def write_chain_bag(path: Path, scenario, run: dict) -> Path:
    store = bags.typestore()
    spec = {"kind": "line", "start_xy": [0.0, 0.0], "heading_rad": 0.0,
            "length_m": scenario.path.length_m}
    (obstacle,) = scenario.obstacles
    messages = [(bags.DEFINITION, 0.0, bags.build(store, "std_msgs/msg/String",
                                                  data=yaml.safe_dump(spec))),
                (bags.OBSTACLES, 0.0, bags.build(store, bags.TYPES[bags.OBSTACLES], markers=[
                    bags.build(store, "visualization_msgs/msg/Marker",
                               header=bags.header(store, 0.0), type=3, action=0,
                               pose=bags.build(store, "geometry_msgs/msg/Pose",
                                               position=bags.build(
                                                   store, "geometry_msgs/msg/Point",
                                                   x=obstacle.x_m, y=obstacle.y_m)),
                               scale=bags.build(store, "geometry_msgs/msg/Vector3",
                                                x=2 * obstacle.radius_m,
                                                y=2 * obstacle.radius_m, z=1.0))]))]
    for k, t_s in enumerate(run["t"]):
        pose = bags.build(store, "geometry_msgs/msg/Pose", position=bags.build(
            store, "geometry_msgs/msg/Point", x=run["x"][k], y=run["y"][k]))
        pose.orientation.z, pose.orientation.w = math.sin(run["yaw"][k] / 2), math.cos(
            run["yaw"][k] / 2)
        messages.append((bags.TRUTH, t_s, bags.build(
            store, bags.TYPES[bags.TRUTH], header=bags.header(store, t_s),
            pose=bags.build(store, "geometry_msgs/msg/PoseWithCovariance", pose=pose))))
        messages.append((bags.STATE, t_s, bags.build(
            store, bags.TYPES[bags.STATE], header=bags.header(store, t_s), s=run["s"][k],
            y=run["lateral"][k], speed=run["speed"][k], mode=int(run["mode"][k]),
            alpha_translation=run["alpha_1"][k], alpha_rotation=run["alpha_2"][k])))
        messages.append((bags.WRENCH, t_s, bags.build(  # a Scooter bag: it has a wrench
            store, bags.TYPES[bags.WRENCH], header=bags.header(store, t_s, "ft_sensor"),
            wrench=bags.build(store, "geometry_msgs/msg/Wrench", force=bags.build(
                store, "geometry_msgs/msg/Vector3", x=9.0, y=0.1 * math.sin(7.0 * t_s))))))
    return bags.write_ours(path, messages)


@pytest.fixture(scope="module")
def obstacle_runs(tmp_path_factory):
    """The bundled scenario as designed, with the push never released, and without a push."""
    runs = {name: line_obstacle_run(name) for name in ("designed", "no_push")}
    scenario, _ = runs["designed"]
    (push,) = scenario.operator.pushes
    held = dataclasses.replace(scenario, operator=dataclasses.replace(
        scenario.operator, pushes=(dataclasses.replace(push, end_s_m=40.0),)))
    runs["held"] = (held, run_chain(held))
    root = tmp_path_factory.mktemp("obstacle_runs")
    return {name: write_chain_bag(root / name, variant, run)
            for name, (variant, run) in runs.items()}


def test_the_designed_obstacle_run_succeeds_by_its_own_gains(obstacle_runs, tmp_path):
    (row,) = report(obstacle_runs["designed"], tmp_path / "out")["trials"]
    assert row["hit_obstacle"] is False and row["returned_to_path"] is True
    assert row["success"] is True
    assert row["vehicle"] == "scooter" and row["gains_source"].endswith("scooter.yaml")
    assert (row["k_p_lateral"], row["k_v_lateral"]) == (4.0, 4.0)  # config/scooter.yaml
    assert row["return_tolerance_m"] == pytest.approx(0.02)
    assert 2.0 < row["settle_m"] < 4.2
    # the old fixed rule (settle within 2 m, 5 cm) failed this run
    (old,) = report(obstacle_runs["designed"], tmp_path / "old", "--settle-m", "2",
                    "--return-tolerance", "0.05")["trials"]
    assert old["returned_to_path"] is False


def test_a_push_never_released_has_not_returned(obstacle_runs, tmp_path):
    (row,) = report(obstacle_runs["held"], tmp_path / "out")["trials"]
    assert row["hit_obstacle"] is False
    assert row["returned_to_path"] is False and row["success"] is False
    assert "never released" in row["return_note"]


def test_a_run_into_the_obstacle_is_no_success(obstacle_runs, tmp_path):
    (row,) = report(obstacle_runs["no_push"], tmp_path / "out")["trials"]
    assert row["hit_obstacle"] is True and row["success"] is False


def test_softer_gains_from_a_params_file_judge_later(obstacle_runs, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"controller": {"ros__parameters": {
        "vehicle": "scooter", "scooter": {"k_p_lateral": 1.0, "k_v_lateral": 2.0}}}}))
    (row,) = report(obstacle_runs["designed"], tmp_path / "out", "--params-file",
                    str(params))["trials"]
    assert (row["k_p_lateral"], row["k_v_lateral"]) == (1.0, 2.0)
    assert row["gains_source"] == str(params)
    assert row["settle_m"] > 5.0 and row["returned_to_path"] is False  # path too short


def test_band_ratio_of_a_power_spectrum_matches_its_measure():
    t_ns = np.round(np.arange(0, 20.0, 0.01) * 1e9).astype(np.int64)
    force = np.sin(2 * np.pi * 3 * t_ns / 1e9) + np.sin(2 * np.pi * 20 * t_ns / 1e9)
    content = ta.high_frequency_content(t_ns, force,
                                        measure=ta.HighFrequencyMeasure.PERIODOGRAM_POWER)
    assert ta.band_ratio(content.spectrum, cutoff_hz=10, max_hz=50) == pytest.approx(
        content.ratio)
