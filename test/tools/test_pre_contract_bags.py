"""Bags recorded before the restructuring still read and re-run to their recorded commands.

The fixtures (test/fixtures/pre_contract_bags, see its README) are the behaviour oracle of every
refactoring step: the controller of today, fed each recorded tick's inputs, must command what the
controller of then commanded, to 1e-9.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from epc_ros.bag.reader import BagReader  # noqa: E402
from epc_ros.tools import rerun as rerun_tool  # noqa: E402

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "pre_contract_bags"

# Recorded ticks per fixture (a re-run that silently drops ticks must fail, not pass on fewer).
RECORDED_TICKS = {"wheelchair_short_elastic": 801, "scooter_line_obstacle_5s": 551}


@pytest.mark.parametrize("run", sorted(RECORDED_TICKS))
def test_pre_contract_bag_reruns_to_its_recorded_commands(run, tmp_path):
    directory = FIXTURES / run
    out = tmp_path / "rerun"
    result = rerun_tool.rerun(directory / "bag", out=out, params_file=directory / "params.yaml")
    assert result.ticks == RECORDED_TICKS[run]
    assert result.damage == ()
    assert result.max_command_difference <= 1e-9
    assert result.max_state_difference <= 1e-9
    assert result.mode_mismatches == 0
    # The re-run's own bag holds a state per recorded tick, in the recorded modes.
    modes = {}
    for name, bag in (("recorded", directory / "bag"), ("rerun", out)):
        with BagReader(bag) as reader:
            modes[name] = [int(m.message.mode) for m in reader.messages(["/epc/state"])]
    assert len(modes["rerun"]) == RECORDED_TICKS[run]
    assert modes["rerun"] == modes["recorded"]
    assert len(set(modes["recorded"])) > 1  # the run changed mode: not a standing vehicle


def test_a_run_without_drive_parameters_reruns_without_lag_compensation(tmp_path):
    # Old runs had no lag compensation: their params.yaml names no drive.*, so tau = 0.
    old = FIXTURES / "wheelchair_short_elastic" / "params.yaml"
    assert "drive:" not in old.read_text()
    assert rerun_tool.controller_parameters(old, [])["drive"].time_constant_s == 0.0
    new = tmp_path / "params.yaml"
    new.write_text("controller:\n  ros__parameters:\n    drive:\n      time_constant_s: 0.12\n")
    assert rerun_tool.controller_parameters(new, [])["drive"].time_constant_s == 0.12
    assert rerun_tool.controller_parameters(None, [])["drive"].time_constant_s == 0.15
    assert rerun_tool.controller_parameters(
        old, ["drive.time_constant_s=0.2"])["drive"].time_constant_s == 0.2


def test_a_run_led_by_tau_alone_reruns_without_the_command_hold(tmp_path):
    # Runs from before the hold was accounted for name drive.* but not
    # compensate_command_hold: they led by tau alone.
    before = tmp_path / "before.yaml"
    before.write_text("controller:\n  ros__parameters:\n    drive:\n      time_constant_s: 0.15\n")
    assert not rerun_tool.controller_parameters(before, [])["drive"].compensate_command_hold
    after = tmp_path / "after.yaml"
    after.write_text("controller:\n  ros__parameters:\n    drive:\n      time_constant_s: 0.15\n"
                     "      compensate_command_hold: true\n")
    assert rerun_tool.controller_parameters(after, [])["drive"].compensate_command_hold
    assert rerun_tool.controller_parameters(None, [])["drive"].compensate_command_hold


def test_a_run_from_before_the_virtual_caster_reruns_its_free_mode_as_a_translation(tmp_path):
    # The Scooter's MANUAL mode translated before free_mode.law: a params.yaml naming none.
    old = FIXTURES / "scooter_line_obstacle_5s" / "params.yaml"
    assert "free_mode" not in old.read_text()
    assert rerun_tool.controller_parameters(old, [])["free_mode"].law.value == "translation"
    new = tmp_path / "params.yaml"
    new.write_text("controller:\n  ros__parameters:\n    free_mode:\n      law: caster\n")
    assert rerun_tool.controller_parameters(new, [])["free_mode"].law.value == "caster"
    assert rerun_tool.controller_parameters(None, [])["free_mode"].law.value == "caster"


@pytest.mark.parametrize("run", sorted(RECORDED_TICKS))
def test_pre_contract_bag_still_reports(run, tmp_path, capsys):
    """Recorded before ElasticState gained reason_code: the run summary and `epc-ros report`
    read it with the bag's own definition (fault_ticks from its modes)."""
    from epc_ros.core.sim.scenario import load_scenario
    from epc_ros.tools import report
    from epc_ros.tools.run_report import summarize_run

    directory = FIXTURES / run
    summary = summarize_run(directory / "bag", load_scenario(directory / "scenario.yaml"))
    assert summary["ticks"] == RECORDED_TICKS[run] and summary["fault_ticks"] == 0
    assert report.main([str(directory / "bag"), "--out", str(tmp_path / "report")]) == 0
