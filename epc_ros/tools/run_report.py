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
from epc_ros.core.units import NS_PER_S, ns_from_header, yaw_of
from epc_ros.graph import names

__all__ = ["load_run_series", "summarize_series", "summarize_run", "plot_run"]

STATE_TOPIC = names.resolved(names.ELASTIC_STATE)
TRUTH_TOPIC = names.resolved(names.GROUND_TRUTH)
AFTER_RELEASE_M = 2.0
SETTLED_AFTER_RELEASE_M = 3.0



def load_run_series(bag_path: Path) -> dict[str, np.ndarray]:
    """Arrays (by header stamp) of the controller state and the ground truth in a bag."""
    from rosbags.highlevel import AnyReader

    from epc_ros.bag.typestore import typestore

    state_rows, truth_rows = [], []
    paths = [bag_path]
    with AnyReader(paths, default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic in (STATE_TOPIC, TRUTH_TOPIC)]
        # (an empty list would mean "every connection" to rosbags)
        for connection, _, raw in (reader.messages(connections=connections)
                                   if connections else ()):
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == STATE_TOPIC:
                state_rows.append((
                    ns_from_header(message.header), message.s, message.y, message.heading_error,
                    message.alpha_translation, message.alpha_rotation, message.normal_input,
                    message.speed, message.mode, message.limits_engaged,
                    message.orientation_error, message.torque_input))
            else:
                pose = message.pose.pose
                truth_rows.append((ns_from_header(message.header), pose.position.x,
                                   pose.position.y, yaw_of(pose.orientation)))
    state = np.array(sorted(state_rows), dtype=float).reshape(-1, 12)
    truth = np.array(sorted(truth_rows), dtype=float).reshape(-1, 4)
    return {
        # Times are the stamps themselves: sim time starts at 0 with the plant.
        "state_time_s": state[:, 0] / NS_PER_S,
        "s_m": state[:, 1], "lateral_m": state[:, 2], "heading_error_rad": state[:, 3],
        "alpha_translation": state[:, 4], "alpha_rotation": state[:, 5],
        "normal_input": state[:, 6], "speed_mps": state[:, 7], "mode": state[:, 8],
        "limits": state[:, 9], "orientation_error_rad": state[:, 10],
        "torque_input": state[:, 11],
        "truth_time_s": truth[:, 0] / NS_PER_S,
        "x_m": truth[:, 1], "y_m": truth[:, 2], "yaw_rad": truth[:, 3],
    }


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
