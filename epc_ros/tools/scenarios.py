"""`epc-ros scenarios`: run every bundled scenario and write the stop table (`make scenarios`).

Each scenario under ``config/scenarios/`` (its subdirectories too) runs once as the graph of
node processes `epc-ros sim` starts, in lockstep (also the fault-campaign scenarios, which
ask for real time: here they run deterministically, without faults). Per scenario the table
gives `epc-ros sim`'s verdict and the stop check every scenario test makes: the peak of the
50 ms moving average of the tracked point's true deceleration (the plant's ground truth)
against DECELERATION_TOLERANCE x the scenario's ``max_deceleration_mps2``. Results go to
``scenarios/results.json`` and ``scenarios/results.md`` (committed: a test checks that the
Markdown is what :func:`render_markdown` makes of the JSON and that no row is over its bar);
the runs themselves to ``scenarios/runs/`` (not committed).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import time
from pathlib import Path

from epc_ros.core.analysis.run_metrics import (
    DECELERATION_TOLERANCE,
    DecelerationCheck,
    deceleration_limit_mps2,
)

__all__ = ["bundled_scenarios", "scenario_row", "render_markdown", "row_passes", "main"]


def scenarios_directory() -> Path:
    from epc_ros.tools.sim import share_directory
    return share_directory() / "config" / "scenarios"


def bundled_scenarios(directory: Path | None = None) -> dict[str, Path]:
    """{name: file} of every bundled scenario; the name is the path below the scenarios
    directory without ``.yaml`` (``scooter_hidden_paths/left_45_trial1``), in sorted order."""
    directory = directory or scenarios_directory()
    return {path.relative_to(directory).with_suffix("").as_posix(): path
            for path in sorted(directory.rglob("*.yaml"))}


def scenario_row(name: str, scenario, summary: dict) -> dict:
    """One table row from a run's summary (see `epc-ros sim`); peak and bar in m/s^2."""
    a_max = deceleration_limit_mps2(scenario.parameters_for("controller"))
    peak = summary.get("peak_deceleration_mps2")
    check = DecelerationCheck(float(peak), a_max) if peak is not None else None
    return {
        "scenario": name,
        "vehicle": getattr(scenario.vehicle, "value", scenario.vehicle),
        "mode": summary.get("mode"),
        "verdict": summary.get("verdict", "fail: no summary"),
        "sim_time_s": summary.get("sim_time_s"),
        "max_deceleration_mps2": a_max,
        "peak_deceleration_mps2": None if check is None else check.peak_mps2,
        "deceleration_bar_mps2": DECELERATION_TOLERANCE * a_max,
        "peak_over_max_deceleration": None if check is None else check.peak_over_limit,
        "within_bar": bool(check is not None and check.is_within_bar),
    }


def row_passes(row: dict) -> bool:
    """The run passed `epc-ros sim`'s verdict and braked within its bar."""
    return row["verdict"] == "pass" and bool(row["within_bar"])


def _fmt(value, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def render_markdown(rows: list[dict], meta: dict) -> str:
    """The committed table (scenarios/results.md) of ``rows`` (from :func:`scenario_row`)."""
    passed = sum(row_passes(row) for row in rows)
    worst = max((row["peak_over_max_deceleration"] for row in rows
                 if row["peak_over_max_deceleration"] is not None), default=None)
    lines = [
        f"{passed} of {len(rows)} bundled scenarios passed (`make scenarios`, lockstep graph "
        f"of node processes, {meta['date']}). Passed: `epc-ros sim`'s verdict (the plant "
        "finished, no controller tick in FAULT) and no stop braking harder than "
        f"{DECELERATION_TOLERANCE:g} x max_deceleration_mps2: the peak of the 50 ms moving "
        "average of the tracked point's deceleration on ground truth. Worst peak: "
        f"{_fmt(worst)} x a_max.",
        "",
        "| scenario | vehicle | verdict | peak decel. (m/s²) | bar (m/s²) | peak / a_max |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        verdict = row["verdict"] if row["within_bar"] else f"{row['verdict']}; OVER THE BAR"
        lines.append(
            f"| {row['scenario']} | {row['vehicle']} | {verdict.replace('|', '/')} | "
            f"{_fmt(row['peak_deceleration_mps2'])} | {_fmt(row['deceleration_bar_mps2'])} | "
            f"{_fmt(row['peak_over_max_deceleration'])} |")
    return "\n".join(lines) + "\n"


def _interrupt(_signal_number: int, _frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str], prog: str = "epc-ros scenarios") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("scenarios"),
                        help="results directory: results.json, results.md, runs/ (default: "
                        "./scenarios)")
    parser.add_argument("--only", action="append", metavar="NAME",
                        help="run only this scenario (repeatable); the other rows are kept "
                        "from the existing results.json")
    options = parser.parse_args(argv)
    # Started in the background, SIGINT may be ignored: both signals unwind, so every node
    # process is stopped and reaped (run_scenario's finally).
    for signal_number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signal_number, _interrupt)
    from epc_ros.core.sim.scenario import load_scenario
    from epc_ros.tools.sim import run_scenario

    scenarios = bundled_scenarios()
    unknown = sorted(set(options.only or ()) - set(scenarios))
    if unknown:
        print(f"{prog}: no scenario {', '.join(unknown)}; bundled: {', '.join(scenarios)}",
              file=sys.stderr)
        return 2
    results_json = options.out / "results.json"
    rows = {}
    if options.only and results_json.is_file():
        rows = {row["scenario"]: row for row in json.loads(results_json.read_text())["rows"]}
    for name, scenario_file in scenarios.items():
        if options.only and name not in options.only:
            continue
        run_dir = (options.out / "runs" / name).resolve()
        shutil.rmtree(run_dir, ignore_errors=True)   # a fresh bag each time
        print(f"{prog}: {name} -> {run_dir}", flush=True)
        scenario = load_scenario(scenario_file)
        try:
            summary = run_scenario(scenario_file, run_dir, plot=False, force_lockstep=True)
        except (RuntimeError, ValueError, OSError) as err:
            summary = {"verdict": f"fail: {err}"}
        rows[name] = scenario_row(name, scenario, summary)
        print(f"{prog}: {name}: {rows[name]['verdict']}, peak "
              f"{_fmt(rows[name]['peak_deceleration_mps2'])} m/s^2 (bar "
              f"{_fmt(rows[name]['deceleration_bar_mps2'])})", flush=True)
    ordered = [rows[name] for name in scenarios if name in rows]
    meta = {"date": time.strftime("%Y-%m-%d"), "machine": f"{os.cpu_count()} cores"}
    table = render_markdown(ordered, meta)
    options.out.mkdir(parents=True, exist_ok=True)
    results_json.write_text(json.dumps({"meta": meta, "rows": ordered}, indent=2) + "\n")
    (options.out / "results.md").write_text(table)
    print(table)
    return 0 if all(row_passes(row) for row in ordered) else 1
