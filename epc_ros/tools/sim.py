"""`epc-ros sim [SCENARIO] [--out DIR]`: run a scenario as a graph of separate node processes.

Starts every node of ``sim_graph.SIM_NODES`` as its own process (exactly the executables
``ros2 run epc_ros <name>`` runs), in lockstep by default, waits for the plant to finish the
scenario, stops the rest with SIGINT (then SIGTERM, then SIGKILL, each reaped by PID), lets
the recorder close the bag, then prints a summary and writes ``summary.json`` and a plot.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path

import yaml

from epc_ros.core.sim.scenario import PlantOutcome, RunOutcome
from epc_ros.graph.namespaces import frame_parameters, namespace_remaps, normalized_namespace
from epc_ros.graph.nodes import (
    NODES,
    closest_name,
    flat_parameters,
    is_rclpy_parameter,
    node_block,
    params_file_key,
)
from epc_ros.tools.child_processes import popen_tied
from epc_ros.tools.fast_dds import fast_dds_profiles, profiles_are_ours_to_choose
from epc_ros.tools.sim_graph import REALTIME_PRIORITY_NODES, SIM_NODES, START_LAST

__all__ = ["main", "run_scenario", "resolve_scenario"]

STOP_GRACE_S = 5.0
COMPOSED = "composed"
"""The process name (and log name) of a composed graph run."""
LOCKSTEP_WATCHDOG_S = 6.0
"""The plant's watchdog in the simulated graph (a scenario may set its own): longer than Fast
DDS's reliable repair of a message the transport dropped, which waits for the writer's next
heartbeat (every 3 s): in lockstep nothing else is sent meanwhile. With 2 s, 7 of 10 runs on
the loaded 2-core machine ended at step 0 with a fault; with 8 s none did, one took 3 s more."""
CLOCK_FREE_NODES = ("plant", "operator")
"""Nodes that never read their clock, so run without use_sim_time (no /clock subscription)."""


def share_directory() -> Path:
    """config/ lives in the source tree and, installed, in share/epc_ros."""
    source = Path(__file__).resolve().parents[2]
    if (source / "config" / "scenarios").is_dir():
        return source
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory("epc_ros"))


def resolve_scenario(name_or_path: str | None) -> Path:
    """A scenario file: a path, or a name in config/scenarios/ ('default' when None)."""
    candidate = Path(name_or_path or "default")
    if candidate.suffix in (".yaml", ".yml") and candidate.is_file():
        return candidate.resolve()
    directory = share_directory() / "config" / "scenarios"
    for found in (directory / f"{candidate}.yaml", directory / candidate):
        if found.is_file():
            return found
    names = sorted(p.stem for p in directory.rglob("*.yaml"))
    raise SystemExit(f"no scenario {name_or_path!r}; bundled: {', '.join(names)}")


def executable(name: str) -> Path:
    """Where `ros2 run epc_ros <name>` finds it: <ament prefix of epc_ros>/lib/epc_ros/."""
    from ament_index_python.packages import get_package_prefix
    path = Path(get_package_prefix("epc_ros")) / "lib" / "epc_ros" / name
    if not path.is_file():
        raise SystemExit(f"executable {path} is missing: run `make setup` (or colcon build)")
    return path


def node_parameters(scenario, scenario_file: Path, run_dir: Path, realtime: bool, *,
                    input_bag: Path | None = None, namespace: str = "/") -> dict:
    """The params file for the whole graph: vehicle config, scenario overrides, sim wiring.

    Under a ``namespace`` other than ``/`` (a fleet member) every frame is the namespace's
    vehicle's (``chair1/odom``, ``chair1/base_link``) and the recorder records only the
    namespace (``own_namespace_only``).
    """
    from epc_ros.core.vehicle import VehicleKind

    vehicle = getattr(scenario.vehicle, "value", scenario.vehicle)
    namespace = normalized_namespace(namespace)
    check_scenario_parameters(scenario, scenario_file)
    vehicle_config = share_directory() / "config" / f"{vehicle}.yaml"
    config = yaml.safe_load(vehicle_config.read_text()) or {}
    document = {name: {"ros__parameters": node_block(config, name)} for name in SIM_NODES
                if node_block(config, name)}
    start_x, start_y, start_yaw = scenario.start_pose
    wiring = {
        "controller": {"node.lockstep": not realtime, "node.path_file": str(
            run_dir / "path.yaml")},
        "plant": {"scenario_file": str(scenario_file), "lockstep": not realtime,
                  "required_subscriber_nodes": "recorder",
                  "lockstep_watchdog_s": LOCKSTEP_WATCHDOG_S,
                  "outcome_file": str(outcome_path(run_dir))},
        "operator": {"scenario_file": str(scenario_file), "lockstep": not realtime,
                     **({"recorded_input_bag": str(input_bag)} if input_bag else {})},
        "input": {"lockstep": not realtime},
        "driver": {"lockstep": not realtime},
        "odometry": {"initial_x_m": start_x, "initial_y_m": start_y,
                     "initial_yaw_rad": start_yaw, "lockstep": not realtime},
        "recorder": {"output_dir": str(run_dir / "bag"),
                     **({"own_namespace_only": True} if namespace != "/" else {})},
    }
    for name in SIM_NODES:
        section = document.setdefault(name, {}).setdefault("ros__parameters", {})
        section.update(frame_parameters(NODES[name], VehicleKind(vehicle), namespace))
        # The plant is the clock and the operator answers ground-truth stamps: neither reads
        # its clock, so neither subscribes to /clock (one delivery less each, every step).
        section["use_sim_time"] = name not in CLOCK_FREE_NODES
        if name in ("controller", "input", "odometry", "driver"):
            section["vehicle"] = vehicle
        section.update(flat_parameters(wiring.get(name, {})))
        section.update(flat_parameters(scenario.parameters.get(name, {})))
    return document


def check_scenario_parameters(scenario, scenario_file: Path) -> None:
    """Refuse a scenario override naming a node or parameter the graph does not have.

    Raises:
        ScenarioError: one line naming the file, the node, the parameter and the closest
            declared name (the node would refuse it at start-up too, less directly).
    """
    from epc_ros.core.sim.scenario import ScenarioError
    from epc_ros.core.vehicle import VehicleKind

    vehicle = VehicleKind(getattr(scenario.vehicle, "value", scenario.vehicle))
    for node_name, overrides in scenario.parameters.items():
        spec = NODES.get(node_name)
        if spec is None:
            closest = closest_name(node_name, list(NODES))
            hint = f" (closest: {closest!r})" if closest else ""
            raise ScenarioError(str(scenario_file), None,
                                f"parameters: no node {node_name!r} in the graph{hint}")
        declared = spec.parameter_names(vehicle)
        for name in flat_parameters(dict(overrides)):
            if name not in declared and not is_rclpy_parameter(name):
                closest = closest_name(name, declared)
                hint = f" (closest: {closest!r})" if closest else ""
                raise ScenarioError(
                    str(scenario_file), None,
                    f"parameters.{node_name}: node {node_name} ({vehicle.value}) has no "
                    f"parameter {name!r}{hint}")


def _nest(flat: dict) -> dict:
    """ROS params files nest dotted names; rclpy accepts either, nesting reads better."""
    nested: dict = {}
    for key, value in flat.items():
        target = nested
        parts = key.split(".")
        for part in parts[:-1]:
            target = target.setdefault(part, {})
        target[parts[-1]] = value
    return nested


class GraphProcesses:
    """The running node processes; always stopped and reaped, whatever happens."""

    def __init__(self, run_dir: Path, params_file: Path,
                 environment: dict[str, str] | None = None, *,
                 common_ros_args: Sequence[str] = ()) -> None:
        self.run_dir = run_dir
        self.params_file = params_file
        self.environment = environment
        # Every process's ros-args (a namespace and its clock's remap), before its own.
        self.common_ros_args = list(common_ros_args)
        # Per process name: a command its command line is handed to, as ros2 launch's
        # ``prefix=`` (``ip netns exec robot``: the node runs on another network's host).
        self.prefixes: dict[str, list[str]] = {}
        self.processes: dict[str, subprocess.Popen] = {}
        # Per process name: the executable (default: the name) and extra ros-args (remaps,
        # -p overrides), kept so that a restart starts the same process again.
        self.executables: dict[str, str] = {}
        self.ros_args: dict[str, list[str]] = {}
        # Per process name: its nice value, set in the child before exec, so every thread it
        # starts (DDS's included) inherits it.
        self.nice_values: dict[str, int] = {}
        (run_dir / "logs").mkdir(parents=True, exist_ok=True)

    def start(self, name: str) -> None:
        log = open(self.run_dir / "logs" / f"{name}.log", "ab")
        argv = [*self.prefixes.get(name, ()), str(executable(self.executables.get(name, name))),
                "--ros-args", "--params-file", str(self.params_file), *self.common_ros_args,
                *self.ros_args.get(name, ())]
        # A recorder that outlives this tool closes its bag (SIGTERM); any other node dies.
        is_recorder = self.executables.get(name, name) == "recorder"
        nice_value = self.nice_values.get(name)
        self.processes[name] = popen_tied(
            argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=self.environment,
            death_signal=signal.SIGTERM if is_recorder else signal.SIGKILL,
            preexec=None if nice_value is None else lambda: _set_nice(nice_value))
        log.close()

    def start_composed(self, names: Sequence[str], *, process_name: str = COMPOSED) -> None:
        """Start ``names`` as nodes of one process (``epc_ros.nodes.composed``), kept under
        ``process_name`` (with its prefix, if any): the plant and the recorder first, so that
        the recorder is destroyed after every node it hears and the plant last."""
        first = [n for n in (START_LAST, "recorder") if n in names]
        order = first + [n for n in names if n not in first]
        log = open(self.run_dir / "logs" / f"{process_name}.log", "ab")
        # -P: the installed epc_ros, as the other executables import it, never a source tree
        # that happens to be the working directory (Python >= 3.11).
        argv = [*self.prefixes.get(process_name, ()), sys.executable, "-P", "-m",
                "epc_ros.nodes.composed", *order, "--ros-args",
                "--params-file", str(self.params_file), *self.common_ros_args]
        # SIGTERM when this tool dies: the process then closes the bag, as a lone recorder.
        self.processes[process_name] = popen_tied(
            argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=self.environment, death_signal=signal.SIGTERM)
        log.close()

    def wait_for(self, name: str, timeout_s: float) -> int | None:
        try:
            return self.processes[name].wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def dead(self) -> list[str]:
        return [name for name, proc in self.processes.items() if proc.poll() is not None]

    def stop(self, names=None) -> dict[str, int | None]:
        """SIGINT, then SIGTERM, then SIGKILL of the process group; reap each by PID."""
        names = list(self.processes) if names is None else names
        codes = {}
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [n for n in names if self.processes[n].poll() is None]
            for name in alive:
                try:
                    os.killpg(self.processes[name].pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + STOP_GRACE_S
            for name in alive:
                try:
                    self.processes[name].wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for name in names:
            codes[name] = self.processes[name].poll()
        return codes


def graph_environment(run_dir: Path, *, realtime: bool = False,
                      base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The node processes' environment: ``base`` (ours by default), plus this graph's Fast DDS
    profiles (:func:`fast_dds.fast_dds_profiles`) unless it names a Fast DDS profiles file of
    its own (not one :mod:`epc_ros.tools.fast_dds` wrote) or another middleware. A realtime
    run on the LOCALHOST range without static peers gets the UDP-loopback profile and the
    SUBNET range it needs (:data:`fast_dds.UDP_LOOPBACK_PROFILE`)."""
    environment = dict(os.environ if base is None else base)
    if profiles_are_ours_to_choose(environment):
        udp_loopback = (realtime and not environment.get("ROS_STATIC_PEERS")
                        and environment.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST")
        profiles = run_dir / "fastdds_profiles.xml"
        profiles.write_text(fast_dds_profiles(udp_loopback=udp_loopback))
        environment["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profiles)
        if udp_loopback:
            environment["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    return environment


def launch_environment(run_dir: Path, *, realtime: bool) -> dict[str, str]:
    """What sim.launch.py sets for its nodes: the variables :func:`graph_environment` changes,
    on the LOCALHOST range ``epc-ros sim`` defaults to, so both start the same graph."""
    base = dict(os.environ)
    base.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    environment = graph_environment(run_dir, realtime=realtime, base=base)
    return {name: value for name, value in environment.items()
            if os.environ.get(name) != value}


def wait_for_graph(names, timeout_s: float, *, namespace: str = "/") -> list[str]:
    """Wait until every named node of ``namespace`` is on the graph; returns the missing
    ones (another fleet member's nodes of the same names do not count)."""
    import rclpy
    from rclpy.node import Node

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        probe = Node("epc_ros_sim_probe", namespace=namespace, context=context)
        deadline = time.monotonic() + timeout_s
        missing = list(names)
        while time.monotonic() < deadline:
            present = {name for name, node_namespace in probe.get_node_names_and_namespaces()
                       if node_namespace == namespace}
            missing = [name for name in names if name not in present]
            if not missing:
                break
            time.sleep(0.1)
        probe.destroy_node()
        return missing
    finally:
        context.try_shutdown()


START_RETRIES = 1


def outcome_path(run_dir: Path) -> Path:
    """Where the plant of a run writes its PlantOutcome."""
    return run_dir / "logs" / "plant_outcome.json"


def read_outcome(run_dir: Path):
    """The run's PlantOutcome, or None when the plant wrote none (it died, or never ran)."""
    try:
        return PlantOutcome.from_json(outcome_path(run_dir).read_text())
    except (OSError, ValueError):
        return None


def step_0_never_answered(run_dir: Path) -> bool:
    """The plant reports that its lockstep chain never answered the very first step."""
    outcome = read_outcome(run_dir)
    return (outcome is not None and outcome.outcome is RunOutcome.LOCKSTEP_STALL
            and outcome.stalled_step == 0)


def run_scenario(scenario_file: Path, run_dir: Path, **options) -> dict:
    """Run one scenario (see :func:`run_scenario_once`), starting the graph again once when
    step 0 was never answered.

    That happens when DDS has not finished matching one mid-chain writer with its reader
    when step 0's message goes out (a volatile reliable message is then never delivered):
    seen about once in a few dozen runs on a loaded machine. Nothing had been simulated yet,
    so the attempt is kept beside the run (``<run_dir>.start-failed-N``) and the graph is
    started afresh; ``start_retries`` in the summary says it happened. A failure at any
    later step is never retried.
    """
    for attempt in range(START_RETRIES + 1):
        summary = run_scenario_once(scenario_file, run_dir, **options)
        never_answered = summary.get("plant_exit_code") != 0 and step_0_never_answered(run_dir)
        if not never_answered or attempt == START_RETRIES:
            break
        kept = run_dir.with_name(f"{run_dir.name}.start-failed-{attempt + 1}")
        shutil.rmtree(kept, ignore_errors=True)
        run_dir.rename(kept)
        print(f"epc-ros sim: step 0 was never answered; starting the graph again "
              f"(first attempt kept in {kept})", file=sys.stderr)
    summary["start_retries"] = attempt
    passed, reasons = verdict(summary)
    summary["verdict"] = "pass" if passed else "fail: " + "; ".join(reasons)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


def prepare_run(scenario, scenario_file: Path, run_dir: Path, *, realtime: bool,
                input_bag: Path | None = None, namespace: str = "/") -> Path:
    """Write a run directory's path.yaml and params.yaml (the whole graph's parameters, as
    :func:`node_parameters` makes them); returns the params file. ``ros2 launch epc_ros
    sim.launch.py`` starts the graph on it as ``epc-ros sim`` does."""
    from epc_ros.core.files.path_files import path_to_yaml

    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "path.yaml").write_text(path_to_yaml(scenario.path))
    document = node_parameters(scenario, scenario_file, run_dir, realtime, input_bag=input_bag,
                               namespace=namespace)
    params_file = run_dir / "params.yaml"
    params_file.write_text(yaml.safe_dump(
        {params_file_key(name): {"ros__parameters": _nest(section["ros__parameters"])}
         for name, section in document.items()}, sort_keys=False))
    return params_file


NICE_RANGE = (-20, 19)
"""Linux's nice values: -20 is the most favoured."""


def _set_nice(nice_value: int) -> None:
    os.setpriority(os.PRIO_PROCESS, 0, nice_value)


def check_chain_nice(nice_value: int) -> None:
    """Refuse a nice value this user may not take, before any node starts.

    Raises:
        ValueError: out of -20..19, or the kernel refuses it (one line with the remedy).
    """
    if not NICE_RANGE[0] <= nice_value <= NICE_RANGE[1]:
        raise ValueError(f"--chain-nice {nice_value}: nice values are -20..19")
    probe = subprocess.run(
        [sys.executable, "-c", "import os, sys; os.setpriority(os.PRIO_PROCESS, 0, "
         "int(sys.argv[1]))", str(nice_value)], capture_output=True, text=True, check=False)
    if probe.returncode != 0:
        lines = probe.stderr.strip().splitlines()
        raise ValueError(
            f"--chain-nice {nice_value}: the kernel refuses it here "
            f"({lines[-1] if lines else 'error'}); allow it with a nice limit "
            f"(/etc/security/limits.conf: '<user> - nice {nice_value}') or run as root")


def default_run_dir(scenario_file: Path) -> Path:
    """``runs/<scenario>-<UTC time>``, relative to the working directory."""
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    return Path("runs") / f"{Path(scenario_file).stem}-{stamp}"


def fresh_run(scenario: str | None, out: str | Path | None, *,
              realtime: bool = False, namespace: str = "/") -> tuple[Path, Path]:
    """A new run directory for a scenario (name or file), prepared as ``epc-ros sim``
    prepares one (:func:`prepare_run`); for sim.launch.py. Returns (run dir, params file).

    Raises:
        ValueError: the run directory already holds a bag (the recorder would refuse it).
    """
    from epc_ros.core.sim.scenario import load_scenario

    scenario_file = resolve_scenario(scenario)
    run_dir = Path(out or default_run_dir(scenario_file)).resolve()
    if (run_dir / "bag").exists():
        raise ValueError(f"{run_dir} already holds a run's bag: give a new out:= directory")
    loaded = load_scenario(scenario_file)
    return run_dir, prepare_run(loaded, scenario_file, run_dir,
                                realtime=realtime or loaded.realtime, namespace=namespace)


def run_scenario_once(scenario_file: Path, run_dir: Path, *, realtime: bool = False,
                      plot: bool = True, timeout_s: float | None = None,
                      on_started=None, analyse: bool = True, ros_args=None,
                      extra_nodes=None, force_lockstep: bool = False,
                      composed: bool = False, chain_nice: int | None = None,
                      input_bag: Path | None = None, namespace: str = "/",
                      node_prefixes: Mapping[str, Sequence[str]] | None = None) -> dict:
    """Run one scenario; returns the summary (also written to run_dir/summary.json).

    It runs in real time when ``realtime`` or the scenario asks for it, unless
    ``force_lockstep`` (`make scenarios`: every bundled scenario, deterministic).

    ``on_started(graph)``, if given, is called once every node is up (fault injection).
    ``analyse=False`` skips reading the bag back (benchmarks): the summary then has the run's
    timings and exit codes, and ``steps``/``wall_time_stepping_s`` from the plant's log.
    ``ros_args``: {process name: [extra ros-args]} (remaps, ``-p`` overrides) per node.
    ``extra_nodes``: {process name: executable} started and stopped with the graph (a fault
    injector, a second recorder); each must be a node of that name on the graph
    (``-r __node:=<name>`` in ``ros_args`` renames one).
    ``composed``: every node in one process (``epc_ros.nodes.composed``), lockstep only, with
    none of the per-process options above; the same figures as separate processes, faster.
    ``input_bag``: a run's bag whose operator input the simulated operator plays instead of
    its script (lockstep replay: the same joystick or handle stream, sample for step; the
    thesis's Fig. 5.8 fed one run's stream to the other F_perp methods).
    ``namespace``: every node's (``/chair1``: one member of a fleet in a shared ROS domain),
    with ``/clock`` remapped into it, the frames prefixed and the recorder recording only the
    namespace (:func:`node_parameters`).
    ``node_prefixes``: {node name: a command its command line is handed to} (ros2 launch's
    ``prefix=``; :func:`parse_prefixes`): ``ip netns exec robot`` runs the node in another
    network namespace, a host of its own. Composed, the nodes of one prefix are one process.
    ``chain_nice``: realtime runs only: the nice value (-20..19; negative favours them) of
    ``REALTIME_PRIORITY_NODES``, so that tools joining the graph cannot starve the control
    chain (README "Running a simulation"); checked before any node starts.
    """
    from epc_ros.core.sim.scenario import load_scenario
    from epc_ros.tools.run_report import summarize_run

    scenario = load_scenario(scenario_file)
    realtime = (realtime or scenario.realtime) and not force_lockstep
    if composed and (realtime or on_started or ros_args or extra_nodes):
        raise ValueError("a composed run is lockstep, with no per-process options (fault "
                         "injection, ros_args, extra nodes)")
    if chain_nice is not None:
        if not realtime:
            raise ValueError("--chain-nice is for realtime runs (--realtime): a lockstep run "
                             "waits for every node and cannot go stale")
        check_chain_nice(chain_nice)
    namespace = normalized_namespace(namespace)
    params_file = prepare_run(scenario, scenario_file, run_dir, realtime=realtime,
                              input_bag=input_bag, namespace=namespace)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not os.environ.get("ROS_DOMAIN_ID"):
        # A domain of its own: two simulations on one machine must never cross-talk.
        from epc_ros.tools.ros_domain import claim_domain_id
        os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())

    graph = GraphProcesses(run_dir, params_file, graph_environment(run_dir, realtime=realtime),
                           common_ros_args=namespace_ros_args(namespace))
    graph.ros_args.update({name: list(args) for name, args in (ros_args or {}).items()})
    graph.executables.update(extra_nodes or {})
    if chain_nice is not None:
        graph.nice_values.update(dict.fromkeys(REALTIME_PRIORITY_NODES, chain_nice))
    every = list(SIM_NODES) + list(extra_nodes or {})
    node_prefixes = dict(node_prefixes or {})
    unknown = sorted(set(node_prefixes) - set(every))
    if unknown:
        raise ValueError(f"a prefix for {', '.join(unknown)}: not a node of the graph "
                         f"({', '.join(every)})")
    groups = composed_groups(every, node_prefixes) if composed else {}
    if composed:
        graph.prefixes.update({process: list(prefix) for process, (_, prefix)
                               in groups.items()})
        plant_process = next(process for process, (members, _) in groups.items()
                             if START_LAST in members)
        recorder_process = next(process for process, (members, _) in groups.items()
                                if "recorder" in members)
    else:
        graph.prefixes.update({name: list(prefix) for name, prefix in node_prefixes.items()})
        plant_process, recorder_process = START_LAST, "recorder"
    started = time.monotonic()
    plant_code: int | None = None
    try:
        # All at once, as launch/sim.launch.py does (waiting for the others before starting
        # the plant cost seconds per run): the plant (the clock) holds step 0 until every
        # chain topic is connected and the recorder subscribes to every topic.
        if composed:
            for process, (members, _) in groups.items():
                graph.start_composed(members, process_name=process)
        else:
            for name in every:
                graph.start(name)
        # The plant may be done already (a short scenario), so it is judged by its exit code.
        missing = wait_for_graph([n for n in every if n != START_LAST], timeout_s=30.0,
                                 namespace=namespace)
        dead = [n for n in graph.dead() if n != plant_process]
        if composed and plant_process in graph.dead():
            # The plant's process ends with the plant: its other nodes went with it, judged
            # by its exit code (a short scenario can end before the probe saw them).
            missing = [n for n in missing if n not in groups[plant_process][0]]
        if missing or dead:
            raise RuntimeError(f"nodes did not come up: {sorted(set(missing) | set(dead))}"
                               f" (see {run_dir / 'logs'})")
        if on_started is not None:
            on_started(graph)
        limit = timeout_s or max(60.0, 20.0 * scenario.duration_s)
        plant_code = graph.wait_for(plant_process, limit)
        if plant_code is None:
            raise RuntimeError(f"the plant did not finish within {limit:.0f} s")
    finally:
        started_nodes = set(graph.processes)
        last = (recorder_process, plant_process)
        codes = graph.stop([n for n in graph.processes if n not in last])
        for name in dict.fromkeys(last):
            if name in started_nodes:
                codes.update(graph.stop([name]))
    wall_s = time.monotonic() - started
    if analyse:
        summary = summarize_run(run_dir / "bag", scenario, plot_path=(
            run_dir / "run.png") if plot else None)
    else:
        summary = {}
    summary.update(outcome_figures(read_outcome(run_dir)))
    summary.update({"scenario": scenario.name, "scenario_file": str(scenario_file),
                    "namespace": namespace,
                    "ros_domain_id": int(os.environ["ROS_DOMAIN_ID"]),
                    "mode": "realtime" if realtime else "lockstep", "wall_time_s": wall_s,
                    "plant_exit_code": plant_code, "exit_codes": codes})
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


def composed_groups(names: Sequence[str], node_prefixes: Mapping[str, Sequence[str]]
                    ) -> dict[str, tuple[list[str], tuple[str, ...]]]:
    """The processes of a composed run: {process name: (its nodes, their prefix)}, one
    process per prefix; the plant's is :data:`COMPOSED`, the others ``composed-2``, ... in
    the order their first node comes."""
    by_prefix: dict[tuple[str, ...], list[str]] = {}
    for name in names:
        by_prefix.setdefault(tuple(node_prefixes.get(name, ())), []).append(name)
    ordered = sorted(by_prefix.items(), key=lambda item: START_LAST not in item[1])
    return {COMPOSED if index == 0 else f"{COMPOSED}-{index + 1}": (members, prefix)
            for index, (prefix, members) in enumerate(ordered)}


def parse_prefixes(texts: Sequence[str]) -> dict[str, list[str]]:
    """``--prefix NODES=COMMAND`` options as {node name: the command, split as a shell
    would} (``plant,driver=ip netns exec robot``).

    Raises:
        ValueError: no ``=``, an empty command, an unknown node or one given twice.
    """
    prefixes: dict[str, list[str]] = {}
    for text in texts:
        nodes, separator, command = text.partition("=")
        argv = shlex.split(command)
        if not separator or not argv:
            raise ValueError(f"--prefix {text!r}: give NODES=COMMAND (e.g. "
                             "'plant,driver=ip netns exec robot')")
        for name in (node.strip() for node in nodes.split(",") if node.strip()):
            if name not in SIM_NODES:
                raise ValueError(f"--prefix {text!r}: no node {name!r} in the graph "
                                 f"({', '.join(SIM_NODES)})")
            if name in prefixes:
                raise ValueError(f"--prefix {text!r}: {name} has a prefix already")
            prefixes[name] = argv
    return prefixes


def namespace_ros_args(namespace: str) -> list[str]:
    """The ros-args that put every node of a process into ``namespace`` with its own clock
    (none for ``/``)."""
    namespace = normalized_namespace(namespace)
    if namespace == "/":
        return []
    arguments = ["-r", f"__ns:={namespace}"]
    for source, target in namespace_remaps(namespace):
        arguments += ["-r", f"{source}:={target}"]
    return arguments


def outcome_figures(outcome) -> dict:
    """The summary's view of the plant's outcome: ``outcome`` and its reason; for a finished
    run ``steps``, ``wall_time_stepping_s`` (step 0 to the last step) and
    ``wall_time_first_step_s`` (step 0 alone: the first round through the chain, which DDS can
    hold up while connections are still being completed). Empty without an outcome."""
    if outcome is None:
        return {}
    figures = {"outcome": outcome.outcome.value, "steps": outcome.steps}
    if outcome.outcome is RunOutcome.FINISHED:
        figures.update(wall_time_stepping_s=outcome.wall_time_stepping_s,
                       wall_time_first_step_s=outcome.wall_time_first_step_s)
    else:
        figures["outcome_reason"] = outcome.reason
    return figures


def verdict(summary: dict) -> tuple[bool, list[str]]:
    """Whether a run passed, and why not: the plant finished its scenario (exit 0) and the
    controller never reported FAULT. (A fault campaign judges its runs itself.)"""
    reasons = []
    if summary.get("plant_exit_code") != 0:
        reasons.append("the plant did not finish: " + (
            summary.get("outcome_reason") or f"exit code {summary.get('plant_exit_code')}"))
    if summary.get("fault_ticks", 0):
        reasons.append(f"{summary['fault_ticks']} controller ticks in FAULT")
    return not reasons, reasons


def main(argv: list[str], prog: str = "epc-ros sim") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", help="scenario name or YAML file (default: "
                        "default)")
    parser.add_argument("--out", type=Path, help="run directory (default: runs/<name>-<time>)")
    parser.add_argument("--realtime", action="store_true",
                        help="pace to the wall clock with timers instead of lockstep")
    parser.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    parser.add_argument("--composed", action="store_true",
                        help="every node in one process (lockstep only): the same figures, "
                        "faster")
    parser.add_argument("--input-from", type=Path, metavar="BAG",
                        help="the simulated person plays this run's recorded input (joy or "
                        "handle wrench) instead of the scenario's script, sample for step")
    parser.add_argument("--chain-nice", type=int, metavar="N",
                        help="with --realtime: run the control chain and the simulated "
                        "devices at nice value N (-20..19; negative needs root or a nice "
                        "limit)")
    parser.add_argument("--namespace", default="/", metavar="NS",
                        help="every node's namespace (e.g. chair1), with its own /clock "
                        "(NS/clock), frames NS/odom and NS/base_link, and a recorder that "
                        "records only NS: one vehicle of a fleet in a shared ROS domain")
    parser.add_argument("--fleet", type=int, metavar="N",
                        help="run N vehicles of the scenario at once in one ROS domain "
                        "(namespaces chair1..chairN, or scooter1..), each a --namespace run "
                        "in <out>/<member>; fleet_summary.json beside them")
    parser.add_argument("--prefix", action="append", default=[], metavar="NODES=COMMAND",
                        help="start these nodes (comma-separated) through COMMAND, as ros2 "
                        "launch's prefix= does: 'plant,driver=ip netns exec robot' runs them "
                        "in another network namespace (repeatable; composed: one process "
                        "per prefix)")
    options = parser.parse_args(argv)
    try:
        options.namespace = normalized_namespace(options.namespace)
    except ValueError as err:
        print(f"{prog}: --namespace: {err}", file=sys.stderr)
        return 1
    try:
        node_prefixes = parse_prefixes(options.prefix)
    except ValueError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    if options.input_from is not None and not options.input_from.exists():
        print(f"{prog}: --input-from {options.input_from}: no such bag", file=sys.stderr)
        return 1
    if options.fleet is not None:
        return fleet_main(options, prog)
    scenario_file = resolve_scenario(options.scenario)
    run_dir = options.out or default_run_dir(scenario_file)
    try:
        summary = run_scenario(scenario_file, run_dir.resolve(), realtime=options.realtime,
                               plot=not options.no_plot, composed=options.composed,
                               chain_nice=options.chain_nice,
                               input_bag=options.input_from and options.input_from.resolve(),
                               namespace=options.namespace, node_prefixes=node_prefixes)
    except (RuntimeError, ValueError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    for key, value in summary.items():
        if key != "exit_codes":
            print(f"{key:>32}: {value}")
    print(f"{'run directory':>32}: {run_dir}")
    return 0 if summary["verdict"] == "pass" else 1


def fleet_main(options: argparse.Namespace, prog: str) -> int:
    """``--fleet N``: the members' runs (``epc_ros.tools.fleet``), one line per member."""
    from epc_ros.tools.fleet import run_fleet

    if options.namespace != "/":
        print(f"{prog}: --fleet names its members' namespaces itself; drop --namespace",
              file=sys.stderr)
        return 1
    scenario_file = resolve_scenario(options.scenario)
    out_dir = (options.out or default_run_dir(scenario_file)).resolve()
    member_options = [flag for flag, given in (
        ("--realtime", options.realtime), ("--no-plot", options.no_plot),
        ("--composed", options.composed)) if given]
    if options.chain_nice is not None:
        member_options += ["--chain-nice", str(options.chain_nice)]
    if options.input_from is not None:
        member_options += ["--input-from", str(options.input_from.resolve())]
    for prefix in options.prefix:
        member_options += ["--prefix", prefix]
    try:
        summary = run_fleet(scenario_file, out_dir, members=options.fleet,
                            member_options=member_options)
    except ValueError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    for name, member in summary["members"].items():
        print(f"{name:>10}: {member.get('verdict')} ({member.get('ticks', '?')} ticks, "
              f"{member.get('distance_travelled_m', float('nan')):.3f} m, "
              f"{member.get('wall_time_s', float('nan')):.1f} s)")
    print(f"{'fleet':>10}: {summary['verdict']} in {summary['wall_time_s']:.1f} s, ROS domain "
          f"{summary['ros_domain_id']}; {out_dir}")
    return 0 if summary["verdict"] == "pass" else 1
