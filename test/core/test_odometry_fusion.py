"""Tests for the weighted least-squares odometry fusion and its fault flags."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from epc_ros.core.estimation import odometry_fusion
from epc_ros.core.estimation.odometry_fusion import (
    OdometryParameters,
    ScooterOdometry,
    WheelchairGeometry,
    WheelchairOdometry,
    chi_square_survival,
    chi_square_threshold,
    displacement_between,
    pose_after_displacement,
    twist_from_wheel_speeds,
    wheel_speeds_from_twist,
)
from epc_ros.core.kinematics.scooter_geometry import (
    ScooterGeometry,
    glide_wheel_rows,
    steering_angles_from_motion,
    twist_from_motion,
)

PERIOD_NS = 10_000_000
PERIOD_S = PERIOD_NS / 1e9
CHAIR = WheelchairGeometry()
SCOOTER = ScooterGeometry()
GLIDE_ROWS = glide_wheel_rows(SCOOTER.glide_wheel_positions(), SCOOTER.glide_wheel_angles())


def _chair_increments(speed: float, yaw_rate: float, dt_s: float) -> np.ndarray:
    return np.array(wheel_speeds_from_twist(CHAIR, speed, yaw_rate)) * dt_s


def _glide_increments(twist: np.ndarray, dt_s: float) -> np.ndarray:
    return GLIDE_ROWS @ twist * dt_s / SCOOTER.glide_wheel_radius_m


def _scooter_motion(phi: float, sigma: float, speed: float):
    twist = twist_from_motion(phi, sigma, speed)
    steering = steering_angles_from_motion(phi, sigma, SCOOTER.steering_wheel_positions(),
                                           np.zeros(3))
    return twist, steering


@pytest.mark.parametrize(
    ("dof", "probability", "expected"),
    [(1, 0.05, 3.841459), (2, 0.05, 5.991465), (3, 1e-3, 16.26624), (4, 0.01, 13.27670),
     (5, 0.05, 11.07050), (6, 1e-4, 27.85634)],
)
def test_chi_square_threshold_matches_tables(dof, probability, expected):
    assert chi_square_threshold(dof, probability) == pytest.approx(expected, rel=1e-5)
    assert chi_square_survival(expected, dof) == pytest.approx(probability, rel=1e-4)


@settings(max_examples=80, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-6, 6), st.floats(-3, 3))
def test_displacement_between_inverts_pose_after_displacement(dx, dy, dyaw, yaw):
    start = np.array([1.0, -2.0, yaw])
    end = pose_after_displacement(start, (dx, dy, dyaw))
    assert_allclose(displacement_between(start, end), [dx, dy, dyaw], atol=1e-9)


def test_exponential_is_an_exact_arc():
    # 1 m/s with 0.5 rad/s for 2 s from the origin: a circle of radius 2 m.
    end = pose_after_displacement((0, 0, 0), (2.0, 0.0, 1.0))
    assert_allclose(end, [2 * math.sin(1.0), 2 * (1 - math.cos(1.0)), 1.0])
    tiny = pose_after_displacement((0, 0, 0), (2.0, 0.0, 1e-9))
    assert_allclose(tiny, [2.0, 1e-9, 1e-9], atol=1e-12)


@pytest.mark.parametrize("dyaw", [0.0, 1e-5, 1e-3 * 0.999, 1e-3 * 1.001, 0.7, -2.5])
def test_pose_jacobians_match_finite_differences(dyaw):
    pose = np.array([0.3, -0.4, 0.9])
    displacement = np.array([0.2, -0.05, dyaw])
    by_pose, by_displacement = odometry_fusion._pose_jacobians(pose, displacement)
    step = 1e-6
    for column in range(3):
        delta = np.zeros(3)
        delta[column] = step
        numeric_pose = (pose_after_displacement(pose + delta, displacement)
                        - pose_after_displacement(pose - delta, displacement)) / (2 * step)
        numeric_disp = (pose_after_displacement(pose, displacement + delta)
                        - pose_after_displacement(pose, displacement - delta)) / (2 * step)
        assert_allclose(by_pose[:, column], numeric_pose, atol=1e-7)
        assert_allclose(by_displacement[:, column], numeric_disp, atol=1e-7)


@settings(max_examples=200, deadline=None)
@given(st.floats(-4.0, 4.0), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-2.0, 2.0),
       st.integers(0, 2**32 - 1))
def test_float_covariance_propagation_is_the_jacobian_product(yaw, dx, dy, dyaw, seed):
    """_propagated_pose_covariance (floats on the Jacobians' zeros and ones) is
    J_p P J_p^T + J_xi C J_xi^T, symmetrized, as numpy multiplies it (any P and C, also
    asymmetric)."""
    generator = np.random.default_rng(seed)
    pose_covariance = generator.normal(size=(3, 3)) * 10.0 ** generator.uniform(-8, 0)
    displacement_covariance = generator.normal(size=(3, 3)) * 10.0 ** generator.uniform(-8, 0)
    by_pose, by_displacement = odometry_fusion._pose_jacobians(np.array([0.3, -0.2, yaw]),
                                                               np.array([dx, dy, dyaw]))
    expected = (by_pose @ pose_covariance @ by_pose.T
                + by_displacement @ displacement_covariance @ by_displacement.T)
    expected = 0.5 * (expected + expected.T)
    propagated = odometry_fusion._propagated_pose_covariance(
        pose_covariance, yaw, (dx, dy, dyaw), displacement_covariance)
    scale = float(np.abs(pose_covariance).max() + np.abs(displacement_covariance).max())
    assert_allclose(propagated, expected, rtol=1e-13, atol=1e-14 * scale)
    assert np.array_equal(propagated, propagated.T)


def _tracked_with_arrays(resolution, time_constant_s, stamps_ns, readings):
    """EncoderCountTracker's rule in numpy's array form (what its float loop replaced)."""
    estimate = speed = None
    previous_ns = None
    tracked = []
    for stamp_ns, reading in zip(stamps_ns, readings):
        low = np.asarray(reading, dtype=float)
        if previous_ns is None or stamp_ns <= previous_ns:
            new = low + 0.5 * resolution
            speed = np.zeros(low.shape)
        else:
            dt_s = (stamp_ns - previous_ns) / 1e9
            new = np.clip(estimate + speed * dt_s, low, low + resolution)
            smoothing = 1.0 - math.exp(-dt_s / time_constant_s)
            speed = speed + smoothing * ((new - estimate) / dt_s - speed)
        previous_ns, estimate = stamp_ns, new
        tracked.append(new.copy())
    return tracked


@settings(max_examples=60, deadline=None)
@given(st.integers(64, 8192), st.floats(0.01, 0.5), st.floats(-20.0, 20.0),
       st.floats(-20.0, 20.0), st.integers(0, 2**32 - 1))
def test_the_count_tracker_is_its_array_rule(counts, time_constant_s, left_speed, right_speed,
                                             seed):
    """Whole-count readings of two wheels at irregular (also repeated) stamps: the float
    tracker's angles equal the array rule's."""
    generator = np.random.default_rng(seed)
    resolution = 2.0 * math.pi / counts
    steps = generator.integers(0, 30_000_000, size=80)
    stamps_ns = np.cumsum(steps).tolist()
    times = np.array(stamps_ns) / 1e9
    angles = np.column_stack([left_speed * times, right_speed * times])
    angles += generator.normal(0.0, 0.01, size=angles.shape)
    readings = np.floor(angles / resolution) * resolution
    tracker = odometry_fusion.EncoderCountTracker(counts, time_constant_s)
    tracked = [tracker.update(stamp, reading) for stamp, reading in zip(stamps_ns, readings)]
    expected = _tracked_with_arrays(resolution, time_constant_s, stamps_ns, readings)
    for value, reference in zip(tracked, expected):
        assert value.shape == reference.shape
        assert_allclose(value, reference, rtol=1e-15, atol=0.0)


def test_wheel_speed_conversions_are_inverse():
    left, right = wheel_speeds_from_twist(CHAIR, 0.8, -0.6)
    assert twist_from_wheel_speeds(CHAIR, left, right) == pytest.approx((0.8, -0.6))


def test_first_sample_only_sets_the_baseline():
    odometry = WheelchairOdometry(CHAIR)
    first = odometry.update(0, [10.0, -3.0])
    assert not first.ok
    assert "baseline" in first.reason
    assert_allclose(first.pose, 0.0)


@settings(max_examples=40, deadline=None)
@given(st.floats(-2, 2), st.floats(-2, 2))
def test_wheelchair_recovers_a_known_twist_exactly(speed, yaw_rate):
    odometry = WheelchairOdometry(CHAIR)
    positions = np.array([3.0, -1.0])
    odometry.update(0, positions)
    for tick in range(1, 51):
        positions = positions + _chair_increments(speed, yaw_rate, PERIOD_S)
        update = odometry.update(tick * PERIOD_NS, positions)
        assert update.ok
    assert_allclose(update.twist, [speed, 0.0, yaw_rate], atol=1e-9)
    expected = pose_after_displacement((0, 0, 0), (speed * 0.5, 0.0, yaw_rate * 0.5))
    assert_allclose(update.pose, expected, atol=1e-9)
    assert update.chi_square < 1e-12


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.2, 1.2), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
def test_scooter_recovers_a_known_twist_exactly(phi, sigma, speed):
    twist, steering = _scooter_motion(phi, sigma, speed)
    odometry = ScooterOdometry(SCOOTER)
    positions = np.zeros(3)
    odometry.update(0, positions, steering)
    for tick in range(1, 21):
        positions = positions + _glide_increments(twist, PERIOD_S)
        update = odometry.update(tick * PERIOD_NS, positions, steering)
        assert update.ok
    assert_allclose(update.twist, twist, atol=1e-9)
    assert_allclose(update.pose, pose_after_displacement((0, 0, 0), twist * 0.2), atol=1e-9)
    assert update.chi_square < 1e-6
    assert not update.is_inconsistent


def test_scooter_without_steering_angles_uses_the_glide_wheels_alone():
    twist, _ = _scooter_motion(0.2, 0.4, 1.0)
    odometry = ScooterOdometry(SCOOTER)
    odometry.update(0, np.zeros(3))
    update = odometry.update(PERIOD_NS, _glide_increments(twist, PERIOD_S))
    assert update.ok
    assert_allclose(update.twist, twist, atol=1e-9)
    assert update.residuals.size == 3
    assert math.isinf(update.chi_square_threshold)


@pytest.mark.parametrize("vehicle", ["wheelchair", "scooter"])
def test_a_dropped_sample_loses_no_distance(vehicle):
    if vehicle == "wheelchair":
        make = lambda: WheelchairOdometry(CHAIR)  # noqa: E731
        increment = _chair_increments(0.9, 0.4, PERIOD_S)
        steering = None
    else:
        make = lambda: ScooterOdometry(SCOOTER)  # noqa: E731
        twist, steering = _scooter_motion(0.3, 0.6, 1.1)
        increment = _glide_increments(twist, PERIOD_S)
    full, lossy = make(), make()
    positions = np.zeros(len(increment))
    for odometry in (full, lossy):
        odometry._update(0, positions, steering)
    for tick in range(1, 41):
        positions = positions + increment
        full._update(tick * PERIOD_NS, positions, steering)
        if tick % 3 != 0 and tick not in (10, 11, 12):  # drop every third and a burst
            lossy._update(tick * PERIOD_NS, positions, steering)
    assert_allclose(lossy.pose, full.pose, atol=1e-9)


def test_twist_covariance_scales_with_encoder_noise_squared():
    def covariance(std):
        odometry = WheelchairOdometry(CHAIR, OdometryParameters(encoder_increment_std_rad=std))
        odometry.update(0, [0.0, 0.0])
        return odometry.update(PERIOD_NS, _chair_increments(1.0, 0.2, PERIOD_S)).twist_covariance

    small, large = covariance(1e-3), covariance(2e-3)
    assert large[0, 0] == pytest.approx(4 * small[0, 0])
    assert large[2, 2] == pytest.approx(4 * small[2, 2])
    assert large[1, 1] == pytest.approx(small[1, 1])  # set by the no-slip constraint alone
    # One encoder increment std of R*s on each wheel: var(v) = (R s)^2 / 2 / dt^2.
    expected = (CHAIR.wheel_radius_m * 1e-3) ** 2 / 2 / PERIOD_S**2
    assert small[0, 0] == pytest.approx(expected)


def test_the_glide_wheels_own_the_scooter_pose_the_steering_rows_only_test_it():
    twist, steering = _scooter_motion(0.2, 0.5, 1.0)
    with_angles, glide_only = ScooterOdometry(SCOOTER), ScooterOdometry(SCOOTER)
    with_angles.update(0, np.zeros(3), steering)
    glide_only.update(0, np.zeros(3))
    increments = _glide_increments(twist, PERIOD_S)
    fused = with_angles.update(PERIOD_NS, increments, steering).twist_covariance
    alone = glide_only.update(PERIOD_NS, increments).twist_covariance
    # The steering wheels' tyres slip under the push: their rows would bias the pose, so
    # it (and its covariance) is the glide wheels' alone; the rows feed the chi-square test.
    assert_allclose(fused, alone, rtol=1e-12, atol=0.0)


def test_pose_covariance_grows_while_driving():
    odometry = WheelchairOdometry(CHAIR)
    positions = np.zeros(2)
    odometry.update(0, positions)
    traces = []
    for tick in range(1, 101):
        positions = positions + _chair_increments(1.0, 0.3, PERIOD_S)
        traces.append(np.trace(odometry.update(tick * PERIOD_NS, positions).pose_covariance))
    assert np.all(np.diff(traces) > 0)
    assert np.all(np.linalg.eigvalsh(odometry.pose_covariance) >= -1e-15)


@pytest.mark.parametrize(
    ("stamp", "positions", "reason"),
    [
        (2 * PERIOD_NS, [float("nan"), 0.0], "non-finite"),
        (2 * PERIOD_NS, [float("inf"), 0.0], "non-finite"),
        (PERIOD_NS, [0.01, 0.01], "not after"),
        (PERIOD_NS // 2, [0.01, 0.01], "not after"),
        (2 * PERIOD_NS, [50.0, 0.0], "max_wheel_speed_rad_per_s"),
        (2 * PERIOD_NS, [0.0], "expected 2 wheel positions"),
        (2 * PERIOD_NS, ["a", "b"], "not numeric"),
        (2.0e7, [0.01, 0.01], "integer"),
        (True, [0.01, 0.01], "integer"),
    ],
)
def test_bad_samples_are_rejected_with_a_reason_and_change_nothing(stamp, positions, reason):
    odometry = WheelchairOdometry(CHAIR)
    odometry.update(0, [0.0, 0.0])
    before = odometry.update(PERIOD_NS, [0.05, 0.05])
    update = odometry.update(stamp, positions)
    assert not update.ok
    assert reason in update.reason
    assert_allclose(update.pose, before.pose)
    # The next good sample fuses the whole interval since the last accepted one.
    after = odometry.update(3 * PERIOD_NS, [0.15, 0.15])
    assert after.ok
    assert after.pose[0] == pytest.approx(0.15 * CHAIR.wheel_radius_m)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(),
                          st.none(), st.text(max_size=2)), max_size=4),
       st.one_of(st.integers(-10**12, 10**12), st.floats(), st.none()))
def test_update_never_raises_on_garbage(positions, stamp):
    odometry = ScooterOdometry(SCOOTER)
    odometry.update(0, np.zeros(3), np.zeros(3))
    update = odometry.update(stamp, positions, positions)  # type: ignore[arg-type]
    assert isinstance(update.ok, bool)


def test_persistent_rejections_rebaseline():
    params = OdometryParameters(rebaseline_after_rejections=3)
    odometry = WheelchairOdometry(CHAIR, params)
    odometry.update(0, [0.0, 0.0])
    reasons = [odometry.update(tick * PERIOD_NS, [1000.0, 1000.0]).reason for tick in (1, 2, 3)]
    assert "re-baselined" not in reasons[0]
    assert "re-baselined" in reasons[2]
    update = odometry.update(4 * PERIOD_NS, [1000.01, 1000.01])
    assert update.ok
    assert update.pose[0] == pytest.approx(0.01 * CHAIR.wheel_radius_m)


def test_long_gap_is_integrated_but_not_fault_tested():
    twist, steering = _scooter_motion(0.0, 0.0, 1.0)
    odometry = ScooterOdometry(SCOOTER)
    odometry.update(0, np.zeros(3), steering)
    update = odometry.update(2 * 10**9, _glide_increments(twist, 2.0), steering)
    assert update.ok
    assert "max_sample_gap_s" in update.reason
    assert update.pose[0] == pytest.approx(2.0)
    assert math.isinf(update.chi_square_threshold)


def _run_faulty(wheel: int, fault: str, ticks: int = 6, *, exclude: bool = True):
    twist, steering = _scooter_motion(0.3, 0.5, 1.0)
    odometry = ScooterOdometry(SCOOTER, OdometryParameters(exclude_suspect_constraint=exclude))
    positions = np.zeros(3)
    updates = [odometry.update(0, positions, steering)]
    for tick in range(1, ticks + 1):
        increments = _glide_increments(twist, PERIOD_S)
        increments[wheel] = 0.0 if fault == "stuck" else 0.6 * increments[wheel]
        positions = positions + increments
        updates.append(odometry.update(tick * PERIOD_NS, positions, steering))
    return twist, updates


@pytest.mark.parametrize("fault", ["stuck", "slipping"])
@pytest.mark.parametrize("wheel", [0, 1, 2])
def test_faulty_glide_wheel_is_flagged_and_identified(wheel, fault):
    twist, updates = _run_faulty(wheel, fault)
    persistence = OdometryParameters().fault_persistence_samples
    assert [u.is_fault_detected for u in updates[1:]] == (
        [False] * (persistence - 1) + [True] * (len(updates) - persistence)
    )
    assert all(u.is_inconsistent and u.suspect_wheel == wheel for u in updates[1:])
    assert updates[-1].suspect_constraint == wheel
    assert updates[-1].is_suspect_excluded
    # Leaving the suspect out keeps the estimate exact.
    assert_allclose(updates[-1].twist, twist, atol=1e-9)
    assert int(np.argmax(np.abs(updates[-1].residuals))) == wheel


@pytest.mark.parametrize(("reading", "expected_suspect"), [(0.8, None), (0.6, 1)])
def test_identification_abstains_while_two_explanations_fit(reading, expected_suspect):
    """Driving straight, glide wheel 1 misreading by 20 % fits the data as well as a skid of
    the front wheel (both leave-one-out fits pass), so no wheel is named; at 40 % only one
    explanation survives."""
    twist, steering = _scooter_motion(0.0, 0.0, 1.0)
    odometry = ScooterOdometry(SCOOTER)
    odometry.update(0, np.zeros(3), steering)
    increments = _glide_increments(twist, PERIOD_S)
    increments[1] *= reading
    update = odometry.update(PERIOD_NS, increments, steering)
    assert update.is_inconsistent
    assert update.suspect_wheel == expected_suspect


def test_without_exclusion_a_faulty_wheel_corrupts_the_estimate():
    twist, updates = _run_faulty(1, "stuck", exclude=False)
    assert updates[-1].suspect_wheel == 1
    assert not updates[-1].is_suspect_excluded
    assert np.max(np.abs(updates[-1].twist - twist)) > 0.01


def test_healthy_noisy_data_keeps_false_alarms_below_the_bound():
    """3000 samples with noise drawn from the stated model: few alarms, none declared."""
    params = OdometryParameters()
    rng = np.random.default_rng(7)
    odometry = ScooterOdometry(SCOOTER, params)
    positions = np.zeros(3)
    count, inconsistent, declared = 3000, 0, 0
    for tick in range(count + 1):
        phi = 0.5 * math.sin(tick * 0.003)
        sigma = 0.8 * math.cos(tick * 0.002)
        twist, steering = _scooter_motion(phi, sigma, 1.0)
        if tick:
            positions = positions + _glide_increments(twist, PERIOD_S) + rng.normal(
                scale=params.encoder_increment_std_rad, size=3)
        measured = steering + rng.normal(scale=params.steering_angle_std_rad, size=3)
        update = odometry.update(tick * PERIOD_NS, positions, measured)
        if tick:
            assert update.ok
            inconsistent += update.is_inconsistent
            declared += update.is_fault_detected
    # p = 1e-3 per sample; 12 / 3000 is a generous binomial upper bound (expected <= 3).
    assert inconsistent <= 12
    assert declared == 0


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.2, 1.2), st.floats(-1.5, 1.5), st.integers(0, 2),
       st.sampled_from([0.0, 0.5, 1.3]), st.integers(0, 2**16))
def test_a_named_suspect_is_always_the_faulty_wheel(phi, sigma, wheel, scale, seed):
    """Identification may abstain (one wheel barely rolling makes two faults look alike)
    but must never blame a healthy wheel."""
    params = OdometryParameters()
    rng = np.random.default_rng(seed)
    twist, steering = _scooter_motion(phi, sigma, 1.2)
    odometry = ScooterOdometry(SCOOTER, params)
    positions = np.zeros(3)
    odometry.update(0, positions, steering)
    for tick in range(1, 6):
        increments = _glide_increments(twist, PERIOD_S)
        increments[wheel] *= scale
        positions = positions + increments + rng.normal(
            scale=params.encoder_increment_std_rad, size=3)
        update = odometry.update(tick * PERIOD_NS, positions, steering)
        if update.suspect_wheel is not None:
            assert update.suspect_wheel == wheel


def test_bad_configuration_raises():
    with pytest.raises(ValueError, match="fault_persistence_samples"):
        OdometryParameters(fault_persistence_samples=0)
    with pytest.raises(ValueError, match="reference_point_from_rear_m"):
        WheelchairGeometry(reference_point_from_rear_m=2.0)
    with pytest.raises(ValueError, match="covariance"):
        WheelchairOdometry(CHAIR).reset((0, 0, 0), np.eye(2))


def test_reset_restarts_from_the_given_pose():
    odometry = WheelchairOdometry(CHAIR)
    odometry.reset((1.0, 2.0, math.pi / 2), np.eye(3) * 0.01)
    odometry.update(0, [0.0, 0.0])
    update = odometry.update(PERIOD_NS, [0.1, 0.1])
    assert_allclose(update.pose, [1.0, 2.0 + 0.1 * CHAIR.wheel_radius_m, math.pi / 2])
    assert update.pose_covariance[0, 0] >= 0.01


def test_wheelchair_footprint_places_the_reference_point():
    corners = CHAIR.footprint_vertices()
    assert corners[:, 0].max() == pytest.approx(0.8)
    assert corners[:, 0].min() == pytest.approx(-0.3)
    assert corners[:, 1].max() == pytest.approx(0.34)


def test_count_tracker_stays_inside_the_count_and_removes_most_of_its_noise():
    counts = 4096
    resolution = 2.0 * math.pi / counts
    tracker = odometry_fusion.EncoderCountTracker(counts, 0.05)
    time = np.arange(600) * 0.01
    # A wheel speeding up from rest and weaving: 2-9 rad/s, as the wheelchair's.
    truth = np.column_stack([2.0 * time + 0.5 * time**2, 3.0 * time - 0.4 * np.cos(1.3 * time)])
    readings = np.floor(truth / resolution) * resolution
    tracked = np.array([tracker.update(index * 10_000_000, reading)
                        for index, reading in enumerate(readings)])
    assert np.all(tracked >= readings) and np.all(tracked <= readings + resolution)
    raw_error = (readings + 0.5 * resolution - truth)[50:]
    tracked_error = (tracked - truth)[50:]
    # The step-to-step error (what a heading difference integrates) shrinks (to 0.65x here).
    assert (np.std(np.diff(tracked_error, axis=0))
            < 0.75 * np.std(np.diff(raw_error, axis=0)))


def test_wheelchair_odometry_tracks_counts_only_when_told_its_resolution():
    geometry = WheelchairGeometry()
    exact = WheelchairOdometry(geometry)
    tracked = WheelchairOdometry(geometry, OdometryParameters(encoder_counts_per_revolution=4096))
    for odometry in (exact, tracked):
        odometry.update(0, [0.0, 0.0])
        odometry.update(10_000_000, [0.05, 0.05])
    assert exact.pose[0] == pytest.approx(0.05 * geometry.wheel_radius_m, rel=1e-12)
    # Both wheels start at the middle of their counts and turn alike: the tracked chair
    # drives straight, within a count of the exact distance.
    assert tracked.pose[0] == pytest.approx(exact.pose[0], abs=2 * math.pi / 4096 * 0.17)
    assert tracked.pose[2] == pytest.approx(0.0, abs=1e-12)
    tracked.reset()
    assert tracked.update(20_000_000, [float("nan"), 0.0]).ok is False


def _weighted_solve(rows, measured, variances):
    """The odometry's weighted solve, uncached: the one-SVD factorization, then the solve."""
    factorization = odometry_fusion._factorize(rows, variances)
    return odometry_fusion._solve_factorized(factorization, rows, measured)


def _lstsq_and_pinv(rows, measured, variances):
    """The weighted solve as lstsq + pinv spell it (what _factorize replaced)."""
    weights = 1.0 / np.sqrt(variances)
    weighted = rows * weights[:, None]
    displacement, *_ = np.linalg.lstsq(weighted, measured * weights, rcond=None)
    return displacement, np.linalg.pinv(weighted.T @ weighted)


@pytest.mark.parametrize("shape", [(6, 3), (5, 3), (3, 3), (2, 3), (4, 2)])
def test_the_one_svd_weighted_solve_equals_lstsq_and_pinv_to_1e_12(shape):
    """Full rank, square, and fewer rows than unknowns (a wheel left out: minimum norm)."""
    generator = np.random.default_rng(sum(shape))
    for _ in range(50):
        rows = generator.normal(size=shape)
        measured = generator.normal(size=shape[0]) * 1e-3
        variances = generator.uniform(1e-8, 1e-6, size=shape[0])
        solution = _weighted_solve(rows, measured, variances)
        displacement, covariance = _lstsq_and_pinv(rows, measured, variances)
        assert_allclose(solution.displacement, displacement,
                        rtol=1e-12, atol=1e-12 * np.abs(displacement).max())
        expected = 0.5 * (covariance + covariance.T)
        assert_allclose(solution.covariance, expected, rtol=1e-12,
                        atol=1e-12 * np.abs(expected).max())


def test_the_one_svd_weighted_solve_drops_a_dependent_row_as_lstsq_and_pinv_do():
    """A repeated row (rank 2 of 3): the same minimum-norm displacement and covariance."""
    rows = np.array([[1.0, 0.0, 0.2], [1.0, 0.0, 0.2], [0.0, 1.0, -0.3]])
    measured = np.array([1e-3, 2e-3, -1e-3])
    variances = np.full(3, 1e-6)
    solution = _weighted_solve(rows, measured, variances)
    displacement, covariance = _lstsq_and_pinv(rows, measured, variances)
    assert_allclose(solution.displacement, displacement, rtol=1e-12, atol=1e-15)
    assert_allclose(solution.covariance, 0.5 * (covariance + covariance.T), rtol=1e-9,
                    atol=1e-9 * np.abs(covariance).max())


def test_the_scooters_glide_solver_is_lstsq_on_the_glide_rows():
    odometry = ScooterOdometry(ScooterGeometry())
    generator = np.random.default_rng(3)
    for _ in range(20):
        measured = generator.normal(size=len(odometry._glide_rows)) * 1e-3
        expected, *_ = np.linalg.lstsq(odometry._glide_rows, measured, rcond=None)
        assert_allclose(odometry._glide_solver @ measured, expected, rtol=1e-12, atol=1e-18)


# --- the float normal-equation solve against the SVD factorization ---------------------------


def _svd_solution(rows, measured, variances):
    return odometry_fusion._solve_factorized(odometry_fusion._factorize(rows, variances), rows,
                                             measured)


def test_float_solve_agrees_with_the_svd_factorization():
    """_solve_floats (3x3 normal equations) gives _factorize's displacement, covariance,
    residuals and chi-square to ~1e-12 on random weighted rows (3 to 6, the Scooter's
    included) whose conditioning it accepts; it declines (None: the SVD decides) a
    rank-deficient set, a badly conditioned one and non-finite values."""
    rng = np.random.default_rng(21)
    accepted = 0
    for trial in range(3000):
        count = 3 + trial % 4
        rows = rng.normal(0.0, 1.0, (count, 3)) * rng.uniform(0.2, 2.0, 3)
        variances = rng.uniform(0.1, 10.0, count) * 10.0 ** rng.uniform(-10, 0)
        measured = rng.normal(0.0, 1.0, count) * np.sqrt(variances) * 30.0
        fast = odometry_fusion._solve_floats(rows, measured, variances)
        if fast is None:
            continue
        accepted += 1
        slow = _svd_solution(rows, measured, variances)
        scale = float(np.max(np.abs(measured / np.sqrt(variances))))
        assert_allclose(fast.displacement, slow.displacement, rtol=1e-11,
                        atol=1e-12 * float(np.max(np.abs(slow.displacement))))
        assert_allclose(fast.covariance, slow.covariance, rtol=1e-11,
                        atol=1e-12 * float(np.max(np.abs(slow.covariance))))
        assert_allclose(fast.residuals, slow.residuals, rtol=0, atol=1e-12 * scale)
        assert fast.chi_square == pytest.approx(slow.chi_square, rel=1e-11,
                                                abs=1e-12 * scale * scale)
    assert accepted > 2000
    rows = np.array([[1.0, 0.0, 0.5], [2.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0]])
    ones = np.ones(4)
    assert odometry_fusion._solve_floats(rows, ones, ones) is None  # rank 2
    skewed = np.diag([1.0, 1.0, 1e-3])
    assert odometry_fusion._solve_floats(skewed, np.ones(3), np.ones(3)) is None  # cond 1e6
    assert odometry_fusion._solve_floats(np.eye(3), np.ones(3), np.ones(3)) is not None
    with_nan = np.eye(3)
    with_nan[1, 1] = math.nan
    assert odometry_fusion._solve_floats(with_nan, np.ones(3), np.ones(3)) is None


@pytest.mark.parametrize("fault", [None, "stuck", "slipping"])
def test_scooter_float_fusion_gives_the_svd_fusions_updates(fault, monkeypatch):
    """The Scooter odometry with its float constraints and solve against the same odometry
    forced through the SVD factorization: the same poses, covariances, residuals, chi-square
    and fault decisions over a run with encoder and steering noise (a stuck or slipping
    glide wheel exercises the leave-one-out search and the exclusion)."""
    rng = np.random.default_rng(8)
    samples, glide, t_ns = [], np.zeros(3), 0
    for index in range(300):
        phi, sigma, speed = 0.3 * math.sin(index / 40), 0.8 * math.cos(index / 60), 0.7
        twist, steering = _scooter_motion(phi, sigma, speed)
        increments = _glide_increments(twist, PERIOD_S) + rng.normal(0.0, 1e-3, 3)
        if fault is not None and index > 100:
            increments[1] = 0.0 if fault == "stuck" else 0.6 * increments[1]
        glide = glide + increments
        t_ns += PERIOD_NS
        samples.append((t_ns, glide.copy(), steering + rng.normal(0.0, 2e-3, 3)))
    params = OdometryParameters(exclude_suspect_constraint=True)

    def run():
        odometry = ScooterOdometry(SCOOTER, params)
        return [odometry.update(*sample) for sample in samples]

    fast = run()
    monkeypatch.setattr(odometry_fusion, "_solve_floats", lambda *args: None)
    slow = run()
    for a, b in zip(fast, slow):
        assert (a.ok, a.is_inconsistent, a.is_fault_detected, a.suspect_constraint,
                a.is_suspect_excluded) == (b.ok, b.is_inconsistent, b.is_fault_detected,
                                           b.suspect_constraint, b.is_suspect_excluded)
        assert_allclose(a.pose, b.pose, rtol=1e-12, atol=1e-13)
        assert_allclose(a.pose_covariance, b.pose_covariance, rtol=1e-10, atol=1e-20)
        assert_allclose(a.twist, b.twist, rtol=1e-12, atol=1e-12)
        assert_allclose(a.residuals, b.residuals, rtol=0, atol=1e-9)
        assert a.chi_square == pytest.approx(b.chi_square, rel=1e-10, abs=1e-9)
    if fault is not None:
        assert any(update.is_suspect_excluded for update in fast)


def test_scooter_float_constraints_are_the_array_formulas():
    """The Scooter's constraint rows and variances built in floats: the array formulas
    (glide rows, lateral rows l_i^T [I | z x r_i], variances with the travel term)."""
    params = OdometryParameters()
    odometry = ScooterOdometry(SCOOTER, params)
    rng = np.random.default_rng(2)
    positions = SCOOTER.steering_wheel_positions()
    for _ in range(200):
        increments = rng.normal(0.0, 0.3, 3)
        steering = rng.uniform(-4.0, 4.0, 3)
        dt_s = float(rng.uniform(0.005, 0.05))
        rows, measured, variances, labels = odometry._constraints(increments, steering, dt_s)
        radius = SCOOTER.glide_wheel_radius_m
        glide_only = np.linalg.pinv(GLIDE_ROWS) @ (radius * increments)
        travel = np.hypot(glide_only[0] - glide_only[2] * positions[:, 1],
                          glide_only[1] + glide_only[2] * positions[:, 0])
        cos_a, sin_a = np.cos(steering), np.sin(steering)
        lateral = np.column_stack([-sin_a, cos_a,
                                   positions[:, 0] * cos_a + positions[:, 1] * sin_a])
        assert_allclose(rows, np.vstack([GLIDE_ROWS, lateral]), rtol=1e-14, atol=1e-15)
        assert_allclose(measured, np.concatenate([radius * increments, np.zeros(3)]),
                        rtol=1e-15, atol=0)
        expected = np.concatenate([
            np.full(3, (radius * params.encoder_increment_std_rad) ** 2),
            (params.lateral_slip_std_mps * dt_s) ** 2
            + (params.steering_angle_std_rad * travel) ** 2])
        assert_allclose(variances, expected, rtol=1e-12)
        assert labels == odometry.constraint_labels
