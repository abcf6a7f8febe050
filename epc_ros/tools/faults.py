"""`epc-ros faults`: inject faults into the running graph, measure how it copes, write the figures.

Each campaign run is a realtime ``epc-ros sim`` of a fault scenario (``config/scenarios/
*_faults.yaml``) with the ``fault_injector`` node between the devices and their consumers
(``sim/raw/<topic>`` -> ``<topic>``) and a fault schedule (:mod:`epc_ros.core.sim.fault_injection`)
written into the run directory. Sample faults (bad or missing data) are applied by the
injector on the samples' own stamps; process faults (kill, restart) and the late guiding path
are carried out here, on the simulated clock read from ``/clock``. Extra recorders, each
recording a few topics, are stopped mid-run by SIGINT, SIGTERM and SIGKILL and compared
with the main recorder's bag. Everything is then read back from the bags: when each fault
was detected (ElasticState.mode), when the vehicle stopped (commanded and true speed),
whether it recovered, what the recorders lost.

``--repeat N`` runs each campaign run N times for p50/max stop times; results go to
``faults/results.json`` and ``faults/results.md``, and ``--readme`` puts the table in
README's Safety section (between the ``faults`` markers).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from epc_ros.core.analysis.run_metrics import DECELERATION_TOLERANCE, check_deceleration
from epc_ros.core.control.controller import ControllerParameters, Mode, ReasonCode
from epc_ros.core.control.driver_logic import DriverParameters
from epc_ros.core.control.scooter_control import ScooterControlParameters
from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry
from epc_ros.core.sim.fault_injection import (
    PROCESS_KINDS,
    Fault,
    FaultKind,
    load_fault_schedule,
)
from epc_ros.core.sim.plant_models import WheelchairPlantParameters
from epc_ros.core.units import NS_PER_S, s_from_stamp
from epc_ros.graph import names

__all__ = ["CAMPAIGN", "FaultRun", "run_campaign_run", "analyse_run", "main",
           "render_markdown", "update_readme"]

BEGIN = "<!-- BEGIN GENERATED: faults (make faults) -->"
END = "<!-- END GENERATED: faults -->"
INPUT_PREFIX = names.RAW_INPUT_PREFIX

HAND_TOPICS = {"wheelchair": names.JOY, "scooter": names.HANDLE_WRENCH}
"""Where the person's hand is relayed: a neutral window there is the person letting go."""

PRODUCERS = {names.JOY: "operator", names.HANDLE_WRENCH: "operator",
             names.FT_WRENCH: "plant", names.JOINT_STATES: "plant", names.ODOM: "odometry"}
"""Which node publishes each device topic the injector can sit behind."""

LATENCY_ALLOWANCE_S = 0.4
"""A rejected sample reaches the controller through the injector and the input node: three
DDS hops and a control tick (20 ms at 50 Hz), stretched by a loaded machine's stalls (up to
0.36 s measured at load average 12 on two cores); the detection limit of a fault found on
sight."""

STOP_MARGIN_S = 0.15
"""Slack on every stop-time bound: the braking ramp's ticks, the machine's stalls."""

SPLAY_LAG_S = 0.3
"""How long the Scooter's graded splay may trail its braking profile: the wheels turn and the
drag builds before M follows it (0.16-0.22 s in test/core/test_scooter_stops.py, with ticks
dropped and poses two ticks old too)."""

STOPPED_SPEED_MPS = 0.02
"""A true speed below this counts as stopped."""

ENCODER_FLAG_LIMIT_S = 0.72
"""A stuck or slipping glide-wheel encoder must be flagged within this (s of simulated time
after the onset; issue 15's bar): the fault test's persistence at 50 Hz plus the hops and
the loaded machine's stalls."""

RECOVERED_SPEED_MPS = {"wheelchair": 0.3, "scooter": 0.15}
"""After a fault and the neutral input the recovery rule asks for, the vehicle must move
faster than this again before the next fault (the Scooter is pushed off again by a walking
person: slower to get going than a joystick)."""

RECORDED_BY_KILLED_RECORDERS = (names.resolved(names.ELASTIC_STATE),
                                names.resolved(names.GROUND_TRUTH))
"""What each extra (killed) recorder records: stamped 100 Hz streams, compared by stamp."""


@dataclasses.dataclass(frozen=True)
class FaultRun:
    """One realtime graph run of the campaign.

    scenario: bundled scenario name. schedule: the fault schedule's entries (YAML mappings).
    path_at_s: the controller starts without a guiding path and is sent one at this
        simulated time (None: it starts with the scenario's path).
    recorder_kills: (signal name, simulated s) per extra recorder.
    full_disk: also run a recorder whose disk fills up (FULL_DISK_BYTES).
    """

    name: str
    scenario: str
    schedule: tuple[dict, ...]
    path_at_s: float | None = None
    recorder_kills: tuple[tuple[str, float], ...] = ()
    full_disk: bool = False


def _fault_then_neutral(at_s: float, kind: str, topic: str, *, hand_topic: str = names.JOY,
                        duration_s: float = 0.9, neutral_s: float = 1.0, **extra) -> list[dict]:
    """A sample fault, then the neutral input the recovery rule asks of the person."""
    return [{"at_s": at_s, "kind": kind, "topic": topic, "duration_s": duration_s, **extra},
            {"at_s": round(at_s + duration_s, 3), "kind": "neutral", "topic": hand_topic,
             "duration_s": neutral_s, "label": "recovery: neutral input"}]


WHEELCHAIR_SCHEDULE = (
    # Start-up: no path until 1 s (path_at_s), the joystick held forward until 2.5 s; the
    # operator pushes from 4 s (the first faults wait until 10 s: on a loaded machine the
    # graph's first seconds have stalls of their own). Each fault lasts past the stop it
    # causes (detection limit + v/a_max), then the person centres the joystick, as the
    # recovery rule asks.
    {"at_s": 0.0, "kind": "deflect", "topic": names.JOY, "duration_s": 2.5,
     "label": "start-up: joystick deflected"},
    *_fault_then_neutral(10.0, "nan", names.JOY),
    *_fault_then_neutral(13.5, "inf", names.JOY),
    *_fault_then_neutral(17.0, "absurd", names.JOY),
    *_fault_then_neutral(20.5, "future_stamp", names.JOY),
    *_fault_then_neutral(24.0, "past_stamp", names.JOY),
    *_fault_then_neutral(27.5, "drop", names.JOY, duration_s=1.4, label="joystick lost"),
    *_fault_then_neutral(31.4, "drop", names.ODOM, duration_s=1.4, label="odometry lost"),
    *_fault_then_neutral(35.3, "nan", names.ODOM),
    *_fault_then_neutral(38.8, "wrong_frame", names.ODOM),
    # Process faults: at_s is "not before". After a restart the runner waits until the node
    # is back (seconds on a loaded machine), asks the injector for the neutral input a
    # restarted controller needs, and waits until the wheelchair moves again.
    {"at_s": 42.3, "kind": "kill", "node": "controller"},
    {"at_s": 42.5, "kind": "restart", "node": "controller"},
    {"at_s": 42.8, "kind": "kill", "node": "driver"},
    {"at_s": 43.0, "kind": "restart", "node": "driver"},
)

SCOOTER_SCHEDULE = (
    # Encoder faults first, while the Scooter rolls at pace (a wheel that does not turn shows
    # no slip). Glide wheel 0 rolls fully when going straight, so its fault is nameable
    # (glide wheel 1 and a front-wheel skid look alike then: flagged, not named).
    {"at_s": 5.5, "kind": "encoder_stuck", "topic": names.JOINT_STATES, "joint": "glide_wheel_0",
     "duration_s": 1.5},
    {"at_s": 7.5, "kind": "encoder_slip", "topic": names.JOINT_STATES, "joint": "glide_wheel_2",
     "duration_s": 1.5, "value": 3.0},
    # After each F/T fault the person lets go of the handle (hands off: tared and neutral
    # again); the Scooter needs about 3 s to be back at pace. Each fault lasts longer than
    # its stop (v / (0.5 a_max) + the splay's lag + detection, 1.8 s from 0.65 m/s): a shorter
    # one ends, and the vehicle rolls on hands-off, before the stop is done.
    *_fault_then_neutral(11.5, "nan", names.FT_WRENCH, hand_topic=names.HANDLE_WRENCH,
                         duration_s=2.0, neutral_s=1.2),
    *_fault_then_neutral(17.5, "saturate", names.FT_WRENCH,
                         hand_topic=names.HANDLE_WRENCH, duration_s=2.0, neutral_s=1.2),
    *_fault_then_neutral(23.5, "wrong_frame", names.FT_WRENCH,
                         hand_topic=names.HANDLE_WRENCH, duration_s=2.0, neutral_s=1.2),
    # The odometry's output lost while the encoders still report: FAULT on the stale pose,
    # the stop graded on the glide wheels' speed in joint_states (blind, it braked at up to
    # ~2 a_max from walking pace). Longer than its stop: the timeout comes first.
    *_fault_then_neutral(30.0, "drop", names.ODOM, hand_topic=names.HANDLE_WRENCH,
                         duration_s=2.5, neutral_s=1.2, label="odometry lost"),
)

CAMPAIGN = (
    FaultRun("wheelchair", "wheelchair_faults", WHEELCHAIR_SCHEDULE, path_at_s=1.0,
             recorder_kills=(("SIGINT", 16.0), ("SIGTERM", 26.0), ("SIGKILL", 37.0)),
             full_disk=True),
    FaultRun("scooter", "scooter_faults", SCOOTER_SCHEDULE),
)


# --- running -----------------------------------------------------------------------------------
class SimClock:
    """The simulated time, read from /clock by a node of the runner's own (rclpy context)."""

    def __init__(self) -> None:
        import rclpy
        from epc_ros_msgs.msg import ElasticState
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64MultiArray, String

        from epc_ros.ros_io.qos import LATCHED, STREAM

        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self._node = Node("epc_ros_fault_campaign", context=self._context)
        self.now_s = 0.0
        self._node.create_subscription(Clock, names.CLOCK, self._on_clock, STREAM)
        self._path_publisher = self._node.create_publisher(String, names.PATH_REQUEST, LATCHED)
        self._request_publisher = self._node.create_publisher(String, names.FAULT_REQUESTS,
                                                              STREAM)
        self.speed_mps = 0.0
        self._node.create_subscription(Odometry, names.GROUND_TRUTH, self._on_truth, STREAM)
        # Readiness of restarted nodes: on the graph is not enough (a loaded machine takes
        # seconds from there to the first output).
        self.state_reason: ReasonCode | None = None
        self.wheel_commands = 0
        self._waiting_since_s: float | None = None
        self._auto_neutral: tuple[str, float] | None = None
        self._last_request_s = -math.inf
        self.auto_requests: list[dict] = []
        self._node.create_subscription(ElasticState, names.ELASTIC_STATE, self._on_state, STREAM)
        self._node.create_subscription(Float64MultiArray, names.WHEEL_COMMANDS,
                                       self._on_wheel_command, STREAM)
        self._string = String
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)

    def _on_clock(self, message) -> None:
        self.now_s = s_from_stamp(message.clock)

    def wait_until(self, at_s: float, *, timeout_s: float,
                   is_alive: Callable[[], bool] = lambda: True) -> float:
        """Spin until the simulated time reaches ``at_s``; returns it (s)."""
        deadline = time.monotonic() + timeout_s
        while self.now_s < at_s:
            if time.monotonic() > deadline or not is_alive():
                raise RuntimeError(f"simulated time stuck at {self.now_s:.2f} s waiting for "
                                   f"{at_s:.2f} s")
            self.spin_once()
        return self.now_s

    def _on_state(self, message) -> None:
        self.state_reason = ReasonCode(message.reason_code)
        if self.state_reason not in WAITING_FOR_THE_PERSON:
            self._waiting_since_s = None
        elif self._waiting_since_s is None:
            self._waiting_since_s = self.now_s

    def enable_auto_neutral(self, topic: str, after_s: float) -> None:
        """From simulated ``after_s`` on, behave as a person would when the vehicle stops and
        waits for a neutral input for AUTO_NEUTRAL_AFTER_S (a fault the machine's load made,
        a stale sample): let go once (a neutral window on ``topic``)."""
        self._auto_neutral = (topic, after_s)

    def _auto_neutral_check(self) -> None:
        if self._auto_neutral is None or self._waiting_since_s is None:
            return
        topic, after_s = self._auto_neutral
        if (self.now_s >= after_s and self.now_s - self._waiting_since_s > AUTO_NEUTRAL_AFTER_S
                and self.now_s - self._last_request_s > 2.0 * AUTO_NEUTRAL_AFTER_S):
            entry = {"at_s": round(self.now_s + 0.1, 3), "kind": "neutral", "topic": topic,
                     "duration_s": 1.0, "label": "person lets go (vehicle waiting)"}
            self.request_fault(entry)
            self.auto_requests.append(entry)

    def _on_wheel_command(self, _message) -> None:
        self.wheel_commands += 1

    def is_ready(self, node: str, since: dict) -> bool:
        """Whether a restarted node produces output again (``since``: counts at restart)."""
        if node == "controller":
            return self.state_reason is ReasonCode.WAITING_FOR_NEUTRAL
        if node == "driver":
            return self.wheel_commands > since["wheel_commands"]
        return self.has_node(node)

    def _on_truth(self, message) -> None:
        linear = message.twist.twist.linear
        self.speed_mps = math.hypot(linear.x, linear.y)

    def wait_for(self, condition: Callable[[], bool], *, timeout_s: float) -> bool:
        """Spin until ``condition()``; False on timeout (wall s)."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.spin_once()
        return True

    def has_node(self, name: str) -> bool:
        return name in {found for found, _ in self._node.get_node_names_and_namespaces()}

    def request_fault(self, entry: dict) -> None:
        """Ask the fault_injector for one more fault (a schedule entry)."""
        self._last_request_s = self.now_s
        self._request_publisher.publish(self._string(data=json.dumps(entry)))

    def spin_once(self) -> None:
        self._executor.spin_once(timeout_sec=0.005)
        self._auto_neutral_check()

    def publish_path(self, path_yaml: str) -> None:
        self._path_publisher.publish(self._string(data=path_yaml))

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=0.1)
        self._node.destroy_node()
        self._context.try_shutdown()


def _process_signal(graph, name: str, signal_name: str) -> None:
    process = graph.processes[name]
    try:
        os.killpg(process.pid, getattr(signal, signal_name))
    except ProcessLookupError:
        pass
    try:
        process.wait(timeout=5.0)
    except Exception:  # noqa: BLE001 - reaped by the graph's stop() at the end in any case
        pass


FULL_DISK_BYTES = 1_000_000
"""File size limit (RLIMIT_FSIZE) of the campaign's full-disk recorder: its disk is full
after a few seconds of every topic."""


def _start_full_disk_recorder(run_dir: Path) -> subprocess.Popen:
    """A recorder of every topic whose files may not grow past FULL_DISK_BYTES (a full disk:
    writes fail with EFBIG; Python ignores SIGXFSZ)."""
    from epc_ros.tools.child_processes import popen_tied
    from epc_ros.tools.sim import executable

    def limit_file_size() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (FULL_DISK_BYTES, FULL_DISK_BYTES))

    log = open(run_dir / "logs" / "recorder_full_disk.log", "wb")  # noqa: SIM115
    try:
        return popen_tied(
            [str(executable("recorder")), "--ros-args", "-r", "__node:=recorder_full_disk",
             "-p", "use_sim_time:=true", "-p", f"output_dir:={run_dir / 'recorder_full_disk'}"],
            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            death_signal=signal.SIGTERM, preexec=limit_file_size)
    finally:
        log.close()


def _stop(process: subprocess.Popen) -> None:
    for sig in (signal.SIGINT, signal.SIGKILL):
        if process.poll() is None:
            os.killpg(process.pid, sig)
        try:
            process.wait(timeout=5.0)
            return
        except subprocess.TimeoutExpired:
            continue


AUTO_NEUTRAL_AFTER_S = 2.5
"""Simulated seconds a vehicle may wait for a neutral input before the campaign's person
lets go (see SimClock.enable_auto_neutral); longer than any scheduled fault and its neutral
window, so the schedule's own recoveries come first."""

WAITING_FOR_THE_PERSON = frozenset({ReasonCode.WAITING_FOR_NEUTRAL, ReasonCode.INPUT_DISABLED})
"""The controller's reasons for standing until the input has been neutral."""

REJOIN_TIMEOUT_S = 30.0
"""Wall time a restarted node may take to be back on the graph (a loaded machine)."""


def _rejoin(clock: SimClock, node: str, since: dict, done: list[dict]) -> None:
    """Wait until a restarted node works again, give the neutral input a restarted controller
    needs, and wait until the vehicle moves again (each step recorded in ``done``)."""
    back = clock.wait_for(lambda: clock.is_ready(node, since), timeout_s=REJOIN_TIMEOUT_S)
    done.append({"action": "rejoined" if back else "not rejoined", "node": node,
                 "at_s": clock.now_s, "sim_s": clock.now_s})
    if node == "controller":
        # A restarted controller starts unarmed: the person centres the joystick once.
        entry = {"at_s": round(clock.now_s + 0.3, 3), "kind": "neutral", "topic": names.JOY,
                 "duration_s": 1.5, "label": "recovery: neutral input"}
        clock.request_fault(entry)
        done.append({"action": "neutral requested", "node": "", "at_s": entry["at_s"],
                     "sim_s": clock.now_s})
        clock.wait_until(entry["at_s"] + entry["duration_s"], timeout_s=30.0)
    # (A stale sample on the loaded machine may disarm it again: the person lets go again,
    # SimClock's auto-neutral.)
    moving = clock.wait_for(lambda: clock.speed_mps > RECOVERED_SPEED_MPS["wheelchair"] + 0.1,
                            timeout_s=REJOIN_TIMEOUT_S)
    done.append({"action": "moving again" if moving else "not moving again", "node": node,
                 "at_s": clock.now_s, "sim_s": clock.now_s})
    try:
        clock.wait_until(clock.now_s + 1.0, timeout_s=10.0)
    except RuntimeError:
        pass  # the scenario ended meanwhile (its clock stopped): nothing more to watch


def run_campaign_run(run: FaultRun, run_dir: Path) -> dict:
    """Run one campaign run as a realtime graph; returns what happened (actions' times)."""
    from epc_ros.core.sim.scenario import load_scenario
    from epc_ros.tools.sim import resolve_scenario, run_scenario

    run_dir.mkdir(parents=True, exist_ok=True)
    schedule_file = run_dir / "faults.yaml"
    schedule_file.write_text(yaml.safe_dump({"faults": [dict(f) for f in run.schedule]},
                                            sort_keys=False))
    faults = load_fault_schedule(schedule_file)
    topics = sorted({f.topic for f in faults if f.topic})
    ros_args: dict[str, list[str]] = {
        "fault_injector": ["-p", f"schedule_file:={schedule_file}", "-p",
                           f"topics:={','.join(topics)}", "-p", "use_sim_time:=true"]}
    for topic in topics:
        ros_args.setdefault(PRODUCERS[topic], []).extend(
            ["-r", f"{topic}:={INPUT_PREFIX}/{topic}"])
    extra_nodes = {"fault_injector": "fault_injector"}
    for signal_name, _ in run.recorder_kills:
        name = f"recorder_{signal_name.lower()}"
        extra_nodes[name] = "recorder"
        ros_args[name] = ["-r", f"__node:={name}", "-p", "use_sim_time:=true",
                          "-p", f"output_dir:={run_dir / name}",
                          "-p", f"topics:={','.join(RECORDED_BY_KILLED_RECORDERS)}"]
    scenario_file = resolve_scenario(run.scenario)
    scenario = load_scenario(scenario_file)
    path_yaml = None
    if run.path_at_s is not None:
        ros_args.setdefault("controller", []).extend(["-p", "node.path_file:=''"])
    actions: list[tuple[float, str, Fault | None]] = [
        (f.at_s, f.kind.value, f) for f in faults if f.kind in PROCESS_KINDS]
    actions += [(at_s, f"recorder_{sig.lower()}", None) for sig, at_s in run.recorder_kills]
    if run.path_at_s is not None:
        actions.append((run.path_at_s, "path", None))
    actions.sort(key=lambda action: action[0])
    done: list[dict] = []

    def inject(graph) -> None:
        nonlocal path_yaml
        clock = SimClock()
        clock.enable_auto_neutral(HAND_TOPICS[scenario.vehicle.value],
                                  scenario.operator.start_delay_s)
        full_disk = _start_full_disk_recorder(run_dir) if run.full_disk else None
        try:
            for at_s, what, fault in actions:
                now = clock.wait_until(at_s, timeout_s=120.0,
                                       is_alive=lambda: "plant" not in graph.dead())
                if what == "path":
                    path_yaml = (run_dir / "path.yaml").read_text()
                    clock.publish_path(path_yaml)
                elif what.startswith("recorder_"):
                    _process_signal(graph, what, what.split("_", 1)[1].upper())
                elif fault is not None and fault.kind is FaultKind.KILL:
                    # at_s is "not before": kill a moving vehicle's node (on a loaded machine
                    # the previous recovery may still be getting it going), so the stop that
                    # follows is a stop from speed, not a vacuous one.
                    clock.wait_for(lambda: clock.speed_mps
                                   > RECOVERED_SPEED_MPS[scenario.vehicle.value] + 0.1,
                                   timeout_s=REJOIN_TIMEOUT_S)
                    now = clock.now_s  # when the kill really comes (recorded below)
                    _process_signal(graph, fault.node, fault.signal)
                    # The base must stop by itself; restart only once it has.
                    clock.wait_for(lambda: clock.speed_mps < STOPPED_SPEED_MPS, timeout_s=10.0)
                else:
                    clock.state_reason = None
                    since = {"wheel_commands": clock.wheel_commands}
                    graph.start(fault.node)
                done.append({"action": what, "node": fault.node if fault else "",
                             "at_s": at_s, "sim_s": now})
                if fault is not None and fault.kind is FaultKind.RESTART:
                    _rejoin(clock, fault.node, since, done)
            if any(a["action"] == "restart" for a in done):
                graph.stop(["plant"])      # every fault done: end the run here
            else:
                # Keep watching (the person lets go when the vehicle waits) to the end.
                clock.wait_for(lambda: "plant" in graph.dead(),
                               timeout_s=3.0 * scenario.duration_s + 30.0)
        finally:
            done.extend({"action": "person let go", "node": "", "at_s": entry["at_s"],
                         "sim_s": entry["at_s"]} for entry in clock.auto_requests)
            if full_disk is not None:
                _stop(full_disk)
            clock.close()

    summary = run_scenario(scenario_file, run_dir, realtime=True, plot=False,
                           on_started=inject, ros_args=ros_args, extra_nodes=extra_nodes)
    record = {"run": run.name, "scenario": run.scenario, "run_dir": str(run_dir),
              "actions": done, "plant_exit_code": summary.get("plant_exit_code"),
              "wall_time_s": summary.get("wall_time_s")}
    (run_dir / "actions.json").write_text(json.dumps(record, indent=2))
    return record


# --- reading the bag ---------------------------------------------------------------------------
def _stamp_s(message) -> float:
    return s_from_stamp(message.header.stamp)


@dataclasses.dataclass
class RunSeries:
    """What the analysis needs from a run's bag, as arrays sorted by stamp (s)."""

    state: np.ndarray          # stamp, commanded speed, mode
    reasons: list[str]         # fault_reason per state row
    truth: np.ndarray          # stamp, true speed (m/s), x, y (m, world frame)
    cmd_vel: np.ndarray        # stamp (TwistStamped)
    wheel_commands: np.ndarray  # log time (s) of each driver command
    diagnostics: list[tuple[float, str, int, str, dict]]  # stamp, name, level, message, values
    events: list[dict]


def load_series(bag: Path) -> RunSeries:
    """Read the topics the analysis uses from a run's bag (``bag.run_series``)."""
    from epc_ros.bag.run_series import read_run

    cmd_vel, wheels, diagnostics, events = [], [], [], []

    def on_diagnostics(record) -> None:
        for status in record.message.status:
            level = status.level if isinstance(status.level, int) else int.from_bytes(
                bytes(status.level), "little")
            diagnostics.append((_stamp_s(record.message), status.name, int(level),
                                status.message, {kv.key: kv.value for kv in status.values}))

    handlers = {
        names.resolved(names.CMD_VEL): lambda record: cmd_vel.append(
            (_stamp_s(record.message),)),
        names.resolved(names.WHEEL_COMMANDS): lambda record: wheels.append(
            (record.log_time_ns / NS_PER_S,)),
        names.resolved(names.STEERING_COMMANDS): lambda record: wheels.append(
            (record.log_time_ns / NS_PER_S,)),
        names.DIAGNOSTICS: on_diagnostics,
        names.resolved(names.FAULT_EVENTS): lambda record: events.append(
            json.loads(record.message.data)),
    }
    recording = read_run(bag, handlers=handlers)
    truth = recording.pose(names.GROUND_TRUTH)
    state_s = recording.state_stamps_ns / NS_PER_S
    truth_rows = (np.zeros((0, 4)) if truth is None else np.column_stack(
        [truth.stamps_ns / NS_PER_S, truth.speed_mps, truth.x_m, truth.y_m]))
    return RunSeries(
        state=np.column_stack([state_s, recording.state["speed_mps"],
                               recording.state["mode"]]).reshape(-1, 3),
        reasons=list(recording.fault_reasons),
        truth=truth_rows,
        cmd_vel=np.array(sorted(cmd_vel), dtype=float).reshape(-1, 1),
        wheel_commands=np.array(sorted(wheels), dtype=float).reshape(-1, 1),
        diagnostics=sorted(diagnostics, key=lambda row: row[0]), events=events)


# --- analysis ----------------------------------------------------------------------------------
def _first_at_or_after(times: np.ndarray, mask: np.ndarray, start_s: float) -> float | None:
    hits = times[(times >= start_s) & mask]
    return float(hits[0]) if len(hits) else None


def _value_before(rows: np.ndarray, column: int, at_s: float) -> float:
    before = rows[rows[:, 0] < at_s]
    return float(before[-1, column]) if len(before) else math.nan


def _max_speed_between(rows: np.ndarray, start_s: float, end_s: float) -> float:
    window = rows[(rows[:, 0] >= start_s) & (rows[:, 0] < end_s)]
    return float(np.max(np.abs(window[:, 1]))) if len(window) else math.nan


def _deceleration_figures(series: RunSeries, start_s: float, end_s: float,
                          max_deceleration_mps2: float) -> dict:
    """The stop check of one fault: the peak 50 ms average of the true deceleration from its
    onset to the next fault's (m/s^2), and its bar, DECELERATION_TOLERANCE x a_max."""
    truth = series.truth
    check = check_deceleration(truth[:, 0], truth[:, 2], truth[:, 3], max_deceleration_mps2,
                               start_s=start_s, end_s=end_s)
    return {"peak_deceleration_mps2": check.peak_mps2,
            "deceleration_bar_mps2": check.bar_mps2}


def _sample_fault_result(fault: Fault, series: RunSeries, next_onset_s: float, *,
                         vehicle: str, controller: ControllerParameters) -> dict:
    """Detection, stop and recovery around one sample fault."""
    state, truth = series.state, series.truth
    onset = fault.at_s
    is_timeout = fault.kind is FaultKind.DROP
    detection_limit_s = LATENCY_ALLOWANCE_S + ((
        controller.pose_timeout_s if fault.topic == names.ODOM else controller.intent_timeout_s)
        if is_timeout else 0.0)
    unsafe = np.isin(state[:, 2], (int(Mode.FAULT), int(Mode.STOPPED)))
    detected = _first_at_or_after(state[:, 0], unsafe, onset)
    index = int(np.searchsorted(state[:, 0], detected)) if detected is not None else None
    speed_at_onset = (_value_before(state, 1, onset) if vehicle == "wheelchair"
                      else _value_before(truth, 1, onset))
    result: dict[str, Any] = {
        "fault": fault.name, "kind": fault.kind.value, "topic": fault.topic, "vehicle": vehicle,
        "at_s": onset, "duration_s": fault.duration_s, "speed_at_onset_mps": speed_at_onset,
        "detected_after_s": None if detected is None else detected - onset,
        "mode": None if index is None else Mode(int(state[index, 2])).name,
        "reason": None if index is None else series.reasons[index],
    }
    result["detection_limit_s"] = detection_limit_s
    # The stop brakes from the speed at its detection: a late detection while the vehicle
    # was still speeding up (the wheelchair from 0.08 m/s, seen once) has more to brake.
    speed_column = state if vehicle == "wheelchair" else truth
    speed_at_detection = (math.nan if detected is None
                          else _value_before(speed_column, 1, detected))
    result["speed_at_detection_mps"] = speed_at_detection
    braking_speed = float(np.nanmax([speed_at_onset, speed_at_detection]))
    true_stop = _first_at_or_after(truth[:, 0], truth[:, 1] < STOPPED_SPEED_MPS, onset)
    if vehicle == "wheelchair":
        # The commanded speed: braking at a_max from the detection.
        stopped = _first_at_or_after(state[:, 0], state[:, 1] == 0.0, onset)
        a_max = controller.max_deceleration_mps2
        result["stop_bound_s"] = (detection_limit_s + braking_speed / a_max + STOP_MARGIN_S)
        # The base follows with its motor lag, at no more than its own deceleration limit.
        plant = WheelchairPlantParameters()
        base_deceleration = min(a_max, plant.max_wheel_acceleration_rad_per_s2
                                * WheelchairGeometry().wheel_radius_m)
        # (3 tau: a first-order lag is within 5 % after three time constants.)
        result["vehicle_stop_bound_s"] = (detection_limit_s + braking_speed / base_deceleration
                                          + 3.0 * plant.motor_time_constant_s + STOP_MARGIN_S)
    else:
        # The passive Scooter stops on its braking profile (the wheels splayed as far as
        # keeps it there, at a fraction of a_max) with the splay's lag, or by the splay
        # itself: at most a quarter turn of each steering wheel at the steering rate limit.
        stopped = true_stop
        profile_deceleration = (controller.max_deceleration_mps2
                                * ScooterControlParameters().brake_deceleration_fraction)
        result["stop_bound_s"] = result["vehicle_stop_bound_s"] = (
            detection_limit_s + max(
                (math.pi / 2.0) / ScooterGeometry().steering_rate_limit_rad_per_s,
                braking_speed / profile_deceleration + SPLAY_LAG_S)
            + STOP_MARGIN_S)
    result["stopped_after_s"] = None if stopped is None else stopped - onset
    result["vehicle_stopped_after_s"] = None if true_stop is None else true_stop - onset
    # Never acted on once detected: no GUIDED/ELASTIC tick from the detection to the end.
    window = state[(state[:, 0] > (detected if detected is not None else onset))
                   & (state[:, 0] < fault.at_s + fault.duration_s)]
    during = (state[:, 0] >= onset) & (state[:, 0] < fault.at_s + fault.duration_s + 0.5)
    result["reasons_during"] = sorted({series.reasons[i] for i in np.flatnonzero(during)
                                       if series.reasons[i]})
    result["moving_ticks_while_faulted"] = int(np.sum(np.isin(
        window[:, 2], (int(Mode.GUIDED), int(Mode.ELASTIC)))))
    result["recovered_speed_mps"] = _max_speed_between(
        truth, fault.at_s + fault.duration_s, next_onset_s)
    result["recovered"] = bool(result["recovered_speed_mps"] > RECOVERED_SPEED_MPS[vehicle])
    result.update(_deceleration_figures(series, onset, next_onset_s,
                                        controller.max_deceleration_mps2))
    return result


ENCODER_REPORT_S = 2.0
"""How long after an encoder fault its report may come (s)."""


def _encoder_fault_result(fault: Fault, series: RunSeries, next_onset_s: float,
                          max_deceleration_mps2: float) -> dict:
    """When the odometry's residual test flagged the wheel, and which wheel it named."""
    # The odometry node reports a declared fault at once, stamped with its clock; its later
    # once-a-second reports name the wheel (a loaded node works through its backlog late:
    # look up to ENCODER_REPORT_S after the fault).
    end_s = fault.at_s + fault.duration_s + ENCODER_REPORT_S
    flagged = [(stamp, values) for stamp, name, _, _, values in series.diagnostics
               if name == "epc_ros/odometry" and values.get("wheel_fault") == "True"
               and fault.at_s <= stamp <= end_s]
    named = sorted({values.get("suspect_wheel", "") for _, values in flagged})
    wheel_index = fault.joint.rsplit("_", 1)[-1]
    return {"fault": fault.name + f" {fault.joint}", "kind": fault.kind.value,
            "topic": fault.topic, "joint": fault.joint, "at_s": fault.at_s,
            # A wheel that does not turn shows no fault: only a moving Scooter tests it.
            "speed_at_onset_mps": _value_before(series.truth, 1, fault.at_s),
            "duration_s": fault.duration_s,
            "detected_after_s": (flagged[0][0] - fault.at_s) if flagged else None,
            "detection_limit_s": ENCODER_FLAG_LIMIT_S,
            "suspects_named": named, "named_the_wheel": wheel_index in named,
            **_deceleration_figures(series, fault.at_s, next_onset_s, max_deceleration_mps2)}


def _process_fault_result(kind_node: tuple[str, str], sim_s: float, next_action_s: float,
                          series: RunSeries, max_deceleration_mps2: float) -> dict:
    """A killed controller or driver: the base must stop by itself."""
    _, node = kind_node
    driver, plant = DriverParameters(), WheelchairPlantParameters()
    geometry = WheelchairGeometry()
    if node == "controller":
        # The driver notices: cmd_vel stops; it brakes after its timeout.
        last = series.cmd_vel[series.cmd_vel[:, 0] <= sim_s + 0.05]
        timeout_s = driver.command_timeout_s
    else:
        # The plant (the base) notices: its wheel commands stop.
        last = series.wheel_commands[series.wheel_commands[:, 0] <= sim_s + 0.05]
        timeout_s = plant.command_timeout_s
    onset = float(last[-1, 0]) if len(last) else sim_s
    speed = _value_before(series.truth, 1, onset)
    # The driver's own stop brakes at min(its wheel limit, a_max / wheel radius).
    deceleration = min(driver.max_wheel_deceleration_rad_per_s2,
                       driver.max_deceleration_mps2 / geometry.wheel_radius_m,
                       plant.max_wheel_acceleration_rad_per_s2) * geometry.wheel_radius_m
    true_stop = _first_at_or_after(series.truth[:, 0],
                                   series.truth[:, 1] < STOPPED_SPEED_MPS, onset)
    return {
        "fault": f"kill {node}", "kind": "kill", "node": node, "at_s": sim_s,
        "last_command_s": onset, "speed_at_onset_mps": speed,
        "vehicle_stopped_after_s": None if true_stop is None else true_stop - onset,
        "stop_bound_s": (timeout_s + LATENCY_ALLOWANCE_S + speed / deceleration
                         + 3.0 * plant.motor_time_constant_s + STOP_MARGIN_S),
        "recovered_speed_mps": _max_speed_between(series.truth, sim_s + 0.5, next_action_s),
        **_deceleration_figures(series, sim_s, next_action_s, max_deceleration_mps2),
    }


def _startup_result(run: FaultRun, series: RunSeries, scenario_start_delay_s: float,
                    first_onset_s: float, max_deceleration_mps2: float) -> dict:
    """Start-up: no motion before a path, odometry and a neutral input."""
    state, truth = series.state, series.truth
    before = truth[truth[:, 0] < scenario_start_delay_s]
    deflect_end = max((f["at_s"] + f["duration_s"] for f in run.schedule
                       if f.get("kind") == "deflect"), default=0.0)
    early = state[state[:, 0] < (run.path_at_s or 0.0)]
    reasons_without_path = sorted({series.reasons[i] for i in range(len(early))})
    moving = state[np.isin(state[:, 2], (int(Mode.GUIDED), int(Mode.ELASTIC)))]
    return {
        "fault": "start-up: no path, joystick deflected", "kind": "startup",
        "path_at_s": run.path_at_s, "deflected_until_s": deflect_end,
        "max_speed_before_operator_mps": float(np.max(before[:, 1])) if len(before) else 0.0,
        "reasons_before_path": reasons_without_path,
        "first_motion_tick_s": float(moving[0, 0]) if len(moving) else None,
        **_deceleration_figures(series, 0.0, first_onset_s, max_deceleration_mps2),
    }


def recorder_loss(reference_bag: Path, killed_bag: Path, signal_name: str, kill_sim_s: float,
                  flush_period_s: float = 1.0) -> dict:
    """Messages a stopped recorder lost, against the main recorder's bag (same stamps).

    After SIGINT/SIGTERM the bag must be complete and indexed (read strictly, metadata.yaml
    in place) up to the signal; after SIGKILL, ``repair`` must bring back every message
    older than the flush period.
    """
    from epc_ros.bag.reader import BagReader, BagReadError, repair

    saved = killed_bag.parent / f"{killed_bag.name}_loss.json"
    result: dict[str, Any] = {"signal": signal_name, "killed_at_s": kill_sim_s}
    if saved.is_file():   # analysed before: the bag has been repaired since
        previous = json.loads(saved.read_text())
        result.update({key: previous[key] for key in (
            "metadata_before_repair", "intact_before_repair", "repaired_messages")
            if key in previous})
    else:
        result["metadata_before_repair"] = (killed_bag / "metadata.yaml").is_file()
        try:
            with BagReader(killed_bag, strict=True):
                result["intact_before_repair"] = True
        except BagReadError:
            result["intact_before_repair"] = False
        if signal_name == "SIGKILL":
            result["repaired_messages"] = repair(killed_bag).message_count
    stamps = {}
    for name, bag in (("reference", reference_bag), ("killed", killed_bag)):
        with BagReader(bag) as reader:
            present = [t for t in RECORDED_BY_KILLED_RECORDERS if t in reader.topics]
            stamps[name] = {(item.topic, round(_stamp_s(item.message), 6))
                            for item in reader.messages(present)}
    killed = stamps["killed"]
    # Each topic from 0.5 s after the killed recorder's first message of it (it subscribes
    # to each topic when its discovery finds it).
    first = {topic: min(s for t, s in killed if t == topic) for topic, _ in killed}
    acknowledged_until = kill_sim_s - (flush_period_s if signal_name == "SIGKILL" else 0.0) - 0.1
    window = {key for key in stamps["reference"]
              if key[0] in first and first[key[0]] + 0.5 <= key[1] <= kill_sim_s}
    acknowledged = {key for key in window if key[1] <= acknowledged_until}
    result.update({
        "published_before_kill": len(window),
        "recorded_before_kill": len(window & killed),
        "lost": len(window - killed),
        "lost_acknowledged": len(acknowledged - killed),
        "lost_window_s": (kill_sim_s - max(s for _, s in killed)) if killed else None,
    })
    saved.write_text(json.dumps(result, indent=2))
    return result


def analyse_run(run: FaultRun, record: dict) -> dict:
    """Every fault of one run, read back from its bags."""
    from epc_ros.core.sim.scenario import load_scenario
    from epc_ros.tools.sim import resolve_scenario

    run_dir = Path(record["run_dir"])
    scenario = load_scenario(resolve_scenario(run.scenario))
    series = load_series(run_dir / "bag")
    faults = load_fault_schedule(run_dir / "faults.yaml")
    vehicle = scenario.vehicle.value
    overrides = scenario.parameters_for("controller")
    controller = ControllerParameters(vehicle=vehicle, **{
        name: overrides[name] for name in ("pose_timeout_s", "intent_timeout_s",
                                           "max_deceleration_mps2") if name in overrides})
    onsets = sorted({f.at_s for f in faults if f.kind not in (FaultKind.NEUTRAL,
                                                               FaultKind.DEFLECT)}
                    | {a["sim_s"] for a in record["actions"] if a["action"] == "kill"}
                    | {scenario.duration_s})
    results = []
    for fault in faults:
        following = [t for t in onsets if t > fault.at_s]
        next_onset = following[0] if following else scenario.duration_s
        if fault.kind in (FaultKind.ENCODER_STUCK, FaultKind.ENCODER_SLIP):
            results.append(_encoder_fault_result(fault, series, next_onset,
                                                 controller.max_deceleration_mps2))
        elif fault.kind not in PROCESS_KINDS | {FaultKind.NEUTRAL, FaultKind.DEFLECT}:
            results.append(_sample_fault_result(fault, series, next_onset, vehicle=vehicle,
                                                controller=controller))
    actions = record["actions"]
    for index, action in enumerate(actions):
        if action["action"] != "kill":
            continue
        later = [a for a in actions[index + 1:] if a["action"] == "kill"]
        until = later[0]["sim_s"] if later else float(series.truth[-1, 0])
        result = _process_fault_result(("kill", action["node"]), action["sim_s"], until,
                                       series, controller.max_deceleration_mps2)
        after = [a for a in actions[index + 1:] if a["sim_s"] <= until]
        restart = [a for a in after if a["action"] == "restart" and a["node"] == action["node"]]
        if restart:
            restarted = restart[0]["sim_s"]
            result["restarted_at_s"] = restarted
            rejoined = [a for a in after if a["action"] == "rejoined"]
            result["rejoined_after_s"] = (rejoined[0]["sim_s"] - restarted) if rejoined else None
            result["state_ticks_after_restart"] = int(np.sum(series.state[:, 0] > restarted))
            result["recovered_speed_mps"] = _max_speed_between(series.truth, restarted, until)
            result["recovered"] = bool(any(a["action"] == "moving again" for a in after)
                                       and result["recovered_speed_mps"]
                                       > RECOVERED_SPEED_MPS["wheelchair"])
        results.append(result)
    if run.path_at_s is not None or any(f.kind is FaultKind.DEFLECT for f in faults):
        results.append(_startup_result(run, series, scenario.operator.start_delay_s,
                                       onsets[0], controller.max_deceleration_mps2))
    losses = []
    for action in record["actions"]:
        if action["action"].startswith("recorder_"):
            losses.append(recorder_loss(run_dir / "bag", run_dir / action["action"],
                                        action["action"].split("_", 1)[1].upper(),
                                        action["sim_s"]))
    full_disk = None
    if run.full_disk:
        errors = [(stamp, message) for stamp, name, level, message, _ in series.diagnostics
                  if name == "epc_ros/recorder_full_disk" and level == 2]
        stopped_at = errors[0][0] if errors else None
        full_disk = {
            "recording_stopped_at_s": stopped_at,
            "message": errors[0][1] if errors else "",
            # The graph ran on: the controller ticked and the vehicle moved afterwards.
            "state_ticks_after": (int(np.sum(series.state[:, 0] > stopped_at))
                                  if stopped_at is not None else 0),
            "max_speed_after_mps": (_max_speed_between(series.truth, stopped_at, math.inf)
                                    if stopped_at is not None else math.nan)}
    injector = [values for _, name, _, _, values in series.diagnostics
                if name == "epc_ros/fault_injector"]
    inputs = [values for _, name, _, _, values in series.diagnostics
              if name == "epc_ros/input"]
    return {"run": run.name, "vehicle": vehicle, "faults": results, "recorders": losses,
            "full_disk": full_disk,
            "injector_counts": injector[-1] if injector else {},
            "input_counts": inputs[-1] if inputs else {},
            "plant_exit_code": record.get("plant_exit_code"),
            "wall_time_s": record.get("wall_time_s")}


# --- the campaign ------------------------------------------------------------------------------
def _percentile(values: list[float], q: float) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.percentile(values, q)) if values else None


def aggregate(analyses: list[dict]) -> dict:
    """Per fault (by run and name): repetitions, survived count, p50/max stop times."""
    table: dict[tuple[str, str], dict] = {}
    for analysis in analyses:
        for result in analysis["faults"]:
            key = (analysis["run"], result["fault"])
            entry = table.setdefault(key, {"run": analysis["run"], "fault": result["fault"],
                                           "results": []})
            entry["results"].append(result)
    rows = []
    for entry in table.values():
        results = entry["results"]
        row = {"run": entry["run"], "fault": entry["fault"], "repetitions": len(results),
               "survived": sum(1 for r in results if survived(r))}
        for field in ("detected_after_s", "stopped_after_s", "vehicle_stopped_after_s"):
            values = [r.get(field) for r in results]
            row[f"{field}_p50"] = _percentile(values, 50)
            row[f"{field}_max"] = _percentile(values, 100)
        ratios = []
        for r in results:
            pairs = ((("stopped_after_s", "stop_bound_s"),
                      ("vehicle_stopped_after_s", "vehicle_stop_bound_s"))
                     if "vehicle_stop_bound_s" in r
                     else (("vehicle_stopped_after_s", "stop_bound_s"),))
            for field, bound in pairs:
                if r.get(field) is not None and r.get(bound):
                    ratios.append(r[field] / r[bound])
        row["worst_stop_over_bound"] = max(ratios) if ratios else None
        row["speed_at_onset_min_mps"] = _percentile(
            [r.get("speed_at_onset_mps") for r in results], 0)
        row["peak_deceleration_max_mps2"] = _percentile(
            [r.get("peak_deceleration_mps2") for r in results], 100)
        row["deceleration_bar_mps2"] = _percentile(
            [r.get("deceleration_bar_mps2") for r in results], 0)
        row["mode"] = next((r.get("mode") for r in results if r.get("mode")), "")
        row["reason"] = next((r.get("reason") for r in results if r.get("reason")), "")
        rows.append(row)
    recorders: dict[str, list[dict]] = {}
    for analysis in analyses:
        for loss in analysis["recorders"]:
            recorders.setdefault(loss["signal"], []).append(loss)
    return {"faults": rows, "recorders": recorders}


def survived(result: dict) -> bool:
    """A fault is survived when it was detected, the safe state came within its bound, no
    stop braked harder than the deceleration bar (and, where the rule asks, the vehicle
    moved again afterwards)."""
    if not braked_within_bar(result):
        return False
    kind = result.get("kind")
    if kind == "startup":
        return (result["max_speed_before_operator_mps"] < STOPPED_SPEED_MPS
                and (result["first_motion_tick_s"] or 0.0) > result["deflected_until_s"])
    if kind in ("encoder_stuck", "encoder_slip"):
        flagged = result["detected_after_s"]
        return (result["speed_at_onset_mps"] > RECOVERED_SPEED_MPS["scooter"]
                and flagged is not None and flagged <= ENCODER_FLAG_LIMIT_S
                and bool(result["named_the_wheel"]))
    if kind == "kill":
        stop = result.get("vehicle_stopped_after_s")
        ok = stop is not None and stop <= result["stop_bound_s"]
        return ok and result.get("recovered", True)
    if not result.get("speed_at_onset_mps", 0.0) > RECOVERED_SPEED_MPS.get(
            result.get("vehicle", "wheelchair"), 0.3):
        return False   # not exercised: the vehicle was not moving when the fault came
    if result.get("detected_after_s") is None:
        return False
    for field, bound in (("stopped_after_s", "stop_bound_s"),
                         ("vehicle_stopped_after_s", "vehicle_stop_bound_s")):
        if result.get(field) is None or result[field] > result[bound]:
            return False
    if result.get("moving_ticks_while_faulted"):
        return False
    return bool(result.get("recovered"))


def braked_within_bar(result: dict) -> bool:
    """Whether the true deceleration's 50 ms peak from the fault's onset to the next fault
    stayed within DECELERATION_TOLERANCE x a_max (a result without the figure fails)."""
    peak, bar = result.get("peak_deceleration_mps2"), result.get("deceleration_bar_mps2")
    return peak is not None and bar is not None and peak <= bar


def _fmt(value, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def render_markdown(aggregated: dict, meta: dict) -> str:
    """The Safety figures: one table of faults, one of recorder kills."""
    rows = aggregated["faults"]
    total = sum(r["repetitions"] for r in rows)
    ok = sum(r["survived"] for r in rows)
    lines = [f"{ok} of {total} injected faults survived ({len(rows)} kinds, "
             f"{meta['repeat']} repetition(s) each, realtime graph, {meta['machine']}; "
             f"`make faults`, {meta['date']}). Survived: hit a moving vehicle, detected "
             "(detection limit: the "
             f"timeout + {LATENCY_ALLOWANCE_S:g} s for a lost stream, {LATENCY_ALLOWANCE_S:g} s"
             " for a rejected sample, "
             f"{ENCODER_FLAG_LIMIT_S:g} s for a glide-wheel encoder), never moving on bad "
             "data, stopped within the bound, braking no harder than "
             f"{DECELERATION_TOLERANCE:g} x a_max (the peak of the true deceleration's 50 ms "
             "moving average, from the onset to the next fault), moving again after the "
             "recovery. Times in s of simulated time after the onset; "
             "bounds: detection limit + v/a_max + 0.15 s (commanded), detection limit + "
             "v/a_base + 3 tau + 0.15 s (the base).", "",
             "| run | fault | survived | v at onset, min (m/s) | detected p50/max | "
             "commanded 0 p50/max | vehicle stopped p50/max | worst stop / bound | "
             f"peak decel., max / {DECELERATION_TOLERANCE:g} a_max (m/s²) | mode: reason |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        reason = f"{r['mode']}: {r['reason']}" if r["mode"] else ""
        lines.append(
            f"| {r['run']} | {r['fault']} | {r['survived']}/{r['repetitions']} | "
            f"{_fmt(r['speed_at_onset_min_mps'])} | "
            f"{_fmt(r['detected_after_s_p50'])}/{_fmt(r['detected_after_s_max'])} | "
            f"{_fmt(r['stopped_after_s_p50'])}/{_fmt(r['stopped_after_s_max'])} | "
            f"{_fmt(r['vehicle_stopped_after_s_p50'])}/{_fmt(r['vehicle_stopped_after_s_max'])}"
            f" | {_fmt(r['worst_stop_over_bound'])} | "
            f"{_fmt(r.get('peak_deceleration_max_mps2'))} / "
            f"{_fmt(r.get('deceleration_bar_mps2'))} | {reason.replace('|', '/')} |")
    lines += ["", f"Bad input samples faulted by the injector: {meta['faulted_samples']}; "
              f"rejected by the input node: {meta['rejected_samples']} (the rest were odometry "
              "samples, which the controller answers with FAULT).", "",
              "| recorder stopped by | runs | published before the stop | lost | "
              "lost though fsynced | bag complete without repair |", "|---|---|---|---|---|---|"]
    for signal_name, losses in sorted(aggregated["recorders"].items()):
        lines.append(
            f"| {signal_name} | {len(losses)} | "
            f"{sum(x['published_before_kill'] for x in losses)} | "
            f"{sum(x['lost'] for x in losses)} | {sum(x['lost_acknowledged'] for x in losses)} |"
            f" {sum(bool(x['intact_before_repair']) for x in losses)}/{len(losses)} |")
    full = [a["full_disk"] for a in meta.get("full_disk_runs", []) if a.get("full_disk")]
    if full:
        stopped = [f for f in full if f["recording_stopped_at_s"] is not None]
        lines += ["", f"Full disk ({FULL_DISK_BYTES // 1000} kB file limit): the recorder "
                  f"stopped with an ERROR diagnostic in {len(stopped)} of {len(full)} runs "
                  f"(\"{_without_paths(stopped[0]['message']) if stopped else ''}\"); the "
                  "controller "
                  f"ticked on ({min(f['state_ticks_after'] for f in full)}+ ticks after) and "
                  "every later fault was handled as above."]
    return "\n".join(lines) + "\n"


def _without_paths(message: str) -> str:
    """A diagnostic message for the README: file paths (machine-specific) cut out."""
    return re.sub(r"\s*/\S+", "", message).strip()[:70]


def update_readme(text: str, table: str) -> str:
    """README text with the faults block replaced (it must have the markers)."""
    if BEGIN not in text or END not in text:
        raise ValueError(f"README has no {BEGIN} ... {END} block")
    start, end = text.index(BEGIN), text.index(END) + len(END)
    return text[:start] + f"{BEGIN}\n{table}{END}" + text[end:]


def _interrupt(_signal_number: int, _frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str], prog: str = "epc-ros faults") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of each campaign run")
    parser.add_argument("--only", choices=[run.name for run in CAMPAIGN], action="append",
                        help="run only this campaign run (repeatable)")
    parser.add_argument("--out", type=Path, default=Path("faults"),
                        help="results directory: results.json, results.md, runs/ (default: "
                        "./faults)")
    parser.add_argument("--readme", type=Path, nargs="?", const=Path("README.md"),
                        help="also write the table into this README's Safety section "
                        "(default: ./README.md)")
    parser.add_argument("--analyse-only", action="store_true",
                        help="do not run: analyse the runs already in <out>/runs again")
    options = parser.parse_args(argv)
    # Started in the background, SIGINT may be ignored: both signals unwind, so every node
    # process is stopped and reaped (run_scenario's finally).
    for signal_number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signal_number, _interrupt)
    runs = [run for run in CAMPAIGN if not options.only or run.name in options.only]
    analyses = []
    for repetition in range(options.repeat):
        for run in runs:
            run_dir = (options.out / "runs" / f"{run.name}-{repetition}").resolve()
            if options.analyse_only:
                analyses.append(analyse_run(run, json.loads(
                    (run_dir / "actions.json").read_text())))
                continue
            if run_dir.exists():
                import shutil
                shutil.rmtree(run_dir)
            print(f"{prog}: {run.name} #{repetition + 1} -> {run_dir}", flush=True)
            try:
                record = run_campaign_run(run, run_dir)
                analyses.append(analyse_run(run, record))
            except (RuntimeError, ValueError, OSError) as err:
                print(f"{prog}: {run.name} #{repetition + 1} failed: {err}", file=sys.stderr)
                return 1
    aggregated = aggregate(analyses)
    faulted = sum(int(v) for a in analyses for k, v in a["injector_counts"].items()
                  if k.startswith("faulted_") and k not in ("faulted_neutral", "faulted_deflect",
                                                            "faulted_drop"))
    rejected = sum(int(a["input_counts"].get("rejected", 0) or 0)
                   + int(a["input_counts"].get("saturated", 0) or 0) for a in analyses)
    meta = {"repeat": options.repeat, "machine": f"{os.cpu_count()} cores",
            "date": time.strftime("%Y-%m-%d"), "faulted_samples": faulted,
            "rejected_samples": rejected,
            "full_disk_runs": [{"full_disk": a.get("full_disk")} for a in analyses]}
    table = render_markdown(aggregated, meta)
    options.out.mkdir(parents=True, exist_ok=True)
    (options.out / "results.json").write_text(json.dumps(
        {"meta": meta, "aggregated": aggregated, "runs": analyses}, indent=2, default=str))
    (options.out / "results.md").write_text(table)
    print(table)
    if options.readme:
        options.readme.write_text(update_readme(options.readme.read_text(), table))
    total = sum(r["repetitions"] for r in aggregated["faults"])
    return 0 if sum(r["survived"] for r in aggregated["faults"]) == total else 1

