"""The thesis simulator's Scooter options (5.1): control front wheel, curvature, or both.

``scooter.user_controls`` says what the handle wrench may deform. The person of
``scooter_twist/push_and_twist`` pushes left by 18 N and twists by 8 N*m at once (run in
process, tyres without slip); with ``both`` y and theta~ settle at their formulas
(test_rotational_elasticity.py). Here each option alone: the other input is ignored and its
channel stays on the path.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from epc_ros.core.control.elastic import ElasticParameters, elastic_factor, steady_deviation
from epc_ros.core.control.scooter_control import ScooterControlParameters, UserControls
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.graph.nodes import node_block
from epc_ros.tools.in_process import run_in_process
from epc_ros.tools.sim import resolve_scenario

from helpers.switching import assert_a_switch_while_moving_waits_for_neutral

# In-process lockstep runs of 38-48 s of sim time each (about a minute on an idle core).
pytestmark = [pytest.mark.timeout(900), pytest.mark.long_closed_loop]

CONFIG = Path(__file__).resolve().parents[2] / "config"
_CONTROLLER = node_block(yaml.safe_load((CONFIG / "scooter.yaml").read_text()), "controller")
SCOOTER = ScooterControlParameters(**dict(_CONTROLLER["scooter"]))
TRANSLATION = ElasticParameters(**dict(_CONTROLLER["elastic_translation"]))
ROTATION = ElasticParameters(**dict(_CONTROLLER["elastic_rotation"]))
HOLD_END_S_M = 22.5
"""Where the scenario's push and twist start to fall (end_s_m 24 - ramp 1.5)."""


def steady_orientation_error(torque: float, distance_m: float) -> float:
    """theta~ where u_theta = 0 on a line (rad)."""
    alpha = float(elastic_factor(torque, distance_m, ROTATION))
    return alpha * SCOOTER.k_tau * torque / ((1.0 - alpha) * SCOOTER.k_p_orientation)

def _run(option: str):
    scenario_file = resolve_scenario("scooter_twist/push_and_twist")
    scenario = load_scenario(scenario_file)
    controller = {**scenario.parameters_for("controller"), "scooter.user_controls": option}
    scenario = dataclasses.replace(scenario, parameters={**scenario.parameters,
                                                         "controller": controller})
    return run_in_process(scenario_file, scenario=scenario).series


@pytest.fixture(scope="module")
def front_wheel():
    return _run("front_wheel")


@pytest.fixture(scope="module")
def curvature():
    return _run("curvature")


def _last_metre(series):
    s = series["s_m"]
    return (s > HOLD_END_S_M - 1.0) & (s <= HOLD_END_S_M)


def test_front_wheel_only_a_push_moves_y_to_its_formula_and_the_twist_is_ignored(front_wheel):
    series = front_wheel
    mask = _last_metre(series)
    assert np.max(np.abs(series["torque_input"][mask])) > 7.5  # the twist was there
    assert np.max(series["alpha_rotation"]) == 0.0
    force = float(np.mean(series["normal_input"][mask]))
    expected = steady_deviation(force, TRANSLATION, k_p=SCOOTER.k_p_lateral, k_f=SCOOTER.k_f,
                                saturation_m=SCOOTER.max_restoring_deviation_m)
    assert float(series["lateral_m"][mask][-1]) == pytest.approx(expected, rel=0.05)
    assert expected > 0.5
    assert np.max(np.abs(series["orientation_error_rad"])) < math.radians(1.0)


def test_curvature_only_a_twist_turns_the_body_to_its_formula_and_the_push_is_ignored(
        curvature):
    series = curvature
    mask = _last_metre(series)
    # the push was there (F_perp = 18 N cos(theta~), the body turned by the twist)
    assert np.max(np.abs(series["normal_input"][mask])) > 10.0
    assert np.max(series["alpha_translation"]) == 0.0
    torque = float(np.mean(series["torque_input"][mask]))
    expected = steady_orientation_error(torque, float(np.mean(np.abs(
        series["lateral_m"][mask]))))
    assert float(series["orientation_error_rad"][mask][-1]) == pytest.approx(expected, rel=0.05)
    assert np.max(np.abs(series["lateral_m"])) < 0.01


def test_an_unknown_option_is_refused_and_a_switch_while_moving_waits_for_neutral():
    with pytest.raises(ValueError, match="both.*front_wheel.*curvature"):
        ScooterControlParameters(user_controls="steer")
    assert ScooterControlParameters().user_controls is UserControls.BOTH
    assert_a_switch_while_moving_waits_for_neutral(lambda controller: controller.update_parameters(
        scooter=ScooterControlParameters(user_controls="curvature")))
