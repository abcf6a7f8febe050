"""The whole graph as separate processes, as `epc-ros sim` starts it; outcomes read from bags."""

import math
import time

import numpy as np
import pytest

from epc_ros.core.sim.scenario import load_scenario
from epc_ros.tools.sim import resolve_scenario, run_scenario

from helpers.stops import assert_stops_within_deceleration

pytestmark = pytest.mark.timeout(600)


@pytest.fixture(scope="module")
def default_runs(default_scenario_run, tmp_path_factory):
    """The default scenario (wheelchair, sine path, obstacle, elastic) twice in lockstep."""
    run_dir = tmp_path_factory.mktemp("default_again")
    return [default_scenario_run, (run_dir, run_scenario(resolve_scenario("default"), run_dir))]


def test_default_scenario_passes_the_obstacle_and_returns(default_runs):
    run_dir, summary = default_runs[0]
    assert summary["plant_exit_code"] == 0, summary
    assert summary["elastic_ticks"] > 0
    assert not summary["hit_obstacle"]
    assert summary["min_footprint_clearance_m"] > 0.0
    assert summary["max_abs_lateral_2m_after_release_m"] < 0.05
    assert_stops_within_deceleration(summary, load_scenario(resolve_scenario("default")))
    assert (run_dir / "run.png").stat().st_size > 10_000
    assert (run_dir / "bag" / "metadata.yaml").is_file()


def test_the_same_lockstep_scenario_twice_gives_the_same_figures(default_runs):
    (_, first), (_, second) = default_runs
    for key, value in first.items():
        if isinstance(value, float) and not key.startswith("wall_time"):  # wall clock
            assert second[key] == pytest.approx(value, abs=1e-6), key


@pytest.mark.parametrize("name", ["wheelchair_line_guided", "wheelchair_sine_guided"])
def test_guided_runs_converge(tmp_path, name):
    summary = run_scenario(resolve_scenario(name), tmp_path, plot=False)
    assert summary["plant_exit_code"] == 0, summary
    assert_stops_within_deceleration(summary, load_scenario(resolve_scenario(name)))
    # |y| < 1 cm and |theta| < 1 deg from a stated path length on: 8 m of travel.
    assert summary["settling_distance_m"] < 8.0, summary


def test_killing_the_operator_in_realtime_stops_the_wheelchair(tmp_path):
    """Realtime: the joystick stream stops; the controller brakes at the input timeout and
    the commanded speed is zero by timeout + v/a_max."""
    timeout_s, a_max = 0.25, 1.2              # controller defaults (config/wheelchair.yaml)
    killed = {}

    def kill_operator(graph):
        time.sleep(9.0)
        killed["wall"] = time.monotonic()
        graph.stop(["operator"])

    # Hands off for the first 3 s: seven processes starting on two cores can delay the
    # first samples past the input node's max age, and after a rejected sample the input
    # must be neutral again before it enables motion (as it must be at start-up).
    scenario = resolve_scenario("wheelchair_line_guided").read_text().replace(
        "start_delay_s: 1.0", "start_delay_s: 3.0")
    assert "start_delay_s: 3.0" in scenario
    scenario_file = tmp_path / "realtime_kill.yaml"
    scenario_file.write_text(scenario)
    summary = run_scenario(scenario_file, tmp_path / "run", realtime=True, plot=False,
                           on_started=kill_operator)
    assert killed
    bag = tmp_path / "run" / "bag"
    joy = stamped_rows(bag, "/joy", lambda m: ())
    last_input_s = joy[:, 0].max()
    rows = stamped_rows(bag, "/epc/state", lambda m: (m.speed, m.mode))
    before = rows[rows[:, 0] <= last_input_s]
    speed_at_loss = before[-1, 1]
    assert speed_at_loss > 0.3
    after = rows[rows[:, 0] > last_input_s]
    stopped = after[after[:, 1] == 0.0]
    assert len(stopped) > 0, "the wheelchair never stopped"
    stop_delay = stopped[0, 0] - last_input_s
    assert stop_delay <= timeout_s + speed_at_loss / a_max + 0.05
    assert np.all(after[after[:, 0] > last_input_s + timeout_s + 0.05, 2] == 3)   # FAULT
    assert math.isfinite(summary["sim_time_s"])
    # The controller's stop, not the driver's, and both within a_max.
    assert_stops_within_deceleration(summary, load_scenario(scenario_file))


def stamped_rows(bag, topic, fields):
    """[(header stamp in s, *fields(message))] of one topic, sorted by stamp."""
    from rosbags.highlevel import AnyReader

    from epc_ros.bag.typestore import typestore
    with AnyReader([bag], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        assert connections, f"{topic} is not in the bag"
        rows = []
        for connection, _, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
            rows.append((stamp, *fields(message)))
    return np.array(sorted(rows)).reshape(len(rows), -1)
