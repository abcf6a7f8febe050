"""Issue #6, benchmark 4: latency through the realtime graph over DDS, against the one-hop floor.

What runs: the installed ``input``, ``controller`` (realtime, ``control_rate_hz`` 100 as
config/wheelchair.yaml deploys it) and ``driver`` executables as separate processes, started
with a params file as ``epc-ros sim`` starts them, in a ROS domain of their own. This script
is the probe: one rclpy node that plays the joystick (sensor_msgs/Joy on ``joy``, 50 Hz with a
random phase, so the wait for the next tick is sampled evenly) and the odometry (``odom``,
50 Hz, a still vehicle on a straight path, stamped 100 ms in the past so that a tick's
``input_stamp`` -- the newest stamp it used -- is always the joystick's), and subscribes to
``user_intent``, ``cmd_vel``, ``epc/state`` and ``wheel_controller/commands``.

How a driver command is attributed to its tick, and the tick to its input:

- every Joy carries its publish time (system clock, the clock every node here uses) as its
  stamp; the input node stamps its UserIntent with that stamp; the controller's ElasticState
  carries the tick's time (``header.stamp``) and ``input_stamp``; its TwistStamped on
  ``cmd_vel`` carries the same tick time;
- the driver answers each cmd_vel with exactly one wheel command, in order (its timeout
  timer publishes only after 250 ms without cmd_vel), but the command has no stamp. So the
  k-th wheel command belongs to the (k + offset)-th cmd_vel, in the order the probe receives
  both. The offset is the one for which every wheel command arrives after the start of its
  tick (the cmd_vel stamp; one system clock, so this is causality, not a guess) with the
  smallest median gap: an offset one too large pairs a command with the next tick and gives
  negative gaps whenever the latency is under a period; one too small adds a whole period.
  A window where no offset fits is dropped and counted. (DDS source timestamps would do
  too, but the EventsExecutor of this rclpy wheel fails on callbacks taking a MessageInfo.)

Figures (microseconds; the receive time is taken in the probe's callback, as for the floor):

- floor: a bare rclpy publisher process (TwistStamped, the nodes' STREAM QoS, run_node)
  -> this probe (the executor of the input and driver nodes), one hop; measured in windows
  alternating with the graph's, the graph idle (no input) during the floor's windows and the
  floor's publisher stopped (SIGSTOP) during the graph's;
- joy -> command: from the Joy that a tick used first to the driver's command of that tick
  (4 hops, plus the wait for the next tick: up to one period);
- input arrival -> command: from the UserIntent's arrival (at the probe, which subscribes
  beside the controller) to the command: the wait for the tick plus the tick's path;
- tick -> command (bar): from the tick's start (ElasticState stamp) to the driver's command at
  the probe: the controller's tick, 2 hops and the driver; bar: at most +0.5 ms (p50) and
  +1 ms (p99) over 2 x floor;
- joy -> command without the wait (bar): (joy -> UserIntent at the probe) + (tick ->
  command), 4 hops: the input node's and the tick's own path together; same bar over 4 x floor.

Only ticks in GUIDED or ELASTIC mode count (the full control law runs). Run:
``tools/with_env.sh .venv/bin/python bench/graph_latency.py``.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH_DIR))

from _harness import Report, Stats, alternate, summarize  # noqa: E402

from epc_ros.graph import names  # noqa: E402
from epc_ros.tools.child_processes import popen_tied  # noqa: E402

ROOT = BENCH_DIR.parent
REPETITIONS = 5
CONTROL_RATE_HZ = 100.0
JOY_MEAN_PERIOD_S = 0.02        # 50 Hz, each period drawn from [0.75, 1.25] x this
ODOMETRY_PERIOD_S = 0.02
ODOMETRY_AGE_NS = 100_000_000   # odometry stamped this far back: input_stamp is the joy's
NEUTRAL_S = 0.8                 # neutral joystick first: the input node and controller arm
DRIVE_S = 1.5                   # then half forward deflection
SETTLE_S = 0.3                  # ticks this soon after the deflection starts are not counted
TAIL_S = 0.15                   # keep receiving after the last joy
FLOOR_RATE_HZ = 100.0
FLOOR_WINDOW_S = 1.2
FLOOR_WARMUP_S = 0.2
STARTUP_TIMEOUT_S = 60.0
STOP_GRACE_S = 3.0
BAR_P50_US = 500.0
BAR_P99_US = 1000.0
LINE_PATH = "kind: line\nstart_xy: [0.0, 0.0]\nheading_rad: 0.0\nlength_m: 50.0\n"
GRAPH_NODES = ("input", "controller", "driver")


# ------------------------------------------------------------------------- processes
class NodeProcesses:
    """Child processes of a bench script: started with logs, paused, always reaped by PID."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.processes: dict[str, subprocess.Popen] = {}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        with open(self.log_dir / f"{name}.log", "wb") as log:
            process = popen_tied(argv, stdout=log, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL)
        self.processes[name] = process
        return process

    def pause(self, name: str) -> None:
        self.processes[name].send_signal(signal.SIGSTOP)

    def resume(self, name: str) -> None:
        self.processes[name].send_signal(signal.SIGCONT)

    def dead(self) -> list[str]:
        return [name for name, process in self.processes.items() if process.poll() is not None]

    def log_tail(self, name: str, lines: int = 15) -> str:
        path = self.log_dir / f"{name}.log"
        text = path.read_text(errors="replace") if path.is_file() else ""
        return "\n".join(text.splitlines()[-lines:])

    def stop_all(self) -> dict[str, int | None]:
        """SIGCONT (a paused child cannot act on a signal), SIGINT, SIGTERM, SIGKILL; reap."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for p in self.processes.values() if p.poll() is None]
            for process in alive:
                try:
                    process.send_signal(signal.SIGCONT)
                    process.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + STOP_GRACE_S
            for process in alive:
                try:
                    process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        return {name: process.poll() for name, process in self.processes.items()}


def claim_bench_domain() -> int:
    """A ROS domain of this script's own, discovery on this host only."""
    from epc_ros.tools.ros_domain import claim_domain_id

    domain_id = claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return domain_id


def executable(name: str) -> str:
    """The installed node executable `ros2 run epc_ros <name>` runs."""
    from epc_ros.tools.sim import executable as installed_executable

    return str(installed_executable(name))


def write_params_file(directory: Path, sections: dict[str, dict]) -> Path:
    """config/wheelchair.yaml with ``sections`` (node -> {parameter: value}) laid over it."""
    import yaml

    document = yaml.safe_load((ROOT / "config" / "wheelchair.yaml").read_text()) or {}
    from epc_ros.graph.nodes import params_file_key

    for node_name, values in sections.items():
        document.setdefault(params_file_key(node_name), {}).setdefault(
            "ros__parameters", {}).update(values)
    path = directory / "params.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def wait_until(node, executor, condition, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


# ------------------------------------------------------------------------ floor side
def run_floor_publisher(rate_hz: float) -> int:
    """The floor's publisher process: TwistStamped stamped with the publish time, STREAM QoS,
    spun by the nodes' own run_node (same executor and main loop)."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.node import Node

    from epc_ros.ros_io.conversions import ns_to_stamp
    from epc_ros.ros_io.node_main import run_node
    from epc_ros.ros_io.qos import STREAM

    class FloorPublisher(Node):
        def __init__(self) -> None:
            super().__init__("floor_publisher")
            self.publisher = self.create_publisher(TwistStamped, "bench/floor", STREAM)
            self.message = TwistStamped()
            self.create_timer(1.0 / rate_hz, self.on_tick)

        def on_tick(self) -> None:
            self.message.header.stamp = ns_to_stamp(time.time_ns())
            self.publisher.publish(self.message)

    return run_node(FloorPublisher, [])


# ------------------------------------------------------------------------ graph side
@dataclass
class GraphWindow:
    """Everything the probe saw in one graph window (times in ns, system clock)."""

    joy_sent: dict[int, int] = field(default_factory=dict)           # stamp -> sent
    intent_received: dict[int, int] = field(default_factory=dict)    # stamp -> received
    commands: list[tuple[int, int]] = field(default_factory=list)    # (received, tick stamp)
    states: dict[int, tuple[int, int]] = field(default_factory=dict)  # tick -> (input, mode)
    wheels: list[int] = field(default_factory=list)                  # received
    measure_from_ns: int = 0


def command_offset(commands: list[tuple[int, int]], wheels: list[int],
                   *, search: int = 40) -> int | None:
    """The offset o pairing wheel command k with cmd_vel k + o (see the module docstring)."""
    best: tuple[float, int] | None = None
    for offset in range(-search, search + 1):
        gaps = [wheels[k] - commands[k + offset][1] for k in range(len(wheels))
                if 0 <= k + offset < len(commands)]
        if len(gaps) < max(10, len(wheels) // 2) or min(gaps) <= 0:
            continue
        gaps.sort()
        median = gaps[len(gaps) // 2]
        if best is None or median < best[0]:
            best = (median, offset)
    return None if best is None else best[1]


@dataclass
class LatencySamples:
    """Per-window latency samples (us), by figure."""

    joy_to_command: list[float] = field(default_factory=list)
    arrival_to_command: list[float] = field(default_factory=list)
    tick_to_command: list[float] = field(default_factory=list)
    joy_to_intent: list[float] = field(default_factory=list)
    chain_without_wait: list[float] = field(default_factory=list)
    tick_to_cmd_vel: list[float] = field(default_factory=list)
    cmd_vel_to_command: list[float] = field(default_factory=list)
    dropped_windows: int = 0


def window_latencies(window: GraphWindow, samples: LatencySamples) -> None:
    """Attribute the window's commands to ticks and inputs; append the samples (us)."""
    from epc_ros_msgs.msg import ElasticState

    offset = command_offset(window.commands, window.wheels)
    if offset is None:
        samples.dropped_windows += 1
        return
    counted_modes = (ElasticState.GUIDED, ElasticState.ELASTIC)
    first_tick_of_input: dict[int, tuple[int, int]] = {}
    for k, received_ns in enumerate(window.wheels):
        if not 0 <= k + offset < len(window.commands):
            continue
        cmd_vel_received_ns, tick_ns = window.commands[k + offset]
        state = window.states.get(tick_ns)
        if state is None or tick_ns < window.measure_from_ns or state[1] not in counted_modes:
            continue
        input_ns = state[0]
        samples.tick_to_command.append((received_ns - tick_ns) / 1e3)
        samples.tick_to_cmd_vel.append((cmd_vel_received_ns - tick_ns) / 1e3)
        samples.cmd_vel_to_command.append((received_ns - cmd_vel_received_ns) / 1e3)
        if input_ns in window.joy_sent and input_ns not in first_tick_of_input:
            first_tick_of_input[input_ns] = (tick_ns, received_ns)
    for input_ns, (tick_ns, received_ns) in first_tick_of_input.items():
        samples.joy_to_command.append((received_ns - input_ns) / 1e3)
        intent_ns = window.intent_received.get(input_ns)
        if intent_ns is not None:
            samples.arrival_to_command.append((received_ns - intent_ns) / 1e3)
            samples.joy_to_intent.append((intent_ns - input_ns) / 1e3)
            samples.chain_without_wait.append(
                ((intent_ns - input_ns) + (received_ns - tick_ns)) / 1e3)


class Probe:
    """The bench's rclpy side: the joystick and odometry it plays, what it hears back."""

    def __init__(self) -> None:
        import rclpy
        from epc_ros_msgs.msg import ElasticState, UserIntent
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Joy
        from std_msgs.msg import Float64MultiArray

        from epc_ros.ros_io.node_main import create_executor
        from epc_ros.ros_io.qos import COMMAND, STREAM

        rclpy.init(args=[])
        self.graph_node = rclpy.create_node("bench_graph_probe")
        self.floor_node = rclpy.create_node("bench_floor_probe")
        # The input and driver nodes' executor (events unless $EPC_ROS_EXECUTOR), twice: a
        # floor window spins only the floor's node, so the idle graph's messages wait in
        # their queues (and are discarded) instead of disturbing the floor.
        self.graph_executor = create_executor()
        self.graph_executor.add_node(self.graph_node)
        self.floor_executor = create_executor()
        self.floor_executor.add_node(self.floor_node)
        self.window = GraphWindow()
        self.floor_samples: list[tuple[int, int]] = []
        node = self.graph_node
        self.joy_publisher = node.create_publisher(Joy, names.JOY, STREAM)
        self.odometry_publisher = node.create_publisher(Odometry, names.ODOM, STREAM)
        node.create_subscription(UserIntent, names.USER_INTENT, self.on_intent, STREAM)
        node.create_subscription(TwistStamped, names.CMD_VEL, self.on_command, COMMAND)
        node.create_subscription(ElasticState, names.ELASTIC_STATE, self.on_state, STREAM)
        node.create_subscription(Float64MultiArray, names.WHEEL_COMMANDS,
                                 self.on_wheels, COMMAND)
        self.floor_node.create_subscription(TwistStamped, "bench/floor", self.on_floor, STREAM)
        self.joy = Joy()
        self.joy.axes = [0.0, 0.0]
        self.odometry = Odometry()
        self.odometry.header.frame_id = names.ODOM_FRAME
        self.odometry.child_frame_id = "base_link"
        self.odometry.pose.pose.position.x = 1.0
        self.odometry.pose.pose.orientation.w = 1.0
        self.random = random.Random(6)

    # callbacks: receive time first, before anything else
    def on_intent(self, message) -> None:
        received_ns = time.time_ns()
        self.window.intent_received[_stamp_ns(message.header.stamp)] = received_ns

    def on_command(self, message) -> None:
        self.window.commands.append((time.time_ns(), _stamp_ns(message.header.stamp)))

    def on_state(self, message) -> None:
        self.window.states[_stamp_ns(message.header.stamp)] = (
            _stamp_ns(message.input_stamp), message.mode)

    def on_wheels(self, message) -> None:
        self.window.wheels.append(time.time_ns())

    def on_floor(self, message) -> None:
        self.floor_samples.append((_stamp_ns(message.header.stamp), time.time_ns()))

    # windows
    def wait_for_graph(self, floor_publisher_started: bool) -> bool:
        node = self.graph_node

        def ready() -> bool:
            return (self.joy_publisher.get_subscription_count() > 0
                    and self.odometry_publisher.get_subscription_count() > 0
                    and node.count_publishers(names.WHEEL_COMMANDS) > 0
                    and node.count_publishers(names.ELASTIC_STATE) > 0
                    and (not floor_publisher_started
                         or self.floor_node.count_publishers("bench/floor") > 0))

        return wait_until(node, self.graph_executor, ready, STARTUP_TIMEOUT_S)

    def graph_window(self) -> GraphWindow:
        """Neutral joystick, then half forward; returns what was seen."""
        from epc_ros.ros_io.conversions import ns_to_stamp

        self.window = GraphWindow()
        start = time.monotonic()
        drive_from = start + NEUTRAL_S
        end = drive_from + DRIVE_S
        self.window.measure_from_ns = time.time_ns() + int((NEUTRAL_S + SETTLE_S) * 1e9)
        next_joy = next_odometry = start
        while True:
            now = time.monotonic()
            if now >= end + TAIL_S:
                break
            if now < end and now >= next_joy:
                self.joy.axes = [0.0, 0.5 if now >= drive_from else 0.0]
                stamp_ns = time.time_ns()
                self.joy.header.stamp = ns_to_stamp(stamp_ns)
                self.joy_publisher.publish(self.joy)
                if now >= drive_from:
                    self.window.joy_sent[stamp_ns] = stamp_ns
                next_joy += JOY_MEAN_PERIOD_S * self.random.uniform(0.75, 1.25)
            if now < end and now >= next_odometry:
                self.odometry.header.stamp = ns_to_stamp(time.time_ns() - ODOMETRY_AGE_NS)
                self.odometry_publisher.publish(self.odometry)
                next_odometry += ODOMETRY_PERIOD_S
            wake = min(next_joy, next_odometry) if now < end else end + TAIL_S
            self.graph_executor.spin_once(timeout_sec=max(0.0, min(wake - time.monotonic(),
                                                                   0.01)))
        return self.window

    def floor_window(self) -> list[float]:
        """One-hop latencies (us) of the floor publisher's messages in one window."""
        self.floor_samples = []
        start_ns = time.time_ns()
        end = time.monotonic() + FLOOR_WINDOW_S
        while time.monotonic() < end:
            self.floor_executor.spin_once(timeout_sec=0.01)
        first_ns = start_ns + int(FLOOR_WARMUP_S * 1e9)
        return [(received - sent) / 1e3 for sent, received in self.floor_samples
                if sent >= first_ns]

    def discard_queued(self) -> None:
        """Drain what queued while the other side ran (its samples are not used)."""
        end = time.monotonic() + 0.05
        while time.monotonic() < end:
            self.graph_executor.spin_once(timeout_sec=0.0)
            self.floor_executor.spin_once(timeout_sec=0.0)

    def close(self) -> None:
        import rclpy

        self.graph_executor.shutdown()
        self.floor_executor.shutdown()
        self.graph_node.destroy_node()
        self.floor_node.destroy_node()
        rclpy.try_shutdown()


def executor_label() -> str:
    """The executors in use: $EPC_ROS_EXECUTOR for all, else each node's own choice."""
    forced = os.environ.get("EPC_ROS_EXECUTOR", "")
    return forced or "single (controller: events)"


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


# ------------------------------------------------------------------------------ main
def hop_bar(name: str, stats: Stats, floor: Stats, hops: int, report: Report) -> None:
    allowed_p50 = hops * floor.median + BAR_P50_US
    allowed_p99 = hops * floor.p99 + BAR_P99_US
    report.add(name, "us", stats,
               reference=f"{hops} x floor = {hops * floor.median:.0f} / "
                         f"{hops * floor.p99:.0f} us (p50/p99)",
               bar=f"p50 <= {allowed_p50:.0f}, p99 <= {allowed_p99:.0f} us",
               passed=stats.median <= allowed_p50 and stats.p99 <= allowed_p99,
               note=f"excess over hops x floor: {stats.median - hops * floor.median:+.0f} us "
                    f"p50, {stats.p99 - hops * floor.p99:+.0f} us p99")


def main(argv: list[str]) -> int:
    if argv[:1] == ["--floor-publisher"]:
        return run_floor_publisher(float(argv[1]))
    claim_bench_domain()
    run_dir = Path(tempfile.mkdtemp(prefix="epc_bench_graph_latency_"))
    (run_dir / "path.yaml").write_text(LINE_PATH)
    params_file = write_params_file(run_dir, {
        "controller": {"node.lockstep": False, "node.path_file": str(run_dir / "path.yaml"),
                       "control_rate_hz": CONTROL_RATE_HZ},
        "driver": {"lockstep": False},
    })
    processes = NodeProcesses(run_dir)
    report = Report("graph_latency", "Latency through the realtime graph (joy -> input -> "
                    "controller -> driver) over DDS, against the one-hop floor")
    probe = None
    try:
        for name in GRAPH_NODES:
            processes.start(name, [executable(name), "--ros-args", "--params-file",
                                   str(params_file)])
        processes.start("floor_publisher", [sys.executable, str(Path(__file__).resolve()),
                                            "--floor-publisher", str(FLOOR_RATE_HZ)])
        probe = Probe()
        if not probe.wait_for_graph(floor_publisher_started=True) or processes.dead():
            for name in processes.dead() or list(processes.processes):
                print(f"--- {name} log:\n{processes.log_tail(name)}", file=sys.stderr)
            raise RuntimeError("the graph did not come up")
        samples = LatencySamples()

        def graph_side() -> list[float]:
            processes.pause("floor_publisher")
            probe.discard_queued()
            window_latencies(probe.graph_window(), samples)
            return []

        def floor_side() -> list[float]:
            processes.resume("floor_publisher")
            probe.discard_queued()
            return probe.floor_window()

        floor_side()  # warm-up: DDS matched, queues flowing
        graph_side()
        samples = LatencySamples()
        floor = summarize(alternate({"graph": graph_side, "floor": floor_side},
                                    repetitions=REPETITIONS)["floor"])
        note = "receive time in the probe's callback; VM shared with other runs (noisy)"
        report.add("one-hop floor (bare rclpy, TwistStamped)", "us", floor,
                   reference=f"receiver on the {executor_label()} executor, QoS STREAM",
                   note=note)
        if samples.dropped_windows:
            report.add("graph windows dropped (no command offset fits)", "windows",
                       float(samples.dropped_windows), passed=False)
        period_us = 1e6 / CONTROL_RATE_HZ
        report.add("joy -> driver command (first tick using it)", "us",
                   summarize(samples.joy_to_command),
                   reference=f"4 x floor = {4 * floor.median:.0f} us + the wait for the next "
                             f"tick (0..{period_us:.0f} us at {CONTROL_RATE_HZ:.0f} Hz)")
        report.add("input arrival -> driver command", "us",
                   summarize(samples.arrival_to_command),
                   reference=f"2 x floor = {2 * floor.median:.0f} us + the wait for the tick")
        report.add("joy -> user_intent (input node, 2 hops)", "us",
                   summarize(samples.joy_to_intent),
                   reference=f"2 x floor = {2 * floor.median:.0f} us")
        report.add("breakdown: tick -> cmd_vel at the probe (1 hop)", "us",
                   summarize(samples.tick_to_cmd_vel),
                   reference=f"floor {floor.median:.0f} us", note="the controller's tick + 1 hop")
        report.add("breakdown: cmd_vel -> driver command, both at the probe", "us",
                   summarize(samples.cmd_vel_to_command),
                   note="the driver's callback + 1 hop (the driver and the probe get cmd_vel "
                        "alike)")
        hop_bar("tick -> driver command (tick's own path, 2 hops)",
                summarize(samples.tick_to_command), floor, 2, report)
        hop_bar("joy -> driver command without the tick wait (4 hops)",
                summarize(samples.chain_without_wait), floor, 4, report)
    finally:
        if probe is not None:
            probe.close()
        codes = processes.stop_all()
    unclean = {name: code for name, code in codes.items() if code not in (0,)}
    if unclean:
        print(f"note: exit codes {unclean}", file=sys.stderr)
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
