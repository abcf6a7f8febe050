"""epc-ros sim's helpers that need no graph: the plant's outcome, the verdict, the nodes'
environment, the start-up retry."""

import math
import os
import sys

import pytest

from epc_ros.core.sim.scenario import PlantOutcome, RunOutcome
from epc_ros.tools import sim

FINISHED = PlantOutcome(RunOutcome.FINISHED, 1200, wall_time_stepping_s=15.148,
                        wall_time_first_step_s=0.014)
STALLED_AT_0 = PlantOutcome(RunOutcome.LOCKSTEP_STALL, 0, stalled_step=0,
                            awaited="driver command",
                            reason="lockstep watchdog: no driver command for step 0 within 6 s")


def test_the_plant_outcome_round_trips_through_its_file(tmp_path):
    for outcome in (FINISHED, STALLED_AT_0,
                    PlantOutcome(RunOutcome.GRAPH_INCOMPLETE, 0, reason="missing odom")):
        sim.outcome_path(tmp_path).parent.mkdir(parents=True, exist_ok=True)
        sim.outcome_path(tmp_path).write_text(outcome.to_json())
        read = sim.read_outcome(tmp_path)
        assert read.outcome is outcome.outcome and read.steps == outcome.steps
        assert read.stalled_step == outcome.stalled_step and read.reason == outcome.reason
        assert (read.wall_time_stepping_s == outcome.wall_time_stepping_s
                or math.isnan(read.wall_time_stepping_s))


def test_outcome_figures_of_a_finished_and_a_stalled_run():
    assert sim.outcome_figures(FINISHED) == {
        "outcome": "finished", "steps": 1200, "wall_time_stepping_s": 15.148,
        "wall_time_first_step_s": 0.014}
    assert sim.outcome_figures(STALLED_AT_0) == {
        "outcome": "lockstep_stall", "steps": 0, "outcome_reason": STALLED_AT_0.reason}
    assert sim.outcome_figures(None) == {}


def test_a_missing_or_malformed_outcome_file_reads_as_none(tmp_path):
    assert sim.read_outcome(tmp_path) is None
    sim.outcome_path(tmp_path).parent.mkdir(parents=True)
    sim.outcome_path(tmp_path).write_text('{"outcome": "exploded", "steps": 3}')
    assert sim.read_outcome(tmp_path) is None


def test_the_verdict_fails_a_run_that_did_not_finish_or_ticked_in_fault():
    assert sim.verdict({"plant_exit_code": 0, "fault_ticks": 0}) == (True, [])
    passed, reasons = sim.verdict({"plant_exit_code": 0, "fault_ticks": 26})
    assert not passed and reasons == ["26 controller ticks in FAULT"]
    passed, reasons = sim.verdict({"plant_exit_code": 1, "outcome_reason": "stalled"})
    assert not passed and reasons == ["the plant did not finish: stalled"]
    passed, reasons = sim.verdict({"plant_exit_code": None})
    assert not passed and reasons == ["the plant did not finish: exit code None"]


def test_graph_environment_gives_fast_dds_a_short_heartbeat(tmp_path, monkeypatch):
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.delenv("FASTDDS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.delenv("RMW_IMPLEMENTATION", raising=False)
    environment = sim.graph_environment(tmp_path)
    profiles = environment["FASTRTPS_DEFAULT_PROFILES_FILE"]
    assert "<heartbeatPeriod><sec>0</sec><nanosec>200000000</nanosec>" in open(profiles).read()


def test_a_realtime_graph_on_localhost_gets_udp_loopback_without_shared_memory(
        tmp_path, monkeypatch):
    """Fast DDS's shared-memory port health check can hold a process's publishers for 333 ms
    when a participant joins (fast_dds.UDP_LOOPBACK_PROFILE): a realtime run's nodes use UDP on
    127.0.0.1 only, on the SUBNET range (rmw's LOCALHOST mode would add shared memory back);
    a lockstep run, or one with static peers (two hosts), keeps the transports it had."""
    import xml.etree.ElementTree as ElementTree

    for variable in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                     "RMW_IMPLEMENTATION", "ROS_STATIC_PEERS"):
        monkeypatch.delenv(variable, raising=False)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    namespace = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"

    def transports(environment):
        root = ElementTree.parse(environment["FASTRTPS_DEFAULT_PROFILES_FILE"]).getroot()
        return ([element.text for element in root.iter(f"{namespace}useBuiltinTransports")],
                [element.text for element in root.iter(f"{namespace}address")])

    realtime = sim.graph_environment(tmp_path, realtime=True)
    assert realtime["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert transports(realtime) == (["false"], ["127.0.0.1", "127.0.0.1"])
    lockstep = sim.graph_environment(tmp_path)
    assert lockstep["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert transports(lockstep) == ([], [])
    monkeypatch.setenv("ROS_STATIC_PEERS", "10.0.0.1")
    two_hosts = sim.graph_environment(tmp_path, realtime=True)
    assert two_hosts["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert transports(two_hosts) == ([], [])


def test_a_profiles_file_epc_ros_wrote_is_replaced_by_the_graphs_own(tmp_path, monkeypatch):
    """The test run's own heartbeat file (test/conftest.py) is not a user's choice: a realtime
    graph still gets its UDP-loopback profile and the SUBNET range."""
    from epc_ros.tools.fast_dds import fast_dds_profiles, written_here

    ours = tmp_path / "ours.xml"
    ours.write_text(fast_dds_profiles(udp_loopback=False))
    users = tmp_path / "users.xml"
    users.write_text(ours.read_text().replace("epc_ros", "mine"))
    assert written_here(ours) and not written_here(users)
    assert not written_here(tmp_path / "missing.xml")
    for variable in ("FASTDDS_DEFAULT_PROFILES_FILE", "RMW_IMPLEMENTATION", "ROS_STATIC_PEERS"):
        monkeypatch.delenv(variable, raising=False)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(ours))
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    realtime = sim.graph_environment(run_dir, realtime=True)
    assert realtime["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(run_dir / "fastdds_profiles.xml")
    assert realtime["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(users))
    kept = sim.graph_environment(run_dir, realtime=True)
    assert kept["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(users)


def test_graph_environment_keeps_the_users_profiles_and_middleware(tmp_path, monkeypatch):
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", "/etc/mine.xml")
    assert sim.graph_environment(tmp_path)["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/etc/mine.xml"
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE")
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in sim.graph_environment(tmp_path)
    assert not (tmp_path / "fastdds_profiles.xml").exists()


def test_plant_and_operator_run_without_sim_time(tmp_path):
    from epc_ros.core.sim.scenario import load_scenario

    scenario_file = sim.resolve_scenario("default")
    document = sim.node_parameters(load_scenario(scenario_file), scenario_file, tmp_path,
                                   realtime=False)
    use_sim_time = {name: section["ros__parameters"]["use_sim_time"]
                    for name, section in document.items()}
    assert use_sim_time == {"recorder": True, "controller": True, "driver": True,
                            "input": True, "odometry": True, "operator": False,
                            "plant": False}
    assert document["plant"]["ros__parameters"]["lockstep_watchdog_s"] == (
        sim.LOCKSTEP_WATCHDOG_S)


def _fake_runs(monkeypatch, outcomes):
    """run_scenario_once replaced: each call writes the next plant outcome (exit 0 when it is
    FINISHED)."""
    calls = []

    def run_once(scenario_file, run_dir, **options):
        outcome = outcomes[len(calls)]
        calls.append(run_dir)
        sim.outcome_path(run_dir).parent.mkdir(parents=True, exist_ok=True)
        sim.outcome_path(run_dir).write_text(outcome.to_json())
        return {"plant_exit_code": 0 if outcome.outcome is RunOutcome.FINISHED else 1}

    monkeypatch.setattr(sim, "run_scenario_once", run_once)
    return calls


def test_a_graph_whose_step_0_was_never_answered_is_started_again_once(tmp_path, monkeypatch):
    calls = _fake_runs(monkeypatch, [STALLED_AT_0, FINISHED])
    summary = sim.run_scenario(tmp_path / "s.yaml", tmp_path / "run")
    assert summary == {"plant_exit_code": 0, "start_retries": 1, "verdict": "pass"}
    assert len(calls) == 2
    kept = sim.read_outcome(tmp_path / "run.start-failed-1")
    assert kept.outcome is RunOutcome.LOCKSTEP_STALL and kept.stalled_step == 0


def test_a_failure_after_step_0_is_not_retried(tmp_path, monkeypatch):
    later = PlantOutcome(RunOutcome.LOCKSTEP_STALL, 12, stalled_step=12, reason="no command")
    calls = _fake_runs(monkeypatch, [later, FINISHED])
    summary = sim.run_scenario(tmp_path / "s.yaml", tmp_path / "run")
    assert summary["plant_exit_code"] == 1 and summary["start_retries"] == 0
    assert summary["verdict"].startswith("fail: the plant did not finish") and len(calls) == 1


def test_an_incomplete_graph_is_not_retried(tmp_path, monkeypatch):
    incomplete = PlantOutcome(RunOutcome.GRAPH_INCOMPLETE, 0, reason="missing odom")
    calls = _fake_runs(monkeypatch, [incomplete, FINISHED])
    summary = sim.run_scenario(tmp_path / "s.yaml", tmp_path / "run")
    assert summary["start_retries"] == 0 and len(calls) == 1


def test_a_composed_run_takes_no_per_process_option(tmp_path):
    """Fault injection, remaps and extra nodes act on one node's process: a composed run
    refuses them before anything starts, and realtime (each node on its own timers)."""
    scenario = sim.resolve_scenario("wheelchair_short_elastic")
    for options in ({"realtime": True}, {"ros_args": {"controller": ["-r", "a:=b"]}},
                    {"extra_nodes": {"fault_injector": "fault_injector"}},
                    {"on_started": lambda graph: None}):
        run_dir = tmp_path / str(len(list(tmp_path.iterdir())))
        with pytest.raises(ValueError, match="a composed run is lockstep"):
            sim.run_scenario_once(scenario, run_dir, composed=True, **options)
        assert not run_dir.exists()  # refused before anything is written or started


def test_start_composed_puts_the_plant_and_the_recorder_first(tmp_path, monkeypatch):
    started = []
    monkeypatch.setattr(sim, "popen_tied", lambda argv, **kwargs: started.append(argv))
    graph = sim.GraphProcesses(tmp_path, tmp_path / "params.yaml")
    graph.start_composed(list(sim.SIM_NODES))
    (argv,) = started
    names = argv[argv.index("epc_ros.nodes.composed") + 1:argv.index("--ros-args")]
    assert names[:2] == ["plant", "recorder"] and sorted(names) == sorted(sim.SIM_NODES)
    assert argv[1] == "-P"  # never a source tree in the working directory
    assert argv[-2:] == ["--params-file", str(tmp_path / "params.yaml")]


def test_chain_nice_is_refused_out_of_range_and_for_a_lockstep_run(tmp_path):
    for nice_value in (-21, 20, 100):
        with pytest.raises(ValueError, match="-20..19"):
            sim.check_chain_nice(nice_value)
    scenario = sim.resolve_scenario("wheelchair_short_elastic")
    with pytest.raises(ValueError, match="--chain-nice is for realtime runs"):
        sim.run_scenario_once(scenario, tmp_path / "run", chain_nice=-5)
    assert not (tmp_path / "run").exists()  # refused before anything is written or started
    assert sim.main(["wheelchair_short_elastic", "--out", str(tmp_path / "cli"),
                     "--chain-nice", "-5"]) == 1


NICE_PROBE = """\
import os, threading
values = [os.getpriority(os.PRIO_PROCESS, 0)]
def worker():
    values.append(os.getpriority(os.PRIO_PROCESS, 0))
thread = threading.Thread(target=worker); thread.start(); thread.join()
print(*values)
"""


def test_the_chain_nodes_start_at_their_nice_value_with_every_thread(tmp_path, monkeypatch):
    """GraphProcesses sets the nice value in the child before exec, so threads the node
    starts later (DDS's) inherit it; the recorder is not among the favoured nodes."""
    nice_value = -7
    try:
        sim.check_chain_nice(nice_value)
    except ValueError as refused:
        if os.environ.get("CI") == "true":  # CI runs as root: there it must work
            raise
        pytest.skip(f"this user may not lower a nice value: {refused}")
    assert "recorder" not in sim.REALTIME_PRIORITY_NODES
    assert {"plant", "controller", "driver", "odometry", "input"} <= set(
        sim.REALTIME_PRIORITY_NODES)
    graph = sim.GraphProcesses(tmp_path, tmp_path / "params.yaml")
    graph.nice_values["probe"] = nice_value
    monkeypatch.setattr(sim, "executable", lambda name: sys.executable)
    real_popen = sim.popen_tied
    monkeypatch.setattr(sim, "popen_tied", lambda argv, **kwargs: real_popen(
        [argv[0], "-c", NICE_PROBE], **kwargs))
    graph.start("probe")
    assert graph.wait_for("probe", 30.0) == 0
    printed = (tmp_path / "logs" / "probe.log").read_text().split()
    assert printed == [str(nice_value)] * 2


def test_input_from_puts_the_bag_in_the_operators_parameters_or_is_refused(tmp_path, capsys):
    from epc_ros.core.sim.scenario import load_scenario

    scenario_file = sim.resolve_scenario("fig_5_8/method1")
    bag = tmp_path / "method2" / "bag"
    document = sim.node_parameters(load_scenario(scenario_file), scenario_file, tmp_path,
                                   realtime=False, input_bag=bag)
    assert document["operator"]["ros__parameters"]["recorded_input_bag"] == str(bag)
    plain = sim.node_parameters(load_scenario(scenario_file), scenario_file, tmp_path,
                                realtime=False)
    assert "recorded_input_bag" not in plain["operator"]["ros__parameters"]
    assert sim.main(["fig_5_8/method1", "--out", str(tmp_path / "cli"),
                     "--input-from", str(bag)]) == 1
    assert "no such bag" in capsys.readouterr().err
    assert not (tmp_path / "cli").exists()


def test_a_namespaced_run_gets_its_frames_its_clock_and_a_recorder_of_its_own(tmp_path):
    """``--namespace /chair1``: every frame parameter is chair1's, the recorder records only
    the namespace, and every process takes the namespace and its clock's remap."""
    import yaml

    from epc_ros.core.sim.scenario import load_scenario
    from epc_ros.graph.nodes import node_block

    scenario_file = sim.resolve_scenario("wheelchair_short_elastic")
    scenario = load_scenario(scenario_file)
    document = yaml.safe_load(sim.prepare_run(
        scenario, scenario_file, tmp_path / "run", realtime=False,
        namespace="chair1").read_text())
    plant, controller = node_block(document, "plant"), node_block(document, "controller")
    assert (plant["odom_frame_id"], plant["base_frame_id"]) == ("chair1/odom", "chair1/base_link")
    assert controller["node"]["path_frame_id"] == "chair1/odom"
    assert node_block(document, "odometry")["odom_frame_id"] == "chair1/odom"
    assert node_block(document, "recorder")["own_namespace_only"] is True
    solo = yaml.safe_load(sim.prepare_run(scenario, scenario_file, tmp_path / "solo",
                                          realtime=False).read_text())
    assert node_block(solo, "plant").get("odom_frame_id", "odom") == "odom"
    assert "own_namespace_only" not in node_block(solo, "recorder")
    assert sim.namespace_ros_args("/chair1") == ["-r", "__ns:=/chair1",
                                                 "-r", "/clock:=/chair1/clock"]
    assert sim.namespace_ros_args("/") == []


def test_start_puts_the_namespace_before_a_nodes_own_ros_args(tmp_path, monkeypatch):
    started = []
    monkeypatch.setattr(sim, "popen_tied", lambda argv, **kwargs: started.append(argv))
    monkeypatch.setattr(sim, "executable", lambda name: tmp_path / name)
    graph = sim.GraphProcesses(tmp_path, tmp_path / "params.yaml",
                               common_ros_args=sim.namespace_ros_args("chair2"))
    graph.ros_args["controller"] = ["-p", "node.lockstep:=true"]
    graph.start("controller")
    graph.start_composed(list(sim.SIM_NODES))
    separate, composed = started
    assert separate[separate.index("--ros-args"):] == [
        "--ros-args", "--params-file", str(tmp_path / "params.yaml"), "-r", "__ns:=/chair2",
        "-r", "/clock:=/chair2/clock", "-p", "node.lockstep:=true"]
    assert composed[-4:] == ["-r", "__ns:=/chair2", "-r", "/clock:=/chair2/clock"]


def test_a_bad_namespace_or_a_namespaced_fleet_is_refused_before_anything_runs(tmp_path,
                                                                              capsys):
    assert sim.main(["wheelchair_short_elastic", "--out", str(tmp_path / "a"),
                     "--namespace", "chair 1"]) == 1
    assert "not a valid ROS namespace" in capsys.readouterr().err
    assert sim.main(["wheelchair_short_elastic", "--out", str(tmp_path / "b"),
                     "--fleet", "2", "--namespace", "chair1"]) == 1
    assert "drop --namespace" in capsys.readouterr().err
    assert sim.main(["wheelchair_short_elastic", "--out", str(tmp_path / "c"),
                     "--fleet", "0"]) == 1
    assert "at least 1" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_prefixes_name_graph_nodes_and_a_command():
    given = ["plant, driver=ip netns exec robot", "recorder=taskset -c 1"]
    assert sim.parse_prefixes(given) == {
        "plant": ["ip", "netns", "exec", "robot"], "driver": ["ip", "netns", "exec", "robot"],
        "recorder": ["taskset", "-c", "1"]}
    for bad, message in (("plant", "NODES=COMMAND"), ("plant=", "NODES=COMMAND"),
                         ("planner=ip netns exec a", "no node 'planner'")):
        with pytest.raises(ValueError, match=message):
            sim.parse_prefixes([bad])
    with pytest.raises(ValueError, match="plant has a prefix already"):
        sim.parse_prefixes(["plant=a", "plant,driver=b"])


def test_a_composed_run_is_one_process_per_prefix_the_plants_first():
    far = ("ip", "netns", "exec", "robot")
    groups = sim.composed_groups(list(sim.SIM_NODES), dict.fromkeys(
        ("plant", "operator", "input", "odometry", "driver"), far))
    assert groups == {
        sim.COMPOSED: (["driver", "input", "odometry", "operator", "plant"], far),
        f"{sim.COMPOSED}-2": (["recorder", "controller"], ())}
    assert sim.composed_groups(list(sim.SIM_NODES), {}) == {
        sim.COMPOSED: (list(sim.SIM_NODES), ())}


def test_a_prefix_goes_in_front_of_the_nodes_command(tmp_path, monkeypatch):
    started = []
    monkeypatch.setattr(sim, "popen_tied", lambda argv, **kwargs: started.append(argv))
    monkeypatch.setattr(sim, "executable", lambda name: tmp_path / name)
    graph = sim.GraphProcesses(tmp_path, tmp_path / "params.yaml")
    graph.prefixes.update({"driver": ["ip", "netns", "exec", "robot"],
                           "composed-2": ["taskset", "-c", "1"]})
    graph.start("driver")
    graph.start_composed(["controller", "recorder"], process_name="composed-2")
    separate, composed = started
    assert separate[:5] == ["ip", "netns", "exec", "robot", str(tmp_path / "driver")]
    assert composed[:4] == ["taskset", "-c", "1", sys.executable]
    assert (tmp_path / "logs" / "composed-2.log").exists()


def test_the_robot_profile_takes_shared_memory_out_on_every_interface():
    """config/fastdds_udp_only.xml (README: On real hardware): the realtime graph's choice
    for a robot, UDP without an interface white list."""
    import xml.etree.ElementTree as ElementTree
    from pathlib import Path

    namespace = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"
    root = ElementTree.parse(Path(__file__).resolve().parents[2] / "config"
                             / "fastdds_udp_only.xml").getroot()
    assert [e.text for e in root.iter(f"{namespace}useBuiltinTransports")] == ["false"]
    assert [e.text for e in root.iter(f"{namespace}type")] == ["UDPv4"]
    assert not list(root.iter(f"{namespace}interfaceWhiteList"))
