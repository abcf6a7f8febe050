"""Path learning: a driven trajectory becomes a smooth WaypointPath that stays on it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epc_ros.core.files.path_files import load_path_yaml, path_to_yaml
from epc_ros.core.geometry.path_geometry import WaypointPath
from epc_ros.core.geometry.path_learning import (
    PathLearningError,
    PathLearningParameters,
    drive_segments,
    drop_standstill,
    learn_path,
)


def drive(x: np.ndarray, y: np.ndarray, *, wait: int = 150) -> tuple[np.ndarray, np.ndarray]:
    """Stand still at the start and the end, as a recorded run does."""
    return (np.concatenate([np.full(wait, x[0]), x, np.full(wait, x[-1])]),
            np.concatenate([np.full(wait, y[0]), y, np.full(wait, y[-1])]))


def test_standstill_samples_are_dropped():
    x = np.array([0.0, 0.0, 0.001, 0.02, 0.02, 0.05, 0.0501])
    kept = drop_standstill(x, np.zeros_like(x), min_step_m=0.01)
    assert kept.tolist() == [0, 3, 6]  # the last sample replaces the one 0.1 mm before it


@pytest.mark.parametrize("amplitude, wavelength", [(0.5, 8.0), (1.0, 12.0), (0.0, 10.0)])
def test_a_smooth_drive_is_reproduced_with_continuous_curvature(amplitude, wavelength):
    t = np.linspace(0.0, 20.0, 2001)
    x, y = drive(t, amplitude * np.sin(2 * np.pi * t / wavelength))
    learned = learn_path(x, y)
    path = learned.path
    assert isinstance(path, WaypointPath)
    assert learned.samples_used < len(x) - 250  # both waits dropped
    assert learned.max_deviation_m < 0.01
    assert_allclose(path.points_xy[0], [x[0], y[0]])
    assert_allclose(path.points_xy[-1], [x[-1], y[-1]])
    spacing = np.diff(path.waypoint_arc_lengths_m)
    assert_allclose(spacing, 0.5, rtol=0.1)
    # curvature continuous: no jump between neighbouring samples, and bounded like the sine
    s = np.linspace(0.0, path.length_m, 4001)
    curvature = np.asarray(path.sample(s).curvature_per_m)
    assert np.max(np.abs(np.diff(curvature))) < 0.01
    assert np.max(np.abs(curvature)) <= amplitude * (2 * np.pi / wavelength) ** 2 * 1.15 + 0.01
    assert load_path_yaml(path_to_yaml(path)) == path


def test_tremor_is_smoothed_out():
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 15.0, 3001)
    clean = 0.4 * np.sin(2 * np.pi * t / 10.0)
    wiggle = 0.01 * np.sin(2 * np.pi * t / 0.15) + rng.normal(0.0, 0.003, len(t))
    learned = learn_path(t, clean + wiggle)
    offset = learned.path.project(t, clean).lateral_m
    assert np.max(np.abs(offset)) < 0.006  # the path follows the clean curve, not the wiggle
    s = np.linspace(0.0, learned.path.length_m, 2000)
    assert np.max(np.abs(learned.path.sample(s).curvature_per_m)) < 0.4


def test_a_turn_and_an_obstacle_detour():
    # straight, a detour of 0.6 m around s = 6, then a 90 degree left turn of radius 2 m
    s = np.arange(0.0, 10.0, 0.01)
    detour = 0.6 * np.exp(-((s - 6.0) / 1.2) ** 2)
    angle = np.arange(0.0, math.pi / 2, 0.005)
    x = np.concatenate([s, 10.0 + 2.0 * np.sin(angle), np.full(300, 12.0)])
    y = np.concatenate([detour, 2.0 - 2.0 * np.cos(angle), 2.0 + np.arange(300) * 0.01])
    learned = learn_path(x, y)
    assert learned.max_deviation_m < 0.02
    end = learned.path.sample(learned.path.length_m)
    assert float(end.tangent_rad) == pytest.approx(math.pi / 2, abs=0.05)


def test_too_short_or_static_trajectories_are_refused():
    with pytest.raises(PathLearningError, match="only 1 samples"):
        learn_path(np.zeros(100), np.zeros(100))
    with pytest.raises(PathLearningError, match="long"):
        learn_path(np.linspace(0, 0.6, 100), np.zeros(100))


def test_forward_then_backward_learns_the_forward_part():
    # forward 5 m facing +x, then backed up 3 m over the same line, still facing +x
    x = np.concatenate([np.linspace(0.0, 5.0, 501), np.linspace(5.0, 2.0, 301)[1:]])
    y = np.concatenate([np.zeros(501), np.full(300, 0.001)])
    learned = learn_path(x, y, heading_rad=np.zeros_like(x))
    assert [(s.first_index, s.last_index, s.forward) for s in learned.segments] == [
        (0, 500, True), (500, 800, False)]
    assert learned.segment == learned.segments[0]
    assert learned.segment.length_m == pytest.approx(5.0)
    assert learned.path.length_m == pytest.approx(5.0, abs=1e-6)
    assert_allclose(learned.path.points_xy[-1], [5.0, 0.0])


def test_a_three_point_turn_learns_the_longest_forward_leg():
    """Forward 4 m east, back 1 m, then forward 7 m north: three segments, the third taken."""
    east = np.linspace(0.0, 4.0, 201)           # samples 0-200, 2 cm apart
    back = np.linspace(4.0, 3.0, 51)[1:]        # 201-250
    north = np.linspace(0.0, 7.0, 351)[1:]      # 251-600
    x = np.concatenate([east, back, np.full(350, 3.0)])
    y = np.concatenate([np.zeros(251), north])
    heading = np.concatenate([np.zeros(251), np.full(350, math.pi / 2)])
    learned = learn_path(x, y, heading_rad=heading)
    assert [s.forward for s in learned.segments] == [True, False, True]
    assert learned.segment == learned.segments[2]
    assert [(s.first_index, s.last_index) for s in learned.segments] == [
        (0, 200), (200, 250), (250, 600)]
    assert learned.path.length_m == pytest.approx(7.0, abs=0.02)
    end = learned.path.sample(learned.path.length_m)
    assert float(end.tangent_rad) == pytest.approx(math.pi / 2, abs=1e-3)


def test_without_headings_a_reversal_of_travel_still_cuts():
    # 5 m out and 3 m back: the positions alone show the cusp; the longer leg is learned
    x = np.concatenate([np.linspace(0.0, 5.0, 501), np.linspace(5.0, 2.0, 301)[1:]])
    y = np.concatenate([np.zeros(501), np.full(300, 0.001)])
    segments = drive_segments(x, y, min_step_m=0.01, look_m=0.5)
    assert len(segments) == 2 and all(s.forward for s in segments)
    assert segments[0].last_index < 500 < segments[1].first_index  # the cusp in neither
    learned = learn_path(x, y, parameters=PathLearningParameters(max_attempts=3))
    assert learned.segment == segments[0]
    assert 4.4 < learned.path.length_m <= 5.0


def test_a_turn_on_the_spot_cuts_the_drive():
    # 3 m east, turn on the spot, 6 m back west: the path is the west leg
    x = np.concatenate([np.linspace(0.0, 3.0, 301), np.full(50, 3.0),
                        np.linspace(3.0, -3.0, 601)[1:]])
    y = np.concatenate([np.zeros(351), np.full(600, 0.002)])
    heading = np.concatenate([np.zeros(301), np.linspace(0.0, math.pi, 50),
                              np.full(600, math.pi)])
    learned = learn_path(x, y, heading_rad=heading)
    assert len(learned.segments) == 2 and all(s.forward for s in learned.segments)
    assert learned.segment == learned.segments[1]
    assert learned.path.length_m == pytest.approx(6.0, abs=0.5)


def test_a_drive_backward_all_along_is_refused():
    x = np.linspace(0.0, 5.0, 501)
    with pytest.raises(PathLearningError, match="backward all along"):
        learn_path(x, np.zeros_like(x), heading_rad=np.full_like(x, math.pi))


def test_spacings_are_honoured_or_refused_never_grown_with_one_attempt():
    t = np.linspace(0.0, 10.0, 1001)
    x, y = t, 0.5 * np.sin(2 * np.pi * t / 8.0)
    asked = PathLearningParameters(waypoint_spacing_m=0.4, knot_spacing_m=1.0, max_attempts=1)
    learned = learn_path(x, y, parameters=asked)
    assert (learned.waypoint_spacing_m, learned.knot_spacing_m, learned.attempts) == (
        0.4, 1.0, 1)
    # the length in equal parts: no farther apart (waypoints), no closer (knots) than asked
    assert 0.38 < learned.actual_waypoint_spacing_m <= 0.4
    assert 1.0 <= learned.actual_knot_spacing_m < 1.2
    assert_allclose(np.diff(learned.path.waypoint_arc_lengths_m), 0.4, rtol=0.1)
    sharp = PathLearningParameters(max_curvature_per_m=0.05, max_attempts=1)
    with pytest.raises(PathLearningError, match="exceeds max_curvature_per_m"):
        learn_path(x, y, parameters=sharp)
    grown = learn_path(x, y, parameters=PathLearningParameters(max_curvature_per_m=0.3))
    assert grown.attempts > 1 and "exceeds max_curvature_per_m" in grown.first_refusal
    assert grown.knot_spacing_m == pytest.approx(0.75 * 1.5 ** (grown.attempts - 1))


@pytest.mark.parametrize("field, value", [("waypoint_spacing_m", 0.0), ("knot_spacing_m", -1.0),
                                          ("spacing_growth", 1.0), ("max_attempts", 0)])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        PathLearningParameters(**{field: value})
