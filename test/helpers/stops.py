"""The stop check every scenario test shares: the peak 50 ms deceleration of the tracked point
(ground truth) is at most DECELERATION_TOLERANCE x the controller's max_deceleration_mps2."""

from __future__ import annotations

from epc_ros.core.analysis.run_metrics import DECELERATION_TOLERANCE
from epc_ros.core.control.controller import ControllerParameters


def deceleration_limit_mps2(scenario) -> float:
    """The scenario's a_max: its controller override, else the schema default."""
    overrides = scenario.parameters_for("controller")
    return float(overrides.get("max_deceleration_mps2",
                               ControllerParameters().max_deceleration_mps2))


def assert_stops_within_deceleration(summary: dict, scenario) -> None:
    """Fail when the run's ground truth decelerated harder than the tolerance allows."""
    limit = DECELERATION_TOLERANCE * deceleration_limit_mps2(scenario)
    peak = summary["peak_deceleration_mps2"]
    assert peak <= limit, (
        f"{scenario.name}: peak 50 ms deceleration {peak:.3f} m/s^2 > {limit:.3f} m/s^2 "
        f"({DECELERATION_TOLERANCE:g} x max_deceleration_mps2)")
