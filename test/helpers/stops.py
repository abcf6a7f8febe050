"""The stop check every scenario test shares: the peak 50 ms deceleration of the tracked point
(ground truth) is at most DECELERATION_TOLERANCE x the controller's max_deceleration_mps2.
The rule lives in epc_ros.core.analysis.run_metrics (`make scenarios` and `make faults` apply
it too); this only turns it into an assertion."""

from __future__ import annotations

from epc_ros.core.analysis.run_metrics import (
    DECELERATION_TOLERANCE,
    DecelerationCheck,
    deceleration_limit_mps2,
)


def assert_stops_within_deceleration(summary: dict, scenario) -> None:
    """Fail when the run's ground truth decelerated harder than the tolerance allows."""
    check = DecelerationCheck(summary["peak_deceleration_mps2"],
                              deceleration_limit_mps2(scenario.parameters_for("controller")))
    assert check.is_within_bar, (
        f"{scenario.name}: peak 50 ms deceleration {check.peak_mps2:.3f} m/s^2 > "
        f"{check.bar_mps2:.3f} m/s^2 ({DECELERATION_TOLERANCE:g} x max_deceleration_mps2)")
