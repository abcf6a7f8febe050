"""`epc-ros report <bag|dir> --out DIR`: the thesis chapter 6 analyses of one trial, a set, or
a study of several subjects.

Input: one bag (directory, bare .mcap or .db3), one run directory of `epc-ros sim` (``bag/``
beside ``summary.json``), or a directory holding several of them (found recursively, taken
in natural name order: that order is the trial number). Subjects: a directory per subject
under the input, or ``subjects.yaml`` in it; then the thesis's tests run across subjects
(one figure per subject) and each subject gets its own directory of tables and figures.
Output in DIR:

- ``trials.md``, ``trials.csv``, ``report.json``: per trial, success (obstacle passed,
  returned to the path as the run's own gains design it), time, path length, high-frequency
  share of the normal force (the thesis's Fourier-amplitude ratio by default) and, for
  hidden-path trials, the force-dropping point; then the learning figures, the first-five vs
  last-five test and the hidden-path statistics, each named by its scope (across subjects,
  all differences pooled, or within one subject); one line per thing left out.
- PNG plots: ``run.png`` (one trial: `run_report.plot_run`), or ``trajectories.png`` and
  ``series.png`` (overlays), ``high_frequency.png``, ``hidden_paths.png`` and
  ``cutoff_sweep.png`` for sets.

A damaged bag is read up to its damage (the table says so); a bag with no readable run is
reported and skipped. See :mod:`epc_ros.core.analysis.trial_analysis` for the definitions.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import enum
import json
import math
import re
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import yaml

from epc_ros.bag.reader import BagReadError, storage_kind
from epc_ros.bag.run_series import find_topic, read_run, state_series
from epc_ros.core.analysis import subject_statistics as ss
from epc_ros.core.analysis import trial_analysis as ta
from epc_ros.core.analysis.run_metrics import (
    max_abs_after,
    release_index,
    return_criterion,
    return_tolerance,
    steady_tracking_error,
    travelled_distance,
)
from epc_ros.core.control.controller import Mode
from epc_ros.core.units import NS_PER_S
from epc_ros.graph import names
from epc_ros.graph.nodes import node_block
from epc_ros.tools.run_report import plot_run, summarize_series

__all__ = ["TrialData", "find_trials", "load_trial", "analyse", "main"]

STATE = names.ELASTIC_STATE
TRUTH = names.GROUND_TRUTH
ODOM = names.ODOM
WRENCH = names.FT_WRENCH
PATH_DEFINITION = names.PATH_DEFINITION
OBSTACLES = names.OBSTACLES
DIRECTION_PATTERN = r"^(?P<direction>.+?)[_-]?trial[_-]?\d+$"


@dataclasses.dataclass
class TrialData:
    """What one trial's bag holds, as arrays (absolute stamps in ns)."""

    name: str
    source: Path
    series: dict[str, np.ndarray]
    state_time_ns: np.ndarray
    truth_time_ns: np.ndarray
    wrench_time_ns: np.ndarray
    wrench_force_n: np.ndarray          # (n, 2): raw f_x, f_y in the sensor frame
    scenario: Any                       # name, vehicle, path, obstacles (for run_report)
    sensor_yaw_rad: float = 0.0
    trajectory_topic: str = ""
    damage: list[str] = dataclasses.field(default_factory=list)
    spectrum: ta.Spectrum | None = None  # set by trial_row when the bag has a raw wrench


# --- finding and reading trials --------------------------------------------------------------
def _natural_key(path: Path) -> list:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", str(path))]


def _is_bag(path: Path) -> bool:
    """A storage file or a directory of them (the reader's suffixes, file-compressed
    ``.mcap.zstd``/``.db3.zstd`` included), or a directory with a metadata.yaml."""
    if path.is_file():
        return bool(storage_kind(path))
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(
        storage_kind(p) for p in path.iterdir() if p.is_file()))


def _is_run_dir(path: Path) -> bool:
    return path.is_dir() and (path / "bag").is_dir() and (path / "summary.json").is_file()


def find_trials(root: Path) -> list[Path]:
    """The trials under ``root`` (itself if it is a bag or run dir), in natural name order."""
    if _is_run_dir(root) or _is_bag(root):
        return [root]
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such bag or directory")
    found: list[Path] = []
    for child in sorted(root.iterdir(), key=_natural_key):
        if child.name.startswith("."):
            continue
        if _is_run_dir(child) or _is_bag(child):
            found.append(child)
        elif child.is_dir():
            found.extend(find_trials(child) if any(child.iterdir()) else [])
    return sorted(found, key=_natural_key)


def _sensor_yaw_from_params(run_dir: Path) -> float | None:
    params = run_dir / "params.yaml"
    if not params.is_file():
        return None
    try:
        document = yaml.safe_load(params.read_text()) or {}
        section = node_block(document, "input")
        value = section.get("wrench", {}).get("sensor_yaw_rad",
                                              section.get("wrench.sensor_yaw_rad"))
    except (KeyError, TypeError, AttributeError, yaml.YAMLError):
        return None
    return None if value is None else float(value)


def _scenario_from_run_dir(run_dir: Path):
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
        from epc_ros.core.sim.scenario import load_scenario
        return load_scenario(summary["scenario_file"])
    except (OSError, KeyError, ValueError, TypeError):
        return None


def load_trial(source: Path, *, sensor_yaw_rad: float | None = None) -> TrialData:
    """Read one trial's bag (or run dir) into arrays.

    Raises:
        BagReadError: the bag cannot be opened or holds no controller state at all.
    """
    run_dir = source if _is_run_dir(source) else None
    bag = source / "bag" if run_dir else source
    obstacles = None

    def on_obstacles(record) -> None:
        nonlocal obstacles
        obstacles = [SimpleNamespace(x_m=m.pose.position.x, y_m=m.pose.position.y,
                                     radius_m=0.5 * m.scale.x)
                     for m in record.message.markers if m.action == 0]

    recording = read_run(bag, pose_topics=(TRUTH, ODOM), wrench=True, path_definition=True,
                         handlers={OBSTACLES: on_obstacles})
    topics, damage = recording.topics, list(recording.damage)
    if not len(recording.state_stamps_ns):
        raise BagReadError(f"{bag}: no readable {STATE} messages (topics: "
                           f"{', '.join(sorted(topics)) or 'none'})")
    truth = recording.pose(TRUTH)
    trajectory = truth if truth is not None and len(truth.stamps_ns) else recording.pose(ODOM)
    trajectory_topic = trajectory.topic if trajectory is not None else None
    series = state_series(recording, trajectory, from_first_stamp=True)
    state_ns = recording.state_stamps_ns
    truth_ns = trajectory.stamps_ns if trajectory is not None else np.zeros(0, dtype=np.int64)
    wrench_ns = recording.wrench_stamps_ns
    wrench_rows = recording.wrench_n
    path_text = recording.path_definition
    scenario = _scenario_from_run_dir(run_dir) if run_dir else None
    path = scenario.path if scenario is not None else None
    if path_text:
        from epc_ros.core.files.path_files import load_path_yaml
        try:
            where = find_topic(topics, PATH_DEFINITION)
            path = load_path_yaml(path_text, filename=f"{bag}:{where}")
        except ValueError as err:
            damage.append(f"recorded path definition unreadable: {err}")
    if obstacles is None:
        obstacles = list(scenario.obstacles) if scenario is not None else []
    vehicle = (getattr(scenario.vehicle, "value", scenario.vehicle) if scenario is not None
               else ("scooter" if len(wrench_rows) else "wheelchair"))
    name = source.stem if source.is_file() else source.name
    if name == "bag" and source.parent.name:
        name = source.parent.name
    yaw = sensor_yaw_rad
    if yaw is None:
        yaw = (_sensor_yaw_from_params(run_dir) if run_dir else None) or 0.0
    view = SimpleNamespace(name=name, vehicle=vehicle, path=path, obstacles=obstacles)
    return TrialData(name, source, series, state_ns, truth_ns, wrench_ns, wrench_rows[:, :2],
                     view, yaw, trajectory_topic or "", damage)


# --- per-trial figures -----------------------------------------------------------------------
def _motion_time_s(trial: TrialData, onset_distance_m: float) -> float:
    x, y, t = trial.series["x_m"], trial.series["y_m"], trial.series["truth_time_s"]
    if len(x) < 2:
        return math.nan
    start = ta.motion_onset_index(x, y, onset_distance_m=onset_distance_m)
    still = np.hypot(x - x[-1], y - y[-1]) > onset_distance_m
    end = int(np.flatnonzero(still)[-1]) + 1 if np.any(still) else len(x) - 1
    return float(t[min(end, len(t) - 1)] - t[start])


def run_gains(trial: TrialData, options: argparse.Namespace) -> tuple[float, float, str]:
    """The lateral gains (k_p, k_v) the run was driven with, and where they were read.

    From ``--params-file``, else the run's params.yaml (beside its bag), else the vehicle's
    deployment config (config/<vehicle>.yaml), else the parameter schemas' defaults.
    """
    from epc_ros.tools.rerun import controller_parameters, run_parameters_file

    vehicle = str(trial.scenario.vehicle)
    bag = trial.source / "bag" if _is_run_dir(trial.source) else trial.source
    candidates = [options.params_file, run_parameters_file(bag)]
    try:
        from epc_ros.tools.sim import share_directory
        candidates.append(share_directory() / "config" / f"{vehicle}.yaml")
    except Exception:  # noqa: BLE001 - no installed share directory: the defaults follow
        pass
    for candidate in candidates:
        if candidate is None or not Path(candidate).is_file():
            continue
        try:
            values = controller_parameters(Path(candidate), [])
        except (ValueError, OSError, yaml.YAMLError):
            continue
        return (*_lateral_gains(values, vehicle), str(candidate))
    return (*_lateral_gains(controller_parameters(None, []), vehicle), "schema defaults")


def _lateral_gains(values: dict, vehicle: str) -> tuple[float, float]:
    if vehicle == "scooter":
        return float(values["scooter"].k_p_lateral), float(values["scooter"].k_v_lateral)
    return float(values["wheelchair"].k_p), float(values["wheelchair"].k_v)


def _return_columns(trial: TrialData, lateral: np.ndarray, distance: np.ndarray,
                    alpha: np.ndarray, options: argparse.Namespace) -> dict[str, Any]:
    """returned_to_path and how it was judged: from the run's gains unless overridden."""
    columns: dict[str, Any] = {"returned_to_path": False,
                               "max_abs_lateral_after_release_m": None}
    if len(lateral) == 0:
        return columns
    release = release_index(alpha)
    if release is None and np.any(alpha > 0.0):
        columns["return_note"] = "still elastic at the end: the push was never released"
        columns["max_abs_lateral_after_release_m"] = float(abs(lateral[-1]))
        return columns
    k_p, k_v, source = run_gains(trial, options)
    columns.update(k_p_lateral=k_p, k_v_lateral=k_v, gains_source=source)
    if release is None:  # never elastic: judged on where the run ends
        after = float(abs(lateral[-1]))
        tolerance = options.return_tolerance or return_tolerance(
            steady_tracking_error(lateral, distance, alpha))
        columns.update(return_tolerance_m=tolerance)
    else:
        criterion = return_criterion(lateral, distance, alpha, release, k_p=k_p, k_v=k_v)
        settle = options.settle_m if options.settle_m is not None else criterion.settle_m
        tolerance = (options.return_tolerance if options.return_tolerance is not None
                     else criterion.tolerance_m)
        columns.update(settle_m=settle, return_tolerance_m=tolerance,
                       steady_tracking_error_m=criterion.steady_error_m)
        after = max_abs_after(lateral, distance, release, settle)
        if not math.isfinite(after):
            columns["return_note"] = (f"the run ends {distance[-1] - distance[release]:.3g} m "
                                      f"after the release, before the {settle:.3g} m it "
                                      f"needs to settle")
    columns["max_abs_lateral_after_release_m"] = after if math.isfinite(after) else None
    columns["returned_to_path"] = bool(math.isfinite(after) and after <= tolerance)
    return columns


def trial_row(trial: TrialData, options: argparse.Namespace) -> dict[str, Any]:
    """The table row of one trial (plain numbers, booleans and strings)."""
    row: dict[str, Any] = {"trial": trial.name, "source": str(trial.source),
                           "vehicle": trial.scenario.vehicle}
    series = trial.series
    if len(series["x_m"]) and trial.scenario.path is not None:
        summary = summarize_series(series, trial.scenario)
    else:
        summary = {"error": "no trajectory (ground truth or odom) or no path in the bag"}
    row["hit_obstacle"] = summary.get("hit_obstacle")
    clearance = summary.get("min_footprint_clearance_m", math.nan)
    row["min_footprint_clearance_m"] = clearance if math.isfinite(clearance) else None
    # STOPPED/FAULT ticks carry no projection (s = y = 0) and no elastic factor: the return
    # is judged on the ticks that track the path.
    tracked = ~np.isin(series["mode"], (Mode.STOPPED, Mode.FAULT))
    alpha = np.maximum(series["alpha_translation"], series["alpha_rotation"])[tracked]
    distance = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(series["s_m"][tracked])))])
    row.update(_return_columns(trial, series["lateral_m"][tracked], distance, alpha, options))
    row["success"] = bool(row["returned_to_path"] and row["hit_obstacle"] is False)
    row["time_s"] = _motion_time_s(trial, options.onset_distance)
    row["path_length_m"] = (float(travelled_distance(series["x_m"], series["y_m"])[-1])
                            if len(series["x_m"]) else None)
    row["hf_ratio"] = None
    if len(trial.wrench_time_ns) >= 16:
        try:
            t_ns, force = ta.normal_force_from_wrench(
                trial.wrench_time_ns, trial.wrench_force_n[:, 0], trial.wrench_force_n[:, 1],
                trial.state_time_ns, series["heading_error_rad"],
                sensor_yaw_rad=trial.sensor_yaw_rad)
            content = ta.high_frequency_content(
                t_ns, force, cutoff_hz=options.cutoff_hz, max_hz=options.max_hz,
                measure=ta.HighFrequencyMeasure(options.hf_measure),
                segment_s=options.segment_s)
            row["hf_ratio"] = content.ratio
            row["hf_measure"] = content.measure.value
            row["hf_band_hz"] = f"{content.cutoff_hz:g}-{content.max_hz:g}"
            row["wrench_rate_hz"] = content.sensor_rate_hz
            row["spectrum_rate_hz"] = content.rate_hz
            trial.spectrum = content.spectrum
        except ValueError as err:
            row["hf_note"] = f"{trial.name}: no high-frequency share: {err}"
    else:
        row["hf_note"] = (f"{trial.name}: no high-frequency share: {len(trial.wrench_time_ns)} "
                          f"raw {WRENCH} samples (needs 16)")
    row["damage"] = "; ".join(trial.damage)
    return row


# --- the set analyses ------------------------------------------------------------------------
def _direction(name: str, pattern: re.Pattern) -> str | None:
    match = pattern.match(name)
    return match.group("direction") if match else None


def hidden_path_trials(trials: list[TrialData], pattern: re.Pattern
                       ) -> list[ta.HiddenPathTrial]:
    """The trials whose names carry a direction (``<direction>_trial<k>``), as analysis input."""
    result = []
    for trial in trials:
        direction = _direction(trial.name, pattern)
        if direction is None or len(trial.truth_time_ns) < 3:
            continue
        zero = trial.truth_time_ns[0]
        result.append(ta.HiddenPathTrial(
            trial.name, direction, (trial.truth_time_ns - zero) / NS_PER_S,
            trial.series["x_m"], trial.series["y_m"], (trial.state_time_ns - zero) / NS_PER_S,
            trial.series["normal_input"]))
    return result


def _clean(value: Any) -> Any:
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (np.floating, np.integer)):
        return _clean(value.item())
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def analyse(trials: list[TrialData], rows: list[dict], options: argparse.Namespace) -> dict:
    """Learning trend, first-vs-last t-test and the hidden-path analysis, where they apply."""
    result: dict[str, Any] = {}
    pattern = re.compile(options.direction_pattern)
    learning_rows = [row for row in rows if _is_learning_row(row, pattern)]
    numbered = [(index + 1, row["hf_ratio"]) for index, row in enumerate(learning_rows)
                if row["hf_ratio"] is not None]
    if len(numbered) >= 3:
        numbers, ratios = zip(*numbered)
        trend = ta.learning_trend(ratios, numbers)
        result["learning_trend"] = {**dataclasses.asdict(trend),
                                    "scope": ss.SampleScope.WITHIN_SUBJECT.value}
        try:
            comparison = ta.first_vs_last(ratios, count=options.compare_count)
            result["first_vs_last"] = {**dataclasses.asdict(comparison),
                                       "scope": ss.SampleScope.WITHIN_SUBJECT.value}
        except ValueError as err:
            result["first_vs_last"] = {"note": str(err)}
    hidden = hidden_path_trials(trials, pattern)
    if options.hidden_paths == "auto":
        run_hidden = len(hidden) >= 2 and len({t.direction for t in hidden}) >= 2
    else:
        run_hidden = options.hidden_paths == "yes"
    if run_hidden:
        try:
            analysis = ta.hidden_path_analysis(hidden, grid_step_s=options.grid_step_s)
        except ValueError as err:
            result["hidden_paths"] = {"note": str(err)}
        else:
            result["hidden_paths"] = {**_hidden_summary(analysis, hidden),
                                      "scope": ss.SampleScope.WITHIN_SUBJECT.value}
            result["_hidden_analysis"] = (analysis, hidden)
            by_name = {row["trial"]: row for row in rows}
            for trial, drop, difference in zip(hidden, analysis.drops,
                                               analysis.differences_m):
                row = by_name[trial.name]
                row["direction"] = trial.direction
                row["drop_time_s"] = drop.time_s if drop else None
                row["drop_x_m"] = drop.x_m if drop else None
                row["divergence_minus_drop_x_m"] = difference
    return result


def _hidden_summary(analysis: ta.HiddenPathAnalysis, hidden: list[ta.HiddenPathTrial]
                    ) -> dict:
    divergence = analysis.divergence
    return {
        "trials": len(hidden),
        "alignment": "time from each trial's motion onset",
        "divergence_time_s": divergence.time_s, "divergence_x_m": divergence.x_m,
        "radius_m": divergence.radius_m,
        "final_rise_time_s": float(analysis.deviation.time_s[divergence.final_rise_index]),
        "mean_drop_x_m": float(np.nanmean([d.x_m for d in analysis.drops if d] or [math.nan])),
        "differences_t_statistic": analysis.t_statistic,
        "differences_p_value_greater_than_0": analysis.t_p_value,
        "anova_f": analysis.anova_f, "anova_p_value": analysis.anova_p_value,
        "by_direction": [dataclasses.asdict(d) for d in analysis.by_direction],
    }


# --- subjects ------------------------------------------------------------------------------
SUBJECTS_MANIFEST = "subjects.yaml"
"""In the input directory: ``{subject: [trial or directory, ...]}``, paths relative to it."""


def group_by_subject(root: Path, sources: list[Path], mode: str = "auto"
                     ) -> dict[str, list[Path]]:
    """{subject: its trials in order}; one subject named "" when the input is one subject.

    A ``subjects.yaml`` manifest in ``root`` names the subjects; else (``auto`` or ``dirs``)
    each directory directly under ``root`` is a subject, when the trials lie in two or more
    of them and none lies loose in ``root`` (``dirs`` forces it; loose trials then form a
    subject named after ``root``).

    Raises:
        ValueError: a manifest that is not a mapping of lists, or names a missing path.
    """
    if mode == "none" or not root.is_dir():
        return {"": sources}
    manifest = root / SUBJECTS_MANIFEST
    if manifest.is_file():
        document = yaml.safe_load(manifest.read_text()) or {}
        if not isinstance(document, dict) or not all(
                isinstance(v, list) for v in document.values()):
            raise ValueError(f"{manifest}: expected {{subject: [trial path, ...]}}")
        groups: dict[str, list[Path]] = {}
        for subject, entries in document.items():
            for entry in entries:
                path = root / str(entry)
                if not path.exists():
                    raise ValueError(f"{manifest}: subject {subject}: no {path}")
                groups.setdefault(str(subject), []).extend(find_trials(path))
        return groups
    by_directory: dict[str | None, list[Path]] = {}
    for source in sources:
        parts = source.relative_to(root).parts
        by_directory.setdefault(parts[0] if len(parts) > 1 else None, []).append(source)
    if mode == "dirs" or (None not in by_directory and len(by_directory) >= 2):
        loose = by_directory.pop(None, [])
        groups = {str(k): v for k, v in sorted(by_directory.items(),
                                              key=lambda item: _natural_key(Path(item[0])))}
        if loose:
            groups[root.name] = loose
        return groups
    return {"": sources}


def _is_learning_row(row: dict, pattern: re.Pattern) -> bool:
    return _direction(row["trial"], pattern) is None


def subject_learning(subject: str, rows: list[dict], pattern: re.Pattern
                     ) -> ss.SubjectLearning:
    """Table 6.1's row of one subject from its learning trials (those without a direction).

    Raises:
        ValueError: no learning trial, or a trial whose obstacle contact is unknown.
    """
    learning = [row for row in rows if _is_learning_row(row, pattern)]
    if not learning:
        raise ValueError(f"{subject}: no learning trial (every trial names a direction)")
    unknown = [row["trial"] for row in learning if row.get("hit_obstacle") is None]
    if unknown:
        raise ValueError(f"{subject}: obstacle contact unknown (no trajectory, path or "
                         f"obstacle) in {', '.join(unknown)}")
    return ss.SubjectLearning(subject, len(learning), tuple(
        number for number, row in enumerate(learning, start=1) if row["hit_obstacle"]))


def _learning_ratios(rows: list[dict], pattern: re.Pattern) -> list[float]:
    return [row["hf_ratio"] for row in rows
            if _is_learning_row(row, pattern) and row["hf_ratio"] is not None]


def _test_dict(test: ss.OneSampleTest | None) -> dict | None:
    return None if test is None else _clean(dataclasses.asdict(test))


def across_subjects(subjects: dict[str, tuple[list[TrialData], list[dict]]],
                    options: argparse.Namespace) -> dict[str, Any]:
    """The thesis's tests across subjects; ``notes`` holds one line per thing left out."""
    pattern = re.compile(options.direction_pattern)
    notes: list[str] = []
    result: dict[str, Any] = {"notes": notes}
    records = []
    for subject, (_, rows) in subjects.items():
        try:
            records.append(subject_learning(subject, rows, pattern))
        except ValueError as err:
            notes.append(str(err))
    learners = set(subjects)
    if records:
        result["table_6_1"] = [{"subject": r.subject, "trials": r.trials, "hits": list(r.hits),
                                "last_hit_trial": r.last_hit_trial} for r in records]
        try:
            learning = ss.learning_statistics(records)
        except ValueError as err:
            notes.append(str(err))
        else:
            result["learning"] = _clean(dataclasses.asdict(learning))
            learners = set(learning.subjects) | (set(subjects) - {r.subject for r in records})
            notes += [f"{name}: never hit the obstacle (no learning): left out of the "
                      f"learning figures and the first-vs-last test" for name in
                      learning.excluded]
    ratios = {subject: _learning_ratios(rows, pattern)
              for subject, (_, rows) in subjects.items() if subject in learners}
    try:
        paired = ss.paired_first_vs_last(ratios, count=options.compare_count)
    except ValueError as err:
        notes.append(f"first vs last across subjects: {err}")
    else:
        notes += list(paired.skipped)
        result["first_vs_last"] = {
            "differences": [dataclasses.asdict(d) for d in paired.differences],
            "test": _test_dict(paired.test)}
    result["cutoff_sweep"] = _sweep_across(subjects, learners, options, pattern)
    hidden = {subject: [(row["direction"], row["divergence_minus_drop_x_m"]
                         if row.get("divergence_minus_drop_x_m") is not None else math.nan)
                        for row in rows if row.get("direction")]
              for subject, (_, rows) in subjects.items()}
    hidden = {subject: trials for subject, trials in hidden.items() if trials}
    if hidden:
        try:
            across = ss.hidden_paths_across_subjects(hidden)
        except ValueError as err:
            notes.append(f"hidden paths across subjects: {err}")
        else:
            notes += list(across.skipped)
            result["hidden_paths"] = {
                "subject_means_m": dict(across.subject_means_m),
                "direction_means_m": {k: dict(v) for k, v in across.direction_means_m.items()},
                "across_subjects": _test_dict(across.across_subjects),
                "all_differences": _test_dict(across.all_differences),
                "anova": (None if across.anova is None
                          else _clean(dataclasses.asdict(across.anova)))}
    return result


def _sweep_ratios(trials: list[TrialData], rows: list[dict], pattern: re.Pattern,
                  cutoff_hz: float, max_hz: float) -> list[float]:
    ratios = []
    for trial, row in zip(trials, rows):
        if trial.spectrum is None or not _is_learning_row(row, pattern):
            continue
        try:
            ratios.append(ta.band_ratio(trial.spectrum, cutoff_hz=cutoff_hz, max_hz=max_hz))
        except ValueError:
            continue
    return ratios


def _sweep_across(subjects, learners, options, pattern) -> list[dict]:
    sweep = []
    for cutoff in options.cutoffs_hz:
        per_subject = {subject: _sweep_ratios(trials, rows, pattern, cutoff, options.max_hz)
                       for subject, (trials, rows) in subjects.items() if subject in learners}
        try:
            paired = ss.paired_first_vs_last(per_subject, count=options.compare_count)
        except ValueError:
            continue
        sweep.append({"cutoff_hz": cutoff, "mean_difference": paired.test.mean,
                      "p_value": paired.test.p_value, "subjects": paired.test.count,
                      "scope": ss.SampleScope.ACROSS_SUBJECTS.value})
    return sweep


def _sweep_within(trials: list[TrialData], rows: list[dict], options) -> list[dict]:
    pattern = re.compile(options.direction_pattern)
    sweep = []
    for cutoff in options.cutoffs_hz:
        ratios = _sweep_ratios(trials, rows, pattern, cutoff, options.max_hz)
        try:
            comparison = ta.first_vs_last(ratios, count=options.compare_count)
        except ValueError:
            continue
        sweep.append({"cutoff_hz": cutoff, "mean_difference": comparison.mean_difference,
                      "p_value": comparison.p_value, "trials": len(ratios),
                      "scope": ss.SampleScope.WITHIN_SUBJECT.value})
    return sweep


def plot_cutoff_sweep(sweep: list[dict], out: Path) -> Path | None:
    """cutoff_sweep.png: the first-minus-last difference and its p against the cut-off."""
    if not sweep:
        return None
    plt = _pyplot()
    figure, left = plt.subplots(figsize=(8, 4.5))
    cutoffs = [entry["cutoff_hz"] for entry in sweep]
    left.plot(cutoffs, [entry["mean_difference"] for entry in sweep], "o-", color="C0",
              label="first - last (mean)")
    left.axhline(0.0, color="k", lw=0.5)
    left.set_xlabel("cut-off [Hz]")
    left.set_ylabel("first - last high-frequency share", color="C0")
    right = left.twinx()
    right.semilogy(cutoffs, [max(entry["p_value"], 1e-12) for entry in sweep], "s--",
                   color="C3", label="p")
    right.axhline(0.05, color="C3", lw=0.5, ls=":")
    right.set_ylabel("p", color="C3")
    left.set_title(f"cut-off sweep ({sweep[0]['scope']})")
    left.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(out / "cutoff_sweep.png", dpi=110)
    plt.close(figure)
    return out / "cutoff_sweep.png"


# --- output ----------------------------------------------------------------------------------
COLUMNS = ["trial", "vehicle", "success", "hit_obstacle", "min_footprint_clearance_m",
           "returned_to_path", "max_abs_lateral_after_release_m", "settle_m",
           "return_tolerance_m", "time_s", "path_length_m",
           "hf_ratio", "direction", "drop_time_s", "drop_x_m", "divergence_minus_drop_x_m",
           "damage"]


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else ""
    return str(value)


def write_tables(rows: list[dict], analyses: dict, out: Path) -> None:
    """trials.csv, trials.md and report.json."""
    columns = [c for c in COLUMNS if any(row.get(c) not in (None, "") for row in rows)]
    with open(out / "trials.csv", "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for row in rows:
            writer.writerow(["" if row.get(c) is None else row.get(c) for c in columns])
    lines = ["# Trials", "", "| # | " + " | ".join(columns) + " |",
             "|---|" + "---|" * len(columns)]
    for index, row in enumerate(rows, start=1):
        lines.append(f"| {index} | " + " | ".join(_format(row.get(c)) for c in columns) + " |")
    lines += _analysis_lines(analyses)
    (out / "trials.md").write_text("\n".join(lines) + "\n")
    public = {k: v for k, v in analyses.items() if not k.startswith("_")}
    (out / "report.json").write_text(json.dumps(_clean({"trials": rows, **public}), indent=2))


def _analysis_lines(analyses: dict) -> list[str]:
    lines: list[str] = []
    trend = analyses.get("learning_trend")
    if trend:
        lines += ["", "## High-frequency content of the normal force (tests within one "
                  "subject)", "",
                  f"- learning trend: slope {trend['slope_per_trial']:+.4g} per trial "
                  f"(p = {trend['p_value']:.3g}, r = {trend['r_value']:+.3f})"]
        comparison = analyses.get("first_vs_last", {})
        if "p_value" in comparison:
            lines.append(
                f"- first {comparison['count']} vs last {comparison['count']} trials: mean "
                f"{comparison['first_mean']:.4g} vs {comparison['last_mean']:.4g}, difference "
                f"{comparison['mean_difference']:+.4g}, t = {comparison['statistic']:.3g}, "
                f"p = {comparison['p_value']:.3g} ({comparison['alternative']})")
        elif comparison:
            lines.append(f"- first vs last: {comparison['note']}")
    hidden = analyses.get("hidden_paths")
    if hidden:
        lines += ["", "## Hidden paths", "", "Over this subject's trials.", ""]
        if "note" in hidden:
            lines.append(f"- not analysed: {hidden['note']}")
        else:
            lines += [
                f"- divergence point: t = {hidden['divergence_time_s']:.3g} s after motion "
                f"onset, x = {hidden['divergence_x_m']:.3g} m (radius "
                f"{hidden['radius_m']:.3g} m, final rise from t = "
                f"{hidden['final_rise_time_s']:.3g} s)",
                f"- mean force-dropping x: {hidden['mean_drop_x_m']:.3g} m"]
            if "differences_t_statistic" in hidden:
                lines += [
                    f"- within-subject test, divergence x - drop x > 0: t = "
                    f"{_format(hidden['differences_t_statistic'])}, p = "
                    f"{_format(hidden['differences_p_value_greater_than_0'])} (one-sided)",
                    f"- ANOVA across directions: F = {_format(hidden['anova_f'])}, p = "
                    f"{_format(hidden['anova_p_value'])}"]
            else:
                # _within_only dropped them: the across-subject tests are the ones asked for.
                lines.append("- within-subject tests not run (see the across-subject tests)")
            lines += ["", "| direction | trials | mean difference [m] | std [m] |",
                      "|---|---|---|---|"]
            for entry in hidden["by_direction"]:
                lines.append(f"| {entry['direction']} | {len(entry['differences_m'])} | "
                             f"{_format(entry['mean_m'])} | {_format(entry['std_m'])} |")
    return lines


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_overlays(trials: list[TrialData], rows: list[dict], out: Path) -> list[Path]:
    """trajectories.png and series.png: every trial over the others."""
    plt = _pyplot()
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, max(2, len(trials))))
    written = []
    figure, ax = plt.subplots(figsize=(12, 6))
    drawn_paths: set[str] = set()
    drawn_obstacles: set[tuple] = set()
    for trial, colour in zip(trials, colours):
        path = trial.scenario.path
        if path is not None and repr(path.spec()) not in drawn_paths:
            drawn_paths.add(repr(path.spec()))
            sample = path.sample(np.linspace(0.0, path.length_m, 600))
            ax.plot(sample.x_m, sample.y_m, "k--", lw=0.8,
                    label="guiding path" if len(drawn_paths) == 1 else None)
        for obstacle in trial.scenario.obstacles:
            key = (round(obstacle.x_m, 3), round(obstacle.y_m, 3), round(obstacle.radius_m, 3))
            if key not in drawn_obstacles:
                drawn_obstacles.add(key)
                ax.add_patch(plt.Circle(key[:2], key[2], color="C3", alpha=0.6))
        ax.plot(trial.series["x_m"], trial.series["y_m"], color=colour, lw=1.2,
                label=trial.name)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{len(trials)} trials: trajectories, guiding paths (dashed), obstacles (red)")
    ax.grid(alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    figure.tight_layout()
    figure.savefig(out / "trajectories.png", dpi=110)
    plt.close(figure)
    written.append(out / "trajectories.png")

    figure, axes = plt.subplots(2, 2, figsize=(13, 8), sharex=False)
    for trial, colour in zip(trials, colours):
        s = trial.series
        # STOPPED/FAULT ticks carry no projection (s = y = 0): leave them out of y(s).
        tracked = ~np.isin(s["mode"], (2, 3))
        axes[0, 0].plot(s["s_m"][tracked], s["lateral_m"][tracked], color=colour, lw=1,
                        label=trial.name)
        axes[0, 1].plot(s["state_time_s"], np.maximum(s["alpha_translation"],
                                                      s["alpha_rotation"]), color=colour, lw=1)
        axes[1, 0].plot(s["state_time_s"], s["normal_input"], color=colour, lw=1)
        axes[1, 1].plot(s["state_time_s"], s["speed_mps"], color=colour, lw=1)
    labels = [("s [m]", "y [m] (+ left of path)", "deviation from the guiding path"),
              ("t [s]", "max(alpha_1, alpha_2)", "elastic factor"),
              ("t [s]", "F_perp (N or joystick units)", "normal input"),
              ("t [s]", "speed [m/s]", "speed")]
    for ax, (xlabel, ylabel, title) in zip(axes.flat, labels):
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0, 0].axhline(0.0, color="k", lw=0.5)
    if len(trials) <= 14:
        axes[0, 0].legend(fontsize=7, ncol=2)
    figure.tight_layout()
    figure.savefig(out / "series.png", dpi=110)
    plt.close(figure)
    written.append(out / "series.png")
    return written


def plot_high_frequency(trials: list[TrialData], rows: list[dict], analyses: dict,
                        options: argparse.Namespace, out: Path) -> Path | None:
    """high_frequency.png: the ratio per trial with its trend; spectra of first and last."""
    numbered = [(i + 1, row["hf_ratio"]) for i, row in enumerate(rows)
                if row["hf_ratio"] is not None]
    if not numbered:
        return None
    plt = _pyplot()
    figure, (left, right) = plt.subplots(1, 2, figsize=(13, 5))
    numbers, ratios = map(np.array, zip(*numbered))
    left.plot(numbers, ratios, "o-", color="C0", label="trial")
    trend = analyses.get("learning_trend")
    if trend:
        line = trend["intercept"] + trend["slope_per_trial"] * numbers
        left.plot(numbers, line, "k--", lw=1,
                  label=f"trend {trend['slope_per_trial']:+.3g}/trial (p = "
                        f"{trend['p_value']:.2g})")
    comparison = analyses.get("first_vs_last", {})
    if "p_value" in comparison:
        count = comparison["count"]
        left.axvspan(numbers[0] - 0.4, numbers[count - 1] + 0.4, color="C1", alpha=0.12,
                     label=f"first/last {count}: p = {comparison['p_value']:.2g}")
        left.axvspan(numbers[-count] - 0.4, numbers[-1] + 0.4, color="C1", alpha=0.12)
    left.set_xlabel("trial")
    amplitude = options.hf_measure == ta.HighFrequencyMeasure.FOURIER_AMPLITUDE.value
    left.set_ylabel(f"{'amplitude' if amplitude else 'power'} {options.cutoff_hz:g}-"
                    f"{options.max_hz:g} Hz / total")
    left.set_title("high-frequency share of the normal force")
    left.grid(alpha=0.3)
    left.legend(fontsize=8)
    with_spectrum = [t for t in trials if t.spectrum is not None]
    for trial, style in zip([with_spectrum[0], with_spectrum[-1]][: len(with_spectrum)],
                            ("C0", "C3")):
        spectrum = trial.spectrum
        values = (spectrum.amplitude if isinstance(spectrum, ta.AmplitudeSpectrum)
                  else spectrum.power)
        right.semilogy(spectrum.frequency_hz, np.maximum(values, 1e-12), style, lw=1,
                       label=trial.name)
    right.axvspan(options.cutoff_hz, options.max_hz, color="C1", alpha=0.12,
                  label="high band")
    right.set_xlabel("f [Hz]")
    right.set_ylabel("|X(f)| of F_perp [N]" if amplitude else "PSD of F_perp [N^2/Hz]")
    right.set_title(f"spectrum ({options.hf_measure}), first and last trial")
    right.grid(alpha=0.3)
    right.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(out / "high_frequency.png", dpi=110)
    plt.close(figure)
    return out / "high_frequency.png"


def plot_hidden_paths(analyses: dict, out: Path) -> Path | None:
    """hidden_paths.png: deviation with radius and divergence; x-y with drops; differences."""
    if "_hidden_analysis" not in analyses:
        return None
    analysis, hidden = analyses["_hidden_analysis"]
    plt = _pyplot()
    figure = plt.figure(figsize=(14, 9))
    grid = figure.add_gridspec(2, 2, height_ratios=[1, 1.1])
    deviation, divergence = analysis.deviation, analysis.divergence
    ax = figure.add_subplot(grid[0, 0])
    ax.plot(deviation.time_s, deviation.std_m, "C0", label="std of y across trials")
    ax.axhline(divergence.radius_m, color="C1", ls="--",
               label=f"radius {divergence.radius_m:.3g} m")
    ax.axvline(divergence.time_s, color="C3", label=f"divergence t = {divergence.time_s:.3g} s")
    ax.axvline(deviation.time_s[divergence.final_rise_index], color="0.5", ls=":",
               label="start of the final rise")
    ax.set_xlabel("t after motion onset [s]")
    ax.set_ylabel("std of y [m]")
    ax.set_title("divergence of the trials")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax = figure.add_subplot(grid[0, 1])
    directions = sorted({t.direction for t in hidden})
    for trial in hidden:
        colour = f"C{directions.index(trial.direction) % 10}"
        ax.plot(trial.force_time_s - deviation.onset_s[hidden.index(trial)], trial.normal_force,
                color=colour, lw=0.8)
        drop = analysis.drops[hidden.index(trial)]
        if drop is not None:
            ax.plot(drop.time_s - deviation.onset_s[hidden.index(trial)],
                    np.interp(drop.time_s, trial.force_time_s, trial.normal_force), "k+",
                    ms=10)
    ax.set_xlabel("t after motion onset [s]")
    ax.set_ylabel("F_perp")
    ax.set_title("normal force, dropping points (+)")
    ax.grid(alpha=0.3)
    ax = figure.add_subplot(grid[1, 0])
    for trial in hidden:
        colour = f"C{directions.index(trial.direction) % 10}"
        ax.plot(trial.x_m, trial.y_m, color=colour, lw=1,
                label=trial.direction if trial is next(
                    t for t in hidden if t.direction == trial.direction) else None)
    drops = [d for d in analysis.drops if d is not None]
    drop_y = [float(np.interp(d.time_s, t.time_s, t.y_m))
              for d, t in zip(analysis.drops, hidden) if d is not None]
    ax.plot([d.x_m for d in drops], drop_y, "k+", ms=10, label="force drop")
    ax.plot([np.mean([d.x_m for d in drops])], [np.mean(drop_y)], "ks", mfc="none", ms=10,
            label="mean drop")
    ax.axvline(divergence.x_m, color="C3", ls="--", label=f"divergence x = "
               f"{divergence.x_m:.3g} m")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("trajectories by direction")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax = figure.add_subplot(grid[1, 1])
    for index, entry in enumerate(analysis.by_direction):
        ax.bar(index, entry.mean_m, color=f"C{directions.index(entry.direction) % 10}",
               alpha=0.6, yerr=0.0 if not math.isfinite(entry.std_m) else entry.std_m,
               capsize=4)
        ax.plot([index] * len(entry.differences_m), entry.differences_m, "ko", ms=4)
    ax.set_xticks(range(len(analysis.by_direction)),
                  [entry.direction for entry in analysis.by_direction])
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_ylabel("divergence x - drop x [m]")
    ax.set_title(f"per direction (ANOVA p = {_format(analysis.anova_p_value)}; "
                 f"> 0: p = {_format(analysis.t_p_value)})")
    ax.grid(alpha=0.3, axis="y")
    figure.tight_layout()
    figure.savefig(out / "hidden_paths.png", dpi=110)
    plt.close(figure)
    return out / "hidden_paths.png"


# --- the command -----------------------------------------------------------------------------
def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("input", type=Path, help="a bag, a run directory, or a directory of them")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--cutoff-hz", type=float, default=10.0,
                        help="lower edge of the high-frequency band (default 10)")
    parser.add_argument("--max-hz", type=float, default=50.0,
                        help="upper edge of the band, clipped to Nyquist (default 50)")
    parser.add_argument("--hf-measure", choices=[m.value for m in ta.HighFrequencyMeasure],
                        default=ta.HighFrequencyMeasure.FOURIER_AMPLITUDE.value,
                        help="high-frequency share: the thesis's Fourier-amplitude ratio at "
                             "100 Hz (default), or a power ratio")
    parser.add_argument("--segment-s", type=float, default=4.0,
                        help="Welch segment length (welch-power only; default 4 s)")
    parser.add_argument("--cutoffs-hz", type=lambda text: [float(v) for v in text.split(",")],
                        default=[2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 20.0],
                        help="cut-offs of the sweep figure, comma-separated")
    parser.add_argument("--compare-count", type=int, default=5,
                        help="trials in each group of the first-vs-last test (default 5)")
    parser.add_argument("--subjects", choices=("auto", "dirs", "none"), default="auto",
                        help="trials grouped by subject: a directory per subject (dirs), one "
                             "subject (none), or auto: subjects.yaml in the input, else a "
                             "directory per subject when the trials lie in two or more")
    parser.add_argument("--tests", choices=("auto", "across", "within", "both"),
                        default="auto",
                        help="across subjects (the thesis's), within each subject, or both; "
                             "auto: across with two or more subjects, else within")
    parser.add_argument("--return-tolerance", type=float, default=None,
                        help="|y| at or below which a trial has returned (default: max(2 cm, "
                             "2 x the run's steady tracking error))")
    parser.add_argument("--settle-m", type=float, default=None,
                        help="travel after the release before 'returned' is judged (default: "
                             "the designed response's settle distance from the release "
                             "state, with the run's gains, + 1 m)")
    parser.add_argument("--params-file", type=Path, default=None,
                        help="ROS params file with the run's gains (default: the run's "
                             "params.yaml, else config/<vehicle>.yaml)")
    parser.add_argument("--onset-distance", type=float, default=0.02,
                        help="motion onset: first sample this far from the start (default 0.02 m)")
    parser.add_argument("--sensor-yaw-rad", type=float, default=None,
                        help="F/T sensor yaw in the base frame (default: from a run dir's "
                             "params.yaml, else 0)")
    parser.add_argument("--hidden-paths", choices=("auto", "yes", "no"), default="auto",
                        help="run the hidden-path analysis (auto: when trial names carry "
                             "two or more directions)")
    parser.add_argument("--direction-pattern", default=DIRECTION_PATTERN,
                        help="regex with a 'direction' group matched against trial names")
    parser.add_argument("--grid-step-s", type=float, default=0.05,
                        help="time grid of the across-trial deviation (default 0.05 s)")
    parser.add_argument("--no-figures", dest="figures", action="store_false",
                        help="tables, report.json and the page only: no PNG figures (the "
                        "figures take most of a report's time)")
    return parser


def _load_all(sources: list[Path], options, prog: str, *,
              announce_skips: bool = True) -> tuple[dict, list[str]]:
    loaded, skipped = {}, []
    for source in sources:
        try:
            trial = load_trial(source, sensor_yaw_rad=options.sensor_yaw_rad)
        except BagReadError as err:
            # The reader's errors mostly name the bag already: name it once.
            reason = str(err) if str(err).startswith(str(source)) else f"{source}: {err}"
            skipped.append(reason)
            if announce_skips:
                print(f"{prog}: skipped {reason}", file=sys.stderr)
            continue
        for damage in trial.damage:
            print(f"{prog}: {source}: damaged, read up to the damage: {damage}",
                  file=sys.stderr)
        loaded[source] = trial
    return loaded, skipped


def _within_only(analyses: dict, tests: str) -> dict:
    """The per-subject analyses without their within-subject tests unless asked for."""
    if tests in ("within", "both"):
        return analyses
    kept = {k: v for k, v in analyses.items() if k not in ("learning_trend", "first_vs_last")}
    if "hidden_paths" in kept and "note" not in kept["hidden_paths"]:
        kept["hidden_paths"] = {k: v for k, v in kept["hidden_paths"].items() if k not in (
            "differences_t_statistic", "differences_p_value_greater_than_0", "anova_f",
            "anova_p_value")}
    return kept


def _write_subject_figures(trials: list[TrialData], rows: list[dict], analyses: dict,
                           options, out: Path) -> list[Path]:
    plots: list[Path] = []
    if not options.figures:
        return plots
    if len(trials) == 1 and trials[0].scenario.path is not None and len(
            trials[0].series["x_m"]):
        plot_run(trials[0].series, trials[0].scenario, out / "run.png")
        plots.append(out / "run.png")
    elif len(trials) > 1:
        plots += plot_overlays(trials, rows, out)
    for plot in (plot_high_frequency(trials, rows, analyses, options, out),
                 plot_hidden_paths(analyses, out)):
        if plot is not None:
            plots.append(plot)
    return plots


def _note_lines(notes: list[str]) -> list[str]:
    return ["", "## Left out", ""] + [f"- {note}" for note in notes] if notes else []


def _row_notes(rows: list[dict]) -> list[str]:
    """One line per trial a measure could not be taken of (subject/trial: what is missing)."""
    return [(f"{row['subject']}/" if row.get("subject") else "") + row[key]
            for row in rows for key in ("hf_note",) if row.get(key)]


def _fmt_test(test: dict | None) -> str:
    if not test:
        return "not run"
    return (f"mean {test['mean']:+.4g} (SD {test['std']:.4g}, n = {test['count']}), "
            f"t = {test['statistic']:.3g}, df = {test['df']}, p = {test['p_value']:.3g} "
            f"({test['alternative']}; {test['scope']})")


def across_lines(across: dict) -> list[str]:
    """The Markdown of the across-subject analyses."""
    lines: list[str] = []
    learning = across.get("learning")
    if across.get("table_6_1"):
        lines += ["", "## Learning (Table 6.1)", "", "| subject | trials | trials hitting the "
                  "obstacle | last hit |", "|---|---|---|---|"]
        for entry in across["table_6_1"]:
            lines.append(f"| {entry['subject']} | {entry['trials']} | "
                         f"{', '.join(map(str, entry['hits'])) or '-'} | "
                         f"{entry['last_hit_trial']} |")
    if learning:
        trials, last = learning["trials"], learning["last_hit_trial"]
        literal = learning["trials_before_first_success_run"]
        lines += ["", f"Over the {len(learning['subjects'])} subjects who learnt: "
                  f"{trials['mean']:.4g} trials (min {trials['minimum']:.0f}, max "
                  f"{trials['maximum']:.0f}, SD {_format(trials['std'])}); last trial that "
                  f"hit {last['mean']:.3g} (SD {_format(last['std'])}); trials before the "
                  f"first five successes in a row {_format(literal['mean'])} (SD "
                  f"{_format(literal['std'])})."]
    paired = across.get("first_vs_last")
    if paired:
        lines += ["", "## High-frequency content: first five vs last five, across subjects",
                  "", "| subject | first mean | last mean | difference |", "|---|---|---|---|"]
        for entry in paired["differences"]:
            lines.append(f"| {entry['subject']} | {entry['first_mean']:.4g} | "
                         f"{entry['last_mean']:.4g} | {entry['difference']:+.4g} |")
        lines += ["", f"- paired t-test (one-sample on the differences): "
                      f"{_fmt_test(paired['test'])}"]
    hidden = across.get("hidden_paths")
    if hidden:
        anova = hidden.get("anova")
        groups = ", ".join(f"{g} ({n})" for g, n in zip(anova["groups"], anova["group_sizes"])
                           ) if anova else ""
        lines += ["", "## Hidden paths across subjects", "",
                  f"- divergence x - drop x > 0, subject means (default): "
                  f"{_fmt_test(hidden['across_subjects'])}",
                  f"- the same over all trials' differences: "
                  f"{_fmt_test(hidden['all_differences'])}",
                  "- ANOVA of the subject x direction means across directions: " + (
                      f"F = {anova['statistic']:.3g}, p = {anova['p_value']:.4g} (groups "
                      f"{groups})" if anova else "not run")]
    return lines + _note_lines(across.get("notes", []))


def _subject_summary(subject: str, rows: list[dict], analyses: dict) -> dict:
    ratios = [row["hf_ratio"] for row in rows if row["hf_ratio"] is not None]
    hidden = analyses.get("hidden_paths", {})
    return {"subject": subject, "trials": len(rows),
            "hits": sum(1 for row in rows if row.get("hit_obstacle")),
            "successes": sum(1 for row in rows if row.get("success")),
            "hf_trials": len(ratios),
            "mean_divergence_minus_drop_x_m": (float(np.nanmean(
                [row["divergence_minus_drop_x_m"] for row in rows
                 if row.get("divergence_minus_drop_x_m") is not None] or [math.nan]))
                if hidden and "note" not in hidden else None)}


def report_subjects(trials_by_subject: dict[str, list[TrialData]], skipped: list[str],
                    tests: str, options: argparse.Namespace, *, title: str | None = None
                    ) -> tuple[dict, list[Path]]:
    """The analyses of several subjects' trials, written into ``options.out``: per subject a
    directory of tables and figures, then the across-subject tests, ``trials.md``,
    ``trials.csv``, ``report.json`` and the page a person reads, ``report.md``.

    Returns:
        (the report.json document, the figures written).
    """
    skipped = list(skipped)
    subjects: dict[str, tuple[list[TrialData], list[dict]]] = {}
    per_subject: dict[str, Any] = {}
    plots: list[Path] = []
    all_rows: list[dict] = []
    for subject, trials in trials_by_subject.items():
        if not trials:
            skipped.append(f"{subject}: no readable trial")
            continue
        rows = [{"subject": subject, **trial_row(trial, options)} for trial in trials]
        analyses = _within_only(analyse(trials, rows, options), tests)
        out = options.out / subject
        out.mkdir(parents=True, exist_ok=True)
        write_tables(rows, analyses, out)
        plots += _write_subject_figures(trials, rows, analyses, options, out)
        subjects[subject] = (trials, rows)
        per_subject[subject] = {k: v for k, v in analyses.items() if not k.startswith("_")}
        all_rows += rows
    across = across_subjects(subjects, options) if tests in ("across", "both") else {
        "notes": []}
    across["notes"] = skipped + _row_notes(all_rows) + across["notes"]
    sweep = across.get("cutoff_sweep") or []
    if options.figures:
        sweep_plot = plot_cutoff_sweep(sweep, options.out)
        plots += [sweep_plot] if sweep_plot else []
        bars = plot_across_subjects(across, options.out)
        plots += [bars] if bars else []
    columns = ["subject"] + [c for c in COLUMNS if any(row.get(c) not in (None, "")
                                                      for row in all_rows)]
    with open(options.out / "trials.csv", "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for row in all_rows:
            writer.writerow(["" if row.get(c) is None else row.get(c) for c in columns])
    summaries = [_subject_summary(subject, rows, per_subject[subject])
                 for subject, (_, rows) in subjects.items()]
    lines = [f"# {len(subjects)} subjects, {len(all_rows)} trials", "",
             "Tests: " + {"across": "across subjects", "within": "within each subject "
                          "(see each subject's trials.md)", "both": "across subjects, and "
                          "within each subject in its trials.md"}[tests] + ".", ""]
    lines += subject_table_lines(summaries)
    lines += across_lines(across)
    (options.out / "trials.md").write_text("\n".join(lines) + "\n")
    document = {"subjects": {entry["subject"]: {**entry, "trials": subjects[entry["subject"]][1],
                                                **per_subject[entry["subject"]]}
                             for entry in summaries},
                "tests": tests, "across_subjects": across}
    document = _clean(document)
    (options.out / "report.json").write_text(json.dumps(document, indent=2))
    write_page(options.out, document, plots,
               title or f"{len(subjects)} subjects, {len(all_rows)} trials")
    return document, plots


def subject_table_lines(summaries: list[dict]) -> list[str]:
    """The Markdown table of per-subject counts."""
    lines = ["| subject | trials | hit the obstacle | successes | with HF share | mean "
             "divergence - drop x [m] |", "|---|---|---|---|---|---|"]
    for entry in summaries:
        lines.append(f"| {entry['subject']} | {entry['trials']} | {entry['hits']} | "
                     f"{entry['successes']} | {entry['hf_trials']} | "
                     f"{_format(entry['mean_divergence_minus_drop_x_m'])} |")
    return lines


def plot_across_subjects(across: dict, out: Path) -> Path | None:
    """across_subjects.png: per subject, the first-five minus last-five difference and the
    mean divergence-minus-drop difference, each bar a subject (thesis Figs. 6.8-6.17)."""
    paired = (across.get("first_vs_last") or {}).get("differences") or []
    hidden = (across.get("hidden_paths") or {}).get("subject_means_m") or {}
    if not paired and not hidden:
        return None
    plt = _pyplot()
    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    left, right = axes
    left.bar([d["subject"] for d in paired], [d["difference"] for d in paired], color="C0")
    left.axhline(0.0, color="k", lw=0.5)
    left.set_ylabel("first five - last five HF share")
    left.set_title("high-frequency content per subject")
    right.bar(list(hidden), [hidden[k] for k in hidden], color="C2")
    right.axhline(0.0, color="k", lw=0.5)
    right.set_ylabel("divergence x - drop x [m]")
    right.set_title("hidden paths per subject (mean)")
    figure.tight_layout()
    path = out / "across_subjects.png"
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


PAGE_NAME = "report.md"


def write_page(out: Path, document: dict, plots: list[Path], title: str) -> Path:
    """``report.md``: the page a person reads, its numbers taken from the report.json
    ``document`` (so the two agree), its figures linked relative to ``out``."""
    across = document.get("across_subjects", {})
    summaries = [{**entry, "trials": len(entry["trials"])}
                 for entry in document.get("subjects", {}).values()]
    lines = [f"# {title}", "", "Tables: [trials.csv](trials.csv), "
             "[report.json](report.json); per subject: its directory.", "",
             "## Subjects", ""]
    lines += subject_table_lines(summaries)
    lines += across_lines(across)
    page = out / PAGE_NAME
    page.write_text("\n".join(lines + figure_lines(out, plots)) + "\n")
    return page


def figure_lines(out: Path, plots: list[Path]) -> list[str]:
    """A Markdown section linking each figure, relative to ``out``."""
    lines = ["", "## Figures", ""]
    for plot in plots:
        relative = Path(plot).resolve().relative_to(Path(out).resolve())
        lines += [f"### {relative.with_suffix('')}", "", f"![{relative.stem}]({relative})", ""]
    return lines


def main(argv: list[str], prog: str = "epc-ros report") -> int:
    options = build_parser(prog).parse_args(argv)
    try:
        sources = find_trials(options.input)
    except FileNotFoundError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    if not sources:
        print(f"{prog}: {options.input}: no bag or run directory found", file=sys.stderr)
        return 2
    try:
        groups = group_by_subject(options.input, sources, options.subjects)
    except ValueError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    trials_found = [s for group in groups.values() for s in group]
    loaded, skipped = _load_all(trials_found, options, prog,
                                announce_skips=len(trials_found) > 1)
    if not loaded:
        # One bag given: its reason is the whole refusal, in one line; several: each was
        # named as skipped above.
        print(f"{prog}: cannot report, {skipped[0]}" if len(trials_found) == 1
              else f"{prog}: no readable trial", file=sys.stderr)
        return 1
    options.out.mkdir(parents=True, exist_ok=True)
    tests = options.tests
    if tests == "auto":
        tests = "across" if len(groups) >= 2 else "within"
    if len(groups) == 1:
        return _main_one_subject(list(loaded.values()), skipped, tests, options, prog)
    trials_by_subject = {subject: [loaded[source] for source in group if source in loaded]
                         for subject, group in groups.items()}
    document, _plots = report_subjects(trials_by_subject, skipped, tests, options)
    for note in document["across_subjects"]["notes"]:
        print(f"{prog}: {note}", file=sys.stderr)
    print((options.out / "trials.md").read_text())
    print(f"written: trials.md, report.md, trials.csv, report.json, {len(_plots)} figures in "
          f"{options.out} (one directory per subject)")
    return 0


def _main_one_subject(trials: list[TrialData], skipped: list[str], tests: str, options,
                      prog: str) -> int:
    rows = [trial_row(trial, options) for trial in trials]
    analyses = analyse(trials, rows, options)
    notes = list(skipped) + _row_notes(rows)
    if tests in ("across", "both"):
        notes.append("tests across subjects need two or more subjects: give a directory "
                     "per subject or subjects.yaml (--tests within runs them over this "
                     "subject's trials)")
    if tests == "across":
        analyses = _within_only(analyses, tests)
    sweep = _sweep_within(trials, rows, options) if tests != "across" else []
    if sweep:
        analyses["cutoff_sweep"] = sweep
    if skipped:
        analyses["skipped"] = skipped
    analyses["notes"] = notes
    write_tables(rows, analyses, options.out)
    with open(options.out / "trials.md", "a") as stream:
        stream.write("\n".join(_note_lines(notes)) + ("\n" if notes else ""))
    plots = _write_subject_figures(trials, rows, analyses, options, options.out)
    sweep_plot = plot_cutoff_sweep(sweep, options.out) if options.figures else None
    plots += [sweep_plot] if sweep_plot else []
    # The page: trials.md's tables (the JSON's numbers) with the figures.
    (options.out / PAGE_NAME).write_text(
        (options.out / "trials.md").read_text() + "\n".join(
            figure_lines(options.out, plots)) + "\n")
    for note in notes[len(skipped):]:
        print(f"{prog}: {note}", file=sys.stderr)
    print((options.out / "trials.md").read_text())
    print(f"written: {', '.join(p.name for p in plots + [options.out / 'trials.md'])} "
          f"in {options.out}")
    return 0
