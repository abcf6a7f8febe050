"""The lockstep graph starts without a stall: ten starts in a row, each answered at step 0 the
first time (no retry), each finishing its 20 steps.

A step's messages are published once and the chain waits for them, so a message published
before DDS had matched its writer with a reader used to stall the run at step 0 (about once in
a few dozen starts on a loaded machine; `epc-ros sim` then started the graph again). The chain
topics now use transient-local durability in lockstep (ros_io/qos.py LOCKSTEP_CHAIN): a match
completed late still delivers the message. `make soak-start` counts stalls over 200 starts.
"""

from pathlib import Path

import pytest

from epc_ros.tools.sim import read_outcome, run_scenario

pytestmark = pytest.mark.timeout(900)

SCENARIOS = Path(__file__).resolve().parents[1] / "fixtures" / "scenarios"
STARTS = [SCENARIOS / "wheelchair_start_only.yaml", SCENARIOS / "scooter_start_only.yaml"] * 5


def test_ten_lockstep_starts_in_a_row_never_stall(tmp_path):
    stalls = []
    for index, scenario in enumerate(STARTS):
        run_dir = tmp_path / f"start-{index}"
        summary = run_scenario(scenario, run_dir, plot=False, analyse=False)
        outcome = read_outcome(run_dir)
        if summary["start_retries"] or outcome is None or outcome.outcome.value != "finished":
            stalls.append((scenario.stem, summary))
        else:
            assert outcome.steps == 20
    assert stalls == []



def test_a_composed_run_over_before_the_probe_saw_its_nodes_is_judged_by_the_plant(
        tmp_path, monkeypatch):
    """A composed graph is one process that ends with the plant: a short run can be over
    before the start-up probe discovered its nodes (the lockstep bench's 1 s runs, every
    time). Such a run is judged by the plant's outcome, not reported as nodes missing."""
    from epc_ros.tools import sim

    graphs = []
    start_composed = sim.GraphProcesses.start_composed

    def start_and_keep(graph, names, **options):
        graphs.append(graph)
        start_composed(graph, names, **options)

    def probe_seeing_nothing_until_the_process_ended(names, timeout_s, namespace="/"):
        graphs[0].wait_for(sim.COMPOSED, timeout_s)
        return list(names)

    monkeypatch.setattr(sim.GraphProcesses, "start_composed", start_and_keep)
    monkeypatch.setattr(sim, "wait_for_graph", probe_seeing_nothing_until_the_process_ended)
    run_dir = tmp_path / "composed"
    summary = run_scenario(STARTS[0], run_dir, plot=False, analyse=False, composed=True)
    outcome = read_outcome(run_dir)
    assert summary["start_retries"] == 0 and summary["plant_exit_code"] == 0
    assert outcome is not None and outcome.outcome.value == "finished" and outcome.steps == 20
