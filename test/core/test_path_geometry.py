"""Tests of epc_ros.core.geometry.path_geometry: analytic values, projection, mirroring, specs,
errors."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy import integrate

from epc_ros.core.geometry.path_geometry import (
    Circle,
    CircularArc,
    FigureEight,
    GuidePath,
    PathSpecError,
    SineWave,
    StraightLine,
    WaypointPath,
    path_from_spec,
)

CORRIDOR = [[0.0, 0.0], [4.0, 0.0], [8.0, 0.0], [11.0, 0.5], [13.0, 2.0], [14.0, 4.5],
            [14.5, 8.0], [14.5, 12.0]]
LOOP = [[0.0, 0.0], [6.0, -0.5], [10.0, 2.0], [9.0, 7.0], [4.0, 8.0], [-1.0, 5.0]]

PATHS: dict[str, GuidePath] = {
    "line": StraightLine(start_xy=(1.0, -2.0), heading_rad=0.7, length_m=12.0),
    "arc_ccw": CircularArc(center_xy=(2.0, 1.0), radius_m=5.0, start_angle_rad=-0.5,
                           sweep_rad=2.0),
    "arc_cw": CircularArc(center_xy=(0.0, 0.0), radius_m=3.0, start_angle_rad=1.0,
                          sweep_rad=-2.5),
    "circle": Circle(center_xy=(1.0, 2.0), radius_m=4.0, start_angle_rad=0.3),
    "circle_cw": Circle(radius_m=2.5, clockwise=True),
    "sine": SineWave(amplitude_m=0.6, wavelength_m=7.0, length_x_m=20.0, start_xy=(1.0, 1.0),
                     heading_rad=0.4, phase_rad=0.3),
    "figure_eight": FigureEight(half_length_m=5.0, center_xy=(1.0, -1.0), heading_rad=0.2),
    "waypoints": WaypointPath(CORRIDOR),
    "waypoints_closed": WaypointPath(LOOP, closed=True),
}
OPEN_PATHS = [name for name, path in PATHS.items() if not path.is_closed]


def _interior_s(path: GuidePath, count: int = 41) -> np.ndarray:
    return np.linspace(0.02, 0.98, count) * path.length_m


def _normal(tangent_rad: np.ndarray) -> np.ndarray:
    return np.stack([-np.sin(tangent_rad), np.cos(tangent_rad)], axis=-1)


def _wrap_angle(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


# ----------------------------------------------------------------- analytic values
def test_straight_line_matches_closed_form() -> None:
    path = PATHS["line"]
    s = np.linspace(-3.0, 15.0, 19)  # including both straight extensions
    sample = path.sample(s)
    assert_allclose(sample.x_m, 1.0 + s * math.cos(0.7), atol=1e-12)
    assert_allclose(sample.y_m, -2.0 + s * math.sin(0.7), atol=1e-12)
    assert_allclose(sample.tangent_rad, 0.7, atol=1e-12)
    assert_allclose(sample.curvature_per_m, 0.0, atol=1e-12)
    assert_allclose(sample.curvature_rate_per_m2, 0.0, atol=1e-12)
    assert path.length_m == 12.0


@pytest.mark.parametrize(
    ("name", "center", "radius", "start", "sign", "length"),
    [
        ("arc_ccw", (2.0, 1.0), 5.0, -0.5, 1.0, 10.0),
        ("arc_cw", (0.0, 0.0), 3.0, 1.0, -1.0, 7.5),
        ("circle", (1.0, 2.0), 4.0, 0.3, 1.0, 8.0 * math.pi),
        ("circle_cw", (0.0, 0.0), 2.5, 0.0, -1.0, 5.0 * math.pi),
    ],
)
def test_arcs_match_closed_form(name: str, center: tuple[float, float], radius: float,
                                start: float, sign: float, length: float) -> None:
    path = PATHS[name]
    assert_allclose(path.length_m, length, rtol=1e-14)
    s = _interior_s(path)
    angle = start + sign * s / radius
    sample = path.sample(s)
    assert_allclose(sample.x_m, center[0] + radius * np.cos(angle), atol=1e-12)
    assert_allclose(sample.y_m, center[1] + radius * np.sin(angle), atol=1e-12)
    assert_allclose(_wrap_angle(sample.tangent_rad - (angle + sign * math.pi / 2)), 0.0,
                    atol=1e-12)
    assert_allclose(sample.curvature_per_m, sign / radius, rtol=1e-12)
    assert_allclose(sample.curvature_rate_per_m2, 0.0, atol=1e-12)


def test_sine_matches_closed_form() -> None:
    amplitude, wavelength = 0.6, 7.0
    k = 2.0 * math.pi / wavelength
    path = SineWave(amplitude_m=amplitude, wavelength_m=wavelength, length_x_m=21.0)
    sample = path.sample(_interior_s(path, 201))
    x = np.asarray(sample.x_m)
    slope = amplitude * k * np.cos(k * x)
    assert_allclose(sample.y_m, amplitude * np.sin(k * x), atol=1e-12)
    assert_allclose(sample.tangent_rad, np.arctan(slope), atol=1e-12)
    assert_allclose(sample.curvature_per_m,
                    -amplitude * k**2 * np.sin(k * x) / (1.0 + slope**2) ** 1.5, atol=1e-12)
    # At the crest (x = λ/4) the slope is 0 and the curvature is -A k² (turning right).
    crest = path.project(wavelength / 4.0, amplitude)
    assert_allclose(crest.lateral_m, 0.0, atol=1e-12)
    assert_allclose(crest.sample.curvature_per_m, -amplitude * k**2, rtol=1e-12)
    assert_allclose(crest.sample.curvature_rate_per_m2, 0.0, atol=1e-10)
    trough = path.project(3.0 * wavelength / 4.0, -amplitude)
    assert_allclose(trough.sample.curvature_per_m, amplitude * k**2, rtol=1e-12)


def test_figure_eight_crossing_and_lobes() -> None:
    a = 4.0
    path = FigureEight(half_length_m=a)
    length = path.length_m
    crossing = path.sample(np.array([0.0, 0.5 * length]))
    assert_allclose(crossing.x_m, 0.0, atol=1e-9)
    assert_allclose(crossing.y_m, 0.0, atol=1e-9)
    assert_allclose(crossing.tangent_rad, [math.pi / 4, 3 * math.pi / 4], atol=1e-9)
    assert_allclose(crossing.curvature_per_m, 0.0, atol=1e-9)
    tips = path.sample(np.array([0.25, 0.75]) * length)  # t = π/2 and 3π/2, by symmetry
    assert_allclose(tips.x_m, [a, -a], atol=1e-9)
    assert_allclose(tips.curvature_per_m, [-1.0 / a, 1.0 / a], rtol=1e-9)
    mirrored = FigureEight(half_length_m=a, right_lobe_clockwise=False)
    assert_allclose(mirrored.sample(0.25 * length).curvature_per_m, 1.0 / a, rtol=1e-9)


# ------------------------------------------------------ derivatives and arc length
@pytest.mark.parametrize("name", list(PATHS))
def test_derivatives_agree_with_finite_differences(name: str) -> None:
    """dr/ds = (cos θ, sin θ), dθ/ds = c and dc/ds = g on the smooth curve (test only)."""
    path = PATHS[name]
    s = _interior_s(path)
    h = 1e-4
    ahead, behind, here = path.sample(s + h), path.sample(s - h), path.sample(s)
    dx = (np.asarray(ahead.x_m) - np.asarray(behind.x_m)) / (2 * h)
    dy = (np.asarray(ahead.y_m) - np.asarray(behind.y_m)) / (2 * h)
    assert_allclose(dx, np.cos(here.tangent_rad), atol=1e-7)
    assert_allclose(dy, np.sin(here.tangent_rad), atol=1e-7)
    dtheta = _wrap_angle(np.asarray(ahead.tangent_rad) - np.asarray(behind.tangent_rad)) / (2 * h)
    assert_allclose(dtheta, here.curvature_per_m, atol=1e-6)
    dc = (np.asarray(ahead.curvature_per_m) - np.asarray(behind.curvature_per_m)) / (2 * h)
    assert_allclose(dc, here.curvature_rate_per_m2, atol=2e-5, rtol=1e-5)


def test_sine_arc_length_matches_adaptive_quadrature() -> None:
    amplitude, wavelength, length_x = 0.8, 5.0, 17.3
    k = 2.0 * math.pi / wavelength
    path = SineWave(amplitude_m=amplitude, wavelength_m=wavelength, length_x_m=length_x,
                    phase_rad=0.4)
    expected, _ = integrate.quad(
        lambda x: math.sqrt(1.0 + (amplitude * k * math.cos(k * x + 0.4)) ** 2), 0.0,
        length_x, epsabs=1e-13, epsrel=1e-13, limit=500)
    assert_allclose(path.length_m, expected, atol=1e-9)


def test_figure_eight_arc_length_matches_adaptive_quadrature() -> None:
    a = 3.0
    expected, _ = integrate.quad(
        lambda t: a * math.sqrt(math.cos(t) ** 2 + math.cos(2 * t) ** 2), 0.0, 2 * math.pi,
        epsabs=1e-13, epsrel=1e-13, limit=500)
    assert_allclose(FigureEight(half_length_m=a).length_m, expected, atol=1e-9)


@pytest.mark.parametrize("name", ["sine", "figure_eight", "waypoints", "waypoints_closed"])
def test_arc_length_equals_fine_polyline_length(name: str) -> None:
    """Sampling at equal steps of s gives chords of exactly that length (to O(h² c²))."""
    path = PATHS[name]
    s = np.linspace(0.0, path.length_m, 40_001)
    sample = path.sample(s)
    chords = np.hypot(np.diff(sample.x_m), np.diff(sample.y_m))
    assert_allclose(chords.sum(), path.length_m, rtol=2e-8)
    assert_allclose(chords, np.diff(s), rtol=1e-6)


@pytest.mark.parametrize("name", ["waypoints", "waypoints_closed"])
def test_waypoint_arc_length_matches_adaptive_quadrature_of_the_spline(name: str) -> None:
    path = PATHS[name]
    assert isinstance(path, WaypointPath)

    def speed(u: float) -> float:  # |r'(u)| of the spline itself (private access: test only)
        r1 = path._curve_derivatives(np.array([u]), 1)[1][0]
        return float(np.hypot(*r1))

    knots = path._u_breaks
    expected = sum(integrate.quad(speed, a, b, epsabs=1e-12, epsrel=1e-12, limit=200)[0]
                   for a, b in zip(knots[:-1], knots[1:]))
    assert_allclose(path.length_m, expected, atol=1e-9)


def test_closed_paths_are_periodic_and_sample_wraps() -> None:
    for name in ("circle", "figure_eight", "waypoints_closed"):
        path = PATHS[name]
        s = _interior_s(path, 7)
        here, lap_later, lap_before = (path.sample(s), path.sample(s + path.length_m),
                                       path.sample(s - 3 * path.length_m))
        for other in (lap_later, lap_before):
            assert_allclose(other.x_m, here.x_m, atol=1e-9)
            assert_allclose(other.curvature_per_m, here.curvature_per_m, atol=1e-7)
        assert not np.any(path.is_past_end(s + 10 * path.length_m))


# ---------------------------------------------------------- waypoint smoothness
@pytest.mark.parametrize("name", ["waypoints", "waypoints_closed"])
def test_waypoint_spline_interpolates_with_continuous_curvature(name: str) -> None:
    path = PATHS[name]
    assert isinstance(path, WaypointPath)
    knots = path.waypoint_arc_lengths_m
    at_knots = path.sample(knots)
    assert_allclose(np.column_stack([at_knots.x_m, at_knots.y_m]), path.points_xy, atol=1e-9)
    interior = knots[1:-1] if not path.is_closed else knots
    left, right = path.sample(interior - 1e-9), path.sample(interior + 1e-9)
    assert_allclose(left.curvature_per_m, right.curvature_per_m, atol=1e-6)
    assert_allclose(left.curvature_rate_per_m2, right.curvature_rate_per_m2, atol=1e-6)
    dense = path.sample(np.linspace(0.0, path.length_m, 20_001))
    assert np.all(np.isfinite(dense.curvature_rate_per_m2))
    assert np.max(np.abs(dense.curvature_rate_per_m2)) < 1.0  # gentle corridor: bounded g_c


def test_open_waypoint_path_curvature_is_zero_at_ends_and_continues_straight() -> None:
    path = PATHS["waypoints"]
    ends = path.sample(np.array([0.0, path.length_m]))
    assert_allclose(ends.curvature_per_m, 0.0, atol=1e-9)
    beyond = path.sample(np.array([-2.0, path.length_m + 3.0]))
    assert_allclose(beyond.tangent_rad, ends.tangent_rad, atol=1e-12)
    assert_allclose(beyond.curvature_per_m, 0.0, atol=0.0)
    assert_allclose(beyond.curvature_rate_per_m2, 0.0, atol=0.0)
    assert_allclose(beyond.x_m[0], ends.x_m[0] - 2.0 * math.cos(ends.tangent_rad[0]),
                    atol=1e-12)


# --------------------------------------------------------------------- projection
@pytest.mark.parametrize("name", list(PATHS))
def test_projection_round_trip(name: str) -> None:
    """p = r(s) + y n(s) with |y| < 1/|c| projects back to (s, y), hinted and unhinted."""
    path = PATHS[name]
    s = _interior_s(path, 25)
    sample = path.sample(s)
    limit = 0.4 / np.maximum(np.abs(sample.curvature_per_m), 1e-3)
    lateral = np.clip(np.linspace(-1.0, 1.0, len(s)), -limit, limit)
    point = np.column_stack([sample.x_m, sample.y_m]) + lateral[:, None] * _normal(
        np.asarray(sample.tangent_rad))
    hinted = path.project(point[:, 0], point[:, 1], s_hint_m=s + 0.3)
    assert_allclose(hinted.s_m, s, atol=1e-8)
    assert_allclose(hinted.lateral_m, lateral, atol=1e-9)
    unhinted = path.project(point[:, 0], point[:, 1])
    if name != "figure_eight":  # the crossing has two answers without a hint
        assert_allclose(unhinted.s_m, s, atol=1e-8)
        assert_allclose(unhinted.lateral_m, lateral, atol=1e-9)


def test_lateral_sign_is_positive_to_the_left() -> None:
    line = StraightLine(length_m=10.0)  # along +x: left is +y
    assert line.project(5.0, 0.5).lateral_m == pytest.approx(0.5)
    assert line.project(5.0, -0.5).lateral_m == pytest.approx(-0.5)
    circle = Circle(radius_m=2.0)  # counter-clockwise: the centre is on the left
    assert circle.project(1.0, 0.0).lateral_m == pytest.approx(1.0)
    assert Circle(radius_m=2.0, clockwise=True).project(1.0, 0.0).lateral_m == \
        pytest.approx(-1.0)


def _assert_projection_is_closest(path: GuidePath, px: float, py: float) -> None:
    result = path.project(px, py)
    offset = np.array([px - result.sample.x_m, py - result.sample.y_m])
    tangent = np.array([math.cos(result.sample.tangent_rad),
                        math.sin(result.sample.tangent_rad)])
    distance = float(np.hypot(*offset))
    assert abs(offset @ tangent) <= 1e-7 * max(1.0, distance)
    assert abs(abs(result.lateral_m) - distance) <= 1e-9
    dense = path.sample(np.linspace(0.0, path.length_m, 4001))
    assert distance <= np.min(np.hypot(dense.x_m - px, dense.y_m - py)) + 1e-9


def _random_walk(seed: int, count: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.uniform(-0.6, 0.6, count - 1))
    steps = rng.uniform(1.0, 4.0, count - 1)[:, None] * np.column_stack(
        [np.cos(heading), np.sin(heading)])
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])


FAST = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(seed=st.integers(0, 10_000), count=st.integers(2, 12),
       fraction=st.floats(0.0, 1.0), offset=st.floats(-1.5, 1.5))
def test_projection_of_points_near_random_waypoints_is_closest(
        seed: int, count: int, fraction: float, offset: float) -> None:
    path = WaypointPath(_random_walk(seed, count))
    sample = path.sample(fraction * path.length_m)
    px = sample.x_m - offset * math.sin(sample.tangent_rad)
    py = sample.y_m + offset * math.cos(sample.tangent_rad)
    _assert_projection_is_closest(path, px, py)


@FAST
@given(amplitude=st.floats(-1.0, 1.0), wavelength=st.floats(3.0, 12.0),
       phase=st.floats(-3.0, 3.0), px=st.floats(0.0, 15.0), py=st.floats(-2.0, 2.0))
def test_projection_onto_random_sine_is_closest(amplitude: float, wavelength: float,
                                                phase: float, px: float, py: float) -> None:
    path = SineWave(amplitude_m=amplitude, wavelength_m=wavelength, length_x_m=15.0,
                    phase_rad=phase)
    _assert_projection_is_closest(path, px, py)


def test_the_unhinted_search_finds_the_nearest_dense_samples_block_by_block(monkeypatch):
    """The global search's nearest dense samples (by brute force, a block of points at a
    time) are the k nearest by a full sort, whatever the block size; and the projection
    of many points at once is each point's own."""
    from epc_ros.core.geometry import path_geometry

    path = SineWave(amplitude_m=0.5, wavelength_m=8.0, length_x_m=24.0)
    points = np.random.default_rng(5).uniform([-3.0, -3.0], [27.0, 3.0], size=(500, 2))
    path.prepare_search()
    dense = path._dense_points
    distance_sq = np.sum((points[:, None, :] - dense[None, :, :]) ** 2, axis=2)
    expected = np.sort(distance_sq, axis=1)[:, :4]
    whole = path._nearest_dense_samples(points, 4)
    monkeypatch.setattr(path_geometry, "_GLOBAL_SEARCH_BLOCK_ELEMENTS", 7 * len(dense))
    blocks = path._nearest_dense_samples(points, 4)
    for index in (whole, blocks):
        assert_allclose(np.sort(np.take_along_axis(distance_sq, index, axis=1), axis=1),
                        expected, rtol=0, atol=0)
    one_by_one = [path.project(x, y).s_m for x, y in points[:40]]
    assert_allclose(path.project(points[:40, 0], points[:40, 1]).s_m, one_by_one, atol=1e-12)


# -------------------------------------------------------------------- mirroring
def _assert_mirror(path: GuidePath) -> None:
    mirror = path.mirrored()
    assert mirror.is_closed == path.is_closed
    assert_allclose(mirror.length_m, path.length_m, rtol=1e-12)
    s = np.linspace(0.0, path.length_m, 57)
    original, reflected = path.sample(s), mirror.sample(s)
    assert_allclose(reflected.x_m, original.x_m, atol=1e-9)
    assert_allclose(reflected.y_m, -np.asarray(original.y_m), atol=1e-9)
    assert_allclose(_wrap_angle(np.asarray(reflected.tangent_rad) +
                                np.asarray(original.tangent_rad)), 0.0, atol=1e-9)
    assert_allclose(reflected.curvature_per_m, -np.asarray(original.curvature_per_m),
                    atol=1e-8)
    assert_allclose(reflected.curvature_rate_per_m2,
                    -np.asarray(original.curvature_rate_per_m2), atol=1e-7)
    assert mirror.mirrored() == path


@pytest.mark.parametrize("name", list(PATHS))
def test_mirroring_flips_curvature(name: str) -> None:
    _assert_mirror(PATHS[name])


@FAST
@given(seed=st.integers(0, 10_000), count=st.integers(2, 10))
def test_mirroring_random_waypoints_flips_curvature(seed: int, count: int) -> None:
    _assert_mirror(WaypointPath(_random_walk(seed, count)))


@FAST
@given(amplitude=st.floats(-2.0, 2.0), wavelength=st.floats(2.0, 20.0),
       heading=st.floats(-3.0, 3.0), phase=st.floats(-3.0, 3.0),
       start=st.tuples(st.floats(-10, 10), st.floats(-10, 10)))
def test_mirroring_random_sines_flips_curvature(amplitude: float, wavelength: float,
                                               heading: float, phase: float,
                                               start: tuple[float, float]) -> None:
    _assert_mirror(SineWave(amplitude_m=amplitude, wavelength_m=wavelength, length_x_m=12.0,
                            start_xy=start, heading_rad=heading, phase_rad=phase))


# ---------------------------------------------------- warm start, laps and ends
def test_figure_eight_traversal_is_continuous_through_the_crossing() -> None:
    path = FigureEight(half_length_m=3.0)
    step = 0.05
    s_true = np.arange(0.3, 1.2 * path.length_m, step)
    sample = path.sample(s_true)
    lateral = 0.15 * np.sin(s_true)  # wander a little either side of the path
    points = np.column_stack([sample.x_m, sample.y_m]) + lateral[:, None] * _normal(
        np.asarray(sample.tangent_rad))
    s_hint = s_true[0]
    estimates = []
    for x, y in points:
        s_hint = path.project(x, y, s_hint_m=s_hint).s_m
        estimates.append(s_hint)
    estimates_arr = np.array(estimates)
    assert np.all(np.diff(estimates_arr) > 0.0)
    assert_allclose(estimates_arr, s_true, atol=1e-8)  # no jump at s = L/2 or at the lap


def test_two_laps_of_a_circle_unwrap_to_twice_its_length() -> None:
    path = Circle(center_xy=(1.0, 1.0), radius_m=2.0)
    angles = np.linspace(0.0, 4.0 * math.pi, 127)
    s_hint = 0.0
    for angle in angles:
        s_hint = path.project(1.0 + 2.1 * math.cos(angle), 1.0 + 2.1 * math.sin(angle),
                              s_hint_m=s_hint).s_m
    assert_allclose(s_hint, 2.0 * path.length_m, atol=1e-9)
    backwards = path.project(1.0 + 2.0 * math.cos(-0.2), 1.0 + 2.0 * math.sin(-0.2),
                             s_hint_m=0.0)
    assert_allclose(backwards.s_m, -0.4, atol=1e-9)  # before the first lap: s < 0


def test_unhinted_projection_on_closed_path_is_within_one_lap() -> None:
    path = PATHS["waypoints_closed"]
    result = path.project(np.array([0.0, 10.0, 4.0]), np.array([0.5, 2.0, 8.3]))
    assert np.all((result.s_m >= 0.0) & (result.s_m < path.length_m))


@pytest.mark.parametrize("name", OPEN_PATHS)
@pytest.mark.parametrize("hinted", [True, False])
def test_projection_past_open_ends_follows_the_tangent_lines(name: str, hinted: bool) -> None:
    path = PATHS[name]
    ends = path.sample(np.array([0.0, path.length_m]))
    distance = np.array([-1.5, 4.0])  # before the start, past the end
    side = np.array([0.3, -0.4])
    tangent = np.column_stack([np.cos(ends.tangent_rad), np.sin(ends.tangent_rad)])
    points = (np.column_stack([ends.x_m, ends.y_m]) + distance[:, None] * tangent
              + side[:, None] * _normal(np.asarray(ends.tangent_rad)))
    expected_s = np.array([-1.5, path.length_m + 4.0])
    hint = np.array([0.2, path.length_m - 0.2]) if hinted else None
    result = path.project(points[:, 0], points[:, 1], s_hint_m=hint)
    assert_allclose(result.s_m, expected_s, atol=1e-9)
    assert_allclose(result.lateral_m, side, atol=1e-9)
    assert_allclose(result.sample.curvature_per_m, 0.0, atol=0.0)
    assert list(path.is_past_end(result.s_m)) == [False, True]
    assert path.is_past_end(path.length_m) is True
    assert path.is_past_end(path.length_m - 1e-6) is False


def test_far_past_the_end_with_a_hint_is_found() -> None:
    path = PATHS["waypoints"]
    end = path.sample(path.length_m)
    px = end.x_m + 60.0 * math.cos(end.tangent_rad)
    py = end.y_m + 60.0 * math.sin(end.tangent_rad)
    result = path.project(px, py, s_hint_m=path.length_m)
    assert_allclose(result.s_m, path.length_m + 60.0, atol=1e-9)


def test_stale_hint_widens_the_window() -> None:
    path = StraightLine(length_m=100.0)
    assert_allclose(path.project(47.0, 0.2, s_hint_m=40.0).s_m, 47.0, atol=1e-12)
    long_path = WaypointPath(_random_walk(3, 40))
    s = 0.6 * long_path.length_m
    target = long_path.sample(s)
    result = long_path.project(target.x_m, target.y_m, s_hint_m=s - 9.0)
    assert_allclose(result.s_m, s, atol=1e-8)


def test_vectorized_projection_equals_scalar_projection() -> None:
    rng = np.random.default_rng(7)
    for name in ("sine", "figure_eight", "waypoints_closed", "waypoints"):
        path = PATHS[name]
        s = rng.uniform(0.0, path.length_m, 16)
        sample = path.sample(s)
        x = np.asarray(sample.x_m) + rng.normal(0.0, 0.3, 16)
        y = np.asarray(sample.y_m) + rng.normal(0.0, 0.3, 16)
        hint = s + rng.uniform(-0.3, 0.3, 16)
        hint[3] = np.nan  # no hint for this vehicle: global search
        together = path.project(x, y, s_hint_m=hint)
        for i in range(16):
            alone = path.project(float(x[i]), float(y[i]),
                                 s_hint_m=None if np.isnan(hint[i]) else float(hint[i]))
            assert isinstance(alone.s_m, float)
            assert_allclose(together.s_m[i], alone.s_m, atol=1e-12)
            assert_allclose(together.lateral_m[i], alone.lateral_m, atol=1e-12)
            assert_allclose(together.sample.curvature_per_m[i], alone.sample.curvature_per_m,
                            atol=1e-12)
        grid = path.project(x.reshape(4, 4), y.reshape(4, 4), s_hint_m=hint.reshape(4, 4))
        assert np.shape(grid.s_m) == (4, 4)
        assert np.shape(grid.sample.tangent_rad) == (4, 4)


def _median_call_time(path: GuidePath, s_values: np.ndarray) -> float:
    sample = path.sample(s_values)
    times = []
    for x, y, s in zip(sample.x_m, sample.y_m, s_values):
        start = time.perf_counter()
        path.project(float(x) + 0.05, float(y) + 0.1, s_hint_m=float(s) + 0.02)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def test_hinted_projection_cost_does_not_grow_with_path_length() -> None:
    def wavy(count: int) -> WaypointPath:
        x = np.arange(count, dtype=np.float64)
        return WaypointPath(np.column_stack([x, 0.3 * np.sin(x / 5.0)]))

    short, huge = wavy(1_000), wavy(1_000_000)
    rng = np.random.default_rng(0)
    short_s = rng.uniform(0.0, short.length_m, 150)
    huge_s = rng.uniform(0.0, huge.length_m, 150)
    _median_call_time(short, short_s[:10])  # warm up
    _median_call_time(huge, huge_s[:10])
    short_time = min(_median_call_time(short, short_s) for _ in range(2))
    huge_time = min(_median_call_time(huge, huge_s) for _ in range(2))
    assert huge_time <= 2.0 * short_time, (short_time, huge_time)


# ----------------------------------------------------------------- specs and errors
@pytest.mark.parametrize("name", list(PATHS))
def test_spec_round_trip_gives_an_identical_path(name: str) -> None:
    path = PATHS[name]
    spec = path.spec()
    rebuilt = path_from_spec(json.loads(json.dumps(spec)))
    assert rebuilt == path
    assert rebuilt.spec() == spec
    s = np.linspace(-1.0, path.length_m + 1.0, 33)
    a, b = path.sample(s), rebuilt.sample(s)
    for field in ("x_m", "y_m", "tangent_rad", "curvature_per_m", "curvature_rate_per_m2"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_spec_defaults_may_be_left_out() -> None:
    assert path_from_spec({"kind": "line", "length_m": 3}) == StraightLine(length_m=3.0)
    assert path_from_spec({"kind": "circle", "radius_m": 2.0}) == Circle(radius_m=2.0)


BAD_PATHS = [
    ("one point", lambda: WaypointPath([[0.0, 0.0]]), r"at least 2 points, got 1"),
    ("closed two points", lambda: WaypointPath([[0, 0], [1, 0]], closed=True),
     r"closed waypoint path needs at least 3 points, got 2"),
    ("not pairs", lambda: WaypointPath([[0, 0, 0], [1, 0, 0]]), r"\[x, y\] pairs"),
    ("nan point", lambda: WaypointPath([[0, 0], [1, float("nan")], [2, 0]]),
     r"point 1 must be finite"),
    ("inf point", lambda: WaypointPath([[0, 0], [1, 0], [float("inf"), 0]]),
     r"point 2 must be finite"),
    ("duplicate", lambda: WaypointPath([[0, 0], [1, 0], [1, 0], [2, 0]]),
     r"points 1 and 2 are duplicates"),
    ("closed repeats first", lambda: WaypointPath([[0, 0], [4, 0], [2, 3], [0, 0]],
                                                  closed=True),
     r"last point 3 repeats the first"),
    ("cusp", lambda: WaypointPath([[0, 0], [2, 0], [0, 0.01]]), r"cusp between points 0 and 1"),
    ("loop", lambda: WaypointPath([[0, 0], [5, 0], [5.3, 0.3], [0, 0.6]]),
     r"loop between points 2 and 3"),
    ("closed loop", lambda: WaypointPath([[0, 0], [4, 0], [2, 0.3]], closed=True),
     r"loop between points 0 and 1"),
    ("zero length", lambda: StraightLine(length_m=0.0), r"length_m must be > 0, got 0.0"),
    ("nan heading", lambda: StraightLine(length_m=1.0, heading_rad=float("nan")),
     r"heading_rad must be finite"),
    ("bad start", lambda: StraightLine(length_m=1.0, start_xy=(1.0,)),
     r"start_xy must be an \(x, y\) pair"),
    ("zero radius", lambda: Circle(radius_m=0.0), r"radius_m must be > 0, got 0.0"),
    ("negative radius", lambda: CircularArc(center_xy=(0, 0), radius_m=-1.0,
                                            start_angle_rad=0.0, sweep_rad=1.0),
     r"radius_m must be > 0, got -1.0"),
    ("zero sweep", lambda: CircularArc(center_xy=(0, 0), radius_m=1.0, start_angle_rad=0.0,
                                       sweep_rad=0.0), r"sweep_rad must be nonzero"),
    ("over a turn", lambda: CircularArc(center_xy=(0, 0), radius_m=1.0, start_angle_rad=0.0,
                                        sweep_rad=7.0), r"sweep_rad must be within"),
    ("bad wavelength", lambda: SineWave(amplitude_m=1.0, wavelength_m=-2.0, length_x_m=5.0),
     r"wavelength_m must be > 0, got -2.0"),
    ("inf amplitude", lambda: SineWave(amplitude_m=math.inf, wavelength_m=2.0, length_x_m=5.0),
     r"amplitude_m must be finite"),
    ("zero sine length", lambda: SineWave(amplitude_m=1.0, wavelength_m=2.0, length_x_m=0.0),
     r"length_x_m must be > 0"),
    ("figure eight size", lambda: FigureEight(half_length_m=0.0), r"half_length_m must be > 0"),
    ("clockwise not bool", lambda: Circle(radius_m=1.0, clockwise="yes"),  # type: ignore
     r"clockwise must be true or false"),
]


@pytest.mark.parametrize(("case", "build", "message"), BAD_PATHS, ids=[c[0] for c in BAD_PATHS])
def test_bad_paths_are_rejected_with_a_precise_message(case: str, build, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build()


BAD_SPECS = [
    ("not a mapping", [1, 2], r"must be a mapping", ()),
    ("no kind", {"length_m": 2.0}, r"needs a 'kind'", ()),
    ("unknown kind", {"kind": "spiral"}, r"unknown path kind 'spiral'", ("kind",)),
    ("missing field", {"kind": "sine", "amplitude_m": 1.0, "wavelength_m": 2.0},
     r"needs 'length_x_m'", ()),
    ("unknown field", {"kind": "line", "length_m": 2.0, "lenght": 3.0},
     r"unknown field 'lenght'", ("lenght",)),
    ("string number", {"kind": "line", "length_m": "1e3"}, r"length_m must be a number.*1\.0e3",
     ("length_m",)),
    ("bool number", {"kind": "line", "length_m": True}, r"length_m must be a number",
     ("length_m",)),
    ("bad point", {"kind": "waypoints", "points": [[0, 0], [1, "a"]]}, r"point 1 must hold",
     ("points", 1)),
    ("duplicate point", {"kind": "waypoints", "points": [[0, 0], [1, 0], [1, 0]]},
     r"points 1 and 2 are duplicates", ("points", 2)),
    ("closed not bool", {"kind": "waypoints", "points": [[0, 0], [1, 0]], "closed": 1},
     r"closed must be true or false", ("closed",)),
    ("radius", {"kind": "circle", "radius_m": -2.0}, r"radius_m must be > 0", ("radius_m",)),
]


@pytest.mark.parametrize(("case", "spec", "message", "field"), BAD_SPECS,
                         ids=[c[0] for c in BAD_SPECS])
def test_bad_specs_are_rejected_naming_the_field(case: str, spec, message: str,
                                                 field: tuple) -> None:
    with pytest.raises(PathSpecError, match=message) as caught:
        path_from_spec(spec)
    assert caught.value.field == field


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda p: p.sample(float("nan")), r"s_m must be finite"),
        (lambda p: p.project(float("inf"), 0.0), r"x_m must be finite"),
        (lambda p: p.project(0.0, np.array([0.0, np.nan])), r"y_m must be finite"),
        (lambda p: p.project(0.0, 0.0, s_hint_m=math.inf), r"s_hint_m must be finite or NaN"),
    ],
)
def test_non_finite_queries_are_rejected(call, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call(PATHS["sine"])
