"""The Scooter graph's chain in pure core, in lockstep order: the regression test of its loop.

Per step, as the nodes do it: the plant's ground truth -> the scripted person (pace regulated
on the ground-truth speed of M) -> handle wrench -> F/T sample -> WrenchShaper + interlock ->
UserIntent; glide encoders + steering joints -> ScooterOdometry -> pose and the speed of M
along the front wheel; steering joints -> (phi, sigma) -> ElasticPathController -> driver ->
steering angles -> plant step. The parameters are the graph's (config/scooter.yaml and the
scenario's overrides: ``in_process.chain_values``) and the chain is ``in_process.ScooterChain``,
so this is what `epc-ros sim scooter_line_obstacle` runs, without DDS.
"""

import dataclasses
import math

import numpy as np
import pytest

from epc_ros.core.analysis.run_metrics import (
    DECELERATION_TOLERANCE,
    max_abs_after,
    peak_deceleration,
    release_index,
)
from epc_ros.core.control.controller import (
    ControllerParameters,
    ElasticPathController,
    IntentSample,
    Mode,
    PoseSample,
    steering_sample_from_joints,
)
from epc_ros.core.input.input_shaping import WrenchShaper, WrenchShaperParameters
from epc_ros.core.kinematics.joints import STEERING_JOINTS
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry, splay_angles

from helpers.scooter_chain import XDIST_GROUP, line_obstacle_run, run_chain

# (the chain's loop is helpers.scooter_chain.run_chain; its two plain runs are made once for
# this module and test/tools/test_report_chapter6.py, on one xdist worker)
pytestmark = [pytest.mark.long_closed_loop, XDIST_GROUP]


@pytest.fixture(scope="module")
def obstacle_run():
    """(scenario, run) as designed: the run test/tools/test_report_chapter6.py reads too."""
    return line_obstacle_run("designed")


@pytest.fixture(scope="module")
def guided_run():
    """(scenario, run) without the push (shared with test_report_chapter6.py's no_push)."""
    return line_obstacle_run("no_push")


def _walking(run):
    # (the last half metre of the 14 m line is the braking approach to its end)
    return ((run["t"] > 4.0) & (run["s"] < 13.5)
            & np.isin(run["mode"], (Mode.GUIDED, Mode.ELASTIC)))


def test_guided_scooter_starts_straight_and_tracks_the_path(guided_run):
    _, run = guided_run
    # Leaving the splay pose (no rigid motion) the wheels are set along the path, not to the
    # least-squares fit of the splay (a sideways motion).
    first_guided = int(np.flatnonzero(run["mode"] == Mode.GUIDED)[0])
    assert abs(run["phi_command"][first_guided]) < 1e-6
    assert np.max(np.abs(run["y"])) < 0.01
    assert np.max(np.abs(run["yaw"])) < math.radians(1.0)
    assert set(np.unique(run["mode"])) <= {Mode.STOPPED, Mode.GUIDED}
    speed = run["speed"][_walking(run)]
    assert 0.5 < speed.min() and speed.max() < 0.8
    assert run["x"][-1] == pytest.approx(14.0, abs=0.2)  # stopped at the end of the path


def test_scooter_passes_the_obstacle_at_walking_pace_and_returns(obstacle_run):
    from epc_ros.tools.run_report import summarize_series

    scenario, run = obstacle_run
    series = {"state_time_s": run["t"], "s_m": run["s"], "lateral_m": run["lateral"],
              "heading_error_rad": run["yaw"], "alpha_translation": run["alpha_1"],
              "alpha_rotation": run["alpha_2"], "normal_input": run["torque"],
              "speed_mps": run["speed"], "mode": run["mode"], "limits": run["mode"] * 0,
              "truth_time_s": run["t"], "x_m": run["x"], "y_m": run["y"], "yaw_rad": run["yaw"]}
    summary = summarize_series(series, scenario)
    assert summary["min_footprint_clearance_m"] > 0.05, summary
    assert summary["elastic_ticks"] > 0
    # A lateral push is a translation request: it gives no yaw torque about the handle.
    assert np.max(np.abs(run["torque"])) < 1.0
    assert np.max(run["alpha_2"]) == 0.0
    speed = run["speed"][_walking(run)]
    assert 0.45 < speed.min() and speed.max() < 0.9
    # Back on the path (ground truth, not just odometry) within 3 m of the release.
    release = release_index(run["alpha_1"])
    assert release is not None
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(run["x"]),
                                                          np.diff(run["y"])))])
    assert max_abs_after(run["y"], travelled, release, 3.0) < 0.05
    assert summary["max_abs_lateral_3m_after_release_m"] < 0.05
    # Odometry stays on the ground truth through the sideways push (tyre slip).
    assert np.max(np.hypot(run["odom_x"] - run["x"], run["odom_y"] - run["y"])) < 0.02
    assert np.max(np.abs(run["odom_yaw"] - run["yaw"])) < math.radians(0.5)


def test_a_lateral_push_on_the_handle_is_no_torque_input():
    shaper = WrenchShaper(WrenchShaperParameters(filter_kind="none", force_deadband_n=0.0,
                                                 torque_deadband_nm=0.0))
    for step in range(60):
        shaper.update([0.0, 0.0, 0.0], stamp_ns=step * 10_000_000, now_ns=step * 10_000_000)
    shaped = shaper.update([0.0, 20.0, 0.5], stamp_ns=600_000_000, now_ns=600_000_000)
    assert shaped.ok
    np.testing.assert_allclose(shaped.wrench_in_base, [0.0, 20.0, 0.5], atol=1e-12)


def test_guided_start_from_the_splay_pose_aligns_the_front_wheel_with_the_path():
    from epc_ros.core.geometry.path_geometry import StraightLine

    geometry = ScooterGeometry()
    controller = ElasticPathController(ControllerParameters(vehicle="scooter"),
                                       path=StraightLine(length_m=10.0))
    splay = splay_angles(geometry.steering_wheel_positions())
    steering = steering_sample_from_joints(0, dict(zip(STEERING_JOINTS, splay)), geometry, None,
                                           max_curvature_per_m=2.0)
    assert steering.inconsistency > 0.5
    pose = PoseSample(0, 1.0, 0.0, 0.2, 0.0)
    output = controller.step(0, pose, IntentSample(0, 0.0, 0.0, 0.0, 0.0, True), steering)
    assert output.mode is Mode.GUIDED
    assert output.front_wheel_angle_rad == pytest.approx(-0.2, abs=1e-9)  # psi = 0
    assert output.curvature_command_per_m == pytest.approx(0.0, abs=1e-9)


A_MAX = ControllerParameters().max_deceleration_mps2


def test_the_end_of_path_stop_brakes_within_a_max_while_the_person_walks_on(guided_run):
    """The splay all at once took M from 0.65 m/s to 0.01 m/s in 0.25 s (4.6 m/s^2 peak);
    the profiled splay keeps the 50 ms peak within 1.1 a_max and still stops at the end."""
    _, run = guided_run
    peak = peak_deceleration(run["t"], run["x"], run["y"])
    assert peak <= DECELERATION_TOLERANCE * A_MAX, peak
    assert peak > 0.5 * A_MAX  # it did brake (not a roll-out)
    assert run["speed"][-1] < 0.02 and run["mode"][-1] == Mode.STOPPED
    assert run["x"][-1] == pytest.approx(14.0, abs=0.1)


LOCKED_RUN_S = 14.0
"""The locking run's length: 8 s locked. (The scenario's 26 s, measured: from 7.5 s on the
held Scooter creeps at one constant 9.3 mm/s, its peak speed at 7.51 s, and the whole run's
peak deceleration comes at the lock: the same figures in 14 s.)"""


def test_locking_the_scooter_at_walking_pace_brakes_within_a_max(obstacle_run):
    scenario, _ = obstacle_run
    run = run_chain(dataclasses.replace(scenario, duration_s=LOCKED_RUN_S), lock_at_s=6.0)
    at_lock = int(np.searchsorted(run["t"], 6.0))
    assert run["speed"][at_lock] > 0.5
    assert peak_deceleration(run["t"], run["x"], run["y"]) <= DECELERATION_TOLERANCE * A_MAX
    assert np.max(run["speed"][run["t"] > 7.5]) < 0.02  # held by the splay, pushed or not


def _final_position_error(run, prefix):
    return math.hypot(run[f"{prefix}_x"][-1] - run["x"][-1], run[f"{prefix}_y"][-1] - run["y"][-1])


@pytest.mark.parametrize("which", ["guided_run", "obstacle_run"])
def test_ideal_glide_wheels_give_the_pose_to_2_mm(which, request):
    """Ideal encoders (the default plant has 2048 counts; here 0 = exact): the steering
    rows, whose tyres slip, no longer bias the pose (they did by 6.3 mm), guided or pushed
    round the obstacle of scooter_line_obstacle."""
    scenario, _ = request.getfixturevalue(which)
    run = run_chain(scenario, plant_changes={"glide_encoder_counts_per_rev": 0})
    assert _final_position_error(run, "odom") <= 0.002


def test_quantized_noisy_glide_wheels_and_slipping_tyres_the_pose_and_its_test(obstacle_run):
    """2048 counts/rev, 2e-4 rad reading noise, tyres slipping under the 18 N push: the pose
    error is within the estimator's own 2 sigma and no larger than glide-only dead
    reckoning on the same readings, and the chi-square statistic (steering rows against the
    glide wheels) averages its degrees of freedom (0.8-1.2 x), so the test has power."""
    scenario, _ = obstacle_run
    run = run_chain(scenario, plant_changes={
        "glide_encoder_counts_per_rev": 2048, "glide_encoder_noise_std_rad": 2e-4})
    error = _final_position_error(run, "odom")
    assert error <= 2.0 * math.sqrt(run["position_variance"][-1])
    assert error <= _final_position_error(run, "dead") + 1e-12
    tested = np.isfinite(run["chi_square"]) & (run["dof"] > 0)
    ratio = np.mean(run["chi_square"][tested]) / np.mean(run["dof"][tested])
    assert 0.8 <= ratio <= 1.2, ratio
