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


def test_a_reversal_is_refused_with_a_reason():
    # forward 5 m, then straight back over the same line: no path can be smooth there
    x = np.concatenate([np.linspace(0.0, 5.0, 500), np.linspace(5.0, 0.0, 500)[1:]])
    y = np.concatenate([np.zeros(500), np.full(499, 0.001)])
    with pytest.raises(PathLearningError, match="reverse"):
        learn_path(x, y, parameters=PathLearningParameters(max_attempts=3))


@pytest.mark.parametrize("field, value", [("waypoint_spacing_m", 0.0), ("knot_spacing_m", -1.0),
                                          ("spacing_growth", 1.0), ("max_attempts", 0)])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        PathLearningParameters(**{field: value})
