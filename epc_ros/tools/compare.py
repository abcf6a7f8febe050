"""`epc-ros compare <bag> <bag> ... [--out DIR]`: runs side by side, a Markdown table and a plot.

Each bag is read damage-tolerantly (``bag.run_series``) into the series of
``epc_ros.tools.run_report`` and summarized by its ``summarize_series``: max |y|, time, path
length, footprint clearance (when obstacles are known: ``--scenario``, or the scenario named in
the run's summary.json), release and return figures; plus command figures (max and RMS turn
rate or front wheel angle), and each run's largest command difference from the first bag at
the ticks they share (what an open-loop ``epc-ros rerun`` with changed parameters changes). The
trajectory is the ground truth when the bag has it, else the odometry (a re-run bag). The
overlay PNG shows the trajectories over the guiding path, y(s), and the command over time.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from epc_ros.bag.reader import BagReadError
from epc_ros.bag.run_series import find_topic, read_run, state_series
from epc_ros.core.files.path_files import load_path_yaml
from epc_ros.graph import names
from epc_ros.tools.rerun import run_parameters_file
from epc_ros.tools.run_report import STATE_TOPIC, summarize_series

__all__ = ["RunSeries", "load_series", "compare_runs", "markdown_table", "plot_overlay", "main"]

TABLE_ROWS = (
    ("ticks", "ticks", "{:d}"),
    ("time [s]", "sim_time_s", "{:.2f}"),
    ("distance travelled [m]", "distance_travelled_m", "{:.3f}"),
    ("max abs y [m]", "max_abs_lateral_m", "{:.4f}"),
    ("final y [m]", "final_lateral_m", "{:.4f}"),
    ("min footprint clearance [m]", "min_footprint_clearance_m", "{:.3f}"),
    ("hit obstacle", "hit_obstacle", "{}"),
    ("elastic ticks", "elastic_ticks", "{:d}"),
    ("release at s [m]", "release_s_m", "{:.3f}"),
    ("max abs y 2 m after release [m]", "max_abs_lateral_2m_after_release_m", "{:.4f}"),
    ("settling distance [m]", "settling_distance_m", "{:.3f}"),
    ("max abs command", "max_abs_command", "{:.4f}"),
    ("RMS command", "rms_command", "{:.4f}"),
    ("max abs command - first run", "max_command_difference", "{:.3g}"),
    ("trajectory from", "trajectory_source", "{}"),
    ("damage", "damage", "{}"),
)


@dataclass(slots=True)
class RunSeries:
    """One bag's series (run_report's keys plus the command) and what it is."""

    bag: Path
    series: dict[str, np.ndarray]
    stamps_ns: np.ndarray
    command: np.ndarray
    command_name: str
    path: Any
    vehicle: str
    trajectory_source: str
    damage: list[str]



def load_series(bag: Path) -> RunSeries:
    """The run_report series of a bag (``bag.run_series``; a damaged bag: its good part),
    times from the first stamp so runs of any start align.

    Raises:
        BagReadError: unreadable, or no /epc/state.
    """
    recording = read_run(bag, pose_topics=(names.GROUND_TRUTH, names.ODOM),
                         path_definition=True)
    # Under any namespace (a fleet member's bag holds /chair1/epc/state), as read_run reads.
    if find_topic(recording.topics, names.ELASTIC_STATE) is None:
        raise BagReadError(f"{bag}: no {STATE_TOPIC} in the bag: not a controller run")
    truth = recording.pose(names.GROUND_TRUTH)
    trajectory = truth if truth is not None else recording.pose(names.ODOM)
    scooter = find_topic(recording.topics, names.STEERING_COMMAND) is not None
    series = state_series(recording, trajectory, from_first_stamp=True)
    definition = recording.path_definition
    path = load_path_yaml(definition, filename=f"{bag}:/epc/path_definition") if definition \
        else None
    command = recording.state["front_wheel_angle_rad" if scooter else "turn_rate_rad_s"]
    return RunSeries(Path(bag), series, recording.state_stamps_ns, command,
                     "front wheel angle [rad]" if scooter else "turn rate [rad/s]", path,
                     "scooter" if scooter else "wheelchair",
                     "ground truth" if trajectory is truth else "odometry (recorded)",
                     recording.damage)


def _scenario_for(run: RunSeries, scenario_file: Path | None):
    """The run's scenario: given, named in the run's summary.json, or a stand-in with the
    bag's own path and no obstacles."""
    candidates = [scenario_file] if scenario_file else []
    params = run_parameters_file(run.bag)
    if params is not None and (params.parent / "summary.json").is_file():
        try:
            named = json.loads((params.parent / "summary.json").read_text()).get("scenario_file")
        except ValueError:
            named = None
        if named:
            candidates.append(Path(named))
    for candidate in candidates:
        if candidate and Path(candidate).is_file():
            from epc_ros.core.sim.scenario import load_scenario
            return load_scenario(candidate)
    return SimpleNamespace(name=run.bag.name, vehicle=run.vehicle, obstacles=(), path=run.path)


def compare_runs(bags: list[Path], *, scenario_file: Path | None = None
                 ) -> tuple[list[RunSeries], list[dict]]:
    """Each bag's series and summary (summarize_series plus command figures)."""
    runs = [load_series(bag) for bag in bags]
    summaries = []
    for run in runs:
        scenario = _scenario_for(run, scenario_file)
        summary = summarize_series(run.series, scenario)
        if not getattr(scenario, "obstacles", ()):
            summary.pop("min_footprint_clearance_m", None)
            summary.pop("hit_obstacle", None)
        if len(run.command):
            summary["max_abs_command"] = float(np.max(np.abs(run.command)))
            summary["rms_command"] = float(np.sqrt(np.mean(run.command ** 2)))
        first = runs[0]
        shared, mine, theirs = np.intersect1d(run.stamps_ns, first.stamps_ns,
                                              return_indices=True)
        if len(shared):
            summary["max_command_difference"] = float(np.max(np.abs(
                run.command[mine] - first.command[theirs])))
        summary["trajectory_source"] = run.trajectory_source
        summary["damage"] = "; ".join(run.damage) or "none"
        summaries.append(summary)
    return runs, summaries


def _cell(summary: dict, key: str, fmt: str) -> str:
    value = summary.get(key)
    if value is None:
        return "-"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def markdown_table(runs: list[RunSeries], summaries: list[dict]) -> str:
    """The side-by-side table, one column per run."""
    labels = [_label(run) for run in runs]
    lines = ["| metric | " + " | ".join(labels) + " |",
             "|---|" + "---|" * len(labels)]
    for title, key, fmt in TABLE_ROWS:
        if all(key not in summary for summary in summaries):
            continue
        lines.append(f"| {title} | " + " | ".join(_cell(s, key, fmt).replace("|", "\\|")
                                                  for s in summaries) + " |")
    return "\n".join(lines) + "\n"


def _label(run: RunSeries) -> str:
    bag = run.bag.resolve()
    return f"{bag.parent.name}/{bag.name}" if bag.name == "bag" else bag.name


def plot_overlay(runs: list[RunSeries], png_path: Path) -> None:
    """Trajectories over the guiding path; y(s); the command over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(16, 5))
    path = next((run.path for run in runs if run.path is not None), None)
    if path is not None:
        sample = path.sample(np.linspace(0.0, path.length_m, 800))
        axes[0].plot(sample.x_m, sample.y_m, "k--", lw=1, label="guiding path")
    for index, run in enumerate(runs):
        color, label = f"C{index}", _label(run)
        axes[0].plot(run.series["x_m"], run.series["y_m"], color, lw=1.2, label=label)
        axes[1].plot(run.series["s_m"], run.series["lateral_m"], color, lw=1.2, label=label)
        axes[2].plot(run.series["state_time_s"], run.command, color, lw=1.0, label=label)
    axes[0].set_aspect("equal")
    axes[0].set(xlabel="x [m]", ylabel="y [m]", title="trajectories")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].set(xlabel="s [m]", ylabel="y [m] (+ left of path)", title="deviation y(s)")
    axes[2].set(xlabel="t [s]", ylabel=runs[0].command_name if runs else "", title="command")
    for ax in axes:
        ax.legend(loc="best", fontsize=7)
    figure.tight_layout()
    figure.savefig(png_path, dpi=110)
    plt.close(figure)


def main(argv: list[str], prog: str = "epc-ros compare") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", nargs="+", type=Path, help="bags to compare (the first is the "
                        "reference for command differences)")
    parser.add_argument("--scenario", type=Path, help="scenario file (obstacles, footprint)")
    parser.add_argument("--out", type=Path, help="directory for compare.md and compare.png "
                        "(default: the working directory)")
    options = parser.parse_args(argv)
    try:
        runs, summaries = compare_runs(options.bags, scenario_file=options.scenario)
    except (BagReadError, ValueError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    table = markdown_table(runs, summaries)
    print(table, end="")
    out = options.out or Path.cwd()
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.md").write_text(table)
    png = out / "compare.png"
    plot_overlay(runs, png)
    print(f"\nplot: {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
