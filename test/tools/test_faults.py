"""`epc-ros faults`: the campaign's schedules, and the analysis judged on made-up runs."""

import numpy as np
import pytest

from epc_ros.core.control.controller import ControllerParameters, Mode
from epc_ros.core.sim.fault_injection import (
    PROCESS_KINDS,
    Fault,
    FaultKind,
    load_fault_schedule_yaml,
)
from epc_ros.tools import faults as campaign_tool
from epc_ros.tools.faults import (
    BEGIN,
    CAMPAIGN,
    END,
    PRODUCERS,
    RunSeries,
    aggregate,
    render_markdown,
    survived,
    update_readme,
)


@pytest.mark.parametrize("run", CAMPAIGN, ids=lambda run: run.name)
def test_each_campaign_schedule_is_valid_and_its_topics_have_a_producer(run):
    import yaml
    faults = load_fault_schedule_yaml(yaml.safe_dump({"faults": [dict(f) for f in run.schedule]}))
    assert faults
    for fault in faults:
        if fault.kind in PROCESS_KINDS:
            assert fault.node in ("controller", "driver", "odometry", "input", "operator")
        else:
            assert fault.topic in PRODUCERS
    # Sample faults of one topic never overlap (one fault per sample).
    by_topic = {}
    for fault in faults:
        if fault.topic:
            by_topic.setdefault(fault.topic, []).append(fault)
    for items in by_topic.values():
        for first, second in zip(items, items[1:]):
            assert first.at_s + first.duration_s <= second.at_s + 1e-9, (first, second)


def _series(speed_profile, modes, *, truth_lag_s=0.3):
    """A run sampled at 50 Hz: commanded speed and mode per tick; the base follows late."""
    stamps = np.arange(len(speed_profile)) * 0.02
    state = np.column_stack([stamps, speed_profile, modes])
    truth_speed = np.interp(stamps - truth_lag_s, stamps, speed_profile, left=speed_profile[0])
    # (driving along x: the position is the travelled distance)
    truth_x = np.concatenate([[0.0], np.cumsum(truth_speed[:-1] * np.diff(stamps))])
    return RunSeries(state=state, reasons=["x"] * len(stamps),
                     truth=np.column_stack([stamps, truth_speed, truth_x,
                                            np.zeros_like(stamps)]),
                     cmd_vel=stamps[:, None], wheel_commands=stamps[:, None], diagnostics=[],
                     events=[])


def _braking_run(onset_s, *, detect_after_s, deceleration, recover=True, resume_in_fault=False):
    speeds, modes = [], []
    speed = 0.8
    for stamp in np.arange(0.0, 8.0, 0.02):
        if stamp < onset_s + detect_after_s:
            mode = Mode.GUIDED
        elif stamp < onset_s + 2.5 or not recover:
            speed = max(speed - deceleration * 0.02, 0.0)
            mode = Mode.FAULT
            if resume_in_fault and stamp > onset_s + 1.0:
                mode = Mode.GUIDED
        else:
            speed = min(speed + 0.6 * 0.02, 0.8)
            mode = Mode.GUIDED
        speeds.append(speed)
        modes.append(int(mode))
    return _series(np.array(speeds), np.array(modes))


NAN_ODOM = Fault(at_s=2.0, kind=FaultKind.NAN, topic="odom", duration_s=1.2)


def _judge(series, fault=NAN_ODOM):
    return campaign_tool._sample_fault_result(fault, series, 8.0, vehicle="wheelchair",
                                              controller=ControllerParameters())


def test_a_prompt_stop_within_the_bound_with_recovery_is_survived():
    result = _judge(_braking_run(2.0, detect_after_s=0.02, deceleration=1.2))
    assert result["detected_after_s"] == pytest.approx(0.02, abs=1e-6)
    assert result["stopped_after_s"] <= result["stop_bound_s"]
    # The stop braked at a_max on ground truth: its 50 ms peak is a_max, within 1.1 x.
    a_max = ControllerParameters().max_deceleration_mps2
    assert result["peak_deceleration_mps2"] == pytest.approx(a_max, rel=0.05)
    assert result["deceleration_bar_mps2"] == pytest.approx(1.1 * a_max)
    assert survived(result)


def test_the_stop_bound_counts_from_the_speed_at_the_detection():
    # Speeding up from 0.08 m/s when the fault began, detected 0.42 s later at 0.5 m/s: the
    # stop has 0.5 m/s to brake, not 0.08 (the bound from the onset speed failed a good stop).
    speeds, modes = [], []
    for stamp in np.arange(0.0, 8.0, 0.02):
        if stamp < 2.0:
            speed = 0.08
        elif stamp < 2.42:
            speed = min(speed + 1.0 * 0.02, 0.8)
        else:
            speed = max(speed - 1.2 * 0.02, 0.0)
        speeds.append(speed)
        modes.append(int(Mode.GUIDED if stamp < 2.42 else Mode.FAULT))
    result = _judge(_series(np.array(speeds), np.array(modes)))
    a_max = ControllerParameters().max_deceleration_mps2
    assert result["speed_at_onset_mps"] == pytest.approx(0.08)
    assert result["speed_at_detection_mps"] == pytest.approx(0.5, abs=0.03)
    assert result["stop_bound_s"] == pytest.approx(
        result["detection_limit_s"] + result["speed_at_detection_mps"] / a_max
        + campaign_tool.STOP_MARGIN_S)
    assert result["stopped_after_s"] <= result["stop_bound_s"] + (
        result["detected_after_s"] - result["detection_limit_s"])


def test_a_stop_braking_harder_than_1_1_a_max_is_not_survived():
    # Prompt, within every time bound, recovered: only the deceleration is too hard.
    result = _judge(_braking_run(2.0, detect_after_s=0.02, deceleration=1.5))
    assert result["stopped_after_s"] <= result["stop_bound_s"]
    assert result["peak_deceleration_mps2"] > result["deceleration_bar_mps2"]
    assert not survived(result)
    assert not campaign_tool.braked_within_bar({})   # no figure: no pass


STUCK_ENCODER = Fault(at_s=2.0, kind=FaultKind.ENCODER_STUCK, topic="joint_states",
                      joint="glide_wheel_0", duration_s=1.5)


def _encoder_result(flagged_after_s):
    series = _braking_run(9.0, detect_after_s=0.0, deceleration=1.0)   # rolls at 0.8 m/s
    series.diagnostics = [(STUCK_ENCODER.at_s + flagged_after_s, "epc_ros/odometry", 2, "",
                           {"wheel_fault": "True", "suspect_wheel": "0"})]
    return campaign_tool._encoder_fault_result(STUCK_ENCODER, series, 6.0, 1.2)


def test_an_encoder_fault_is_survived_when_flagged_and_named_within_0_72_s():
    result = _encoder_result(0.5)
    assert result["detected_after_s"] == pytest.approx(0.5)
    assert result["named_the_wheel"]
    assert result["peak_deceleration_mps2"] == pytest.approx(0.0, abs=1e-9)  # rolling on
    assert survived(result)
    assert not survived(_encoder_result(campaign_tool.ENCODER_FLAG_LIMIT_S + 0.05))


@pytest.mark.parametrize(("arguments", "why"), [
    ({"detect_after_s": 0.6, "deceleration": 1.2}, "detected too late"),
    ({"detect_after_s": 0.02, "deceleration": 0.5}, "braked too gently"),
    ({"detect_after_s": 0.02, "deceleration": 1.2, "recover": False}, "never moved again"),
    ({"detect_after_s": 0.02, "deceleration": 1.2, "resume_in_fault": True},
     "moved on bad data"),
])
def test_a_late_slow_unrecovered_or_resumed_stop_is_not_survived(arguments, why):
    assert not survived(_judge(_braking_run(2.0, **arguments))), why


def test_the_figures_table_and_the_readme_block():
    result = _judge(_braking_run(2.0, detect_after_s=0.02, deceleration=1.2))
    table = render_markdown(
        aggregate([{"run": "wheelchair", "faults": [result, result], "recorders": [
            {"signal": "SIGKILL", "published_before_kill": 100, "lost": 3,
             "lost_acknowledged": 0, "intact_before_repair": False}]}]),
        {"repeat": 2, "machine": "2 cores", "date": "today", "faulted_samples": 10,
         "rejected_samples": 10})
    assert "2 of 2 injected faults survived" in table
    assert "| wheelchair | nan odom | 2/2 | 0.80 |" in table
    assert "| 1.20 / 1.32 |" in table   # peak deceleration, max / 1.1 a_max
    assert "| SIGKILL | 1 | 100 | 3 | 0 | 0/1 |" in table
    readme = f"# x\n{BEGIN}\nold\n{END}\nrest\n"
    assert update_readme(readme, table) == f"# x\n{BEGIN}\n{table}{END}\nrest\n"
    with pytest.raises(ValueError, match="BEGIN GENERATED: faults"):
        update_readme("# no markers\n", table)
