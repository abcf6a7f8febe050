"""A run's summary figures and plot, read from its bag (epc/state, sim/ground_truth)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from epc_ros.core.analysis.run_metrics import (
    Obstacle,
    footprint_clearance,
    max_abs_after,
    peak_deceleration,
    release_index,
    settling_distance,
    travelled_distance,
)
from epc_ros.core.control.controller import Mode
from epc_ros.graph import names

__all__ = ["load_run_series", "summarize_series", "summarize_run", "plot_run"]

STATE_TOPIC = names.resolved(names.ELASTIC_STATE)
TRUTH_TOPIC = names.resolved(names.GROUND_TRUTH)
AFTER_RELEASE_M = 2.0
SETTLED_AFTER_RELEASE_M = 3.0



def load_run_series(bag_path: Path) -> dict[str, np.ndarray]:
    """Arrays (by header stamp, times from 0 of sim time) of the controller state and the
    ground truth in a bag (``bag.run_series``)."""
    # Imported here: the bag layer needs rosbags, mcap and zstandard, which the summary and
    # plot functions (used on in-process runs, also under the core-only numpy 1.26 venv) don't.
    from epc_ros.bag.run_series import read_run, state_series

    recording = read_run(bag_path)
    return state_series(recording, recording.pose(names.GROUND_TRUTH))


def _vehicle(scenario) -> str:
    return getattr(scenario.vehicle, "value", scenario.vehicle)


def _footprint(vehicle: str) -> np.ndarray:
    if vehicle == "scooter":
        from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry
        return ScooterGeometry().footprint_vertices()
    from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
    return WheelchairGeometry().footprint_vertices()


def summarize_series(series: dict[str, np.ndarray], scenario) -> dict:
    """The figures `epc-ros sim` prints (all plain floats, ints or strings)."""
    obstacles = [Obstacle(o.x_m, o.y_m, o.radius_m) for o in scenario.obstacles]
    if len(series["x_m"]) == 0 or len(series["s_m"]) == 0:
        return {"ticks": int(len(series["s_m"])), "error": "the bag holds no run"}
    distance = travelled_distance(series["x_m"], series["y_m"])
    clearance = footprint_clearance(series["x_m"], series["y_m"], series["yaw_rad"],
                                    _footprint(_vehicle(scenario)), obstacles)
    # Per-tick travel along the path, for metrics in the state's own sampling.
    state_distance = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(series["s_m"])))])
    alpha = np.maximum(series["alpha_translation"], series["alpha_rotation"])
    release = release_index(alpha)
    summary = {
        "ticks": int(len(series["s_m"])),
        "sim_time_s": float(series["truth_time_s"][-1]),
        "distance_travelled_m": float(distance[-1]),
        "max_abs_lateral_m": float(np.max(np.abs(series["lateral_m"]))),
        "final_lateral_m": float(series["lateral_m"][-1]),
        "final_heading_error_rad": float(series["heading_error_rad"][-1]),
        "min_footprint_clearance_m": float(clearance),
        "hit_obstacle": bool(clearance <= 0.0),
        "elastic_ticks": int(np.count_nonzero(alpha > 0.0)),
        "peak_deceleration_mps2": peak_deceleration(
            series["truth_time_s"], series["x_m"], series["y_m"]),
        "settling_distance_m": settling_distance(
            series["lateral_m"], series["heading_error_rad"], state_distance,
            lateral_tolerance_m=0.01, heading_tolerance_rad=math.radians(1.0)),
        "modes_seen": sorted({int(m) for m in series["mode"]}),
        "fault_ticks": int(np.count_nonzero(series["mode"] == int(Mode.FAULT))),
    }
    if release is not None:
        summary["release_s_m"] = float(series["s_m"][release])
        summary["max_abs_lateral_2m_after_release_m"] = max_abs_after(
            series["lateral_m"], state_distance, release, AFTER_RELEASE_M)
        summary["max_abs_lateral_3m_after_release_m"] = max_abs_after(
            series["lateral_m"], state_distance, release, SETTLED_AFTER_RELEASE_M)
    return summary


def plot_run(series: dict[str, np.ndarray], scenario, png_path: Path) -> None:
    """Path, obstacles and trajectory; y(s); alpha(t); input and speed (t)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(2, 2, figsize=(12, 8))
    ax = axes[0, 0]
    path = scenario.path
    s = np.linspace(0.0, path.length_m, 800)
    sample = path.sample(s)
    ax.plot(sample.x_m, sample.y_m, "k--", lw=1, label="guiding path")
    ax.plot(series["x_m"], series["y_m"], "C0", lw=1.5, label="vehicle")
    footprint = _footprint(_vehicle(scenario))
    distance = travelled_distance(series["x_m"], series["y_m"])
    for target in np.arange(0.0, distance[-1], 1.0):
        i = int(np.searchsorted(distance, target))
        c, d = math.cos(series["yaw_rad"][i]), math.sin(series["yaw_rad"][i])
        outline = footprint @ np.array([[c, d], [-d, c]]) + [series["x_m"][i], series["y_m"][i]]
        ax.fill(outline[:, 0], outline[:, 1], edgecolor="C0", fill=False, lw=0.5, alpha=0.5)
    for obstacle in scenario.obstacles:
        ax.add_patch(plt.Circle((obstacle.x_m, obstacle.y_m), obstacle.radius_m, color="C3",
                                alpha=0.6))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{scenario.name}: trajectory")
    ax.legend(loc="best", fontsize=8)
    ax = axes[0, 1]
    ax.plot(series["s_m"], series["lateral_m"], "C0")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("s [m]")
    ax.set_ylabel("y [m] (+ left of path)")
    ax.set_title("deviation from the guiding path")
    ax = axes[1, 0]
    ax.plot(series["state_time_s"], series["alpha_translation"], "C1", label="alpha_1")
    if np.any(series["alpha_rotation"] > 0):
        ax.plot(series["state_time_s"], series["alpha_rotation"], "C2", label="alpha_2")
    ax.set_ylim(-0.05, 1.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("elastic factor")
    ax.legend(loc="best", fontsize=8)
    ax = axes[1, 1]
    ax.plot(series["state_time_s"], series["normal_input"], "C4", label="F_perp (input units)")
    ax.plot(series["state_time_s"], series["speed_mps"], "C0", label="speed [m/s]")
    ax.set_xlabel("t [s]")
    ax.legend(loc="best", fontsize=8)
    figure.tight_layout()
    figure.savefig(png_path, dpi=110)
    plt.close(figure)


def summarize_run(bag_path: Path, scenario, *, plot_path: Path | None = None) -> dict:
    """Read the bag, compute the summary, and plot when asked."""
    series = load_run_series(bag_path)
    summary = summarize_series(series, scenario)
    if plot_path is not None and "error" not in summary:
        plot_run(series, scenario, plot_path)
        summary["plot"] = str(plot_path)
    return summary
