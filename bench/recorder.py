"""Benchmark 7: lossless recording, of the whole graph and of one publisher at rising rates.

How the script knows what was sent: the recorder writes each message's DDS publication
sequence number (1, 2, ... per publisher) into the MCAP record's ``sequence`` field.

(a) The whole graph (`epc-ros sim`, every topic recorded) in lockstep at 1 kHz control and in
    realtime at 200 Hz. Per topic, the recorded sequence numbers are checked against what its
    publishers sent: a topic with k publishers must hold sequence s from as many publishers as
    hold any later number (a gap is a lost message). In lockstep every step publishes exactly
    one message on each per-step topic, so those must also hold steps + 1 messages each.
(b) The real recorder executable recording one topic fed by a publisher process at rising
    rates; the publisher reports the sequence range it sent at each rate and repetition, and a
    missing sequence number in that range is a lost message. Rates alternate in order over
    ``REPETITIONS`` repetitions; the figure is the highest rate with zero loss in every
    repetition, as the rates the publisher achieved at it. Bar: median >= 10,000 msg/s.

Run: ``tools/with_env.sh .venv/bin/python bench/recorder.py`` (``--publish`` is the ramp's
publisher process, started by the script itself).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import yaml

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))

from _harness import Report, summarize  # noqa: E402
from lockstep import NEUTRAL_HOLD_S, OPERATOR_START_S, reap  # noqa: E402

from epc_ros.graph import names  # noqa: E402
from epc_ros.tools.child_processes import popen_tied  # noqa: E402

GRAPH_RUNS = {  # name: (step_s, simulated duration_s, realtime)
    "lockstep 1 kHz": (0.001, 0.5, False),
    "realtime 200 Hz": (0.005, 1.5, True),
}
PER_STEP_TOPICS = tuple(names.resolved(name) for name in (
    names.GROUND_TRUTH, names.JOINT_STATES, names.JOY, names.USER_INTENT, names.ODOM, names.TF,
    names.CMD_VEL, names.ELASTIC_STATE, names.WHEEL_COMMANDS))
"""Topics that carry exactly one message per lockstep step (wheelchair graph; /clock is at
most 100 Hz, so at 1 kHz every tenth step; /epc/markers at 10 Hz of sim time)."""

RAMP_RATES_HZ = (5_000, 10_000, 15_000, 20_000, 30_000)
RAMP_SEGMENT_S = 0.3  # per rate and repetition
RAMP_PAUSE_S = 0.15  # between segments, so that one rate's backlog is not the next one's
REPETITIONS = 5
RAMP_TOPIC = "bench_ramp"
RATE_TOLERANCE = 0.95
RAMP_PUBLISHER_DEPTH = 6000
"""Like STREAM (epc_ros/ros_io/qos.py), 200 ms of stall at the top rate: what is measured is
the recorder, not a publisher's history overwriting messages the recorder has not acknowledged.
"""
BAR_MSG_PER_S = 10_000


# --- reading what was recorded --------------------------------------------------------------
def recorded_sequences(bag: Path) -> dict[str, list[int]]:
    """Every recorded message's sequence number, per topic, in file order."""
    from mcap.reader import make_reader

    from epc_ros.bag.reader import storage_files

    sequences: dict[str, list[int]] = collections.defaultdict(list)
    for file in storage_files(bag):
        with open(file, "rb") as stream:
            for _schema, channel, message in make_reader(stream).iter_messages(
                    log_time_order=False):
                sequences[channel.topic].append(message.sequence)
    return dict(sequences)


def lost_messages(sequences: list[int]) -> int:
    """Messages missing from a topic's sequence numbers (any number of publishers).

    Each publisher numbers its messages 1, 2, ..., so the count of messages holding number s
    can only fall as s grows; wherever it is lower than at a later number, messages were lost.
    Numbers below the first one that every publisher's messages hold are left out: a publisher
    may have sent them before the recorder subscribed (a volatile subscription cannot get
    them; with one publisher that is the gap before its first recorded message). Messages
    lost after a publisher's last recorded one cannot be seen this way.
    """
    counts = collections.Counter(sequences)
    if not counts:
        return 0
    publishers = max(counts.values())
    first_complete = min(number for number, count in counts.items() if count == publishers)
    lost, later_max = 0, 0
    for number in range(max(counts), first_complete - 1, -1):
        later_max = max(later_max, counts[number])
        lost += later_max - counts[number]
    return lost


# --- (a) the whole graph ----------------------------------------------------------------------
def graph_scenario(directory: Path, name: str, step_s: float, duration_s: float,
                   realtime: bool) -> Path:
    document = yaml.safe_load((ROOT / "config" / "scenarios" / "default.yaml").read_text())
    rate_hz = round(1.0 / step_s)
    document.update(name=f"bench_recorder_{name.replace(' ', '_')}", step_s=step_s,
                    duration_s=duration_s, realtime=realtime)
    document.pop("expect", None)
    document["operator"]["start_delay_s"] = OPERATOR_START_S
    parameters = document.setdefault("parameters", {})
    parameters.setdefault("controller", {})["control_rate_hz"] = float(rate_hz)
    parameters.setdefault("input", {})["joystick.neutral_hold_s"] = NEUTRAL_HOLD_S
    file = directory / f"{name.replace(' ', '_')}.yaml"
    file.write_text(yaml.safe_dump(document, sort_keys=False))
    return file


def measure_graph(report: Report, work_dir: Path) -> None:
    from epc_ros.tools.sim import run_scenario

    for name, (step_s, duration_s, realtime) in GRAPH_RUNS.items():
        run_dir = work_dir / name.replace(" ", "_")
        scenario = graph_scenario(work_dir, name, step_s, duration_s, realtime)
        try:
            summary = run_scenario(scenario, run_dir, realtime=realtime, plot=False,
                                   analyse=False)
        except RuntimeError as err:
            report.add(f"graph {name}: messages lost", "msg", float("nan"), bar="0",
                       passed=False, note=f"run failed: {err}")
            continue
        sequences = recorded_sequences(run_dir / "bag")
        lost = {topic: lost_messages(numbers) for topic, numbers in sequences.items()}
        unnumbered = sorted(t for t, numbers in sequences.items() if 0 in numbers)
        total = sum(len(numbers) for numbers in sequences.values())
        problems = [f"{topic}: {count} lost" for topic, count in sorted(lost.items()) if count]
        problems += [f"{topic}: no sequence numbers" for topic in unnumbered]
        if not realtime:
            expected = summary.get("steps", -1) + 1
            problems += [f"{topic}: {len(sequences.get(topic, []))} of {expected} steps"
                         for topic in PER_STEP_TOPICS
                         if len(sequences.get(topic, [])) != expected]
        if summary.get("plant_exit_code") != 0:
            problems.append(f"plant exit {summary.get('plant_exit_code')}")
        report.add(f"graph {name}: messages lost", "msg", float(sum(lost.values())),
                   reference=f"{total} recorded on {len(sequences)} topics", bar="0",
                   passed=not problems, note="; ".join(problems) or (
                       "every topic's sequence numbers complete" + (
                           "" if realtime else f"; {summary.get('steps', 0) + 1} per step "
                           f"topic = steps + 1")))


# --- (b) the rate ramp -------------------------------------------------------------------------
def run_publisher(plan_file: Path) -> int:
    """The ramp's publisher process: publish the plan's segments, print what was sent (JSON)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    plan = json.loads(plan_file.read_text())
    rclpy.init(args=[])
    node = Node("bench_ramp_publisher")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=plan["depth"],
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    publisher = node.create_publisher(Float64MultiArray, RAMP_TOPIC, qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + 30.0
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    time.sleep(1.0)  # the recorder's side of the match too
    # Serialized once and published as bytes: the publisher's own cost per message is then
    # rclpy's and DDS's alone, so that on the 2 shared cores it can reach the higher rates.
    message = serialize_message(Float64MultiArray(data=[0.0, 0.0]))
    sequence = 0
    segments = []
    for rate_hz in plan["rates"]:
        first = sequence + 1
        count = int(rate_hz * plan["segment_s"])
        started = time.perf_counter()
        for index in range(count):
            due = started + index / rate_hz
            while time.perf_counter() < due:
                pass  # busy-wait: sleep() cannot pace 30 kHz
            publisher.publish(message)
            sequence += 1
        elapsed = time.perf_counter() - started
        segments.append({"rate_hz": rate_hz, "first": first, "last": sequence,
                         "achieved_hz": count / elapsed if elapsed > 0 else float("inf")})
        time.sleep(plan["pause_s"])
    time.sleep(1.0)  # reliable delivery of the tail before the recorder is stopped
    print(json.dumps(segments), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def ramp_plan() -> list[int]:
    """Rates in alternating order, rising then falling, over the repetitions."""
    plan = []
    for repetition in range(REPETITIONS):
        plan.extend(RAMP_RATES_HZ if repetition % 2 == 0 else RAMP_RATES_HZ[::-1])
    return plan


def measure_ramp(report: Report, work_dir: Path, *, publisher_depth: int,
                 recorder_arguments: list[str]) -> None:
    import subprocess

    from epc_ros.tools.sim import executable

    bag = work_dir / "ramp_bag"
    plan_file = work_dir / "ramp_plan.json"
    plan_file.write_text(json.dumps({"rates": ramp_plan(), "segment_s": RAMP_SEGMENT_S,
                                     "pause_s": RAMP_PAUSE_S, "depth": publisher_depth}))
    log = open(work_dir / "ramp_recorder.log", "wb")
    recorder = popen_tied(
        [str(executable("recorder")), "--ros-args", "-p", f"output_dir:={bag}",
         "-p", f"topics:=/{RAMP_TOPIC}", *recorder_arguments],
        stdout=log, stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL, death_signal=signal.SIGTERM)
    log.close()
    publisher = popen_tied(
        [sys.executable, str(Path(__file__).resolve()), "--publish", str(plan_file)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, text=True)
    try:
        output, _ = publisher.communicate(timeout=120.0)
    finally:
        reap(publisher)
        recorder_code = reap(recorder)
    segments = json.loads(output.strip().splitlines()[-1]) if output.strip() else []
    if not segments or recorder_code != 0:
        report.add("ramp: highest lossless rate", "msg/s", float("nan"), passed=False,
                   bar=f">= {BAR_MSG_PER_S:,}", note=f"publisher printed no result or the "
                   f"recorder exited {recorder_code} (log: {work_dir / 'ramp_recorder.log'})")
        return
    recorded = collections.Counter(recorded_sequences(bag).get(f"/{RAMP_TOPIC}", []))
    by_rate: dict[int, list[tuple[float, float]]] = collections.defaultdict(list)
    for segment in segments:
        span = range(segment["first"], segment["last"] + 1)
        lost = sum(1 for number in span if number not in recorded)
        by_rate[segment["rate_hz"]].append((lost / len(span), segment["achieved_hz"]))
    lossless = []  # target rates recorded without loss in every repetition
    for rate_hz in RAMP_RATES_HZ:
        losses = [fraction for fraction, _ in by_rate[rate_hz]]
        achieved = [hz for _, hz in by_rate[rate_hz]]
        reached = min(achieved) >= RATE_TOLERANCE * rate_hz
        if max(losses) == 0.0:
            lossless.append(rate_hz)
        report.add(f"ramp {rate_hz:,} msg/s: lost", "%", summarize([100 * f for f in losses]),
                   note=f"achieved {min(achieved):,.0f}-{max(achieved):,.0f} msg/s over "
                   f"{len(losses)} repetitions of {RAMP_SEGMENT_S:g} s"
                   + ("" if reached else "; the publisher fell short of the rate (load)"))
    if not lossless:
        report.add("ramp: highest lossless rate", "msg/s", 0.0, bar=f">= {BAR_MSG_PER_S:,}",
                   passed=False, note="loss at every rate")
        return
    best = max(lossless)
    achieved = summarize([hz for _, hz in by_rate[best]])
    report.add("ramp: highest lossless rate", "msg/s", achieved, bar=f">= {BAR_MSG_PER_S:,}",
               passed=achieved.median >= BAR_MSG_PER_S,
               note=f"achieved rates at the {best:,} msg/s target, zero loss in all "
               f"{REPETITIONS} repetitions; std_msgs/Float64MultiArray, reliable keep-last "
               f"{RAMP_PUBLISHER_DEPTH} publisher, the recorder executable with its defaults")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--publish", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--ramp-only", action="store_true", help="skip the whole-graph runs")
    parser.add_argument("--publisher-depth", type=int, default=RAMP_PUBLISHER_DEPTH,
                        help="history of the ramp's publisher (default %(default)s)")
    parser.add_argument("--recorder-arg", action="append", default=[],
                        help="extra recorder ROS argument, e.g. -p queue_depth:=5000")
    options = parser.parse_args(argv)
    if options.publish is not None:
        return run_publisher(options.publish)

    from epc_ros.tools.ros_domain import claim_domain_id

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    report = Report("recorder", "Recorder: no message lost, whole graph and a rate ramp")
    with tempfile.TemporaryDirectory(prefix="epc_bench_recorder_") as temporary:
        work_dir = Path(temporary)
        if not options.ramp_only:
            measure_graph(report, work_dir)
        recorder_arguments = [a for argument in options.recorder_arg for a in ("-p", argument)]
        measure_ramp(report, work_dir, publisher_depth=options.publisher_depth,
                     recorder_arguments=recorder_arguments)
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
