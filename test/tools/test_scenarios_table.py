"""`make scenarios`' committed table (scenarios/results.{json,md}), checked as committed: no
scenario is re-run here (that is the make target's job)."""

import json
from pathlib import Path

import pytest

from epc_ros.core.analysis.run_metrics import DECELERATION_TOLERANCE, deceleration_limit_mps2
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.tools.scenarios import bundled_scenarios, render_markdown, row_passes, scenario_row

RESULTS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def committed():
    return json.loads((RESULTS / "results.json").read_text())


def test_the_committed_markdown_is_what_the_current_code_renders(committed):
    assert (RESULTS / "results.md").read_text() == render_markdown(committed["rows"],
                                                                   committed["meta"])


def test_every_bundled_scenario_has_one_row(committed):
    assert [row["scenario"] for row in committed["rows"]] == list(bundled_scenarios())


def test_no_scenario_braked_harder_than_1_1_a_max_and_each_passed(committed):
    scenarios = bundled_scenarios()
    for row in committed["rows"]:
        # The bar is the scenario's a_max as it is now (a changed limit needs a new table).
        a_max = deceleration_limit_mps2(
            load_scenario(scenarios[row["scenario"]]).parameters_for("controller"))
        assert row["deceleration_bar_mps2"] == pytest.approx(DECELERATION_TOLERANCE * a_max)
        assert row["peak_deceleration_mps2"] is not None, row
        assert row["peak_deceleration_mps2"] <= row["deceleration_bar_mps2"], row
        assert row["mode"] == "lockstep", row
        assert row_passes(row), row


def test_a_row_over_its_bar_fails_and_says_so():
    scenario = load_scenario(bundled_scenarios()["wheelchair_line_guided"])
    a_max = deceleration_limit_mps2(scenario.parameters_for("controller"))
    within = scenario_row("wheelchair_line_guided", scenario,
                          {"verdict": "pass", "mode": "lockstep",
                           "peak_deceleration_mps2": a_max})
    over = scenario_row("wheelchair_line_guided", scenario,
                        {"verdict": "pass", "mode": "lockstep",
                         "peak_deceleration_mps2": 1.2 * a_max})
    missing = scenario_row("wheelchair_line_guided", scenario, {"verdict": "fail: boom"})
    assert row_passes(within) and within["peak_over_max_deceleration"] == pytest.approx(1.0)
    assert not row_passes(over) and not row_passes(missing)
    table = render_markdown([within, over, missing], {"date": "today"})
    assert table.startswith("1 of 3 bundled scenarios passed")
    assert "| wheelchair_line_guided | wheelchair | pass; OVER THE BAR |" in table
    assert "| fail: boom; OVER THE BAR | – |" in table
