"""run_metrics.footprint_clearance (all poses at once) against polygon_circle_clearance at each
pose, and against clearances worked out by hand."""

import math

import numpy as np
import pytest

from epc_ros.core.analysis.run_metrics import (
    Obstacle,
    footprint_clearance,
    polygon_circle_clearance,
)

SQUARE = np.array([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]])  # 1 m, centred
# Concave: an L of three unit squares, so the inside test is not a convex shortcut.
ELL = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])


def per_pose(x, y, yaw, footprint, obstacles) -> float:
    best = math.inf
    for xi, yi, yawi in zip(x, y, yaw):
        c, s = math.cos(yawi), math.sin(yawi)
        world = footprint @ np.array([[c, -s], [s, c]]).T + np.array([xi, yi])
        for o in obstacles:
            best = min(best, polygon_circle_clearance(world, (o.x_m, o.y_m), o.radius_m))
    return best


def test_by_hand_outside_touching_and_inside():
    disc = [Obstacle(2.0, 0.0, 0.5)]
    assert footprint_clearance([0.0], [0.0], [0.0], SQUARE, disc) == pytest.approx(1.0)
    assert footprint_clearance([1.0], [0.0], [0.0], SQUARE, disc) == pytest.approx(0.0)
    # The centre 0.1 m inside the nearest edge: -(0.1 + 0.5).
    assert footprint_clearance([1.6], [0.0], [0.0], SQUARE, disc) == pytest.approx(-0.6)
    # Turned 45 degrees: the corner at 0.5*sqrt(2) reaches towards the disc.
    turned = footprint_clearance([0.0], [0.0], [math.pi / 4], SQUARE, disc)
    assert turned == pytest.approx(2.0 - math.sqrt(0.5) - 0.5)
    assert footprint_clearance([0.0], [0.0], [0.0], SQUARE, []) == math.inf
    assert footprint_clearance([], [], [], SQUARE, disc) == math.inf


@pytest.mark.parametrize("footprint", [SQUARE, ELL], ids=["square", "concave"])
def test_equals_the_per_pose_clearance_on_random_runs(footprint):
    rng = np.random.default_rng(7)
    obstacles = [Obstacle(1.5, 0.8, 0.3), Obstacle(-1.0, 2.0, 0.6), Obstacle(0.9, 0.9, 0.05)]
    for _ in range(5):
        n = 100
        x, y = rng.uniform(-2.5, 2.5, n), rng.uniform(-1.5, 3.0, n)
        yaw = rng.uniform(-math.pi, math.pi, n)
        expected = per_pose(x, y, yaw, footprint, obstacles)
        assert footprint_clearance(x, y, yaw, footprint, obstacles) == pytest.approx(
            expected, abs=1e-12)
    # The concave notch: a small disc at (1.5, 1.5) is outside the L, not inside it.
    if footprint is ELL:
        notch = [Obstacle(1.5, 1.5, 0.1)]
        assert footprint_clearance([0.0], [0.0], [0.0], ELL, notch) == pytest.approx(0.4)
