"""The Scooter's safe stop after a refused handle sample: a graded splay within a_max.

The fault campaign's Scooter run (config/scenarios/scooter_faults.yaml: 50 Hz, a person who
keeps pushing to walk at 0.65 m/s) in the in-process runner, with the F/T readings saturated
for 3 s once at walking pace. On a loaded machine the realtime graph's controller sees poses
a tick or two old and misses ticks; both are reproduced here deterministically (a seeded
share of ticks repeats the previous command, poses reach the controller late), where the
splay switched fully on and off per tick reached 2.4 m/s^2 on the 50 ms average. Poses 0.2-0.4 s
old (the odometry node starved) are reproduced the same way.
"""

from __future__ import annotations

import dataclasses
import math
import random
from pathlib import Path

import numpy as np
import pytest

from epc_ros.core.analysis.run_metrics import check_deceleration
from epc_ros.core.control import controller as controller_module
from epc_ros.core.control.controller import Mode
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.tools.in_process import run_in_process

SCENARIO = Path(__file__).resolve().parents[2] / "config" / "scenarios" / "scooter_faults.yaml"
ONSET_S = 10.0
FAULT_S = 3.0
A_MAX = 1.2  # the controller's max_deceleration_mps2 (the scenario keeps the default)
BRAKE = 0.5 * A_MAX  # scooter.brake_deceleration_fraction's default
SATURATED_N = 1e3  # beyond the sensor's 150 N range
TIMEOUT_S = 0.5  # the scenario's pose_timeout_s and intent_timeout_s


def _saturated_during_the_fault(stamp_ns, wrench):
    if ONSET_S <= stamp_ns / 1e9 < ONSET_S + FAULT_S:
        return (SATURATED_N, wrench[1], wrench[2])
    return wrench


@pytest.fixture
def loaded_machine(monkeypatch):
    """Make the controller see what a starved realtime graph shows it."""
    def install(*, dropped_share: float, pose_delay_ticks: int, seed: int) -> None:
        step = controller_module.ElasticPathController.step
        rng = random.Random(seed)
        poses: list = []
        last: dict = {}

        def starved_step(self, now_ns, pose, intent, steering=None, **kwargs):
            if pose is not None and pose_delay_ticks:
                poses.append(pose)
                pose = poses[max(0, len(poses) - 1 - pose_delay_ticks)]
            if "output" in last and rng.random() < dropped_share:
                # a late tick: the driver repeats what it was last told
                return dataclasses.replace(last["output"], stamp_ns=now_ns)
            last["output"] = step(self, now_ns, pose, intent, steering, **kwargs)
            return last["output"]

        monkeypatch.setattr(controller_module.ElasticPathController, "step", starved_step)
    return install


def _stop(run):
    series = run.series
    t, x, y = series["truth_time_s"], series["x_m"], series["y_m"]
    speed = np.hypot(np.diff(x), np.diff(y)) / np.diff(t)
    onset_speed = float(speed[np.searchsorted(t[1:], ONSET_S)])
    stopped = np.flatnonzero((t[1:] > ONSET_S) & (speed < 0.02))
    stop_s = float(t[1:][stopped[0]] - ONSET_S) if len(stopped) else float("inf")
    during = (t >= ONSET_S - 0.5) & (t <= ONSET_S + FAULT_S)
    check = check_deceleration(t[during], x[during], y[during], A_MAX)
    return onset_speed, stop_s, check


@pytest.mark.parametrize(("dropped_share", "pose_delay_ticks", "seed"), [
    (0.0, 0, 0),     # lockstep, as make scenarios runs it
    (0.4, 2, 6),     # 40 % of ticks late, poses two ticks old
    # The odometry node starved (a realtime campaign run: its poses 0.3-0.8 s behind): with
    # the law on the tick's clock and its gains for fresh poses, 2.06 and 2.55 m/s^2 (0.2 s
    # late) and 2.26 (0.4 s late).
    (0.0, 10, 0),
    (0.4, 10, 6),
    (0.0, 20, 0),
])
def test_the_scooters_splay_stop_keeps_within_a_max_and_stops_on_its_profile(
        loaded_machine, dropped_share, pose_delay_ticks, seed):
    loaded_machine(dropped_share=dropped_share, pose_delay_ticks=pose_delay_ticks, seed=seed)
    scenario = dataclasses.replace(load_scenario(SCENARIO), duration_s=ONSET_S + FAULT_S + 1.0)
    run = run_in_process(SCENARIO, scenario=scenario, wrench_fault=_saturated_during_the_fault)
    onset_speed, stop_s, check = _stop(run)
    assert onset_speed > 0.6  # the person had reached walking pace
    assert check.peak_mps2 <= 1.1 * A_MAX, check
    # The profile stops M in v / BRAKE; the splay lags it by the time the wheels take to
    # turn and the drag to build (0.16-0.22 s seen), well inside the campaign's bound.
    assert stop_s <= onset_speed / BRAKE + 0.3, stop_s
    state_t, mode = run.series["state_time_s"], run.series["mode"]
    during = (state_t > ONSET_S + 0.1) & (state_t < ONSET_S + FAULT_S)
    assert np.all(mode[during] == Mode.STOPPED)


def test_the_splay_is_graded_then_full_at_a_standstill():
    scenario = dataclasses.replace(load_scenario(SCENARIO), duration_s=ONSET_S + FAULT_S)
    fractions = []
    step = controller_module.ElasticPathController.step

    def recording_step(self, *args, **kwargs):
        output = step(self, *args, **kwargs)
        fractions.append((output.stamp_ns / 1e9, output.splay_fraction, output.immobilize))
        return output

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(controller_module.ElasticPathController, "step", recording_step)
        run_in_process(SCENARIO, scenario=scenario, wrench_fault=_saturated_during_the_fault)
    times, fraction, immobilize = (np.array(column) for column in zip(*fractions))
    braking = (times > ONSET_S) & (times < ONSET_S + 1.0)
    graded = fraction[braking][(fraction[braking] > 0.0) & (fraction[braking] < 1.0)]
    assert len(graded) >= 20  # partial splays while M follows the profile
    assert np.all(fraction[(times > 5.0) & (times < ONSET_S - 1.0)] == 0.0)  # rolling
    end = (times > ONSET_S + 2.0) & (times < ONSET_S + FAULT_S)
    assert np.all(fraction[end] == 1.0) and np.all(immobilize[end])


def _held_from(onset_s, *held_inputs, until_s=math.inf):
    """A step that stops receiving ``held_inputs`` ("pose", "intent", "steering") from
    ``onset_s`` until ``until_s`` (each stays at its last sample, so it goes stale), recording
    each tick's (time s, splay fraction, mode)."""
    step = controller_module.ElasticPathController.step
    held: dict = {}
    ticks: list = []

    def held_step(self, now_ns, pose, intent, steering=None, **kwargs):
        given = {"pose": pose, "intent": intent, "steering": steering}
        if onset_s <= now_ns / 1e9 < until_s:
            for name in held_inputs:
                given[name] = held.setdefault(name, given[name])
        output = step(self, now_ns, given["pose"], given["intent"], given["steering"],
                      **kwargs)
        ticks.append((now_ns / 1e9, output.splay_fraction, output.mode))
        return output
    return held_step, ticks


def test_a_pose_that_is_not_new_holds_the_splay():
    """The odometry stalls for 0.2 s mid-stop (the controller ticks on with the last pose,
    within its timeout): the law has nothing new to act on, so the fraction is held (it
    wound up on the repeated excess before)."""
    scenario = dataclasses.replace(load_scenario(SCENARIO), duration_s=ONSET_S + 1.5)
    frozen_from, frozen_to = ONSET_S + 0.2, ONSET_S + 0.4
    stalled_step, fractions = _held_from(frozen_from, "pose", until_s=frozen_to)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(controller_module.ElasticPathController, "step", stalled_step)
        run_in_process(SCENARIO, scenario=scenario, wrench_fault=_saturated_during_the_fault)
    times, fraction, mode = (np.array(column) for column in zip(*fractions))
    frozen = (times >= frozen_from) & (times < frozen_to)
    assert np.all(mode[frozen] == Mode.STOPPED)
    assert 0.0 < fraction[frozen][0] < 1.0  # a graded splay under way
    assert np.all(fraction[frozen] == fraction[frozen][0])


def test_a_stop_whose_poses_and_encoders_go_stale_still_ends_on_its_profile():
    """The odometry and the encoders stop mid-stop (joint_states lost: nothing of M is seen,
    FAULT) while the person pushes on. The stop keeps its clock: the splay rises to full by
    the profile's end plus the splay's lag, and M stands within that, braking within the
    bar. (Held where it was for the fault, the splay let M roll on at the push: a realtime
    campaign stop took 7.6 s against 1.8 s.)"""
    scenario = dataclasses.replace(load_scenario(SCENARIO), duration_s=ONSET_S + FAULT_S)
    blind_from = ONSET_S + 0.3
    held_step, ticks = _held_from(blind_from, "pose", "steering")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(controller_module.ElasticPathController, "step", held_step)
        run = run_in_process(SCENARIO, scenario=scenario,
                             wrench_fault=_saturated_during_the_fault)
    times, fraction, mode = (np.array(column) for column in zip(*ticks))
    blind = times > blind_from + 0.5  # pose_timeout_s (0.5 s here) and a tick on
    assert np.all(mode[blind] == Mode.FAULT)  # it never saw M again
    rising = fraction[blind]
    assert np.all(np.diff(rising) >= 0.0) and rising[0] < 1.0
    onset_speed, stop_s, check = _stop(run)
    assert onset_speed > 0.6
    end_s = onset_speed / BRAKE
    assert np.all(fraction[times > ONSET_S + end_s + 0.35] == 1.0)  # + BLIND_SPLAY_LAG_S
    assert stop_s <= end_s + 0.3, stop_s
    assert check.peak_mps2 <= 1.1 * A_MAX, check


@pytest.mark.parametrize("lost", [("pose",), ("intent",)])
def test_a_rolling_scooter_that_loses_its_pose_or_its_intent_stops_graded_within_a_max(lost):
    """No stop under way, the person pushing on at walking pace. The odometry dies while the
    encoders still report (the stop is graded on M's speed from the glide wheels in
    joint_states), or the handle's stream dies (graded on the pose, which is fine): FAULT
    for the whole stop, which keeps within 1.1 a_max (0.72 m/s^2 measured) and ends behind
    its profile by the PI loop's lag. Blind (the stop before this measure): 2.11 m/s^2 on
    the lost pose, 1.46 on the lost intent, though it stood sooner (1.28 s against 1.76)."""
    scenario = dataclasses.replace(load_scenario(SCENARIO), duration_s=ONSET_S + FAULT_S)
    held_step, ticks = _held_from(ONSET_S, *lost)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(controller_module.ElasticPathController, "step", held_step)
        run = run_in_process(SCENARIO, scenario=scenario)  # no F/T fault: rolling
    onset_speed, stop_s, check = _stop(run)
    assert onset_speed > 0.6
    assert check.peak_mps2 <= 1.1 * A_MAX, check
    # The profile starts at the FAULT, the scenario's timeout after the last sample, and M
    # trails it by the splay's lag (0.18 s here; a seen STOPPED stop from the same pace:
    # 0.16 s), which the campaign allows 0.3 s of.
    assert stop_s <= TIMEOUT_S + onset_speed / BRAKE + 0.3, stop_s
    mode = run.series["mode"][run.series["state_time_s"] > ONSET_S + 0.5]
    assert np.all(mode == Mode.FAULT)


def test_poses_and_encoders_lost_while_rolling_start_a_blind_stop_that_ends_in_its_time():
    """No stop under way: joint_states die at walking pace (the odometry with them) while the
    person pushes on. The stop starts from the last speed seen and ends in its profile's
    time plus the splay's lag (counted from the last pose); nothing seen can grade it, so it
    brakes harder than a seen stop (1.9-2.1 m/s^2 measured), but M does not roll on blind."""
    scenario = dataclasses.replace(load_scenario(SCENARIO), duration_s=ONSET_S + FAULT_S)
    held_step, _ = _held_from(ONSET_S, "pose", "steering")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(controller_module.ElasticPathController, "step", held_step)
        run = run_in_process(SCENARIO, scenario=scenario)  # no F/T fault: rolling
    onset_speed, stop_s, check = _stop(run)
    assert onset_speed > 0.6
    assert stop_s <= onset_speed / BRAKE + 0.3 + 0.05, stop_s
    assert check.peak_mps2 <= 2.0 * A_MAX, check
    mode = run.series["mode"][run.series["state_time_s"] > ONSET_S + 0.5]
    assert np.all(mode == Mode.FAULT)
