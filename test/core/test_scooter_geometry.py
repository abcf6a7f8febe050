"""Tests for the Scooter's wheel geometry: velocity fields, steering angles, ICR, splay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from epc_ros.core.kinematics import scooter_geometry as _geometry
from epc_ros.core.kinematics.scooter_geometry import (
    ScooterGeometry,
    glide_wheel_rows,
    glide_wheel_twist,
    icr_from_steering,
    is_immobilising,
    limit_steering_angles,
    limit_steering_rates,
    motion_from_steering,
    nearest_axle_equivalent,
    point_velocity,
    rigid_motion_constraint_matrix,
    rigid_motion_inconsistency,
    splay_angles,
    steering_angles_from_motion,
    steering_angles_from_twist,
    twist_from_motion,
)
from epc_ros.core.parameters import parameter_specs

GEOMETRY = ScooterGeometry()
WHEELS = GEOMETRY.steering_wheel_positions()

angles = st.floats(-1.4, 1.4)
curvatures = st.floats(-3.0, 3.0).filter(lambda value: abs(value) > 1e-3)
currents = st.lists(st.floats(-4.0, 4.0), min_size=3, max_size=3)


def _same_axle(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> bool:
    """Equal modulo pi."""
    return bool(np.all(np.abs(np.sin(np.asarray(a) - np.asarray(b))) < atol))


def test_point_velocity_is_v_plus_omega_cross_r():
    twist = (0.5, -0.2, 2.0)
    assert_allclose(point_velocity(twist, (1.0, 0.0)), [0.5, 1.8])
    assert_allclose(point_velocity(twist, [[0.0, 1.0], [0.0, 0.0]]), [[-1.5, -0.2], [0.5, -0.2]])


def test_twist_from_motion_gives_omega_equal_v_sigma():
    assert_allclose(twist_from_motion(0.5, 2.0, -1.5), [-1.5 * math.cos(0.5),
                                                        -1.5 * math.sin(0.5), -3.0])


@settings(max_examples=60, deadline=None)
@given(angles, curvatures, currents)
def test_axle_lines_meet_at_the_analytic_icr(phi, sigma, current):
    icr = np.array([-math.sin(phi), math.cos(phi)]) / sigma
    assume(np.min(np.linalg.norm(WHEELS - icr, axis=1)) > 1e-3)
    chosen = steering_angles_from_motion(phi, sigma, WHEELS, current)
    rolling = np.column_stack([np.cos(chosen), np.sin(chosen)])
    # Every axle line {p : rolling_i . (p - r_i) = 0} passes through the ICR.
    tolerance = 1e-9 * (1 + abs(1 / sigma))
    assert_allclose(np.sum(rolling * (icr - WHEELS), axis=1), 0.0, atol=tolerance)
    estimate = icr_from_steering(chosen, WHEELS)
    assert estimate.point_m is not None
    assert_allclose(estimate.point_m, icr, rtol=1e-7, atol=1e-7)
    assert estimate.residual_m < 1e-8
    assert estimate.inconsistency < 1e-9


def test_front_wheel_angle_is_phi():
    chosen = steering_angles_from_motion(0.4, 1.2, WHEELS, np.zeros(3))
    assert chosen[0] == pytest.approx(0.4)


def test_zero_curvature_gives_parallel_wheels_and_no_singularity_nearby():
    straight = steering_angles_from_motion(0.3, 0.0, WHEELS, np.zeros(3))
    assert_allclose(straight, 0.3)
    for sigma in (1e-12, -1e-9, 1e-6):
        assert_allclose(steering_angles_from_motion(0.3, sigma, WHEELS, np.zeros(3)), 0.3,
                        atol=2e-6)
    estimate = icr_from_steering(straight, WHEELS)
    assert estimate.point_m is None
    assert estimate.residual_m == 0.0
    assert estimate.inconsistency < 1e-12


@settings(max_examples=60, deadline=None)
@given(angles, st.floats(-3.0, 3.0), currents)
def test_choice_modulo_pi_is_nearest_the_current_angle(phi, sigma, current):
    chosen = steering_angles_from_motion(phi, sigma, WHEELS, current)
    velocity = point_velocity(twist_from_motion(phi, sigma, 1.0), WHEELS)
    moving = np.linalg.norm(velocity, axis=1) > 1e-6
    wanted = np.arctan2(velocity[:, 1], velocity[:, 0])
    assert _same_axle(chosen[moving], wanted[moving])
    assert np.all(np.abs(chosen - np.asarray(current)) <= math.pi / 2 + 1e-9)


def test_no_half_turn_flip_when_the_motion_reverses():
    forward = steering_angles_from_motion(0.2, 0.5, WHEELS, np.zeros(3))
    backward = steering_angles_from_twist(-twist_from_motion(0.2, 0.5, 1.0), WHEELS, forward)
    assert_allclose(backward, forward)


def test_wheel_at_the_icr_keeps_its_current_angle():
    rear_left = WHEELS[1]
    sigma = 1.0 / float(np.linalg.norm(rear_left))
    phi = math.atan2(-rear_left[0], rear_left[1])
    chosen = steering_angles_from_motion(phi, sigma, WHEELS, [0.0, 0.123, 0.0])
    assert chosen[1] == 0.123
    assert chosen[0] == pytest.approx(phi)


def test_zero_twist_keeps_every_angle():
    assert_allclose(steering_angles_from_twist((0, 0, 0), WHEELS, [0.1, 0.2, 0.3]),
                    [0.1, 0.2, 0.3])


def test_pure_rotation_about_m_is_expressible_as_a_twist():
    chosen = steering_angles_from_twist((0.0, 0.0, 1.0), WHEELS, [0.7, 0.0, 0.0])
    assert chosen[0] == 0.7  # M is the ICR
    motion = motion_from_steering(chosen, WHEELS)
    assert math.isinf(motion.curvature_per_m)


@pytest.mark.parametrize(
    ("angle", "reference", "limit", "expected"),
    [
        (0.1, 3.0, None, 0.1 + math.pi),
        (0.1, -3.0, None, 0.1 - math.pi),
        (0.1, 7.0, None, 0.1 + 2 * math.pi),
        (0.1, 7.0, 1.5 * math.pi, 0.1 + math.pi),  # the nearest lies beyond the limit
        (-1.0, -4.5, 1.5 * math.pi, -1.0 - math.pi),
    ],
)
def test_nearest_axle_equivalent(angle, reference, limit, expected):
    assert float(nearest_axle_equivalent(angle, reference, angle_limit_rad=limit)) == (
        pytest.approx(expected)
    )


@settings(max_examples=60, deadline=None)
@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(math.pi / 2, 2 * math.pi))
def test_limited_choice_stays_inside_the_limit(angle, reference, limit):
    chosen = float(nearest_axle_equivalent(angle, reference, angle_limit_rad=limit))
    assert abs(chosen) <= limit + 1e-9
    assert abs(math.sin(chosen - angle)) < 1e-9


def test_limit_below_half_pi_is_rejected():
    with pytest.raises(ValueError, match="angle_limit_rad"):
        nearest_axle_equivalent(0.0, 0.0, angle_limit_rad=1.0)


@settings(max_examples=60, deadline=None)
@given(angles, st.floats(-3.0, 3.0), currents)
def test_motion_from_steering_inverts_steering_angles_from_motion(phi, sigma, current):
    chosen = steering_angles_from_motion(phi, sigma, WHEELS, current)
    motion = motion_from_steering(chosen, WHEELS, reference_angle_rad=phi)
    assert motion.front_wheel_angle_rad == pytest.approx(phi, abs=1e-7)
    assert motion.curvature_per_m == pytest.approx(sigma, abs=1e-7)
    assert motion.inconsistency < 1e-9
    flipped = motion_from_steering(chosen, WHEELS, reference_angle_rad=phi + math.pi)
    assert flipped.front_wheel_angle_rad == pytest.approx(phi + math.pi, abs=1e-7)
    assert flipped.curvature_per_m == pytest.approx(-sigma, abs=1e-7)


def test_disagreeing_wheels_have_a_residual():
    chosen = steering_angles_from_motion(0.2, 0.8, WHEELS, np.zeros(3))
    disturbed = chosen + np.array([0.0, 0.0, 0.2])
    estimate = icr_from_steering(disturbed, WHEELS)
    assert estimate.residual_m > 0.01
    assert estimate.inconsistency > 0.01
    motion = motion_from_steering(disturbed, WHEELS)
    assert motion.inconsistency == pytest.approx(estimate.inconsistency)


def test_inconsistency_is_continuous_through_straight_motion():
    """Nearly parallel wheels: the distance residual is meaningless, the inconsistency not."""
    straight = np.zeros(3)
    nudged = np.array([0.0, 1e-4, 0.0])
    assert rigid_motion_inconsistency(straight, WHEELS) < 1e-12
    assert rigid_motion_inconsistency(nudged, WHEELS) < 1e-4


def test_splay_pose_admits_no_rigid_motion():
    splay = splay_angles(WHEELS)
    assert is_immobilising(splay, WHEELS)
    assert rigid_motion_inconsistency(splay, WHEELS) > 0.5
    # Independent check: the 3x3 constraint matrix is invertible, so C t = 0 forces t = 0.
    assert abs(np.linalg.det(rigid_motion_constraint_matrix(splay, WHEELS))) > 0.1


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2)), min_size=3, max_size=5),
       st.lists(st.floats(-3, 3), min_size=5, max_size=5))
def test_splay_immobilises_any_non_collinear_wheels(points, current):
    wheels = np.array(points)
    spread = wheels - wheels.mean(axis=0)
    singular = np.linalg.svd(spread, compute_uv=False)
    assume(singular[-1] > 0.2 and np.min(np.linalg.norm(spread, axis=1)) > 0.05)
    splay = splay_angles(wheels, current[: len(wheels)])
    assert is_immobilising(splay, wheels, tolerance=1e-6)


def test_splay_check_fails_for_collinear_wheels():
    collinear = np.array([[0.0, 0.0], [-1.0, 0.0], [-2.0, 0.0]])
    assert not is_immobilising(splay_angles(collinear), collinear)


def test_consistent_angles_are_not_immobilising():
    assert not is_immobilising(steering_angles_from_motion(0.3, 0.6, WHEELS, np.zeros(3)), WHEELS)


def test_angle_limit_reports_which_wheels_were_clipped():
    result = limit_steering_angles([0.0, 5.0, -5.0], 1.5 * math.pi)
    assert_allclose(result.angles_rad, [0.0, 1.5 * math.pi, -1.5 * math.pi])
    assert result.is_limited.tolist() == [False, True, True]
    assert result.is_any_limited
    assert not limit_steering_angles([0.1, 0.2], 1.0).is_any_limited


def test_rate_limit_moves_at_most_rate_times_dt():
    result = limit_steering_rates([1.0, 0.05, -1.0], [0.0, 0.0, 0.0], max_rate_rad_per_s=3.0,
                                  dt_s=0.1)
    assert_allclose(result.angles_rad, [0.3, 0.05, -0.3])
    assert result.is_limited.tolist() == [True, False, True]
    with pytest.raises(ValueError, match="max_rate_rad_per_s"):
        limit_steering_rates([0.0], [0.0], max_rate_rad_per_s=0.0, dt_s=0.1)


def test_geometry_schema_has_units_and_descriptions():
    specs = {spec.name: spec for spec in parameter_specs(ScooterGeometry)}
    assert specs["steering_rate_limit_rad_per_s"].unit == "rad/s"
    assert specs["max_steering_angle_rad"].minimum == pytest.approx(math.pi / 2)
    assert all(spec.description for spec in specs.values())
    assert GEOMETRY.footprint_vertices().shape == (3, 2)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"steering_wheel_positions_m": (0.1, 0.0, -0.9, 0.35, -0.9, -0.35)},
         "steering_wheel_positions_m"),
        ({"steering_wheel_positions_m": (0.0, 0.0, -0.9)}, "steering_wheel_positions_m"),
        ({"glide_wheel_angles_rad": (0.0, 1.0)}, "glide_wheel_angles_rad"),
        ({"glide_wheel_angles_rad": (0.0, 0.0, 0.0)}, "glide_wheel_angles_rad"),
        ({"max_steering_angle_rad": 1.0}, "max_steering_angle_rad"),
        ({"glide_wheel_radius_m": 0.0}, "glide_wheel_radius_m"),
        ({"footprint_polygon_m": (0.0, 0.0, 1.0, 1.0)}, "footprint_polygon_m"),
    ],
)
def test_bad_geometry_is_rejected_naming_the_field(changes, field):
    with pytest.raises(ValueError, match=field):
        ScooterGeometry(**changes)


def _inside_convex(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    edges = np.roll(polygon, -1, axis=0) - polygon
    offsets = points[:, None, :] - polygon[None, :, :]
    cross = edges[None, :, 0] * offsets[:, :, 1] - edges[None, :, 1] * offsets[:, :, 0]
    return np.all(cross > 0, axis=1)


def test_default_footprint_encloses_every_wheel():
    polygon = GEOMETRY.footprint_vertices()
    wheels = np.vstack([WHEELS, GEOMETRY.glide_wheel_positions()])
    assert np.all(_inside_convex(polygon, wheels))


def test_limit_aware_choice_takes_the_far_representative_at_the_end_of_travel():
    limit = GEOMETRY.max_steering_angle_rad
    current = np.full(3, limit - 0.05)
    phi = limit + 0.3 - 2 * math.pi
    wanted = steering_angles_from_motion(phi, 0.0, WHEELS, current)
    assert_allclose(wanted, phi + 2 * math.pi)  # nearest, but beyond the limit
    chosen = steering_angles_from_motion(phi, 0.0, WHEELS, current, angle_limit_rad=limit)
    assert_allclose(chosen, phi + math.pi)
    assert np.all(np.abs(chosen) <= limit)


@given(st.floats(-1.5, 1.5), st.floats(-0.5, 0.5), st.floats(-1.0, 1.0),
       st.floats(0.005, 0.5))
@settings(max_examples=50, deadline=None)
def test_the_glide_wheel_increments_of_a_twist_give_it_back(v_x, v_y, omega, dt_s):
    """The glide wheels' rolling rows forward (a twist at M rolls each wheel by
    row . twist * dt / radius), glide_wheel_twist back: the same twist."""

    geometry = ScooterGeometry()
    twist = np.array([v_x, v_y, omega])
    rows = glide_wheel_rows(geometry.glide_wheel_positions(), geometry.glide_wheel_angles())
    increments = rows @ twist * dt_s / geometry.glide_wheel_radius_m
    assert_allclose(glide_wheel_twist(geometry, increments, dt_s), twist, atol=1e-9)


def test_a_steering_sample_carries_the_glide_wheels_speed_of_m():
    """Two joint_states 20 ms apart, M translating at 0.6 m/s along body x: the second
    sample's glide speed is 0.6 m/s; the first has none (no interval yet), nor has one
    without glide joints."""
    from epc_ros.core.control.controller import steering_sample_from_joints
    from epc_ros.core.kinematics.joints import GLIDE_WHEEL_JOINTS, STEERING_JOINTS

    geometry = ScooterGeometry()
    rows = glide_wheel_rows(geometry.glide_wheel_positions(), geometry.glide_wheel_angles())
    per_second = rows @ np.array([0.6, 0.0, 0.0]) / geometry.glide_wheel_radius_m

    def joints(t_s, glide=True):
        positions = dict.fromkeys(STEERING_JOINTS, 0.0)
        if glide:
            positions.update(zip(GLIDE_WHEEL_JOINTS, per_second * t_s))
        return positions

    first = steering_sample_from_joints(0, joints(0.0), geometry, None, max_curvature_per_m=5.0)
    second = steering_sample_from_joints(20_000_000, joints(0.02), geometry, first,
                                         max_curvature_per_m=5.0)
    assert math.isnan(first.glide_speed_mps)
    assert second.glide_speed_mps == pytest.approx(0.6, abs=1e-9)
    bare = steering_sample_from_joints(40_000_000, joints(0.04, glide=False), geometry,
                                       second, max_curvature_per_m=5.0)
    assert bare.glide_angles_rad is None and math.isnan(bare.glide_speed_mps)


# --- float fast paths against the numpy code they shortcut ----------------------------------


def _random_layout(rng: np.random.Generator) -> np.ndarray:
    """Three to five wheels, M at the origin."""
    count = int(rng.integers(3, 6))
    return np.vstack([[0.0, 0.0], rng.uniform(-1.5, 0.5, (count - 1, 2))])


def test_float_steering_angles_agree_with_the_array_path():
    """steering_angles_from_twist runs finite inputs in plain floats: the numpy path's
    angles on random twists, layouts and current angles, with and without a limit, a wheel
    at the ICR, a zero twist and twists down to 1e-300; non-finite inputs keep the numpy
    path (NaN twist: every wheel keeps its angle)."""
    rng = np.random.default_rng(11)
    for trial in range(3000):
        points = WHEELS if trial % 2 else _random_layout(rng)
        current = rng.uniform(-6.0, 6.0, len(points))
        twist = rng.normal(0.0, 1.0, 3) * 10.0 ** rng.uniform(-300, 3)
        if trial % 7 == 0:  # a wheel at the ICR: twist = omega z x (r - r_k)
            k = int(rng.integers(len(points)))
            omega = float(rng.normal())
            twist = np.array([omega * points[k][1], -omega * points[k][0], omega])
        if trial % 11 == 0:
            twist = np.zeros(3)
        limit = None if trial % 3 == 0 else float(rng.uniform(0.5 * math.pi, 2.0 * math.pi))
        fast = steering_angles_from_twist(twist, points, current, angle_limit_rad=limit)
        slow = _geometry._steering_angles_from_twist_arrays(
            twist, np.asarray(points), current, limit, 1e-9)
        assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)
    for bad in ([math.nan, 0.0, 1.0], [math.inf, 0.0, 0.0]):
        current = np.array([0.1, 0.2, 0.3])
        expected = _geometry._steering_angles_from_twist_arrays(bad, WHEELS, current, None,
                                                                1e-9)
        np.testing.assert_array_equal(steering_angles_from_twist(bad, WHEELS, current),
                                      expected)
    with pytest.raises(ValueError):
        steering_angles_from_twist((1.0, 0.0, 0.0), WHEELS, np.zeros(3), angle_limit_rad=1.0)
    # a zero twist returns before the limit is looked at, in both paths
    np.testing.assert_array_equal(
        steering_angles_from_twist((0.0, 0.0, 0.0), WHEELS, [0.1, 0.2, 0.3],
                                   angle_limit_rad=1.0), [0.1, 0.2, 0.3])


def _svd_motion(angles, points, reference):
    """motion_from_steering through the SVD (the code the closed form shortcuts)."""
    singular, vt, scale = _geometry._scaled_svd(angles, points)
    twist = np.array([vt[2, 0], vt[2, 1], vt[2, 2] / scale])
    phi, sigma, oriented = _geometry.motion_from_twist(twist, reference_angle_rad=reference,
                                                       length_scale_m=scale)
    return phi, sigma, max(0.0, float(singular[2])), oriented


def test_closed_form_least_singular_vector_agrees_with_the_svd():
    """The smallest singular value and vector of the scaled constraint matrix in closed form
    (eigenvector of C^T C, singular value |C v|): the SVD's to ~1e-12 on random angles,
    on consistent angles (inconsistency 0) with noise from 1e-12 to 0.1 and on random
    layouts; the motion built on it is the SVD's. Rank below two (wheels whose rows
    coincide) and non-finite angles go to the SVD itself. A rotation about M (sigma
    infinite) gives phi = the reference in both; its sign is not compared, since LAPACK's
    follows the rounding noise in the singular vector."""
    rng = np.random.default_rng(5)
    closed_count = 0
    for trial in range(4000):
        points = WHEELS if trial % 2 else _random_layout(rng)
        if trial % 3 == 0:
            angles = rng.uniform(-4.0, 4.0, len(points))
        else:
            angles = steering_angles_from_motion(
                rng.uniform(-3, 3), rng.uniform(-3, 3), points, rng.uniform(-3, 3, len(points)))
            angles = angles + rng.normal(0.0, 10.0 ** rng.uniform(-12, -1), len(points))
        rows, _ = _geometry._scaled_rows(np.asarray(angles), np.asarray(points))
        closed = _geometry._least_singular_floats(rows)
        singular, vt, _ = _geometry._scaled_svd(angles, points)
        if closed is not None:
            closed_count += 1
            least, vector = closed
            assert least == pytest.approx(singular[2], abs=1e-13)
            error = min(np.abs(np.array(vector) - vt[2]).max(),
                        np.abs(np.array(vector) + vt[2]).max())
            assert error < 1e-12
        reference = float(rng.uniform(-4, 4))
        motion = motion_from_steering(angles, points, reference_angle_rad=reference)
        phi, sigma, inconsistency, oriented = _svd_motion(angles, points, reference)
        assert motion.inconsistency == pytest.approx(inconsistency, abs=1e-13)
        direction = abs(oriented[0] * math.cos(reference) + oriented[1] * math.sin(reference))
        if math.isfinite(sigma) and direction > 1e-9:
            assert motion.front_wheel_angle_rad == pytest.approx(phi, abs=1e-11)
            assert motion.curvature_per_m == pytest.approx(sigma, rel=1e-9, abs=1e-11)
            assert_allclose(motion.unit_twist, oriented, atol=1e-12)
    assert closed_count > 3900  # the closed form is the rule, the SVD the exception
    # rotation about M: M's wheel anywhere, the others across their radius from M
    for front in (0.0, 0.7, -2.0):
        chosen = steering_angles_from_twist((0.0, 0.0, 1.0), WHEELS, [front, 0.3, -0.2])
        motion = motion_from_steering(chosen, WHEELS, reference_angle_rad=0.4)
        phi, sigma, inconsistency, _ = _svd_motion(chosen, WHEELS, 0.4)
        assert math.isinf(motion.curvature_per_m) and math.isinf(sigma)
        assert motion.front_wheel_angle_rad == phi == 0.4
        assert motion.inconsistency == pytest.approx(inconsistency, abs=1e-13)
    # coinciding rows (three wheels side by side, all straight): rank 1, the SVD's answer
    side_by_side = np.array([[0.0, 0.0], [0.0, 0.35], [0.0, -0.35]])
    rows, _ = _geometry._scaled_rows(np.zeros(3), side_by_side)
    assert _geometry._least_singular_floats(rows) is None
    motion = motion_from_steering(np.zeros(3), side_by_side, reference_angle_rad=0.0)
    phi, sigma, inconsistency, oriented = _svd_motion(np.zeros(3), side_by_side, 0.0)
    assert (motion.front_wheel_angle_rad, motion.curvature_per_m) == (phi, sigma)
    assert motion.inconsistency == inconsistency
    assert_allclose(motion.unit_twist, oriented, atol=0.0)
    # non-finite angles: the SVD decides (it raises, or answers NaN), as before
    rows, _ = _geometry._scaled_rows(np.array([math.nan, 0.0, 0.0]), WHEELS)
    assert _geometry._least_singular_floats(rows) is None
    assert _geometry._least_singular_floats(rows[:2]) is None  # two wheels: the SVD pads


def test_cached_glide_solver_agrees_with_lstsq():
    """glide_wheel_twist multiplies by the glide rows' pseudo-inverse (lstsq's cutoff),
    cached per layout: lstsq's twist on random increments and layouts, more wheels than
    three included."""
    rng = np.random.default_rng(3)
    for trial in range(300):
        count = 3 + trial % 3
        positions = rng.uniform(-1.0, 0.5, (count, 2))
        angles = rng.uniform(-math.pi, math.pi, count)
        rows = glide_wheel_rows(positions, angles)
        if np.linalg.matrix_rank(rows, tol=1e-6) < 3:
            continue
        geometry = ScooterGeometry(glide_wheel_positions_m=tuple(positions.ravel().tolist()),
                                   glide_wheel_angles_rad=tuple(angles.tolist()))
        increments = rng.normal(0.0, 0.5, count)
        dt_s = float(rng.uniform(0.001, 0.1))
        expected, *_ = np.linalg.lstsq(rows, geometry.glide_wheel_radius_m * increments / dt_s,
                                       rcond=None)
        assert_allclose(glide_wheel_twist(geometry, increments, dt_s), expected, rtol=1e-12,
                        atol=1e-12 * float(np.max(np.abs(expected))))
    with pytest.raises(ValueError):
        glide_wheel_twist(GEOMETRY, [0.1, 0.2], 0.01)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.8, 0.8), min_size=3, max_size=3), st.floats(0.001, 0.1))
def test_glide_wheel_speed_is_the_speed_of_the_glide_wheel_twist(increments, dt_s):
    """The per-sample speed of M (floats) is the hypot of glide_wheel_twist's, bit for bit."""
    twist = glide_wheel_twist(GEOMETRY, increments, dt_s)
    assert (_geometry.glide_wheel_speed_mps(GEOMETRY, increments, dt_s)
            == math.hypot(float(twist[0]), float(twist[1])))
    with pytest.raises(ValueError):
        _geometry.glide_wheel_speed_mps(GEOMETRY, increments[:2], dt_s)


@settings(max_examples=60, deadline=None)
@given(currents, st.one_of(st.none(), st.floats(-4.0, 4.0)))
def test_motion_from_steering_floats_on_the_cached_layout_is_motion_from_steering(
        angles, reference):
    """The joint-state path (floats, the geometry's cached layout) gives the array form's
    numbers exactly; a count that does not match the wheels raises in both."""
    layout = GEOMETRY.steering_wheel_layout()
    assert layout is GEOMETRY.steering_wheel_layout()  # cached
    phi, sigma, inconsistency, twist = _geometry.motion_from_steering_floats(
        angles, layout, reference_angle_rad=reference)
    motion = motion_from_steering(angles, GEOMETRY.steering_wheel_positions(),
                                  reference_angle_rad=reference)
    assert (phi, inconsistency) == (motion.front_wheel_angle_rad, motion.inconsistency)
    assert sigma == motion.curvature_per_m or (math.isnan(sigma)
                                               and math.isnan(motion.curvature_per_m))
    np.testing.assert_array_equal(np.array(twist), motion.unit_twist)
    with pytest.raises(ValueError):
        _geometry.motion_from_steering_floats(angles[:2], layout)


def test_steering_angles_from_motion_floats_take_the_array_path_for_non_finite_values():
    """Non-finite angles go through numpy as steering_angles_from_twist sends them."""
    layout = GEOMETRY.steering_wheel_layout()
    current = [0.1, math.nan, 0.3]
    expected = steering_angles_from_twist(twist_from_motion(0.2, 0.5, 1.0),
                                          GEOMETRY.steering_wheel_positions(), current)
    np.testing.assert_array_equal(
        np.array(_geometry.steering_angles_from_motion_floats(0.2, 0.5, layout, current)),
        expected)
    with pytest.raises(ValueError):
        _geometry.steering_angles_from_motion_floats(0.2, 0.5, layout, [0.0, 0.0])
