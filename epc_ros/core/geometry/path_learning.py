"""Guiding paths learned by demonstration: a driven trajectory -> a smooth WaypointPath.

The thesis closes by suggesting that a path a person drove in elastic mode could become the
next guiding path. The steps, each a choice made here:

1. Standstill is dropped: a sample is kept only once it is ``min_step_m`` from the previous
   kept one (waiting at the start, stops, and sensor jitter at rest add nothing).
2. The kept samples are parametrized by their arc length s and x(s), y(s) are fitted by a
   least-squares cubic B-spline with knots every ``knot_spacing_m`` (the smoothing: wiggles
   shorter than a knot interval, such as tremor, are averaged out). The two ends are weighted
   ``endpoint_weight`` times more, and the first and last waypoint are the driven endpoints.
3. The fit is sampled every ``waypoint_spacing_m`` of s; those waypoints define a
   :class:`~epc_ros.core.geometry.path_geometry.WaypointPath` (a C4 quintic spline: curvature
   continuous). Should WaypointPath refuse them (a cusp or a loop between two waypoints), or
   the path curve more than ``max_curvature_per_m``, the spacings grow by ``spacing_growth``
   and the fit is tried again, up to ``max_attempts`` times. A drive that reverses or turns
   on the spot is refused before any fit: a guiding path has one direction.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from epc_ros.core.geometry.path_geometry import PathSpecError, WaypointPath
from epc_ros.core.parameters import parameter, parameter_schema

__all__ = [
    "PathLearningError",
    "PathLearningParameters",
    "LearnedPath",
    "drop_standstill",
    "learn_path",
]

FloatArray = npt.NDArray[np.float64]


class PathLearningError(ValueError):
    """A trajectory cannot be turned into a guiding path; the message says why."""


@parameter_schema
class PathLearningParameters:
    """How a driven trajectory becomes a guiding path."""

    waypoint_spacing_m: float = parameter(
        0.5, unit="m", minimum=0.0, exclusive_minimum=True,
        description="Arc length between the learned path's waypoints.")
    knot_spacing_m: float = parameter(
        0.75, unit="m", minimum=0.0, exclusive_minimum=True,
        description="Knot spacing of the smoothing spline: detail shorter than this is "
                    "averaged out.")
    min_step_m: float = parameter(
        0.01, unit="m", minimum=0.0, exclusive_minimum=True,
        description="A sample is kept once it is this far from the previous kept one "
                    "(drops standstill).")
    endpoint_weight: float = parameter(
        1000.0, minimum=1.0,
        description="Least-squares weight of the first and last sample relative to the rest.")
    max_attempts: int = parameter(
        6, minimum=1, description="Fits tried, spacings growing, before giving up.")
    max_curvature_per_m: float = parameter(
        4.0, unit="1/m", minimum=0.0, exclusive_minimum=True,
        description="A learned path curving more sharply is refused and smoothed more.")
    spacing_growth: float = parameter(
        1.5, minimum=1.0, exclusive_minimum=True,
        description="Factor on both spacings after a waypoint set WaypointPath refuses.")


@dataclasses.dataclass(frozen=True, slots=True)
class LearnedPath:
    """A learned guiding path and how well it matches the trajectory it came from.

    Attributes:
        path: the guiding path.
        samples_used: trajectory samples kept after dropping standstill.
        waypoint_spacing_m, knot_spacing_m: the spacings of the accepted attempt (m).
        attempts: fits tried (1: the first was accepted).
        max_deviation_m: largest |lateral offset| of a kept sample from the path (m).
        rms_deviation_m: root-mean-square lateral offset of the kept samples (m).
    """

    path: WaypointPath
    samples_used: int
    waypoint_spacing_m: float
    knot_spacing_m: float
    attempts: int
    max_deviation_m: float
    rms_deviation_m: float


def drop_standstill(x_m: npt.ArrayLike, y_m: npt.ArrayLike, *, min_step_m: float
                    ) -> npt.NDArray[np.intp]:
    """Indices of the samples kept: each at least ``min_step_m`` from the previous kept one.

    Raises:
        ValueError: unequal lengths, non-finite coordinates, or min_step_m <= 0.
    """
    x = np.asarray(x_m, dtype=float).reshape(-1)
    y = np.asarray(y_m, dtype=float).reshape(-1)
    if x.shape != y.shape:
        raise ValueError(f"x_m and y_m must have equal lengths, got {len(x)} and {len(y)}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("the trajectory must be finite")
    if not min_step_m > 0.0:
        raise ValueError(f"min_step_m must be > 0, got {min_step_m!r}")
    if len(x) == 0:
        return np.zeros(0, dtype=np.intp)
    kept = [0]
    last_x, last_y = x[0], y[0]
    for index in range(1, len(x)):
        if math.hypot(x[index] - last_x, y[index] - last_y) >= min_step_m:
            kept.append(index)
            last_x, last_y = x[index], y[index]
    final = len(x) - 1
    if kept[-1] != final and math.hypot(x[final] - x[kept[-1]], y[final] - y[kept[-1]]) > 0.0:
        # The drive's end is kept exactly: it replaces a kept sample closer than a step.
        if len(kept) > 1 and math.hypot(x[final] - last_x, y[final] - last_y) < min_step_m:
            kept[-1] = final
        else:
            kept.append(final)
    return np.asarray(kept, dtype=np.intp)


def _reversal_index(xy: FloatArray, *, look_m: float) -> int | None:
    """First sample where the direction of travel (over ``look_m``) turns by more than 120°."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    ahead = np.clip(np.searchsorted(s, s + look_m), 0, len(s) - 1)
    behind = np.clip(np.searchsorted(s, s - look_m), 0, len(s) - 1)
    forward = xy[ahead] - xy
    backward = xy - xy[behind]
    norms = np.linalg.norm(forward, axis=1) * np.linalg.norm(backward, axis=1)
    valid = norms > 0.0
    cosine = np.full(len(s), 1.0)
    cosine[valid] = np.einsum("ij,ij->i", forward[valid], backward[valid]) / norms[valid]
    reversed_ = np.flatnonzero(cosine < -0.5)
    return int(reversed_[0]) if len(reversed_) else None


def _smoothed_waypoints(s: FloatArray, xy: FloatArray, *, waypoint_spacing_m: float,
                        knot_spacing_m: float, endpoint_weight: float) -> FloatArray:
    from scipy.interpolate import make_lsq_spline

    length = float(s[-1])
    k = 3
    intervals = max(1, int(math.floor(length / knot_spacing_m)))
    interior = np.linspace(0.0, length, intervals + 1)[1:-1]
    knots = np.concatenate([[0.0] * (k + 1), interior, [length] * (k + 1)])
    weights = np.ones(len(s))
    weights[[0, -1]] = endpoint_weight
    try:
        spline = make_lsq_spline(s, xy, knots, k=k, w=weights)
    except (ValueError, np.linalg.LinAlgError) as err:
        raise PathLearningError(f"cannot fit a smoothing spline with knots every "
                                f"{knot_spacing_m:g} m: {err}") from err
    count = max(2, int(math.ceil(length / waypoint_spacing_m)) + 1)
    waypoints = np.asarray(spline(np.linspace(0.0, length, count)), dtype=float)
    waypoints[0], waypoints[-1] = xy[0], xy[-1]
    return waypoints


def learn_path(x_m: npt.ArrayLike, y_m: npt.ArrayLike, *,
               parameters: PathLearningParameters | None = None) -> LearnedPath:
    """A smooth, curvature-continuous guiding path along a driven trajectory.

    Args:
        x_m, y_m: positions of the base frame over time (m, world frame), in time order.
        parameters: see :class:`PathLearningParameters` (defaults when None).

    Returns:
        The path and its fit figures.

    Raises:
        PathLearningError (a ValueError): too few moving samples, a trajectory shorter than
            two waypoint spacings, a reversal, or no attempt accepted (the last refusal is
            chained).
    """
    settings = parameters or PathLearningParameters()
    kept = drop_standstill(x_m, y_m, min_step_m=settings.min_step_m)
    x = np.asarray(x_m, dtype=float).reshape(-1)[kept]
    y = np.asarray(y_m, dtype=float).reshape(-1)[kept]
    if len(kept) < 8:
        raise PathLearningError(f"the trajectory moves through only {len(kept)} samples "
                                f"{settings.min_step_m:g} m apart; need at least 8")
    xy = np.column_stack([x, y])
    reversal = _reversal_index(xy, look_m=settings.waypoint_spacing_m)
    if reversal is not None:
        raise PathLearningError(
            f"the drive reverses (or turns on the spot) near ({x[reversal]:.3f}, "
            f"{y[reversal]:.3f}) m: a guiding path has one direction; learn from a bag "
            f"(or a part of it) driven forward only")
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    if s[-1] < 2.0 * settings.waypoint_spacing_m:
        raise PathLearningError(f"the trajectory is {s[-1]:.3g} m long; need at least two "
                                f"waypoint spacings ({2.0 * settings.waypoint_spacing_m:g} m)")
    spacing, knots = settings.waypoint_spacing_m, settings.knot_spacing_m
    refusal: PathSpecError | None = None
    for attempt in range(1, settings.max_attempts + 1):
        waypoints = _smoothed_waypoints(s, xy, waypoint_spacing_m=spacing, knot_spacing_m=knots,
                                        endpoint_weight=settings.endpoint_weight)
        try:
            path = WaypointPath(waypoints)
            if path.max_abs_curvature_per_m > settings.max_curvature_per_m:
                raise PathSpecError(f"max |curvature| {path.max_abs_curvature_per_m:.3g} 1/m "
                                    f"exceeds max_curvature_per_m "
                                    f"{settings.max_curvature_per_m:g}")
        except PathSpecError as err:
            refusal = err
            spacing *= settings.spacing_growth
            knots *= settings.spacing_growth
            if 2.0 * spacing > s[-1]:
                break
            continue
        projection = path.project(x, y)
        lateral = np.abs(np.asarray(projection.lateral_m, dtype=float))
        return LearnedPath(path, len(kept), spacing, knots, attempt, float(np.max(lateral)),
                           float(np.sqrt(np.mean(lateral ** 2))))
    raise PathLearningError(f"no smooth path through the trajectory: WaypointPath refused "
                            f"every fit up to waypoint spacing {spacing:.3g} m (last: "
                            f"{refusal})") from refusal
