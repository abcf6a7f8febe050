"""The simulated person lets go after an unexpected stop, and tries again (issue 18, item 1).

After a safe stop the controller moves again only once the input has been neutral, so a
script that pushes on forever leaves the vehicle standing for good after any fault. With
``operator.release_after_stop`` the person notices the standstill, lets go, and resumes.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from epc_ros.core.control.controller import Mode
from epc_ros.core.sim.operator_behaviour import StopReaction, StopWatcher
from epc_ros.core.sim.scenario import ScenarioError, load_scenario, load_scenario_yaml
from epc_ros.tools.in_process import run_in_process
from epc_ros.tools.sim import resolve_scenario

FAULT_FROM_NS, FAULT_UNTIL_NS = 6_000_000_000, 7_000_000_000


def test_the_watcher_lets_go_after_notice_s_standing_and_holds_off_for_hold_s():
    watcher = StopWatcher(StopReaction(notice_s=0.5, hold_s=0.3))
    hands_off = [watcher.update(k * 0.01, 0.0 if k >= 100 else 0.5, pushing=True)
                 for k in range(300)]
    first = hands_off.index(True)
    assert first * 0.01 == pytest.approx(1.5)           # standing from 1.0 s, noticed at 1.5
    assert hands_off[first:first + 30] == [True] * 30   # hands off for hold_s
    assert hands_off[first + 30] is False               # then the script again
    assert watcher.releases == 2      # at 1.5 s and, still standing, at 2.3 s (notice + hold)
    moving = StopWatcher(StopReaction())
    assert not any(moving.update(k * 0.01, 0.3, pushing=True) for k in range(300))
    idle = StopWatcher(StopReaction())
    assert not any(idle.update(k * 0.01, 0.0, pushing=False) for k in range(300))


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan, True, "1"])
def test_a_reaction_needs_positive_finite_times(bad):
    with pytest.raises(ValueError, match="StopReaction.notice_s"):
        StopReaction(notice_s=bad)


def test_the_scenario_key_takes_the_defaults_its_fields_or_refuses_an_unknown_one():
    base = "name: t\nvehicle: wheelchair\npath: {kind: line, length_m: 10}\nduration_s: 1\n"
    assert load_scenario_yaml(base).operator.stop_reaction is None
    assert load_scenario_yaml(base + "operator: {release_after_stop: true}\n"
                              ).operator.stop_reaction == StopReaction()
    custom = load_scenario_yaml(base + "operator: {release_after_stop: {hold_s: 1.5}}\n")
    assert custom.operator.stop_reaction == StopReaction(hold_s=1.5)
    with pytest.raises(ScenarioError, match="notice"):
        load_scenario_yaml(base + "operator: {release_after_stop: {notice: 1}}\n")
    with pytest.raises(ScenarioError, match="hold_s"):
        load_scenario_yaml(base + "operator: {release_after_stop: {hold_s: 0}}\n")


def _run_with_a_lost_force_sensor(release: bool):
    """The Scooter at walking pace; the F/T sensor reads NaN for 1 s (the input node rejects
    it: a safe stop), then it is healthy again."""
    scenario_file = resolve_scenario("scooter_faults")
    scenario = load_scenario(scenario_file)
    operator = dataclasses.replace(scenario.operator,
                                   stop_reaction=StopReaction() if release else None)
    scenario = dataclasses.replace(scenario, operator=operator, duration_s=10.0)

    def lost(stamp_ns, reading):
        return (math.nan,) * 3 if FAULT_FROM_NS <= stamp_ns < FAULT_UNTIL_NS else reading

    return run_in_process(scenario_file, scenario=scenario, wrench_fault=lost).series


@pytest.fixture(scope="module")
def runs():
    return {release: _run_with_a_lost_force_sensor(release) for release in (False, True)}


def test_holding_on_the_scooter_stays_stopped_letting_go_it_moves_again(runs):
    for release, series in runs.items():
        t, mode = series["state_time_s"], series["mode"].astype(int)
        speed = np.hypot(np.diff(series["x_m"]), np.diff(series["y_m"])) / np.diff(
            series["truth_time_s"])
        assert speed[np.searchsorted(series["truth_time_s"], 5.9)] > 0.4  # rolling at the fault
        assert int(Mode.STOPPED) in mode[(t > 6.0) & (t < 7.5)]          # and it stopped
        moving_again = np.max(speed[series["truth_time_s"][1:] > 9.0])
        if release:
            assert moving_again > 0.3, "letting go, the person should move it again"
            assert int(Mode.GUIDED) in mode[t > 9.0]
        else:
            assert moving_again < 0.02, "a script that never lets go keeps it standing"
            assert set(mode[t > 9.0]) == {int(Mode.STOPPED)}
