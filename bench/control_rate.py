"""Issue #6, benchmark 5: the controller's achieved period in realtime mode at 100 Hz, 500 Hz
and 1 kHz, next to a plain Python loop sleeping to absolute deadlines at the same rate.

What runs: three installed ``controller`` executables (namespaces ``/rate_100``,
``/rate_500``, ``/rate_1000``; realtime, wall clock, a straight guiding path), each a process
of its own, all started at once and then paused with SIGSTOP except the one being measured.
This script feeds the running one odometry at 100 Hz (a still vehicle on the path) and
UserIntent at 50 Hz (enabled and neutral: the controller arms at its first fresh tick after a
pause and runs the full law in GUIDED mode, commanding zero) and records the tick stamps of
its ``epc/state`` (ElasticState.header.stamp is the tick's time on the controller's own
clock, so the periods are the controller's, not this probe's receive times; the stream is
reliable and 500 deep, so none is lost).

The reference runs at the same time, in a process of its own (so it meets the same VM
stalls, issue 21): ``deadline += period; sleep(deadline - now)``, recording ``time.time_ns()``
each wake-up, over the same window of wall time as the controller's. Per window (WINDOW_S
after WARMUP_S of warm-up, WINDOWS of them per rate): achieved rate = (ticks - 1) / (last -
first stamp), the p99 of the periods, and the ratio of the controller's p99 to the plain
loop's in that window. Bars: at every rate, the median over windows of that ratio <= 1.2;
at 1 kHz also the controller's median achieved rate >= 95 % of the plain loop's.
$EPC_ROS_EXECUTOR (events, the controller's default, or single) is passed on to the
controllers, to measure either executor. Run:
``tools/with_env.sh .venv/bin/python bench/control_rate.py`` (``--window-s 30`` for long
windows; ``--plain-loop`` is the reference's process, started by the script itself).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH_DIR))

from _harness import Report, summarize  # noqa: E402
from graph_latency import (  # noqa: E402
    LINE_PATH,
    ROOT,
    NodeProcesses,
    claim_bench_domain,
    executable,
)

from epc_ros.graph import names  # noqa: E402
from epc_ros.tools.child_processes import popen_tied  # noqa: E402

RATES_HZ = (100.0, 500.0, 1000.0)
BAR_RATE_HZ = 1000.0
WINDOWS = 10  # per rate
WARMUP_S = 0.25
WINDOW_S = 1.5
DRAIN_S = 0.5         # at most this long to receive the window's last states
ODOMETRY_PERIOD_S = 0.01
INTENT_PERIOD_S = 0.02
STARTUP_TIMEOUT_S = 60.0
BAR_RATE_RATIO = 0.95
BAR_P99_RATIO = 1.2


def namespace(rate_hz: float) -> str:
    return f"/rate_{rate_hz:.0f}"


def write_controller_params(directory: Path, rate_hz: float) -> Path:
    """config/wheelchair.yaml's controller section (as /**/controller), realtime, rate."""
    import yaml

    from epc_ros.graph.nodes import node_block, params_file_key

    document = yaml.safe_load((ROOT / "config" / "wheelchair.yaml").read_text()) or {}
    values = node_block(document, "controller")
    values.update({"control_rate_hz": rate_hz, "node": {
        "lockstep": False, "path_file": str(directory / "path.yaml")}})
    path = directory / f"controller_{rate_hz:.0f}.yaml"
    path.write_text(yaml.safe_dump({params_file_key("controller"): {"ros__parameters": values}},
                                   sort_keys=False))
    return path


def plain_loop(rate_hz: float, duration_s: float) -> list[int]:
    """Wake-up times (ns) of a loop sleeping to absolute deadlines (late wake-ups catch up)."""
    period_s = 1.0 / rate_hz
    wakes: list[int] = []
    deadline = time.monotonic()
    end = deadline + duration_s
    while True:
        wakes.append(time.time_ns())
        deadline += period_s
        now = time.monotonic()
        if now >= end:
            return wakes
        if deadline > now:
            time.sleep(deadline - now)


def run_plain_loop_process() -> int:
    """The reference's process: for each line ``rate_hz duration_s`` on stdin, run
    :func:`plain_loop` and answer one line, the JSON list of its wake-up times (ns)."""
    for line in sys.stdin:
        rate_hz, duration_s = (float(value) for value in line.split())
        print(json.dumps(plain_loop(rate_hz, duration_s)), flush=True)
    return 0


class PlainLoopProcess:
    """The plain loop in a child process, run on request beside a controller window."""

    def __init__(self) -> None:
        self.process = popen_tied([sys.executable, __file__, "--plain-loop"],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def start(self, rate_hz: float, duration_s: float) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write(f"{rate_hz} {duration_s}\n")
        self.process.stdin.flush()

    def wakes(self) -> list[int]:
        assert self.process.stdout is not None
        return json.loads(self.process.stdout.readline())

    def close(self) -> None:
        if self.process.stdin is not None:
            self.process.stdin.close()
        try:
            self.process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def window_figures(stamps_ns: list[int]) -> tuple[float, list[float]]:
    """(achieved rate in Hz, periods in ms) of one window's tick times."""
    if len(stamps_ns) < 3:
        return float("nan"), []
    periods_ms = [(b - a) / 1e6 for a, b in zip(stamps_ns, stamps_ns[1:])]
    return (len(stamps_ns) - 1) / ((stamps_ns[-1] - stamps_ns[0]) / 1e9), periods_ms


def cpu_seconds(pid: int) -> float:
    """User + system CPU time (s) a process has used so far (/proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def percentile(values: list[float], q: float) -> float:
    import numpy as np

    return float(np.percentile(values, q)) if values else float("nan")


class RateProbe:
    """Feeds the running controller and records its tick stamps."""

    def __init__(self) -> None:
        import rclpy
        from epc_ros_msgs.msg import ElasticState, UserIntent
        from nav_msgs.msg import Odometry

        from epc_ros.ros_io.node_main import create_executor
        from epc_ros.ros_io.qos import STREAM

        rclpy.init(args=[])
        self.node = rclpy.create_node("bench_rate_probe")
        # The controller's own executor: at 1 kHz the probe must keep up with the states.
        self.executor = create_executor("events")
        self.executor.add_node(self.node)
        self.odometry_publishers, self.intent_publishers = {}, {}
        self.ticks: dict[float, list[tuple[int, int]]] = {rate: [] for rate in RATES_HZ}
        for rate in RATES_HZ:
            ns = namespace(rate)
            self.odometry_publishers[rate] = self.node.create_publisher(
                Odometry, f"{ns}/odom", STREAM)
            self.intent_publishers[rate] = self.node.create_publisher(
                UserIntent, f"{ns}/user_intent", STREAM)
            self.node.create_subscription(
                ElasticState, f"{ns}/epc/state",
                lambda message, rate=rate: self.ticks[rate].append(
                    (message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec,
                     message.mode)), STREAM)
        self.odometry = Odometry()
        self.odometry.header.frame_id = names.ODOM_FRAME
        self.odometry.pose.pose.position.x = 1.0
        self.odometry.pose.pose.orientation.w = 1.0
        self.intent = UserIntent()
        self.intent.enabled = True
        self.guided_mode = ElasticState.GUIDED

    def wait_for_controllers(self) -> bool:
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while time.monotonic() < deadline:
            if all(self.odometry_publishers[rate].get_subscription_count() > 0
                   and self.intent_publishers[rate].get_subscription_count() > 0
                   and self.node.count_publishers(f"{namespace(rate)}/epc/state") > 0
                   for rate in RATES_HZ):
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return False

    def controller_window(self, rate: float, window_s: float = WINDOW_S
                          ) -> tuple[list[int], float, int, tuple[int, int]]:
        """Tick stamps (ns) of one measured window, the fraction of them in GUIDED mode, the
        number of ticks since the controller was resumed, and the window (ns, wall clock)."""
        from epc_ros.ros_io.conversions import ns_to_stamp

        self.ticks[rate] = []
        start = time.monotonic()
        measure_from_ns = time.time_ns() + int(WARMUP_S * 1e9)
        measure_to_ns = measure_from_ns + int(window_s * 1e9)
        end = start + WARMUP_S + window_s
        next_odometry = next_intent = start
        while time.monotonic() < end:
            now = time.monotonic()
            if now >= next_odometry:
                self.odometry.header.stamp = ns_to_stamp(time.time_ns())
                self.odometry_publishers[rate].publish(self.odometry)
                next_odometry += ODOMETRY_PERIOD_S
            if now >= next_intent:
                self.intent.header.stamp = ns_to_stamp(time.time_ns())
                self.intent_publishers[rate].publish(self.intent)
                next_intent += INTENT_PERIOD_S
            wake = min(next_odometry, next_intent)
            self.executor.spin_once(timeout_sec=max(0.0, wake - time.monotonic()))
        drain_end = time.monotonic() + DRAIN_S
        while (time.monotonic() < drain_end
               and not any(stamp >= measure_to_ns for stamp, _ in self.ticks[rate])):
            self.executor.spin_once(timeout_sec=0.01)
        window = [(stamp, mode) for stamp, mode in self.ticks[rate]
                  if measure_from_ns <= stamp < measure_to_ns]
        guided = sum(mode == self.guided_mode for _, mode in window) / max(1, len(window))
        return ([stamp for stamp, _ in window], guided, len(self.ticks[rate]),
                (measure_from_ns, measure_to_ns))

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plain-loop", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--window-s", type=float, default=WINDOW_S,
                        help=f"measured seconds per window (default {WINDOW_S})")
    parser.add_argument("--windows", type=int, default=WINDOWS,
                        help=f"windows per rate (default {WINDOWS})")
    options = parser.parse_args(argv)
    if options.plain_loop:
        return run_plain_loop_process()
    if options.window_s <= 0 or options.windows < 1:
        parser.error("--window-s must be > 0 and --windows >= 1")
    claim_bench_domain()
    executor_name = os.environ.get("EPC_ROS_EXECUTOR", "") or "events (the controller's own)"
    run_dir = Path(tempfile.mkdtemp(prefix="epc_bench_control_rate_"))
    (run_dir / "path.yaml").write_text(LINE_PATH)
    processes = NodeProcesses(run_dir)
    report = Report("control_rate", "Achieved controller period in realtime mode against a "
                    "plain loop sleeping to absolute deadlines at the same time")
    probe = None
    plain = PlainLoopProcess()
    try:
        for rate in RATES_HZ:
            processes.start(f"controller_{rate:.0f}", [
                executable("controller"), "--ros-args", "-r", f"__ns:={namespace(rate)}",
                "--params-file", str(write_controller_params(run_dir, rate))])
        probe = RateProbe()
        if not probe.wait_for_controllers() or processes.dead():
            for name in processes.dead() or list(processes.processes):
                print(f"--- {name} log:\n{processes.log_tail(name)}", file=sys.stderr)
            raise RuntimeError("the controllers did not come up")
        for rate in RATES_HZ:
            # One window each, not counted: discovery on a loaded machine can take seconds
            # after the graph reports the subscriptions matched.
            probe.controller_window(rate)
        for name in processes.processes:
            processes.pause(name)
        for rate in RATES_HZ:
            measure_rate(rate, options.windows, options.window_s, processes, probe, plain,
                         report, executor_name)
    finally:
        if probe is not None:
            probe.close()
        plain.close()
        codes = processes.stop_all()
    unclean = {name: code for name, code in codes.items() if code != 0}
    if unclean:
        print(f"note: exit codes {unclean}", file=sys.stderr)
    report.write()
    return 0


def measure_rate(rate: float, windows: int, window_s: float, processes: NodeProcesses,
                 probe: RateProbe, plain: PlainLoopProcess, report: Report,
                 executor_name: str) -> None:
    """``windows`` windows of the controller at ``rate`` with the plain loop beside it."""
    name = f"controller_{rate:.0f}"
    pid = processes.processes[name].pid
    results: dict[str, list[tuple[float, list[float]]]] = {"controller": [], "plain": []}
    ratios: list[float] = []
    guided: list[float] = []
    cpu_per_tick_us: list[float] = []
    for _ in range(windows):
        cpu_before_s = cpu_seconds(pid)
        processes.resume(name)
        plain.start(rate, WARMUP_S + window_s + DRAIN_S)
        try:
            stamps, guided_fraction, ticks, (from_ns, to_ns) = probe.controller_window(
                rate, window_s)
        finally:
            processes.pause(name)
        wakes = [wake for wake in plain.wakes() if from_ns <= wake < to_ns]
        controller, reference = window_figures(stamps), window_figures(wakes)
        results["controller"].append(controller)
        results["plain"].append(reference)
        ratios.append(percentile(controller[1], 99) / percentile(reference[1], 99))
        guided.append(guided_fraction)
        cpu_per_tick_us.append((cpu_seconds(pid) - cpu_before_s) / max(1, ticks) * 1e6)
    figures = {}
    for side, side_results in results.items():
        rates = [r for r, _ in side_results]
        p99s = [percentile(periods, 99) for _, periods in side_results]
        periods = [p for _, window_periods in side_results for p in window_periods]
        figures[side] = (summarize(rates), summarize(p99s), summarize(periods))
    (c_rate, c_p99, c_periods), (p_rate, p_p99, p_periods) = (
        figures["controller"], figures["plain"])
    label = f"{rate:.0f} Hz"
    is_rate_bar = rate == BAR_RATE_HZ
    rate_ratio = c_rate.median / p_rate.median
    ratio = summarize(ratios)
    report.add(f"{label}: controller achieved rate", "Hz", c_rate,
               reference=f"plain loop {p_rate.median:.1f} Hz (ratio {rate_ratio:.3f})",
               bar=f">= {BAR_RATE_RATIO:.0%} of the plain loop" if is_rate_bar else "",
               passed=rate_ratio >= BAR_RATE_RATIO if is_rate_bar else None,
               note=f"executor {executor_name}; GUIDED ticks "
                    f"{min(guided):.0%}-{max(guided):.0%}; per-window rates")
    report.add(f"{label}: plain loop achieved rate", "Hz", p_rate, note="per-window rates")
    report.add(f"{label}: controller p99 period (per window)", "ms", c_p99,
               reference=f"plain loop {p_p99.median:.3f} ms")
    report.add(f"{label}: plain loop p99 period (per window)", "ms", p_p99)
    report.add(f"{label}: p99 period, controller / plain loop (per window)", "x", ratio,
               bar=f"median <= {BAR_P99_RATIO}", passed=ratio.median <= BAR_P99_RATIO,
               note=f"{windows} windows of {window_s:g} s, both at once")
    report.add(f"{label}: controller CPU per tick (per window)", "us",
               summarize(cpu_per_tick_us),
               note="whole process (tick, receiving odometry and intent, executor)")
    report.add(f"{label}: controller period (all windows)", "ms", c_periods,
               reference=f"plain loop {p_periods.median:.3f} / {p_periods.p99:.3f} / "
                         f"{p_periods.max:.3f} ms (median/p99/max)",
               note="VM shared with other runs (noisy)")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
