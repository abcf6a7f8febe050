"""Benchmark: ordinary ROS tools joining a realtime graph (issue 18, item 1), not part of
`make bench` (a 2 x 120 s realtime run; `make churn`).

A realtime wheelchair run (`epc-ros sim --realtime`, separate processes, the default 100 Hz
rate and 0.25 s pose and intent timeouts) drives laps of a circle for ``--duration`` s while
short-lived participants join the graph the way `ros2 node list`, `ros2 topic echo` and
`ros2 param get` do: a fresh Python process that starts an rclpy node, spins 3 s for
discovery (`--spin-time 3`), lists nodes and topics, takes one /epc/state message and calls
the controller's get_parameters, then exits. ``--joins`` of them over the run, one at a time
in the first run and two at a time in the second. The bag says what the controller saw: the
ticks in FAULT with a stale pose or intent, and the worst input age (tick stamp minus the
stamp of the inputs it used), each over the whole run; a first run with nobody joining is the
baseline (``--at-once 0``).

Bar: no stale fault (issue 18). Writes bench/results/graph_churn.json, or with
``--chain-nice N`` (the chain at nice N) bench/results/graph_churn_nice.json, or with
``--chain-fifo P`` (the chain under SCHED_FIFO at priority P) graph_churn_fifo.json.

Run: ``tools/with_env.sh .venv/bin/python bench/graph_churn.py --duration 30 --joins 6``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))

from _harness import Report  # noqa: E402

SPIN_S = 3.0
STALE_CODES = (3, 9)  # ElasticState REASON_POSE_STALE, REASON_INTENT_STALE

SCENARIO = """\
name: churn_laps
description: the wheelchair drives laps of a circle at the default rate, for the churn bench
vehicle: wheelchair
path: {{kind: circle, radius_m: 4.0}}
start: {{s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}}
operator: {{forward_input: 0.8, start_delay_s: 1.0, release_after_stop: true}}
duration_s: {duration}
step_s: 0.01
"""

JOIN = """\
import sys, rclpy
from rclpy.node import Node
from epc_ros_msgs.msg import ElasticState
from rcl_interfaces.srv import GetParameters
rclpy.init()
node = Node("churn_probe_" + sys.argv[1])
end = node.get_clock().now().nanoseconds + int(float(sys.argv[2]) * 1e9)
while node.get_clock().now().nanoseconds < end:
    rclpy.spin_once(node, timeout_sec=0.05)
node.get_node_names_and_namespaces(); node.get_topic_names_and_types()
got = []
node.create_subscription(ElasticState, "/epc/state", got.append, 10)
client = node.create_client(GetParameters, "/controller/get_parameters")
for _ in range(40):
    rclpy.spin_once(node, timeout_sec=0.05)
    if got:
        break
if client.wait_for_service(timeout_sec=1.0):
    future = client.call_async(GetParameters.Request(names=["max_speed_mps"]))
    rclpy.spin_until_future_complete(node, future, timeout_sec=2.0)
node.destroy_node(); rclpy.shutdown()
sys.exit(0 if got else 3)  # 3: this participant never heard the graph
"""


def churn(joins: int, at_once: int, duration_s: float, stop: threading.Event,
          heard: list[int]) -> int:
    """Start ``joins`` join processes, ``at_once`` at a time, spread over the run; ``heard``
    gets one entry per join that received an /epc/state message (a join that never
    discovered the graph would prove nothing)."""
    from epc_ros.tools.child_processes import popen_tied

    if at_once == 0:  # the baseline: the same run with nobody joining
        return 0
    started = 0
    period_s = max(duration_s - 10.0, 1.0) / max(joins // at_once, 1)
    stop.wait(5.0)  # the graph up and driving first
    while started < joins and not stop.is_set():
        group = [popen_tied([sys.executable, "-c", JOIN, str(started + k), str(SPIN_S)],
                            stdout=open(os.devnull, "w"), stderr=open(os.devnull, "w"))
                 for k in range(min(at_once, joins - started))]
        started += len(group)
        for process in group:
            if process.wait() == 0:
                heard.append(1)
        stop.wait(max(period_s - SPIN_S - 1.0, 0.2))
    return started


def one_run(duration_s: float, joins: int, at_once: int, directory: Path,
            chain_nice: int | None = None, chain_fifo: int | None = None) -> dict:
    from epc_ros.bag.reader import BagReader
    from epc_ros.core.units import ns_from_stamp
    from epc_ros.tools.sim import run_scenario
    from epc_ros.tools.sim_graph import REALTIME_PRIORITY_NODES

    scenario = directory / f"churn_{at_once}.yaml"
    scenario.write_text(SCENARIO.format(duration=duration_s))
    stop = threading.Event()
    count: list[int] = []
    heard: list[int] = []
    thread = threading.Thread(target=lambda: count.append(churn(joins, at_once, duration_s,
                                                                 stop, heard)))
    thread.start()
    try:
        # SCHED_FIFO through a launch prefix, as a robot's launch file would give it.
        prefixes = ({} if chain_fifo is None else dict.fromkeys(
            REALTIME_PRIORITY_NODES, ["chrt", "--fifo", str(chain_fifo)]))
        summary = run_scenario(scenario, directory / f"run_{at_once}", realtime=True,
                               plot=False, chain_nice=chain_nice, node_prefixes=prefixes)
    finally:
        stop.set()
        thread.join()
    ages, stale, onsets, ticks = [], 0, 0, 0
    faults: dict[int, int] = {}  # reason code -> FAULT ticks
    was_stale = False
    with BagReader(directory / f"run_{at_once}" / "bag") as reader:
        for record in reader.messages(["/epc/state"]):
            message = record.message
            ticks += 1
            used_ns = ns_from_stamp(message.input_stamp)
            if used_ns:
                ages.append((ns_from_stamp(message.header.stamp) - used_ns) / 1e9)
            if message.mode == 3:
                faults[int(message.reason_code)] = faults.get(int(message.reason_code), 0) + 1
            is_stale = message.mode == 3 and message.reason_code in STALE_CODES
            stale += int(is_stale)
            onsets += int(is_stale and not was_stale)
            was_stale = is_stale
    return {"joins": count[0] if count else 0, "joins_that_heard_the_graph": len(heard),
            "stale_ticks": stale, "stale_faults": onsets,
            "worst_input_age_s": float(np.max(ages)) if ages else float("nan"),
            "ticks": ticks, "fault_ticks_by_reason_code": faults, "verdict": summary["verdict"]}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=120.0, help="s of each run")
    parser.add_argument("--joins", type=int, default=30, help="joins per run")
    parser.add_argument("--at-once", type=int, nargs="+", default=[0, 1, 2],
                        help="runs by how many join at a time (0: the baseline, no joins)")
    parser.add_argument("--chain-nice", type=int, metavar="N",
                        help="run the control chain at nice value N (`epc-ros sim "
                        "--chain-nice`); default: normal scheduling")
    parser.add_argument("--chain-fifo", type=int, metavar="P",
                        help="run the control chain under SCHED_FIFO at priority P (1-99, "
                        "`chrt --fifo P` as each node's launch prefix; root or an rtprio "
                        "limit)")
    parser.add_argument("--keep", type=Path, metavar="DIR",
                        help="keep each run's directory (bag, logs) under DIR, to read a stale "
                        "onset's stamps afterwards; default: a temporary directory")
    options = parser.parse_args(argv)
    if options.chain_nice is not None and options.chain_fifo is not None:
        parser.error("--chain-nice and --chain-fifo: one or the other")
    from epc_ros.tools.ros_domain import claim_domain_id

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    scheduling, name = "normal scheduling", "graph_churn"
    if options.chain_nice is not None:
        scheduling, name = f"nice {options.chain_nice}", "graph_churn_nice"
    if options.chain_fifo is not None:
        scheduling, name = f"SCHED_FIFO {options.chain_fifo}", "graph_churn_fifo"
    report = Report(name, f"Tools joining a realtime graph: {options.joins} joins "
                    f"in {options.duration:g} s, by {options.at_once} at a time, the chain "
                    f"under {scheduling}")
    failed = False
    with contextlib.ExitStack() as stack:
        if options.keep is not None:
            options.keep.mkdir(parents=True, exist_ok=True)
            temporary = str(options.keep)
        else:
            temporary = stack.enter_context(
                tempfile.TemporaryDirectory(prefix="epc_bench_churn_"))
        for at_once in options.at_once:
            result = one_run(options.duration, options.joins, at_once, Path(temporary),
                             options.chain_nice, options.chain_fifo)
            print(f"graph_churn: {at_once} at a time: {result}", flush=True)
            failed |= result["stale_faults"] > 0
            report.add(f"{at_once} at a time: stale faults", "onsets",
                       float(result["stale_faults"]), bar="0",
                       passed=result["stale_faults"] == 0,
                       reference=f"{result['joins']} joins "
                       f"({result['joins_that_heard_the_graph']} heard /epc/state), "
                       f"{result['ticks']} ticks, verdict {result['verdict']}")
            if result["joins"]:
                report.add(f"{at_once} at a time: stale faults per join", "onsets",
                           result["stale_faults"] / result["joins"], bar="0")
            report.add(f"{at_once} at a time: stale FAULT ticks", "ticks",
                       float(result["stale_ticks"]))
            report.add(f"{at_once} at a time: worst input age", "s",
                       result["worst_input_age_s"], reference="pose/intent timeout 0.25 s")
    report.write()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
