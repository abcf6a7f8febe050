"""`make bench`: run every bench script in turn, then one Markdown table and a JSON copy.

Writes ``bench/results/latest.md`` and ``bench/results/latest.json`` (the per-script JSON files
stay beside them); ``--readme`` also puts the table into README's Performance section between
its markers. Scripts run one at a time, so none disturbs another's timings.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH_DIR))

from _harness import RESULTS_DIR, markdown_table  # noqa: E402

from epc_ros.tools.child_processes import popen_tied  # noqa: E402

BENCHMARKS = (
    "core_step",       # 1. projection + law + elastic factor, both vehicles
    "batch_sim",       # 2. vectorized simulation over N vehicles
    "offline_speed",   # 3. scalar simulator and `epc-ros rerun` vs real time
    "graph_latency",   # 4. input -> command through the DDS graph, against the one-hop floor
    "control_rate",    # 5. achieved controller period at 100 Hz, 500 Hz, 1 kHz
    "lockstep",        # 6. lockstep graph: wall time per step against hops x floor
    "recorder",        # 7. lossless recording: whole graph, and a rate ramp
    "lag_compensation",  # 8. wheelchair on its lagging drive: fitted loop, with and without
    "fleet",           # 9. four wheelchairs in one ROS domain against one alone
)
"""Run order; `make soak` (memory, 10 minutes) is separate: bench/soak.py."""

BUDGET_S = 600.0
"""The whole run's budget (s): ten windows per rate of the control-rate bench and 4 s lockstep
runs took it past the earlier 5 minutes."""
MIN_TIMEOUT_S = 180.0
"""A benchmark's own limit, however little of the budget is left (a starved 30 s limit once cut
the fleet bench off, reported as a failed script)."""
README_BEGIN = "<!-- BEGIN GENERATED: bench (make bench) -->"
README_END = "<!-- END GENERATED: bench -->"


def run_benchmark(name: str, timeout_s: float) -> dict:
    script = BENCH_DIR / f"{name}.py"
    started = time.monotonic()
    # Tied to this process: `make bench` interrupted or killed leaves no benchmark running
    # (and each benchmark's own children are tied to it).
    process = popen_tied([sys.executable, str(script)], stdin=subprocess.DEVNULL)
    try:
        code: int | str = process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        code = "timeout"
        process.kill()
        process.wait()
    elapsed = time.monotonic() - started
    result = RESULTS_DIR / f"{name}.json"
    if code == 0 and result.is_file() and result.stat().st_mtime >= time.time() - elapsed - 1:
        return json.loads(result.read_text())
    return {"benchmark": name, "title": name, "wall_time_s": elapsed,
            "figures": [{"name": "script failed", "unit": "", "median": None, "p99": None,
                         "max": None, "reference": "", "bar": "", "passed": False,
                         "note": f"exit {code}"}]}


def update_readme(readme: Path, table: str) -> None:
    text = readme.read_text()
    if README_BEGIN not in text or README_END not in text:
        raise SystemExit(f"{readme}: markers {README_BEGIN!r} / {README_END!r} not found")
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    readme.write_text(f"{head}{README_BEGIN}\n{table}{README_END}{tail}")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("only", nargs="*", help="benchmarks to run (default: all)")
    parser.add_argument("--readme", action="store_true", help="update README's table")
    parser.add_argument("--collect", action="store_true", help="run nothing: merge the "
                        "results/<name>.json already there (e.g. after rerunning one script)")
    options = parser.parse_args(argv)
    unknown = sorted(set(options.only) - set(BENCHMARKS))
    if unknown:
        parser.error(f"unknown benchmarks {unknown}; known: {', '.join(BENCHMARKS)}")
    names = [n for n in BENCHMARKS if not options.only or n in options.only]
    started = time.monotonic()
    records = []
    for name in names:
        remaining = BUDGET_S - (time.monotonic() - started)
        if options.collect:
            records.append(json.loads((RESULTS_DIR / f"{name}.json").read_text()))
            continue
        print(f"== {name} ==", flush=True)
        records.append(run_benchmark(name, timeout_s=max(MIN_TIMEOUT_S, remaining)))
    total_s = (sum(r.get("wall_time_s", 0.0) for r in records) if options.collect
               else time.monotonic() - started)
    table = markdown_table(records)
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    (RESULTS_DIR / "latest.md").write_text(table)
    (RESULTS_DIR / "latest.json").write_text(json.dumps(
        {"total_wall_time_s": total_s, "records": records}, indent=2) + "\n")
    print(f"\n{table}\nall benchmarks: {total_s:.0f} s (budget {BUDGET_S:.0f} s); "
          f"table: {RESULTS_DIR / 'latest.md'}")
    if options.readme:
        update_readme(BENCH_DIR.parent / "README.md", table)
    failed = [f for r in records for f in r["figures"] if f["name"] == "script failed"]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
