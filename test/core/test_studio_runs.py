"""The studio's runs, its plot stream and their browser messages (pure): play_run and
compare_runs checked through parse_message, a run's life (Start .. end, one at a time), when a
played input is due, and the plot rows' bounded buffer."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from epc_ros.core.input.browser_input import Refusal, RefusalKind, parse_message
from epc_ros.core.input.plot_stream import (
    STATE_PLOT_FIELDS,
    TRUTH_PLOT_FIELDS,
    PlotBuffer,
    state_row,
    truth_row,
)
from epc_ros.core.input.setup_messages import (
    MAX_COMPARED_RUNS,
    CompareRunsRequest,
    PlayRunRequest,
)
from epc_ros.core.sim.studio_runs import RunSetup, RunStatus, StudioRuns, play_due_times

LIMITS = {"max_force_n": 80.0, "max_torque_nm": 20.0}
SETUP = RunSetup("kind: line\n", (1.0, -0.5, 0.25), ((4.0, 1.0, 0.3),))


def parse(document) -> object:
    return parse_message(json.dumps(document), **LIMITS)


def test_play_and_compare_messages_become_their_requests():
    assert parse({"type": "play_run", "run": 2, "seq": 4}) == PlayRunRequest(2)
    assert parse({"type": "compare_runs", "runs": [3, 1]}) == CompareRunsRequest(
        (3, 1), "lateral_m")
    assert parse({"type": "compare_runs", "runs": [1, 2, 3], "variable": "speed_mps"}) == \
        CompareRunsRequest((1, 2, 3), "speed_mps")
    # (Every variable offered is a series key the comparison has: test/bag/test_run_series.py,
    # since test/core also runs without the bag layer's dependencies.)


@pytest.mark.parametrize(("document", "words"), [
    ({"type": "play_run"}, "missing keys ['run']"),
    ({"type": "play_run", "run": 0}, "run number"),
    ({"type": "play_run", "run": True}, "run number"),
    ({"type": "play_run", "run": 1.0}, "run number"),
    ({"type": "play_run", "run": "1"}, "run number"),
    ({"type": "play_run", "run": 1, "speed": 2}, "unknown keys ['speed']"),
    ({"type": "compare_runs", "runs": [1]}, "2 to 8"),
    ({"type": "compare_runs", "runs": list(range(1, MAX_COMPARED_RUNS + 2))}, "2 to 8"),
    ({"type": "compare_runs", "runs": "1,2"}, "2 to 8"),
    ({"type": "compare_runs", "runs": [1, 1]}, "names a run twice"),
    ({"type": "compare_runs", "runs": [1, -2]}, "run number"),
    ({"type": "compare_runs", "runs": [1, 2], "variable": "__class__"}, "'variable' must be"),
    ({"type": "compare_runs", "runs": [1, 2], "variable": 3}, "'variable' must be"),
])
def test_malformed_run_messages_are_refused_naming_the_problem(document, words):
    refusal = parse(document)
    assert isinstance(refusal, Refusal) and refusal.kind is RefusalKind.MALFORMED
    assert words in refusal.reason


def test_a_run_goes_from_start_to_its_end_one_at_a_time():
    runs = StudioRuns()
    first = runs.begin(10, SETUP)
    assert first is not None and first.number == 1 and runs.recording is first
    assert runs.begin(11, SETUP) is None  # Start pressed twice: the same run
    assert runs.end(30) is first and first.stop_ns == 30 and first.status is RunStatus.READY
    assert runs.recording is None and runs.end(40) is None  # nothing records
    assert runs.ready(1) is first
    played = runs.begin(50, SETUP, played_from=1)
    assert played is not None and played.number == 2
    with pytest.raises(ValueError, match="run 2 is recording"):
        runs.ready(2)
    with pytest.raises(ValueError, match="no run 3"):
        runs.ready(3)
    assert runs.summaries()[0] == {"run": 1, "start_s": 1e-08, "duration_s": 2e-08,
                                   "played_from": None, "status": "ready", "reason": "",
                                   "downloadable": False}
    assert runs.summaries()[1]["played_from"] == 1
    assert runs.summaries()[1]["duration_s"] is None


def test_a_run_that_took_no_time_failed():
    runs = StudioRuns()
    run = runs.begin(10, SETUP)
    assert runs.end(10) is None
    assert run is not None and run.status is RunStatus.FAILED and runs.recording is None
    with pytest.raises(ValueError, match="failed: no time passed"):
        runs.ready(1)


def test_played_inputs_are_due_at_their_recorded_offsets_from_start():
    assert play_due_times([105, 105, 140], 100, 2_000) == [2_005, 2_005, 2_040]
    assert play_due_times([], 100, 2_000) == []
    with pytest.raises(ValueError, match="out of order"):
        play_due_times([120, 110], 100, 2_000)


def test_plot_rows_carry_the_stamp_and_every_field_and_null_for_non_finite():
    fields = {field: float(index) for index, (_, field) in enumerate(STATE_PLOT_FIELDS)}
    fields["y"] = float("nan")
    row = state_row(123_000_000_007, SimpleNamespace(**fields))
    assert row[0] == 123_000_000_007 and len(row) == 1 + len(STATE_PLOT_FIELDS)
    names = [name for name, _ in STATE_PLOT_FIELDS]
    assert row[1 + names.index("y_m")] is None
    assert row[1 + names.index("s_m")] == fields["s"]
    assert truth_row(5, 1.0, 2.0, 0.5, 0.1, 0.0, float("inf")) == [5, 1.0, 2.0, 0.5, 0.1,
                                                                 0.0, None]
    assert len(TRUTH_PLOT_FIELDS) == 6
    json.dumps(row)  # JSON as it is: no NaN


def test_the_plot_buffer_is_bounded_and_counts_what_it_dropped():
    buffer = PlotBuffer(limit=3)
    for index in range(5):
        buffer.add([index])
    assert buffer.take() == [[2], [3], [4]] and buffer.dropped == 2
    assert buffer.take() == []
    with pytest.raises(ValueError):
        PlotBuffer(limit=0)
