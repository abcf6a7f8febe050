"""`make soak-start` (not part of `make bench`): lockstep start-ups of the whole graph in a row,
counting the ones whose step 0 was never answered.

Each start runs a 20-step start-only scenario (test/fixtures/scenarios/, wheelchair and Scooter
in turn) as `epc-ros sim` starts it, every node its own process, but through
``run_scenario_once``: the sim tool's one start retry is bypassed, so a stall is counted, never
hidden. A start is clean when the plant finished all 20 steps; anything else (a lockstep stall
at any step, a node that did not come up) is a stall. Bar: 0 stalls (issue 21: 0 in 200).
Writes bench/results/soak_start.json through the harness.

Run: ``tools/with_env.sh .venv/bin/python bench/soak_start.py --starts 4`` to try it short.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))

from _harness import Report, summarize  # noqa: E402

DEFAULT_STARTS = 200
STEPS = 20
SCENARIOS = (ROOT / "test" / "fixtures" / "scenarios" / "wheelchair_start_only.yaml",
             ROOT / "test" / "fixtures" / "scenarios" / "scooter_start_only.yaml")


def one_start(scenario: Path, run_dir: Path) -> tuple[bool, str, float | None]:
    """(clean, what happened, wall seconds of step 0) for one start of the graph."""
    from epc_ros.tools.sim import read_outcome, run_scenario_once

    try:
        summary = run_scenario_once(scenario, run_dir, plot=False, analyse=False)
    except RuntimeError as err:
        return False, f"did not start: {err}", None
    outcome = read_outcome(run_dir)
    if outcome is None:
        return False, f"no plant outcome (plant exit {summary.get('plant_exit_code')})", None
    if outcome.outcome.value != "finished" or outcome.steps != STEPS:
        return False, (f"{outcome.outcome.value} after {outcome.steps} steps: "
                       f"{outcome.reason}"), None
    return True, "finished", summary.get("wall_time_first_step_s")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--starts", type=int, default=DEFAULT_STARTS,
                        help=f"lockstep starts in a row (default {DEFAULT_STARTS})")
    options = parser.parse_args(argv)
    if options.starts < 1:
        parser.error(f"--starts must be >= 1, got {options.starts}")

    from epc_ros.tools.ros_domain import claim_domain_id

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    report = Report("soak_start", f"Lockstep start-up: stalls in {options.starts} starts "
                    "in a row (no retry)")
    stalls: list[str] = []
    first_steps: list[float] = []
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="epc_bench_soak_start_") as temporary:
        for index in range(options.starts):
            scenario = SCENARIOS[index % len(SCENARIOS)]
            clean, what, first_step_s = one_start(scenario, Path(temporary) / f"start-{index}")
            if clean:
                if first_step_s is not None:
                    first_steps.append(float(first_step_s))
            else:
                stalls.append(f"start {index} ({scenario.stem}): {what}")
                print(f"soak-start: {stalls[-1]}", file=sys.stderr)
    wall_s = time.monotonic() - started
    report.add("stalled starts", "", float(len(stalls)),
               reference=f"{options.starts} starts, {wall_s:.0f} s", bar="0",
               passed=not stalls, note="; ".join(stalls[:5]))
    if first_steps:
        report.add("step 0 wall time", "s", summarize(first_steps),
                   note="the first round through the chain, clean starts")
    report.write()
    return 0 if not stalls else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
