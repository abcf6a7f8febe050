"""Benchmark 6: the whole graph in lockstep (`epc-ros sim`) against the bare one-hop floor.

Each repetition measures, in alternating order (the harness), three things on this machine:

- the floor: bare rclpy one-hop latency between two processes, the same executor loop the
  nodes run (``run_node``: SingleThreadedExecutor, ``spin_once`` with a timeout) and the same
  QoS (``STREAM``: reliable, keep-last 500), a ping-pong of std_msgs/Float64MultiArray (the
  driver's command type), one hop = half a round trip;
- the lockstep graph at 100 Hz and at 1 kHz control (the default scenario, shortened), every
  node its own process exactly as `epc-ros sim` starts it (and at 100 Hz composed into one
  process, `epc-ros sim --composed`), wall time per step from step 1 to
  the last step (the plant's log); start-up, step 0 (reported on its own: the first round
  through the chain waits on DDS completing its connections) and shutdown excluded.

The bars (issue 21), on simulated seconds per wall second at 100 Hz: >= 2.5 with every node
its own process, >= 4 composed (<= 2.5 ms of wall time per step). The reference beside the
wall time per step is serial hops per step x the floor's median: a step has ``SERIAL_HOPS`` =
5 hops in series: plant -> operator (ground truth) -> input (joy) -> controller (user intent)
-> driver (cmd_vel) -> plant (wheel command); odometry's two hops (joint states, odom) run
beside the operator's and the input's.

Run: ``tools/with_env.sh .venv/bin/python bench/lockstep.py`` (``--echo`` is the floor's
second process, started by the script itself).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))

from _harness import Report, alternate, summarize  # noqa: E402

from epc_ros.tools.child_processes import popen_tied  # noqa: E402

SERIAL_HOPS = 5
REPETITIONS = 5
ROUND_TRIPS = 300  # per repetition of the floor
FLOOR_TOPICS = ("bench_ping", "bench_pong")
RATES = {  # name: (step_s, simulated duration_s, composed, bar: simulated s per wall s)
    "100 Hz": (0.01, 4.0, False, 2.5),
    "1 kHz": (0.001, 0.15, False, None),
    "100 Hz composed": (0.01, 4.0, True, 4.0),
}
"""The 100 Hz runs are 4 s long: in a 1 s run a third of the steps met the start-up probe's
discovery traffic (3.1 against 2.6 ms per step composed)."""
OPERATOR_START_S = 0.05  # hands off first (the input's start-up interlock), then drive
NEUTRAL_HOLD_S = 0.02
REAP_GRACE_S = (5.0, 3.0, 3.0)  # after SIGINT, SIGTERM, SIGKILL


def bench_scenario(directory: Path, step_s: float, duration_s: float) -> Path:
    """The default scenario at ``step_s`` for ``duration_s``, the controller ticking with it."""
    document = yaml.safe_load((ROOT / "config" / "scenarios" / "default.yaml").read_text())
    rate_hz = round(1.0 / step_s)
    document.update(name=f"bench_lockstep_{rate_hz}hz", step_s=step_s, duration_s=duration_s)
    document.pop("expect", None)
    document["operator"]["start_delay_s"] = OPERATOR_START_S
    parameters = document.setdefault("parameters", {})
    parameters.setdefault("controller", {})["control_rate_hz"] = float(rate_hz)
    parameters.setdefault("input", {})["joystick.neutral_hold_s"] = NEUTRAL_HOLD_S
    file = directory / f"lockstep_{rate_hz}hz.yaml"
    file.write_text(yaml.safe_dump(document, sort_keys=False))
    return file


def reap(process: subprocess.Popen) -> int | None:
    """SIGINT, then SIGTERM, then SIGKILL, each followed by a wait on this PID."""
    for sig, grace_s in zip((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), REAP_GRACE_S):
        if process.poll() is not None:
            break
        try:
            process.send_signal(sig)
        except ProcessLookupError:
            break
        try:
            process.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            continue
    return process.poll()


# --- the floor ----------------------------------------------------------------------------------
def run_echo() -> int:
    """The floor's second process: answer every ping with the same message (run_node loop)."""
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from epc_ros.ros_io.node_main import run_node
    from epc_ros.ros_io.qos import STREAM

    def build() -> Node:
        node = Node("bench_echo")
        publisher = node.create_publisher(Float64MultiArray, FLOOR_TOPICS[1], STREAM)
        node.create_subscription(Float64MultiArray, FLOOR_TOPICS[0], publisher.publish, STREAM)
        return node

    return run_node(build, [])


class OneHopFloor:
    """The pinging side of the floor (in this process) and its echo process."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Float64MultiArray

        from epc_ros.ros_io.qos import STREAM

        environment = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
        self.echo = popen_tied([sys.executable, str(Path(__file__).resolve()), "--echo"],
                               env=environment, stdin=subprocess.DEVNULL,
                               stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("bench_ping", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.message_type = Float64MultiArray
        self.answers: list[float] = []
        self.publisher = self.node.create_publisher(Float64MultiArray, FLOOR_TOPICS[0], STREAM)
        self.node.create_subscription(Float64MultiArray, FLOOR_TOPICS[1],
                                      lambda _message: self.answers.append(time.perf_counter()),
                                      STREAM)

    def wait_until_matched(self, timeout_s: float = 30.0) -> None:
        """Both directions matched, then one warm-up round trip answered."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.echo.poll() is not None:
                raise RuntimeError(f"the echo process exited ({self.echo.returncode})")
            if (self.publisher.get_subscription_count() and self.node.count_publishers(
                    FLOOR_TOPICS[1])):
                if self._round_trip(timeout_s=1.0) is not None:
                    return
            self.executor.spin_once(timeout_sec=0.05)
        raise RuntimeError("the floor's echo process did not answer within "
                           f"{timeout_s:g} s")

    def _round_trip(self, timeout_s: float) -> float | None:
        self.answers.clear()
        sent = time.perf_counter()
        self.publisher.publish(self.message_type(data=[sent, 0.0]))
        deadline = time.monotonic() + timeout_s
        while not self.answers and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=timeout_s)
        return self.answers[0] - sent if self.answers else None

    def one_hop_us(self, round_trips: int = ROUND_TRIPS) -> list[float]:
        """Half of each round trip (us); a lost round trip (1 s) counts as its timeout."""
        hops = []
        for _ in range(round_trips):
            round_trip = self._round_trip(timeout_s=1.0)
            hops.append(0.5e6 * (1.0 if round_trip is None else round_trip))
        return hops

    def close(self) -> None:
        try:
            self.executor.shutdown()
            self.node.destroy_node()
            self.context.try_shutdown()
        finally:
            reap(self.echo)


# --- the graph ----------------------------------------------------------------------------------
class LockstepRuns:
    """Runs the graph in lockstep on one scenario; one wall-ms-per-step sample per run."""

    def __init__(self, scenario_file: Path, work_dir: Path, name: str,
                 composed: bool = False) -> None:
        self.scenario_file = scenario_file
        self.composed = composed
        self.work_dir = work_dir
        self.name = name
        self.runs = 0
        self.failures: list[str] = []
        self.messages_per_step: list[float] = []
        self.first_step_s: list[float] = []
        self.topics_per_step: dict[str, float] = {}

    def __call__(self) -> float:
        from epc_ros.tools.sim import run_scenario

        self.runs += 1
        run_dir = self.work_dir / f"{self.name.replace(' ', '')}-{self.runs}"
        try:
            summary = run_scenario(self.scenario_file, run_dir, plot=False, analyse=False,
                                   composed=self.composed)
        except RuntimeError as err:
            self.failures.append(f"run {self.runs}: {err}")
            return float("nan")
        if summary.get("plant_exit_code") != 0 or "wall_time_stepping_s" not in summary:
            log = run_dir / "logs" / "plant.log"
            lines = log.read_text(errors="replace").strip().splitlines() if log.is_file() else []
            self.failures.append(f"run {self.runs}: plant exit {summary.get('plant_exit_code')}"
                                 f" {' '.join(lines[-1:])[-160:]}")
            return float("nan")
        self._count_messages(run_dir / "bag" / "metadata.yaml", summary["steps"] + 1)
        self.first_step_s.append(summary["wall_time_first_step_s"])
        steady_s = summary["wall_time_stepping_s"] - summary["wall_time_first_step_s"]
        return 1e3 * steady_s / max(1, summary["steps"] - 1)

    def _count_messages(self, metadata_file: Path, steps: int) -> None:
        """Messages per step, all topics and per topic, from the recorder's metadata.yaml."""
        try:
            info = yaml.safe_load(metadata_file.read_text())["rosbag2_bagfile_information"]
        except (OSError, KeyError, TypeError, yaml.YAMLError):
            return
        counts = {entry["topic_metadata"]["name"]: entry["message_count"]
                  for entry in info["topics_with_message_count"]}
        self.messages_per_step.append(sum(counts.values()) / steps)
        self.topics_per_step = {topic: count / steps for topic, count in counts.items()}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--repetitions", type=int, default=REPETITIONS)
    options = parser.parse_args(argv)
    if options.echo:
        return run_echo()

    from epc_ros.tools.ros_domain import claim_domain_id

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())  # the graph's (run_scenario uses it)
    floor_domain = claim_domain_id()
    report = Report("lockstep", "Lockstep graph: wall time per step against hops x one-hop floor")
    with tempfile.TemporaryDirectory(prefix="epc_bench_lockstep_") as temporary:
        work_dir = Path(temporary)
        runs = {name: LockstepRuns(bench_scenario(work_dir, step_s, duration_s), work_dir, name,
                                   composed)
                for name, (step_s, duration_s, composed, _bar) in RATES.items()}
        floor = OneHopFloor(floor_domain)
        try:
            floor.wait_until_matched()
            samples = alternate({"floor": floor.one_hop_us, **runs},
                                repetitions=options.repetitions)
        finally:
            floor.close()
    hop = summarize(samples["floor"])
    report.add("one-hop floor (bare rclpy, 2 processes)", "us", hop,
               note=f"{ROUND_TRIPS} round trips x {options.repetitions}, STREAM QoS, "
               "run_node's executor loop")
    reference_ms = SERIAL_HOPS * hop.median / 1e3
    for name, (step_s, _duration_s, _composed, bar) in RATES.items():
        finite = [s for s in samples[name] if s == s]
        failures = runs[name].failures
        note = f"{len(finite)} of {runs[name].runs} runs" + (
            f"; failed: {'; '.join(failures)}" if failures else "")
        if not finite:
            report.add(f"lockstep {name}: wall per step", "ms", float("nan"), passed=False,
                       note=note)
            continue
        per_step = summarize(finite)
        report.add(f"lockstep {name}: wall per step", "ms", per_step,
                   reference=f"{SERIAL_HOPS} hops x floor = {reference_ms:.3g} ms",
                   note=f"{per_step.median / reference_ms:.1f} x reference; {note}")
        speed = summarize([1e3 * step_s / s for s in finite])
        report.add(f"lockstep {name}: simulated s per wall s", "s/s", speed,
                   reference="1 = real time", bar="" if bar is None else f">= {bar:g}",
                   passed=None if bar is None else bool(speed.median >= bar and not failures),
                   note=note)
        report.add(f"lockstep {name}: step 0 (first round through the chain)", "s",
                   summarize(runs[name].first_step_s),
                   note="not in the per-step figure: DDS completing its connections (a lost "
                   "first message waits for the writer's 3 s heartbeat)")
        if runs[name].messages_per_step:
            per_topic = ", ".join(f"{topic} {count:.2g}" for topic, count in sorted(
                runs[name].topics_per_step.items(), key=lambda item: -item[1]) if count >= 0.05)
            report.add(f"lockstep {name}: messages published per step", "msg",
                       summarize(runs[name].messages_per_step),
                       note=f"every topic, from the bag; last run: {per_topic}")
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
