"""A guiding path from a planner's poses (nav_msgs/Path): checked, smoothed, within 2 cm.

A planner or a teach-and-repeat tool gives a polyline of poses; the controller needs a
curvature-continuous :class:`WaypointPath`. The poses are checked first (each refusal names
its reason: fewer than 3 distinct poses, two consecutive poses at one place, a cusp where
consecutive segments turn by more than 90 degrees), then the polyline, sampled every
``sample_spacing_m``, is smoothed by the learn-path smoother
(:func:`epc_ros.core.geometry.path_learning.learn_path`) with its knot and waypoint spacings
halved until every given pose is within ``max_deviation_m`` of the path (2 cm by default),
or refused.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from epc_ros.core.geometry.path_geometry import WaypointPath
from epc_ros.core.geometry.path_learning import (
    PathLearningError,
    PathLearningParameters,
    learn_path,
)

__all__ = ["GivenPath", "PosesRefusedError", "guiding_path_from_poses"]

MAX_TURN_RAD = math.pi / 2.0
"""Consecutive segments turning by more than this form a cusp: a guiding path has one
direction of travel."""


class PosesRefusedError(ValueError):
    """The poses cannot become a guiding path; the message says why."""


@dataclasses.dataclass(frozen=True, slots=True)
class GivenPath:
    """A guiding path made from given poses.

    path: the smoothed path. max_deviation_m: the largest distance of a given pose from it (m).
    knot_spacing_m: the smoother's knot spacing that met the bound (m).
    """

    path: WaypointPath
    max_deviation_m: float
    knot_spacing_m: float


def _check(xy: np.ndarray) -> None:
    if len(xy) and not np.all(np.isfinite(xy)):
        raise PosesRefusedError("a pose is not finite")
    steps = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
    duplicate = np.flatnonzero(steps < 1e-9)
    if len(duplicate):
        raise PosesRefusedError(f"poses {duplicate[0]} and {duplicate[0] + 1} are at one place "
                           "(consecutive duplicates)")
    if len(xy) < 3:
        raise PosesRefusedError(f"{len(xy)} distinct poses; a guiding path needs at least 3")
    directions = np.diff(xy, axis=0) / steps[:, None]
    cosines = np.sum(directions[1:] * directions[:-1], axis=1)
    cusps = np.flatnonzero(cosines < math.cos(MAX_TURN_RAD) - 1e-9)  # 90 deg itself is not
    if len(cusps):
        turn = math.degrees(math.acos(float(np.clip(cosines[cusps[0]], -1.0, 1.0))))
        raise PosesRefusedError(f"a cusp at pose {cusps[0] + 1}: the path turns by {turn:.0f} deg "
                           f"(more than {math.degrees(MAX_TURN_RAD):.0f})")


def _polyline_samples(xy: np.ndarray, spacing_m: float) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    count = max(int(math.ceil(s[-1] / spacing_m)), 8) + 1
    grid = np.union1d(np.linspace(0.0, s[-1], count), s)  # keep every given pose
    return np.column_stack([np.interp(grid, s, xy[:, 0]), np.interp(grid, s, xy[:, 1])])


def guiding_path_from_poses(x_m: npt.ArrayLike, y_m: npt.ArrayLike, *,
                            max_deviation_m: float = 0.02, sample_spacing_m: float = 0.05,
                            knot_spacing_m: float = 0.75, min_knot_spacing_m: float = 0.05
                            ) -> GivenPath:
    """The guiding path through poses (m, in the path frame), in their order.

    Raises:
        PosesRefusedError: a refusal above, or no knot spacing down to ``min_knot_spacing_m``
            keeps every pose within ``max_deviation_m``.
    """
    xy = np.column_stack([np.asarray(x_m, dtype=float).reshape(-1),
                          np.asarray(y_m, dtype=float).reshape(-1)])
    _check(xy)
    samples = _polyline_samples(xy, sample_spacing_m)
    knots = knot_spacing_m
    last = ""
    while knots >= min_knot_spacing_m - 1e-12:
        # (built from a dict: the parameter schema decorator hides the fields from mypy)
        parameters = PathLearningParameters(**{
            "knot_spacing_m": knots, "waypoint_spacing_m": max(knots * 2.0 / 3.0, 1e-3),
            "min_step_m": min(0.01, sample_spacing_m / 2.0), "max_attempts": 1,
            "max_curvature_per_m": 50.0})
        try:
            learned = learn_path(samples[:, 0], samples[:, 1], parameters=parameters)
        except PathLearningError as err:
            last = str(err)
        else:
            deviation = max(abs(float(learned.path.project(x, y).lateral_m)) for x, y in xy)
            if deviation <= max_deviation_m:
                return GivenPath(learned.path, deviation, knots)
            last = f"{deviation * 100:.1f} cm from a pose at knot spacing {knots:g} m"
        knots /= 2.0
    raise PosesRefusedError(f"no smooth path within {max_deviation_m * 100:g} cm of every pose "
                       f"({last})")
