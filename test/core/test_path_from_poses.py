"""A planner's poses -> a guiding path: refusals with reasons, and within 2 cm of every pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epc_ros.core.geometry.path_from_poses import PosesRefusedError, guiding_path_from_poses


def _deviations(path, x, y):
    return [abs(float(path.project(px, py).lateral_m)) for px, py in zip(x, y)]


@pytest.mark.parametrize("name", ["three poses on a line", "a 60 degree corner",
                                  "a planner's arc", "a planner's sine at 5 cm"])
def test_every_given_pose_is_within_2_cm_of_the_path(name):
    if name == "three poses on a line":
        x, y = [0.0, 1.0, 2.0], [0.0, 0.0, 0.0]
    elif name == "a 60 degree corner":
        x = [0.0, 1.0, 1.0 + math.cos(math.radians(60))]
        y = [0.0, 0.0, math.sin(math.radians(60))]
    elif name == "a planner's arc":
        angle = np.linspace(0.0, 2.0, 40)
        x, y = 2.0 * np.sin(angle), 2.0 - 2.0 * np.cos(angle)
    else:
        x = np.arange(0.0, 10.0, 0.05)
        y = 0.5 * np.sin(x)
    given = guiding_path_from_poses(x, y)
    deviations = _deviations(given.path, x, y)
    assert max(deviations) <= 0.02
    assert given.max_deviation_m == pytest.approx(max(deviations))
    # It runs from the first pose to the last, in their order.
    assert given.path.project(x[0], y[0]).s_m == pytest.approx(0.0, abs=0.02)
    assert given.path.project(x[-1], y[-1]).s_m == pytest.approx(given.path.length_m, abs=0.02)


@pytest.mark.parametrize(("x", "y", "reason"), [
    ([0.0, 1.0], [0.0, 0.0], "2 distinct poses; a guiding path needs at least 3"),
    ([0.0, 1.0, 1.0, 2.0], [0.0, 0.0, 0.0, 0.0], "poses 1 and 2 are at one place"),
    ([0.0, 1.0, 0.2], [0.0, 0.0, 0.1], "a cusp at pose 1: the path turns by 173 deg"),
    ([0.0, 1.0, 2.0, 2.0], [0.0, 0.0, 0.0, -1.0], "a cusp at pose 2: the path turns by 90"),
    ([0.0, math.nan, 2.0], [0.0, 0.0, 0.0], "a pose is not finite"),
])
def test_poses_that_cannot_be_a_guiding_path_are_refused_with_the_reason(x, y, reason):
    if "turns by 90" in reason:
        # exactly 90 degrees is allowed; a degree more is a cusp
        guiding_path_from_poses(x, y)
        y = [0.0, 0.0, 0.0, -1.0]
        x = [0.0, 1.0, 2.0, 2.0 - math.tan(math.radians(1.0))]
        reason = "a cusp at pose 2: the path turns by 91 deg"
    with pytest.raises(PosesRefusedError, match=reason):
        guiding_path_from_poses(x, y)


def test_a_corner_no_smooth_path_can_hold_within_the_bound_is_refused():
    # 89 degrees over 5 cm legs: a curvature-limited smooth path cannot pass within 1 mm.
    x, y = [0.0, 0.05, 0.05 + 0.05 * math.cos(math.radians(89))], [0.0, 0.0, 0.05]
    with pytest.raises(PosesRefusedError, match="no smooth path within 0.1 cm"):
        guiding_path_from_poses(x, y, max_deviation_m=0.001)
