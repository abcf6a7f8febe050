"""Rotational elasticity (thesis eqs. 4.4.2-4.4.3) in closed loop: the Scooter under a twist.

Each bundled ``config/scenarios/scooter_twist`` scenario runs in process (the lockstep
graph's core objects: simulated person, F/T sensor, wrench shaper, odometry, controller,
driver, plant). The person walks the Scooter along a line and twists the handle; on a line,
at rest in the orientation loop (theta~' = 0), u_theta = 0 gives
    (1 - alpha_2) k_p,theta theta~ = alpha_2 k_tau tau,   alpha_2 = alpha(tau, |y|),
evaluated here at the torque_input the controller recorded. The scenarios stiffen the tyres
(the formula is for wheels that roll without slipping; see README "Rotational elasticity"
for the bias the default tyres' slip gives).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from epc_ros.core.control.elastic import ElasticParameters, elastic_factor, steady_deviation
from epc_ros.core.control.scooter_control import ScooterControlParameters
from epc_ros.graph.nodes import node_block
from epc_ros.tools.in_process import run_in_process
from epc_ros.tools.sim import resolve_scenario

# In-process lockstep runs of 38-48 s of sim time each (about a minute on an idle core).
pytestmark = [pytest.mark.timeout(900), pytest.mark.long_closed_loop]

CONFIG = Path(__file__).resolve().parents[2] / "config"
DOCUMENT = yaml.safe_load((CONFIG / "scooter.yaml").read_text())
SCOOTER = ScooterControlParameters(**dict(node_block(DOCUMENT, "controller").get("scooter")))
ROTATION = ElasticParameters(**dict(node_block(DOCUMENT, "controller")["elastic_rotation"]))
TRANSLATION = ElasticParameters(**dict(node_block(DOCUMENT, "controller")["elastic_translation"]))
HOLD_END_S_M = 22.5
"""Where the scenarios' torque starts to fall (end_s_m 24 - ramp 1.5)."""


def steady_orientation_error(torque: float, distance_m: float) -> float:
    """theta~ where u_theta = 0 on a line (rad)."""
    alpha = float(elastic_factor(torque, distance_m, ROTATION))
    return alpha * SCOOTER.k_tau * torque / ((1.0 - alpha) * SCOOTER.k_p_orientation)


@pytest.fixture(scope="module")
def runs():
    return {name: run_in_process(resolve_scenario(f"scooter_twist/{name}")).series
            for name in ("torque_4nm", "torque_7nm", "torque_8nm", "push_and_twist")}


def _held(series):
    """Samples over the last metre of the full torque, and the hold's whole extent."""
    s = series["s_m"]
    last_metre = (s > HOLD_END_S_M - 1.0) & (s <= HOLD_END_S_M)
    return last_metre


def _slope_at_end(series):
    """theta~' over the last metre of the hold (rad/m), by a straight-line fit."""
    mask = _held(series)
    return float(np.polyfit(series["s_m"][mask], series["orientation_error_rad"][mask], 1)[0])


def test_below_the_threshold_a_twist_leaves_the_orientation_alone(runs):
    series = runs["torque_4nm"]
    assert np.max(np.abs(series["torque_input"])) > 3.8  # the twist reached the controller
    assert np.max(series["alpha_rotation"]) == 0.0
    assert np.max(np.abs(series["orientation_error_rad"])) < math.radians(0.5)


@pytest.mark.parametrize("name", ["torque_7nm", "torque_8nm"])
def test_a_twist_above_the_threshold_settles_at_the_formula(runs, name):
    series = runs[name]
    mask = _held(series)
    torque = float(np.mean(series["torque_input"][mask]))
    distance = float(np.mean(np.abs(series["lateral_m"][mask])))
    expected = steady_orientation_error(torque, distance)
    final = float(series["orientation_error_rad"][mask][-1])
    # held for 19.5 m at full torque (>= 15 m), and settled: |theta~'| < 0.005 rad/m
    assert abs(_slope_at_end(series)) < 0.005
    assert final == pytest.approx(expected, rel=0.05), (math.degrees(final),
                                                        math.degrees(expected))
    # A twist is no push: the front wheel stays on the path.
    assert np.max(np.abs(series["lateral_m"])) < 0.02


@pytest.mark.parametrize("name", ["torque_7nm", "torque_8nm", "push_and_twist"])
def test_after_the_release_the_orientation_returns_within_6_m(runs, name):
    series = runs[name]
    released = np.flatnonzero(series["alpha_rotation"] > 0.0)[-1] + 1
    s = series["s_m"]
    after = s >= s[released] + 6.0
    assert np.any(after)
    assert np.max(np.abs(series["orientation_error_rad"][after])) < math.radians(1.0)


def test_push_and_twist_puts_y_and_the_orientation_at_their_formulas(runs):
    series = runs["push_and_twist"]
    mask = _held(series)
    force = float(np.mean(series["normal_input"][mask]))
    torque = float(np.mean(series["torque_input"][mask]))
    y_final = float(series["lateral_m"][mask][-1])
    expected_y = steady_deviation(force, TRANSLATION, k_p=SCOOTER.k_p_lateral, k_f=SCOOTER.k_f,
                                  saturation_m=SCOOTER.max_restoring_deviation_m)
    assert y_final == pytest.approx(expected_y, rel=0.05)
    expected_theta = steady_orientation_error(torque, abs(y_final))
    final = float(series["orientation_error_rad"][mask][-1])
    assert abs(_slope_at_end(series)) < 0.005
    assert final == pytest.approx(expected_theta, rel=0.05), (math.degrees(final),
                                                              math.degrees(expected_theta))
