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
   and the fit is tried again, up to ``max_attempts`` times (``max_attempts`` 1: the spacings
   asked for are used or the drive is refused with the reason).

A guiding path has one direction, so before any fit the drive is cut into segments
(:func:`drive_segments`): where it is driven backward (the base moving against its heading,
when headings are given) and where the direction of travel reverses or the base turns on the
spot. The longest segment driven forward is learned; :class:`LearnedPath` says which it was.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from epc_ros.core.geometry.path_geometry import PathSpecError, WaypointPath
from epc_ros.core.parameters import parameter, parameter_schema

__all__ = [
    "DriveSegment",
    "PathLearningError",
    "PathLearningParameters",
    "LearnedPath",
    "drive_segments",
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
class DriveSegment:
    """A stretch of a drive with one direction of travel.

    Attributes:
        first_index, last_index: its first and last sample in the trajectory given (inclusive).
        length_m: its arc length over the samples kept (m).
        forward: driven facing the direction of travel (always True without headings).
    """

    first_index: int
    last_index: int
    length_m: float
    forward: bool


@dataclasses.dataclass(frozen=True, slots=True)
class LearnedPath:
    """A learned guiding path and how well it matches the trajectory it came from.

    Attributes:
        path: the guiding path.
        samples_used: trajectory samples kept after dropping standstill.
        waypoint_spacing_m, knot_spacing_m: the spacings asked for in the accepted attempt (m).
        actual_waypoint_spacing_m, actual_knot_spacing_m: the spacings used (m): the segment's
            length divided into equal parts no longer (waypoints) or no shorter (knots) than
            asked.
        attempts: fits tried (1: the first was accepted).
        max_deviation_m: largest |lateral offset| of a kept sample from the path (m).
        rms_deviation_m: root-mean-square lateral offset of the kept samples (m).
        segment: the part of the drive learned (the whole drive when it has one direction).
        segments: every segment the drive was cut into, in time order.
        first_refusal: why the first attempt was refused ('' when it was accepted).
    """

    path: WaypointPath
    samples_used: int
    waypoint_spacing_m: float
    knot_spacing_m: float
    actual_waypoint_spacing_m: float
    actual_knot_spacing_m: float
    attempts: int
    max_deviation_m: float
    rms_deviation_m: float
    segment: DriveSegment
    segments: tuple[DriveSegment, ...]
    first_refusal: str = ""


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


def _reversal_cosines(xy: FloatArray, *, look_m: float) -> FloatArray:
    """Per sample, the cosine between the direction of travel over the ``look_m`` behind it
    and over the ``look_m`` ahead of it (1 where either is empty)."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    ahead = np.clip(np.searchsorted(s, s + look_m), 0, len(s) - 1)
    behind = np.clip(np.searchsorted(s, s - look_m), 0, len(s) - 1)
    forward = xy[ahead] - xy
    backward = xy - xy[behind]
    norms = np.linalg.norm(forward, axis=1) * np.linalg.norm(backward, axis=1)
    valid = norms > 0.0
    cosine = np.full(len(s), 1.0)
    cosine[valid] = np.einsum("ij,ij->i", forward[valid], backward[valid]) / norms[valid]
    return cosine


REVERSAL_COSINE = -0.5
"""The direction of travel turning by more than 120 degrees within a look-ahead is a reversal
(or a turn on the spot): no curvature-continuous path passes it."""


def _split_at_reversals(xy: FloatArray, *, look_m: float) -> list[tuple[int, int]]:
    """[first, last] index ranges of ``xy`` without a reversal; the samples around each
    reversal (where the travel before and after disagree) belong to neither side."""
    cosine = _reversal_cosines(xy, look_m=look_m)
    reversing = cosine < REVERSAL_COSINE
    ranges, first = [], 0
    index = 0
    while index < len(xy):
        if not reversing[index]:
            index += 1
            continue
        if index - 1 > first:
            ranges.append((first, index - 1))
        while index < len(xy) and reversing[index]:
            index += 1
        first = index
    if len(xy) - 1 > first:
        ranges.append((first, len(xy) - 1))
    return ranges


def drive_segments(x_m: npt.ArrayLike, y_m: npt.ArrayLike,
                   heading_rad: npt.ArrayLike | None = None, *, min_step_m: float,
                   look_m: float) -> list[DriveSegment]:
    """The drive cut where it changes between forward and backward driving and where its
    direction of travel reverses (over ``look_m``), in time order.

    Args:
        x_m, y_m: base positions over time (m).
        heading_rad: the base's heading at each sample (rad, same frame); None: every
            segment counts as forward (only reversals of travel cut).
        min_step_m: standstill threshold (m), as in :func:`drop_standstill`.
        look_m: arc length (m) over which directions of travel are compared.

    Raises:
        ValueError: unequal lengths or non-finite values.
    """
    kept = drop_standstill(x_m, y_m, min_step_m=min_step_m)
    x = np.asarray(x_m, dtype=float).reshape(-1)
    y = np.asarray(y_m, dtype=float).reshape(-1)
    if len(kept) < 2:
        return []
    xy = np.column_stack([x[kept], y[kept]])
    step = np.diff(xy, axis=0)
    if heading_rad is None:
        forward_steps = np.ones(len(step), dtype=bool)
    else:
        heading = np.asarray(heading_rad, dtype=float).reshape(-1)
        if heading.shape != x.shape or not np.all(np.isfinite(heading)):
            raise ValueError("heading_rad must be finite, one per position")
        # Heading over a step: the sum of its ends' unit vectors (a turn within the step).
        unit = np.column_stack([np.cos(heading[kept]), np.sin(heading[kept])])
        facing = unit[:-1] + unit[1:]
        forward_steps = np.einsum("ij,ij->i", step, facing) > 0.0
    segments = []
    run_first = 0
    for boundary in [*np.flatnonzero(np.diff(forward_steps)) + 1, len(step)]:
        # Steps run_first..boundary-1 share a direction: kept samples run_first..boundary.
        run = xy[run_first:boundary + 1]
        for first, last in _split_at_reversals(run, look_m=look_m):
            piece = run[first:last + 1]
            length = float(np.sum(np.hypot(*np.diff(piece, axis=0).T)))
            segments.append(DriveSegment(int(kept[run_first + first]),
                                         int(kept[run_first + last]), length,
                                         bool(forward_steps[run_first])))
        run_first = boundary
    return segments


def _smoothed_waypoints(s: FloatArray, xy: FloatArray, *, waypoint_spacing_m: float,
                        knot_spacing_m: float, endpoint_weight: float
                        ) -> tuple[FloatArray, float, float]:
    """The fit's waypoints, and the waypoint and knot spacings used (m): the length in equal
    parts, waypoints no farther apart and knots no closer than asked."""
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
    return waypoints, length / (count - 1), length / intervals


def learn_path(x_m: npt.ArrayLike, y_m: npt.ArrayLike, *,
               heading_rad: npt.ArrayLike | None = None,
               parameters: PathLearningParameters | None = None) -> LearnedPath:
    """A smooth, curvature-continuous guiding path along a driven trajectory.

    Args:
        x_m, y_m: positions of the base frame over time (m, world frame), in time order.
        heading_rad: the base's heading at each sample (rad, world frame), to tell forward
            from backward driving; None: only reversals of travel cut the drive.
        parameters: see :class:`PathLearningParameters` (defaults when None).

    Returns:
        The path, the segment of the drive it was learned from (the longest driven forward,
        see :func:`drive_segments`), and its fit figures.

    Raises:
        PathLearningError (a ValueError): too few moving samples, no forward-driven segment,
            a segment shorter than two waypoint spacings, or no attempt accepted (the last
            refusal is chained).
    """
    settings = parameters or PathLearningParameters()
    x_all = np.asarray(x_m, dtype=float).reshape(-1)
    y_all = np.asarray(y_m, dtype=float).reshape(-1)
    moving = drop_standstill(x_all, y_all, min_step_m=settings.min_step_m)
    if len(moving) < 8:
        raise PathLearningError(f"the trajectory moves through only {len(moving)} samples "
                                f"{settings.min_step_m:g} m apart; need at least 8")
    segments = tuple(drive_segments(x_all, y_all, heading_rad, min_step_m=settings.min_step_m,
                                    look_m=settings.waypoint_spacing_m))
    forward = [segment for segment in segments if segment.forward]
    if not forward:
        raise PathLearningError("the drive is driven backward all along (the base moves "
                                "against its heading): a guiding path is driven forward")
    segment = max(forward, key=lambda candidate: candidate.length_m)
    part = slice(segment.first_index, segment.last_index + 1)
    kept = drop_standstill(x_all[part], y_all[part], min_step_m=settings.min_step_m)
    x, y = x_all[part][kept], y_all[part][kept]
    which = (f"the longest forward-driven segment ({segment.length_m:.3g} m of "
             f"{len(segments)}) " if len(segments) > 1 else "the trajectory ")
    if len(kept) < 8:
        raise PathLearningError(f"{which}moves through only {len(kept)} samples "
                                f"{settings.min_step_m:g} m apart; need at least 8")
    xy = np.column_stack([x, y])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    if s[-1] < 2.0 * settings.waypoint_spacing_m:
        raise PathLearningError(f"{which}is {s[-1]:.3g} m long; need at least two "
                                f"waypoint spacings ({2.0 * settings.waypoint_spacing_m:g} m)")
    spacing, knots = settings.waypoint_spacing_m, settings.knot_spacing_m
    refusal: PathSpecError | None = None
    first_refusal = ""
    for attempt in range(1, settings.max_attempts + 1):
        waypoints, used_spacing, used_knots = _smoothed_waypoints(
            s, xy, waypoint_spacing_m=spacing, knot_spacing_m=knots,
            endpoint_weight=settings.endpoint_weight)
        try:
            path = WaypointPath(waypoints)
            if path.max_abs_curvature_per_m > settings.max_curvature_per_m:
                raise PathSpecError(f"max |curvature| {path.max_abs_curvature_per_m:.3g} 1/m "
                                    f"exceeds max_curvature_per_m "
                                    f"{settings.max_curvature_per_m:g}")
        except PathSpecError as err:
            refusal = err
            first_refusal = first_refusal or str(err)
            if attempt == settings.max_attempts:
                break
            spacing *= settings.spacing_growth
            knots *= settings.spacing_growth
            if 2.0 * spacing > s[-1]:
                break
            continue
        projection = path.project(x, y)
        lateral = np.abs(np.asarray(projection.lateral_m, dtype=float))
        return LearnedPath(path, len(kept), spacing, knots, used_spacing, used_knots, attempt,
                           float(np.max(lateral)), float(np.sqrt(np.mean(lateral ** 2))),
                           segment, segments, first_refusal)
    raise PathLearningError(f"no smooth path through {which.strip()} with waypoints every "
                            f"{spacing:.3g} m and knots every {knots:.3g} m: {refusal}"
                            ) from refusal
