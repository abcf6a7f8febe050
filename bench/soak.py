"""Benchmark 8 (`make soak`, not part of `make bench`): each node's resident memory over a
long realtime run of the whole graph.

Runs the default scenario (wheelchair, 100 Hz) in realtime for ``--minutes`` (default 10) on a
sine path long enough to keep driving the whole time, every topic recorded, every node its own
process as `epc-ros sim` starts it. Every ``SAMPLE_PERIOD_S`` the script reads each node's
VmRSS from /proc/<pid>/status. Growth is the median RSS over the last ``WINDOW_FRACTION`` of
the run against the median over the same length right after the warm-up (the first
``WARMUP_FRACTION``: imports, discovery, first allocations, the bag's first chunks). Bar: no
node grows more than 5 % after warm-up. Writes bench/results/soak.json through the harness.

Run: ``tools/with_env.sh .venv/bin/python bench/soak.py --minutes 1`` to try it short.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))

from _harness import Report  # noqa: E402

DEFAULT_MINUTES = 10.0
SAMPLE_PERIOD_S = 2.0
WARMUP_FRACTION = 0.2
WINDOW_FRACTION = 0.1
BAR_GROWTH_PERCENT = 5.0
CRUISE_SPEED_MPS = 1.0  # above the wheelchair's top speed: the path outlasts the run


def soak_scenario(directory: Path, duration_s: float) -> Path:
    """The default scenario in realtime for ``duration_s``, its sine path long enough."""
    document = yaml.safe_load((ROOT / "config" / "scenarios" / "default.yaml").read_text())
    document.update(name="bench_soak", duration_s=duration_s, realtime=True)
    document.pop("expect", None)
    document["path"]["length_x_m"] = CRUISE_SPEED_MPS * duration_s + 10.0
    file = directory / "soak.yaml"
    file.write_text(yaml.safe_dump(document, sort_keys=False))
    return file


def resident_kib(pid: int) -> int | None:
    """VmRSS of a process (KiB), None once it has gone."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


class ResidentSampler:
    """Samples every node process's RSS on a thread until the plant exits."""

    def __init__(self) -> None:
        self.samples: dict[str, list[tuple[float, int]]] = {}
        self._thread: threading.Thread | None = None

    def start(self, graph) -> None:
        self._thread = threading.Thread(target=self._run, args=(graph,), daemon=True)
        self._thread.start()

    def _run(self, graph) -> None:
        started = time.monotonic()
        plant = graph.processes["plant"]
        while plant.poll() is None:
            now = time.monotonic() - started
            for name, process in list(graph.processes.items()):
                value = resident_kib(process.pid)
                if value is not None and process.poll() is None:
                    self.samples.setdefault(name, []).append((now, value))
            time.sleep(SAMPLE_PERIOD_S)

    def join(self) -> None:
        if self._thread is not None:
            self._thread.join(timeout=2 * SAMPLE_PERIOD_S)


def growth(series: list[tuple[float, int]], duration_s: float) -> tuple[float, float, float]:
    """(after warm-up MiB, at the end MiB, growth %) of one node's samples."""
    times = np.array([t for t, _ in series])
    values = np.array([v for _, v in series], dtype=float) / 1024.0
    window_s = WINDOW_FRACTION * duration_s
    warm_s = WARMUP_FRACTION * duration_s
    after_warmup = values[(times >= warm_s) & (times < warm_s + window_s)]
    end = values[times >= times[-1] - window_s]
    if after_warmup.size == 0 or end.size == 0:
        raise ValueError("too few samples after the warm-up")
    start_mib, end_mib = float(np.median(after_warmup)), float(np.median(end))
    return start_mib, end_mib, 100.0 * (end_mib - start_mib) / start_mib


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=DEFAULT_MINUTES,
                        help="simulated (= wall) minutes of the realtime run (default 10)")
    options = parser.parse_args(argv)
    if options.minutes <= 0:
        parser.error(f"--minutes must be > 0, got {options.minutes}")

    from epc_ros.tools.ros_domain import claim_domain_id
    from epc_ros.tools.sim import run_scenario

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    duration_s = 60.0 * options.minutes
    report = Report("soak", f"Memory: resident size of each node over {options.minutes:g} "
                    "min in realtime")
    sampler = ResidentSampler()
    with tempfile.TemporaryDirectory(prefix="epc_bench_soak_") as temporary:
        work_dir = Path(temporary)
        scenario = soak_scenario(work_dir, duration_s)
        try:
            summary = run_scenario(scenario, work_dir / "run", realtime=True, plot=False,
                                   analyse=False, on_started=sampler.start)
        except RuntimeError as err:
            report.add("soak run", "", float("nan"), passed=False, note=f"run failed: {err}")
            report.write()
            return 0
        finally:
            sampler.join()
    if summary.get("plant_exit_code") != 0:
        report.add("soak run", "", float("nan"), passed=False,
                   note=f"plant exit {summary.get('plant_exit_code')}")
    for name, series in sorted(sampler.samples.items()):
        try:
            start_mib, end_mib, percent = growth(series, duration_s)
        except ValueError as err:
            report.add(f"{name}: RSS growth after warm-up", "%", float("nan"), passed=False,
                       note=str(err))
            continue
        peak_mib = max(v for _, v in series) / 1024.0
        report.add(f"{name}: RSS growth after warm-up", "%", percent,
                   reference=f"{start_mib:.1f} MiB after warm-up, {end_mib:.1f} MiB at the end",
                   bar=f"<= {BAR_GROWTH_PERCENT:g} %", passed=percent <= BAR_GROWTH_PERCENT,
                   note=f"peak {peak_mib:.1f} MiB; {len(series)} samples every "
                   f"{SAMPLE_PERIOD_S:g} s; warm-up {WARMUP_FRACTION * duration_s:.0f} s")
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
