"""`epc-ros report <bag|dir> --out DIR`: the thesis chapter 6 analyses of one trial or a set.

Input: one bag (directory, bare .mcap or .db3), one run directory of `epc-ros sim` (``bag/``
beside ``summary.json``), or a directory holding several of them (found recursively, taken
in natural name order: that order is the trial number). Output in DIR:

- ``trials.md``, ``trials.csv``, ``report.json``: per trial, success (obstacle passed,
  returned to the path), time, path length, high-frequency share of the normal force and,
  for hidden-path sets, the force-dropping point; then the learning trend, the first-five vs
  last-five t-test and the hidden-path statistics.
- PNG plots: ``run.png`` (one trial: `run_report.plot_run`), or ``trajectories.png`` and
  ``series.png`` (overlays), ``high_frequency.png`` and ``hidden_paths.png`` for sets.

A damaged bag is read up to its damage (the table says so); a bag with no readable run is
reported and skipped. See :mod:`epc_ros.core.analysis.trial_analysis` for the definitions.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import re
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import yaml

from epc_ros.bag.reader import BagReader, BagReadError
from epc_ros.core.analysis import trial_analysis as ta
from epc_ros.core.analysis.run_metrics import max_abs_after, release_index, travelled_distance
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
NS_PER_S = 1e9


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
    if path.is_file():
        return path.suffix in (".mcap", ".db3")
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(
        p.suffix in (".mcap", ".db3") for p in path.iterdir() if p.is_file()))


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


def _topic(topics: dict, suffix: str) -> str | None:
    """The recorded topic named ``suffix`` (absolute, or under a namespace)."""
    names = [name for name in topics if name == "/" + suffix or name.endswith("/" + suffix)]
    return min(names, key=len) if names else None


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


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
    state_rows, truth_rows, odom_rows, wrench_rows = [], [], [], []
    path_text, obstacles = None, None
    with BagReader(bag) as reader:
        topics = reader.topics
        wanted = {key: _topic(topics, key) for key in
                  (STATE, TRUTH, ODOM, WRENCH, PATH_DEFINITION, OBSTACLES)}
        names = {name: key for key, name in wanted.items() if name}
        try:
            for record in reader.messages(list(names)):
                key, message = names[record.topic], record.message
                if key == STATE:
                    state_rows.append((
                        _stamp_ns(message.header), message.s, message.y, message.heading_error,
                        message.alpha_translation, message.alpha_rotation,
                        message.normal_input, message.speed, message.mode,
                        message.limits_engaged))
                elif key in (TRUTH, ODOM):
                    pose = message.pose.pose
                    (truth_rows if key == TRUTH else odom_rows).append((
                        _stamp_ns(message.header), pose.position.x, pose.position.y,
                        _yaw(pose.orientation)))
                elif key == WRENCH:
                    wrench_rows.append((_stamp_ns(message.header), message.wrench.force.x,
                                        message.wrench.force.y))
                elif key == PATH_DEFINITION:
                    path_text = message.data
                elif key == OBSTACLES:
                    obstacles = [SimpleNamespace(x_m=m.pose.position.x, y_m=m.pose.position.y,
                                                 radius_m=0.5 * m.scale.x)
                                 for m in message.markers if m.action == 0]
        except BagReadError as err:  # a message that does not deserialize: keep the rest
            damage_from_messages = [str(err)]
        else:
            damage_from_messages = []
        damage = [str(d) for d in reader.damage] + damage_from_messages
    if not state_rows:
        raise BagReadError(f"{bag}: no readable {STATE} messages (topics: "
                           f"{', '.join(sorted(topics)) or 'none'})")
    trajectory_rows, trajectory_topic = (truth_rows, wanted[TRUTH]) if truth_rows else (
        odom_rows, wanted[ODOM])
    state = np.array(sorted(state_rows), dtype=float).reshape(-1, 10)
    truth = np.array(sorted(trajectory_rows), dtype=float).reshape(-1, 4)
    wrench = np.array(sorted(wrench_rows), dtype=float).reshape(-1, 3)
    state_ns = np.array(sorted(r[0] for r in state_rows), dtype=np.int64)
    truth_ns = np.array(sorted(r[0] for r in trajectory_rows), dtype=np.int64)
    wrench_ns = np.array(sorted(r[0] for r in wrench_rows), dtype=np.int64)
    series = {  # the layout of run_report.load_run_series, so its summary and plot apply
        "state_time_s": (state_ns - (state_ns[0] if len(state_ns) else 0)) / NS_PER_S,
        "s_m": state[:, 1], "lateral_m": state[:, 2], "heading_error_rad": state[:, 3],
        "alpha_translation": state[:, 4], "alpha_rotation": state[:, 5],
        "normal_input": state[:, 6], "speed_mps": state[:, 7], "mode": state[:, 8],
        "limits": state[:, 9],
        "truth_time_s": (truth_ns - (truth_ns[0] if len(truth_ns) else 0)) / NS_PER_S,
        "x_m": truth[:, 1], "y_m": truth[:, 2], "yaw_rad": truth[:, 3],
    }
    scenario = _scenario_from_run_dir(run_dir) if run_dir else None
    path = scenario.path if scenario is not None else None
    if path_text:
        from epc_ros.core.files.path_files import load_path_yaml
        try:
            path = load_path_yaml(path_text, filename=f"{bag}:{wanted[PATH_DEFINITION]}")
        except ValueError as err:
            damage.append(f"recorded path definition unreadable: {err}")
    if obstacles is None:
        obstacles = list(scenario.obstacles) if scenario is not None else []
    vehicle = (getattr(scenario.vehicle, "value", scenario.vehicle) if scenario is not None
               else ("scooter" if wrench_rows else "wheelchair"))
    name = source.stem if source.is_file() else source.name
    if name == "bag" and source.parent.name:
        name = source.parent.name
    yaw = sensor_yaw_rad
    if yaw is None:
        yaw = (_sensor_yaw_from_params(run_dir) if run_dir else None) or 0.0
    view = SimpleNamespace(name=name, vehicle=vehicle, path=path, obstacles=obstacles)
    return TrialData(name, source, series, state_ns, truth_ns, wrench_ns, wrench[:, 1:3],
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
    alpha = np.maximum(series["alpha_translation"], series["alpha_rotation"])
    distance = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(series["s_m"])))])
    release = release_index(alpha)
    if release is not None:
        after = max_abs_after(series["lateral_m"], distance, release, options.settle_m)
    else:
        after = float(abs(series["lateral_m"][-1]))
    row["max_abs_lateral_after_release_m"] = after if math.isfinite(after) else None
    row["returned_to_path"] = bool(math.isfinite(after) and after < options.return_tolerance)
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
                segment_s=options.segment_s)
            row["hf_ratio"] = content.ratio
            row["hf_band_hz"] = f"{content.cutoff_hz:g}-{content.max_hz:g}"
            row["wrench_rate_hz"] = content.rate_hz
            trial.spectrum = content.spectrum
        except ValueError as err:
            row["hf_note"] = str(err)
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
    numbered = [(index + 1, row["hf_ratio"]) for index, row in enumerate(rows)
                if row["hf_ratio"] is not None]
    if len(numbered) >= 3:
        numbers, ratios = zip(*numbered)
        trend = ta.learning_trend(ratios, numbers)
        result["learning_trend"] = dataclasses.asdict(trend)
        try:
            comparison = ta.first_vs_last(ratios, count=options.compare_count)
            result["first_vs_last"] = dataclasses.asdict(comparison)
        except ValueError as err:
            result["first_vs_last"] = {"note": str(err)}
    pattern = re.compile(options.direction_pattern)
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
            result["hidden_paths"] = _hidden_summary(analysis, hidden)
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


# --- output ----------------------------------------------------------------------------------
COLUMNS = ["trial", "vehicle", "success", "hit_obstacle", "min_footprint_clearance_m",
           "returned_to_path", "max_abs_lateral_after_release_m", "time_s", "path_length_m",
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
        lines += ["", "## High-frequency content of the normal force", "",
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
        lines += ["", "## Hidden paths", ""]
        if "note" in hidden:
            lines.append(f"- not analysed: {hidden['note']}")
        else:
            lines += [
                f"- divergence point: t = {hidden['divergence_time_s']:.3g} s after motion "
                f"onset, x = {hidden['divergence_x_m']:.3g} m (radius "
                f"{hidden['radius_m']:.3g} m, final rise from t = "
                f"{hidden['final_rise_time_s']:.3g} s)",
                f"- mean force-dropping x: {hidden['mean_drop_x_m']:.3g} m",
                f"- divergence x - drop x > 0: t = {_format(hidden['differences_t_statistic'])}"
                f", p = {_format(hidden['differences_p_value_greater_than_0'])} (one-sided)",
                f"- ANOVA across directions: F = {_format(hidden['anova_f'])}, p = "
                f"{_format(hidden['anova_p_value'])}", "",
                "| direction | trials | mean difference [m] | std [m] |", "|---|---|---|---|"]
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
    left.set_ylabel(f"power {options.cutoff_hz:g}-{options.max_hz:g} Hz / total")
    left.set_title("high-frequency share of the normal force")
    left.grid(alpha=0.3)
    left.legend(fontsize=8)
    with_spectrum = [t for t in trials if t.spectrum is not None]
    for trial, style in zip([with_spectrum[0], with_spectrum[-1]][: len(with_spectrum)],
                            ("C0", "C3")):
        spectrum = trial.spectrum
        right.semilogy(spectrum.frequency_hz, np.maximum(spectrum.power, 1e-12), style, lw=1,
                       label=trial.name)
    right.axvspan(options.cutoff_hz, options.max_hz, color="C1", alpha=0.12,
                  label="high band")
    right.set_xlabel("f [Hz]")
    right.set_ylabel("PSD of F_perp [N^2/Hz]")
    right.set_title("spectrum (Welch), first and last trial")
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
    parser.add_argument("--segment-s", type=float, default=4.0,
                        help="Welch segment length (default 4 s)")
    parser.add_argument("--compare-count", type=int, default=5,
                        help="trials in each group of the first-vs-last t-test (default 5)")
    parser.add_argument("--return-tolerance", type=float, default=0.05,
                        help="|y| below which a trial has returned to the path (default 0.05 m)")
    parser.add_argument("--settle-m", type=float, default=2.0,
                        help="travel after the release before 'returned' is judged (default 2)")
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
    return parser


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
    trials, skipped = [], []
    for source in sources:
        try:
            trial = load_trial(source, sensor_yaw_rad=options.sensor_yaw_rad)
        except BagReadError as err:
            skipped.append(f"{source}: {err}")
            print(f"{prog}: skipped {source}: {err}", file=sys.stderr)
            continue
        for damage in trial.damage:
            print(f"{prog}: {source}: damaged, read up to the damage: {damage}",
                  file=sys.stderr)
        trials.append(trial)
    if not trials:
        print(f"{prog}: no readable trial", file=sys.stderr)
        return 1
    options.out.mkdir(parents=True, exist_ok=True)
    rows = [trial_row(trial, options) for trial in trials]
    analyses = analyse(trials, rows, options)
    if skipped:
        analyses["skipped"] = skipped
    write_tables(rows, analyses, options.out)
    plots = []
    if len(trials) == 1 and trials[0].scenario.path is not None and len(
            trials[0].series["x_m"]):
        plot_run(trials[0].series, trials[0].scenario, options.out / "run.png")
        plots.append(options.out / "run.png")
    elif len(trials) > 1:
        plots += plot_overlays(trials, rows, options.out)
    for plot in (plot_high_frequency(trials, rows, analyses, options, options.out),
                 plot_hidden_paths(analyses, options.out)):
        if plot is not None:
            plots.append(plot)
    print((options.out / "trials.md").read_text())
    print(f"written: {', '.join(p.name for p in plots + [options.out / 'trials.md'])} "
          f"in {options.out}")
    return 0
