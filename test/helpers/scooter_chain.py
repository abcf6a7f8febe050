"""The Scooter graph's chain in pure core, in lockstep order, on scooter_line_obstacle.

``run_chain`` is the loop test/core/test_scooter_closed_loop.py checks (see its docstring);
``line_obstacle_run`` makes the bundled scenario's two runs that module and
test/tools/test_report_chapter6.py both read (as designed, and without the push) once per
test process. The modules using it share one xdist group (:data:`XDIST_GROUP`), so that
under `pytest -n 2 --dist loadgroup` each run is still made once.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np
import pytest

from epc_ros.core.estimation.odometry_fusion import ScooterOdometry
from epc_ros.core.sim.operator_behaviour import ArcLengthTracker, forward_push_force_n
from epc_ros.core.sim.operator_model import operator_input
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.core.units import NS_PER_S
from epc_ros.tools.in_process import ScooterChain, chain_values

CONFIG = Path(__file__).resolve().parents[2] / "config"
SCENARIO = CONFIG / "scenarios" / "scooter_line_obstacle.yaml"
XDIST_GROUP = pytest.mark.xdist_group("scooter_line_obstacle_runs")
"""On the modules reading :func:`line_obstacle_run`: one worker makes its runs once."""
VARIANTS = ("designed", "no_push")


def run_chain(scenario, *, lock_at_s=None, plant_changes=None):
    """Columns (numpy arrays) of one lockstep run of the whole chain (the controller locked
    from ``lock_at_s`` on, if given; ``plant_changes`` replace scooter_plant fields)."""
    _, values = chain_values(scenario, SCENARIO)
    if plant_changes:
        values["plant"] = {**values["plant"], "scooter_plant": dataclasses.replace(
            values["plant"]["scooter_plant"], **plant_changes)}
    chain = ScooterChain(values, scenario.path, scenario.start_pose)
    odometry_values = values["odometry"]
    dead_reckoning = ScooterOdometry(odometry_values["scooter_geometry"],
                                     odometry_values["odometry"])  # glide wheels alone
    dead_reckoning.reset(scenario.start_pose)
    tracker = ArcLengthTracker(scenario.path)
    plant = chain.plant
    rows = []
    for index in range(scenario.step_count + 1):
        now = plant.time_ns
        x, y, yaw = plant.pose
        speed = math.hypot(*plant.twist[:2])
        scripted = operator_input(scenario.operator, now / NS_PER_S, tracker.update(x, y))
        push = forward_push_force_n(scenario.pace, scripted.forward, speed)
        chain.controller.locked = lock_at_s is not None and now / NS_PER_S >= lock_at_s
        step = chain.step((push, scripted.lateral, scripted.torque))
        update, output = step.odometry, step.output
        glide_only = dead_reckoning.update(now, step.glide_rad)
        rows.append((now / NS_PER_S, x, y, yaw, speed, *update.pose, output.s_m,
                     output.lateral_m, int(output.mode), output.alpha_translation,
                     output.alpha_rotation, step.intent.torque_z, output.front_wheel_angle_rad,
                     *glide_only.pose[:2], float(np.trace(update.pose_covariance[:2, :2])),
                     update.chi_square if update.ok else math.nan,
                     len(update.residuals) - 3 if update.ok else 0))
        if index < scenario.step_count:
            chain.advance(step, scenario.step_s)
    names = ("t", "x", "y", "yaw", "speed", "odom_x", "odom_y", "odom_yaw", "s", "lateral",
             "mode", "alpha_1", "alpha_2", "torque", "phi_command", "dead_x", "dead_y",
             "position_variance", "chi_square", "dof")
    return {name: np.array(column) for name, column in zip(names, zip(*rows))}


def line_obstacle_scenario(variant: str):
    """scooter_line_obstacle as designed (``designed``) or without its lateral push
    (``no_push``: guided along the line into the obstacle)."""
    scenario = load_scenario(SCENARIO)
    if variant == "designed":
        return scenario
    if variant == "no_push":
        return dataclasses.replace(scenario, operator=dataclasses.replace(
            scenario.operator, pushes=()))
    raise ValueError(f"unknown variant {variant!r}: one of {VARIANTS}")


@functools.cache
def line_obstacle_run(variant: str) -> tuple:
    """(scenario, run_chain columns) of one variant, made once per process; the columns are
    read-only, since every reader shares them."""
    scenario = line_obstacle_scenario(variant)
    run = run_chain(scenario)
    for column in run.values():
        column.setflags(write=False)
    return scenario, run
