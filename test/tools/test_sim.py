"""epc-ros sim's helpers that need no graph: the plant log's figures, the nodes' environment."""

from epc_ros.tools import sim

FINISHED = ("[INFO] [1797097622.731703868] [plant]: finished: 1200 steps, 12 s simulated in "
            "15.148 s wall (12.623 ms per step; step 0 took 0.014 s)\n")


def test_plant_log_figures_reads_the_finished_line(tmp_path):
    log = tmp_path / "plant.log"
    log.write_text("[INFO] [1797097603.2] [plant]: scenario 'x'\n" + FINISHED)
    assert sim.plant_log_figures(log) == {"steps": 1200, "wall_time_stepping_s": 15.148,
                                          "wall_time_first_step_s": 0.014}


def test_plant_log_figures_of_an_unfinished_run_are_empty(tmp_path):
    log = tmp_path / "plant.log"
    log.write_text("[ERROR] [1797097603.2] [plant]: lockstep watchdog: no driver command\n")
    assert sim.plant_log_figures(log) == {}
    assert sim.plant_log_figures(tmp_path / "missing.log") == {}


def test_graph_environment_gives_fast_dds_a_short_heartbeat(tmp_path, monkeypatch):
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.delenv("FASTDDS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.delenv("RMW_IMPLEMENTATION", raising=False)
    environment = sim.graph_environment(tmp_path)
    profiles = environment["FASTRTPS_DEFAULT_PROFILES_FILE"]
    assert "<heartbeatPeriod><sec>0</sec><nanosec>200000000</nanosec>" in open(profiles).read()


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


def _fake_runs(monkeypatch, plant_logs):
    """run_scenario_once replaced: each call writes the next plant log, exit 0 if 'finished'."""
    from epc_ros.tools import sim

    calls = []

    def run_once(scenario_file, run_dir, **options):
        log = plant_logs[len(calls)]
        calls.append(run_dir)
        (run_dir / "logs").mkdir(parents=True, exist_ok=True)
        (run_dir / "logs" / "plant.log").write_text(log)
        return {"plant_exit_code": 0 if "finished" in log else 1}

    monkeypatch.setattr(sim, "run_scenario_once", run_once)
    return sim, calls


def test_a_graph_whose_step_0_was_never_answered_is_started_again_once(tmp_path, monkeypatch):
    never = "[ERROR] [plant]: lockstep watchdog: no driver command for step 0 within 6 s\n"
    sim, calls = _fake_runs(monkeypatch, [never, "finished: 10 steps\n"])
    summary = sim.run_scenario(tmp_path / "s.yaml", tmp_path / "run")
    assert summary == {"plant_exit_code": 0, "start_retries": 1}
    assert len(calls) == 2
    assert (tmp_path / "run.start-failed-1" / "logs" / "plant.log").read_text() == never


def test_a_failure_after_step_0_is_not_retried(tmp_path, monkeypatch):
    later = "[ERROR] [plant]: lockstep watchdog: no driver command for step 12 within 6 s\n"
    sim, calls = _fake_runs(monkeypatch, [later, "finished\n"])
    summary = sim.run_scenario(tmp_path / "s.yaml", tmp_path / "run")
    assert summary == {"plant_exit_code": 1, "start_retries": 0} and len(calls) == 1
