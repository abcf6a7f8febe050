"""Faults injected into the running graph (separate processes, realtime), outcomes read from bags.

One wheelchair run and one Scooter run carry every fault of epc_ros/tools/faults.py's CAMPAIGN
in sequence, each followed by the recovery the rules ask for (`make faults` repeats them for
the README figures). Bounds, not timings: stop <= detection limit + v / a_max + margin, the
detection limit being the timeout for a lost stream and one hop for a rejected sample.
"""

import re
from pathlib import Path

import pytest

from epc_ros.core.control.controller import Mode
from epc_ros.tools.faults import (
    CAMPAIGN,
    ENCODER_FLAG_LIMIT_S,
    RECOVERED_SPEED_MPS,
    STOPPED_SPEED_MPS,
    analyse_run,
    load_series,
    run_campaign_run,
)

pytestmark = [pytest.mark.timeout(400), pytest.mark.realtime]

RUNS = {run.name: run for run in CAMPAIGN}
REPO_ROOT = Path(__file__).resolve().parents[2]

# What ElasticState says for each fault (mode, fault_reason). A rejected input sample disables
# the intent: "input not enabled", or, if a stale sample of the loaded machine disarmed the
# controller just before, "waiting for a neutral input" (both: standing until neutral).
INPUT_OFF = r"input not enabled|waiting for a neutral input"
EXPECTED_STATE = {
    "nan joy": ("STOPPED", INPUT_OFF),
    "inf joy": ("STOPPED", INPUT_OFF),
    "absurd joy": ("STOPPED", INPUT_OFF),
    "future_stamp joy": ("FAULT|STOPPED", r"future|" + INPUT_OFF),
    "past_stamp joy": ("FAULT|STOPPED", r"user intent stale|" + INPUT_OFF),
    "joystick lost": ("FAULT", r"user intent stale"),
    "odometry lost": ("FAULT", r"pose stale"),
    "nan odom": ("FAULT", r"odometry not finite|pose not finite"),
    "wrong_frame odom": ("FAULT", r"odometry frame 'not_the_expected_frame' is not the path"),
    "nan ft_sensor/wrench": ("STOPPED", INPUT_OFF),
    "saturate ft_sensor/wrench": ("STOPPED", INPUT_OFF),
    "wrong_frame ft_sensor/wrench": ("STOPPED", INPUT_OFF),
}


# The Scooter's run goes to a child process in a domain of its own while the wheelchair's runs
# here: the two realtime runs (~100 s each) side by side, as on a machine under load (the
# bounds hold at a load of two busy loops: README "Safety").
CHILD_RUN = """
import sys
from pathlib import Path
from epc_ros.tools.faults import CAMPAIGN, run_campaign_run
run = next(run for run in CAMPAIGN if run.name == sys.argv[1])
run_campaign_run(run, Path(sys.argv[2]))
"""


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Both campaign runs once, at once: {run name: (analysis, run directory)}."""
    import json
    import os
    import subprocess
    import sys

    from epc_ros.tools.child_processes import popen_tied
    from epc_ros.tools.ros_domain import claim_domain_id

    here, *elsewhere = CAMPAIGN
    children = {}
    for run in elsewhere:
        run_dir = tmp_path_factory.mktemp(f"faults_{run.name}")
        environment = dict(os.environ, ROS_DOMAIN_ID=str(claim_domain_id()))
        log = (run_dir / "campaign.log").open("w")
        children[run.name] = (run, run_dir, log, popen_tied(
            [sys.executable, "-c", CHILD_RUN, run.name, str(run_dir)], env=environment,
            cwd=REPO_ROOT, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT))
    results = {}
    try:
        run_dir = tmp_path_factory.mktemp(f"faults_{here.name}")
        record = run_campaign_run(here, run_dir)
        assert record["plant_exit_code"] == 0, record
        results[here.name] = (analyse_run(here, record), run_dir)
        for name, (run, run_dir, log, child) in children.items():
            code = child.wait(timeout=600)
            log.close()
            assert code == 0, (f"the {name} campaign run exited {code}: "
                               f"{(run_dir / 'campaign.log').read_text()[-3000:]}")
            record = json.loads((run_dir / "actions.json").read_text())
            assert record["plant_exit_code"] == 0, record
            results[name] = (analyse_run(run, record), run_dir)
    finally:
        for _, _, log, child in children.values():
            if child.poll() is None:
                child.kill()
                child.wait()
            log.close()
    return results


def _results(campaign, run_name):
    return {result["fault"]: result for result in campaign[run_name][0]["faults"]}


@pytest.mark.parametrize("run_name", ["wheelchair", "scooter"])
def test_every_bad_or_missing_sample_is_detected_and_the_vehicle_stops_within_its_bound(
        campaign, run_name):
    """Safety, for every fault: detected, never moving on bad data once detected, stopped
    within the bound (detection limit + v/a_max + margin). Liveness (the vehicle was moving
    when the fault came, and moved again after the recovery) is asserted for at least one
    fault per run, so the safety checks are never vacuous: on two cores shared with other
    work a stale sample now and then stops the vehicle by itself (safely, and that is the
    rule), and it may still be getting going when the next fault comes (`make faults`
    counts such misses as not survived)."""
    results = _results(campaign, run_name)
    sample_faults = [name for name in EXPECTED_STATE if name in results]
    assert len(sample_faults) == {"wheelchair": 9, "scooter": 4}[run_name]
    liveness_misses = []
    unseen: set[str] = set()  # faults whose own reason the controller never reported
    for name in sample_faults:
        result = results[name]
        # Detected (its delay is a figure; the stated time is the stop bound below, which
        # includes the detection limit).
        assert result["detected_after_s"] is not None, result
        _, reason = EXPECTED_STATE[name]
        if result["speed_at_onset_mps"] > RECOVERED_SPEED_MPS[run_name]:    # a moving vehicle
            # Its reason is logged while it lasts (a stale sample of the loaded machine may
            # have come first: also a safe stop, with its own reason).
            assert re.fullmatch(r"FAULT|STOPPED", result["mode"]), result
            # The fault's own reason, unless the stream stalled for the whole fault (a busy
            # machine): then the safe stop had another reason (stale input), a liveness miss.
            if not any(re.search(reason, text) for text in result["reasons_during"]):
                liveness_misses.append((name, f"reasons {set(result['reasons_during'])}"))
                unseen.add(name)
        else:
            liveness_misses.append((name, "not moving at the onset"))
        assert result["moving_ticks_while_faulted"] == 0, result
        assert result["peak_deceleration_mps2"] is not None, result
        if run_name == "wheelchair":
            # Stopped within the bound, and no harder than 1.1 x a_max (the 50 ms peak on
            # ground truth). The Scooter's splay stop: test_the_scooters_splay_stop_... below.
            # The bounds count from the detection limit; a bad sample the machine delivered
            # later than that moves them by its lateness (the stop is timed from the data).
            late_s = max(0.0, result["detected_after_s"] - result["detection_limit_s"])
            assert result["stopped_after_s"] <= result["stop_bound_s"] + late_s, result
            assert (result["vehicle_stopped_after_s"]
                    <= result["vehicle_stop_bound_s"] + late_s), result
            assert result["peak_deceleration_mps2"] <= result["deceleration_bar_mps2"], result
        # Recovery: data good again and the input neutral once, the vehicle moves again.
        if not result["recovered"]:
            liveness_misses.append((name, f"recovered only to {result['recovered_speed_mps']}"))
    exercised = [name for name in sample_faults
                 if results[name]["speed_at_onset_mps"] > RECOVERED_SPEED_MPS[run_name]
                 and results[name]["recovered"] and name not in unseen]
    assert exercised, liveness_misses


def test_the_scooters_splay_stop_after_a_refused_handle_sample_keeps_its_bounds(campaign):
    """The Scooter's part of the stop bounds above: stopped within the bound (its profile
    plus the graded splay's lag), and no harder than 1.1 x a_max, against the person's
    continuing push (the per-tick on/off splay it replaced peaked at 2.5-4 m/s^2 here)."""
    results = _results(campaign, "scooter")
    for name in ("nan ft_sensor/wrench", "saturate ft_sensor/wrench",
                 "wrong_frame ft_sensor/wrench"):
        result = results[name]
        if result["speed_at_onset_mps"] <= RECOVERED_SPEED_MPS["scooter"]:
            continue
        late_s = max(0.0, result["detected_after_s"] - result["detection_limit_s"])
        assert result["stopped_after_s"] <= result["stop_bound_s"] + late_s, result
        assert (result["vehicle_stopped_after_s"]
                <= result["vehicle_stop_bound_s"] + late_s), result
        assert result["peak_deceleration_mps2"] <= result["deceleration_bar_mps2"], result


def test_rejected_samples_are_counted_in_the_input_diagnostics(campaign):
    counts = campaign["wheelchair"][0]["input_counts"]
    for kind in ("non_finite", "implausible", "future", "stale"):
        assert int(counts[f"rejected_{kind}"]) > 0, counts
    scooter = campaign["scooter"][0]["input_counts"]
    assert int(scooter["rejected_non_finite"]) > 0 and int(scooter["rejected_wrong_frame"]) > 0
    assert int(scooter["saturated"]) > 0, scooter


def test_a_fault_is_reported_on_diagnostics_while_it_lasts(campaign):
    analysis, run_dir = campaign["wheelchair"]
    series = load_series(run_dir / "bag")
    for result in analysis["faults"]:
        if result.get("topic") != "odom":
            continue
        start, end = result["at_s"], result["at_s"] + result["duration_s"] + 1.0
        levels = [level for stamp, name, level, _, _ in series.diagnostics
                  if name == "epc_ros/controller" and start <= stamp <= end]
        assert levels and max(levels) >= 1, (result["fault"], levels)   # WARN or ERROR


def test_a_killed_controller_or_driver_the_base_stops_by_itself_and_the_restart_rejoins(
        campaign):
    results = _results(campaign, "wheelchair")
    for node in ("controller", "driver"):
        result = results[f"kill {node}"]
        assert result["speed_at_onset_mps"] > RECOVERED_SPEED_MPS["wheelchair"], result
        assert result["vehicle_stopped_after_s"] <= result["stop_bound_s"], result
        # The driver's (or the base's) own brake: no harder than 1.1 x a_max.
        assert result["peak_deceleration_mps2"] <= result["deceleration_bar_mps2"], result
        assert result["rejoined_after_s"] is not None, result
        assert result["state_ticks_after_restart"] > 0, result
        assert result["recovered"], result


def test_no_motion_at_start_up_without_a_path_or_with_a_deflected_joystick(campaign):
    result = _results(campaign, "wheelchair")["start-up: no path, joystick deflected"]
    assert result["max_speed_before_operator_mps"] < STOPPED_SPEED_MPS, result
    assert "no guiding path" in result["reasons_before_path"], result
    # The joystick was held forward until deflected_until_s, with path and odometry present
    # from path_at_s: nothing moved until it had been neutral.
    assert result["first_motion_tick_s"] > result["deflected_until_s"], result
    series = load_series(campaign["wheelchair"][1] / "bag")
    held = series.state[(series.state[:, 0] > result["path_at_s"] + 0.5)
                        & (series.state[:, 0] < result["deflected_until_s"])]
    assert len(held) and set(held[:, 2]) <= {int(Mode.STOPPED), int(Mode.FAULT)}


def test_a_stuck_or_slipping_glide_wheel_encoder_is_flagged_and_named(campaign):
    """Every encoder fault on a rolling Scooter is flagged (within 0.72 s) and the wheel
    named. A standing Scooter (a stale sample on the loaded machine may have stopped it)
    shows no fault to find: that may happen to one of the two."""
    results = _results(campaign, "scooter")
    tested = 0
    for name in ("encoder_stuck joint_states glide_wheel_0",
                 "encoder_slip joint_states glide_wheel_2"):
        result = results[name]
        if result["speed_at_onset_mps"] <= RECOVERED_SPEED_MPS["scooter"]:
            continue
        tested += 1
        assert result["detected_after_s"] <= ENCODER_FLAG_LIMIT_S, result
        assert result["named_the_wheel"], result
    assert tested >= 1, results


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM", "SIGKILL"])
def test_a_recorder_stopped_mid_run_loses_nothing_it_had_acknowledged(campaign, signal_name):
    losses = {loss["signal"]: loss for loss in campaign["wheelchair"][0]["recorders"]}
    loss = losses[signal_name]
    assert loss["published_before_kill"] > 500, loss
    assert loss["lost_acknowledged"] == 0, loss
    if signal_name == "SIGKILL":
        # Only what was not yet fsynced: under one flush period (1 s) before the kill.
        assert loss["lost_window_s"] <= 1.0 + 0.15, loss
        assert loss["repaired_messages"] >= loss["recorded_before_kill"], loss
    else:
        # Closed on the signal: indexed, metadata.yaml written, nothing missing but the
        # messages in flight (a tick or two).
        assert loss["intact_before_repair"] and loss["metadata_before_repair"], loss
        assert loss["lost_window_s"] <= 0.15, loss


def test_a_full_disk_stops_that_recorder_with_an_error_while_the_graph_runs_on(campaign):
    full_disk = campaign["wheelchair"][0]["full_disk"]
    assert full_disk["recording_stopped_at_s"] is not None, full_disk
    assert "recording stopped" in full_disk["message"], full_disk
    # The controller kept ticking and the wheelchair kept being driven (and stopped, see the
    # faults after it) while that recorder could not write.
    assert full_disk["state_ticks_after"] > 100, full_disk    # 2 s at 50 Hz
    assert full_disk["max_speed_after_mps"] > RECOVERED_SPEED_MPS["wheelchair"], full_disk
