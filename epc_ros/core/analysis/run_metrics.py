"""Run metrics from recorded series: obstacle clearance of the footprint, return, settling.

Pure numpy over arrays a bag reader or the offline simulator produces. Poses are of the
base frame in the path frame (m, m, rad); the footprint is a polygon in the base frame.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

__all__ = [
    "Obstacle",
    "polygon_circle_clearance",
    "footprint_clearance",
    "footprint_clearances",
    "travelled_distance",
    "release_index",
    "max_abs_after",
    "settling_distance",
    "DECELERATION_WINDOW_S",
    "DECELERATION_TOLERANCE",
    "peak_deceleration",
    "deceleration_limit_mps2",
    "DecelerationCheck",
    "check_deceleration",
    "ReturnCriterion",
    "lateral_slope_at",
    "steady_tracking_error",
    "return_tolerance",
    "designed_settle_distance",
    "return_criterion",
]

DECELERATION_WINDOW_S = 0.05
"""Averaging window (s) of the deceleration a person feels: a single 10 ms spike is not a
jolt, 50 ms of it is."""

DECELERATION_TOLERANCE = 1.1
"""A run passes when its peak deceleration is at most this times max_deceleration_mps2."""


@dataclasses.dataclass(frozen=True, slots=True)
class Obstacle:
    """A round obstacle in the path frame (m)."""

    x_m: float
    y_m: float
    radius_m: float


def polygon_circle_clearance(vertices_m: np.ndarray, center_xy, radius_m: float) -> float:
    """Signed clearance (m) between a convex or concave polygon and a disc.

    Positive: the gap between them; negative: they overlap (the centre inside the polygon
    counts as the full overlap -(distance to the nearest edge + radius)).
    """
    points = np.asarray(vertices_m, dtype=float)
    center = np.asarray(center_xy, dtype=float)
    start = points
    end = np.roll(points, -1, axis=0)
    edge = end - start
    length_sq = np.maximum(np.einsum("ij,ij->i", edge, edge), 1e-18)
    t = np.clip(np.einsum("ij,ij->i", center - start, edge) / length_sq, 0.0, 1.0)
    nearest = start + t[:, None] * edge
    distance = float(np.min(np.linalg.norm(center - nearest, axis=1)))
    if _inside(points, center):
        return -(distance + radius_m)
    return distance - radius_m


def _inside(points: np.ndarray, point: np.ndarray) -> bool:
    x, y = point
    inside = False
    for (x0, y0), (x1, y1) in zip(points, np.roll(points, -1, axis=0)):
        if (y0 > y) != (y1 > y):
            crossing = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            if x < crossing:
                inside = not inside
    return inside


def footprint_clearance(x_m, y_m, yaw_rad, footprint_m: np.ndarray,
                        obstacles: list[Obstacle]) -> float:
    """Smallest clearance (m) between the moving footprint and any obstacle over a run
    (:func:`footprint_clearances`' minimum).

    Args:
        x_m, y_m, yaw_rad: base-frame poses over time (arrays of equal length).
        footprint_m: polygon vertices in the base frame (k, 2).
        obstacles: discs in the path frame.

    Returns:
        The minimum signed clearance; +inf without obstacles or poses.
    """
    clearances = footprint_clearances(x_m, y_m, yaw_rad, footprint_m, obstacles)
    return float(np.min(clearances)) if clearances.size else math.inf


class Disc(Protocol):
    """What the clearance needs of an obstacle (this module's or the scenario's): centre and
    radius (m)."""

    @property
    def x_m(self) -> float: ...
    @property
    def y_m(self) -> float: ...
    @property
    def radius_m(self) -> float: ...


def footprint_clearances(x_m, y_m, yaw_rad, footprint_m: np.ndarray,
                         obstacles: Sequence[Disc]) -> npt.NDArray[np.float64]:
    """Signed clearance (m) between the footprint at each pose and each obstacle:
    :func:`polygon_circle_clearance` for all poses and obstacles at once (a Python loop over
    a run's thousands of poses was the slowest part of a report).

    Args:
        x_m, y_m, yaw_rad: base-frame poses (arrays of equal length, n).
        footprint_m: polygon vertices in the base frame (k, 2).
        obstacles: discs in the poses' frame (m of them).

    Returns:
        ``(n, m)`` clearances, obstacles in the order given.
    """
    x, y, yaw = (np.asarray(v, dtype=float).ravel() for v in (x_m, y_m, yaw_rad))
    if not obstacles or x.size == 0:
        return np.empty((x.size, len(obstacles)))
    footprint = np.asarray(footprint_m, dtype=float).reshape(-1, 2)
    cos, sin = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    # World vertices per pose, (n, 1, k): the footprint rotated by yaw, moved to (x, y); the
    # middle axis is broadcast over the obstacles.
    world_x = (x[:, None] + cos * footprint[:, 0] - sin * footprint[:, 1])[:, None, :]
    world_y = (y[:, None] + sin * footprint[:, 0] + cos * footprint[:, 1])[:, None, :]
    next_x, next_y = np.roll(world_x, -1, axis=2), np.roll(world_y, -1, axis=2)
    edge_x, edge_y = next_x - world_x, next_y - world_y
    length_sq = np.maximum(edge_x**2 + edge_y**2, 1e-18)
    # Obstacles as (1, m, 1).
    centre_x = np.array([o.x_m for o in obstacles], dtype=float)[None, :, None]
    centre_y = np.array([o.y_m for o in obstacles], dtype=float)[None, :, None]
    radius = np.array([o.radius_m for o in obstacles], dtype=float)[None, :]
    to_x, to_y = centre_x - world_x, centre_y - world_y
    t = np.clip((to_x * edge_x + to_y * edge_y) / length_sq, 0.0, 1.0)
    distance = np.min(np.hypot(to_x - t * edge_x, to_y - t * edge_y), axis=2)
    # Crossing number of a ray from each centre towards +x (as _inside).
    straddles = (world_y > centre_y) != (next_y > centre_y)
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = world_x + (centre_y - world_y) * edge_x / edge_y
    inside = np.count_nonzero(straddles & (centre_x < crossing), axis=2) % 2 == 1
    clearances: npt.NDArray[np.float64] = np.where(inside, -(distance + radius),
                                                   distance - radius)
    return clearances


def travelled_distance(x_m, y_m) -> np.ndarray:
    """Cumulative distance travelled along a sampled trajectory (m), starting at 0."""
    steps = np.hypot(np.diff(np.asarray(x_m, dtype=float)), np.diff(np.asarray(y_m, dtype=float)))
    return np.concatenate([[0.0], np.cumsum(steps)])


def _track_samples(time_s, x_m, y_m) -> tuple[npt.NDArray[np.float64], ...]:
    """``(t, x, y)`` as float arrays of one shape (a track's samples: s, m, m).

    Raises:
        ValueError: arrays of different shapes.
    """
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    if not (t.shape == x.shape == y.shape):
        raise ValueError(f"time_s, x_m and y_m must have one shape, got {t.shape}, "
                         f"{x.shape}, {y.shape}")
    return t, x, y


def peak_deceleration(time_s, x_m, y_m, *, window_s: float = DECELERATION_WINDOW_S) -> float:
    """The largest ``window_s`` moving average of the tracked point's deceleration (m/s^2).

    The speed is |displacement| / dt between consecutive samples (at the interval's
    midpoint); the deceleration -d|v|/dt averaged over a window is the speed lost across it
    divided by its length, so each window from one speed sample to the first at least
    ``window_s`` later gives one value.

    Args:
        time_s: sample times (s, increasing; repeated stamps are dropped).
        x_m, y_m: the tracked point's position at those times (m, world frame).
        window_s: averaging window (s, > 0).

    Returns:
        The peak (m/s^2, > 0 when braking); 0.0 when the run is shorter than one window or
        never slows down.

    Raises:
        ValueError: for a non-positive window or arrays of different lengths.
    """
    if not window_s > 0.0:
        raise ValueError(f"window_s must be > 0, got {window_s!r}")
    t, x, y = _track_samples(time_s, x_m, y_m)
    if t.size:
        keep = np.concatenate([[True], np.diff(t) > 0.0])
        t, x, y = t[keep], x[keep], y[keep]
    if t.size < 3:
        return 0.0
    dt = np.diff(t)
    speed = np.hypot(np.diff(x), np.diff(y)) / dt
    middle = t[:-1] + 0.5 * dt
    later = np.searchsorted(middle, middle + window_s - 1e-9)
    valid = later < len(middle)
    if not np.any(valid):
        return 0.0
    start = np.flatnonzero(valid)
    end = later[valid]
    lost = (speed[start] - speed[end]) / (middle[end] - middle[start])
    return max(0.0, float(np.max(lost)))


def deceleration_limit_mps2(controller_overrides: Mapping[str, Any]) -> float:
    """A run's a_max (m/s^2): ``max_deceleration_mps2`` among the controller's parameter
    overrides (a scenario's ``parameters.controller``), else the parameter's default."""
    from epc_ros.core.control.controller import ControllerParameters

    return float(controller_overrides.get("max_deceleration_mps2",
                                          ControllerParameters().max_deceleration_mps2))


@dataclasses.dataclass(frozen=True, slots=True)
class DecelerationCheck:
    """The stop check of a run or of a stretch of one, on the tracked point's ground truth.

    Attributes:
        peak_mps2: the peak 50 ms moving average of the deceleration (m/s^2).
        max_deceleration_mps2: the controller's a_max for the run (m/s^2).
    """

    peak_mps2: float
    max_deceleration_mps2: float

    @property
    def bar_mps2(self) -> float:
        """The most a stop may brake (m/s^2): DECELERATION_TOLERANCE x a_max."""
        return DECELERATION_TOLERANCE * self.max_deceleration_mps2

    @property
    def is_within_bar(self) -> bool:
        return self.peak_mps2 <= self.bar_mps2

    @property
    def peak_over_limit(self) -> float:
        """The peak as a multiple of a_max (the bar is DECELERATION_TOLERANCE)."""
        return self.peak_mps2 / self.max_deceleration_mps2


def check_deceleration(time_s, x_m, y_m, max_deceleration_mps2: float, *,
                       start_s: float = -math.inf, end_s: float = math.inf
                       ) -> DecelerationCheck:
    """:func:`peak_deceleration` of the samples with ``start_s <= time_s < end_s`` (s) against
    ``max_deceleration_mps2`` (m/s^2, > 0); positions in m, world frame.

    Raises:
        ValueError: a non-positive limit, or arrays of different lengths.
    """
    if not (math.isfinite(max_deceleration_mps2) and max_deceleration_mps2 > 0.0):
        raise ValueError(f"max_deceleration_mps2 must be > 0, got {max_deceleration_mps2!r}")
    t, x, y = _track_samples(time_s, x_m, y_m)
    inside = (t >= start_s) & (t < end_s)
    return DecelerationCheck(peak_deceleration(t[inside], x[inside], y[inside]),
                             float(max_deceleration_mps2))


def release_index(alpha) -> int | None:
    """Index of the first sample after the last elastic one (alpha > 0); None if never
    elastic, or still elastic at the end."""
    elastic = np.flatnonzero(np.asarray(alpha) > 0.0)
    if len(elastic) == 0 or elastic[-1] + 1 >= len(alpha):
        return None
    return int(elastic[-1] + 1)


def max_abs_after(values, distance_m, start_index: int, after_m: float) -> float:
    """max |value| over the samples more than ``after_m`` of travel past ``start_index``."""
    distance = np.asarray(distance_m, dtype=float)
    mask = distance >= distance[start_index] + after_m
    mask[:start_index] = False
    if not np.any(mask):
        return math.nan
    return float(np.max(np.abs(np.asarray(values)[mask])))


def settling_distance(lateral_m, heading_rad, distance_m, *, lateral_tolerance_m: float,
                      heading_tolerance_rad: float) -> float:
    """Travel (m) after which |y| and |theta| stay within tolerance to the end (nan: never)."""
    lateral = np.abs(np.asarray(lateral_m))
    heading = np.abs(np.asarray(heading_rad))
    outside = np.flatnonzero((lateral > lateral_tolerance_m) | (heading > heading_tolerance_rad))
    distance = np.asarray(distance_m, dtype=float)
    if len(outside) == 0:
        return 0.0
    if outside[-1] + 1 >= len(distance):
        return math.nan
    return float(distance[outside[-1] + 1])


# --- success criteria from the run's own gains -----------------------------------------------
@dataclasses.dataclass(frozen=True, slots=True)
class ReturnCriterion:
    """When a run counts as returned to its path, from its gains and its release state.

    Attributes:
        settle_m: travel (path length, m) after the release from which |y| is judged: where
            the designed response y'' + k_v y' + k_p y = 0 from the release state stays
            within the tolerance, plus a margin for the real loop's lag.
        tolerance_m: |y| at or below which the run is on its path (m).
        steady_error_m: the run's own steady tracking error before the push (m).
        release_lateral_m, release_slope: y and dy/ds at the release.
        k_p, k_v: the gains the response was designed with (1/m^2, 1/m).
    """

    settle_m: float
    tolerance_m: float
    steady_error_m: float
    release_lateral_m: float
    release_slope: float
    k_p: float
    k_v: float


def lateral_slope_at(lateral_m, distance_m, index: int, *, window_m: float = 0.1) -> float:
    """dy/ds at ``index``: least-squares slope of y over the travel within ``window_m`` of it.

    Returns 0 when the window holds fewer than two distinct distances (the vehicle stood).
    """
    lateral = np.asarray(lateral_m, dtype=float)
    distance = np.asarray(distance_m, dtype=float)
    near = np.abs(distance - distance[index]) <= window_m
    if np.ptp(distance[near]) <= 0.0:
        return 0.0
    return float(np.polyfit(distance[near], lateral[near], 1)[0])


def steady_tracking_error(lateral_m, distance_m, alpha, *, skip_m: float = 1.0) -> float:
    """max |y| (m) while guided (alpha = 0) before the first elastic sample, past the first
    ``skip_m`` of travel (the start-up transient); 0 when there is no such stretch."""
    lateral = np.abs(np.asarray(lateral_m, dtype=float))
    distance = np.asarray(distance_m, dtype=float)
    elastic = np.flatnonzero(np.asarray(alpha) > 0.0)
    end = int(elastic[0]) if len(elastic) else len(lateral)
    window = np.arange(len(lateral)) < end
    window &= distance >= distance[0] + skip_m
    return float(np.max(lateral[window])) if np.any(window) else 0.0


def return_tolerance(steady_error_m: float, *, floor_m: float = 0.02, factor: float = 2.0
                     ) -> float:
    """max(floor_m, factor x the steady tracking error) (m)."""
    if not (math.isfinite(steady_error_m) and steady_error_m >= 0.0):
        raise ValueError(f"steady_error_m must be finite and >= 0, got {steady_error_m!r}")
    return max(floor_m, factor * steady_error_m)


def designed_settle_distance(lateral_m: float, slope: float, *, k_p: float, k_v: float,
                             tolerance_m: float, step_m: float = 0.005) -> float:
    """Travel (m) after which y'' + k_v y' + k_p y = 0 from (y, y') stays within tolerance.

    Args:
        lateral_m, slope: y (m) and dy/ds at the start.
        k_p, k_v: the lateral gains (1/m^2, 1/m), both > 0 (a stable response).
        tolerance_m: the band (m), > 0.
        step_m: resolution of the answer (m).

    Raises:
        ValueError: a gain or the tolerance not > 0.
    """
    from epc_ros.core.sim.simulation import second_order_response

    for name, value in (("k_p", k_p), ("k_v", k_v), ("tolerance_m", tolerance_m)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be > 0, got {value!r}")
    # The slowest mode decays as exp(-rate s); past the horizon the response is far inside.
    discriminant = 0.25 * k_v * k_v - k_p
    rate = 0.5 * k_v - math.sqrt(discriminant) if discriminant > 0.0 else 0.5 * k_v
    scale = abs(lateral_m) + abs(slope) / max(rate, 1e-9) + tolerance_m
    horizon = (math.log(scale / tolerance_m) + 8.0) / rate
    eta = np.arange(0.0, horizon + step_m, step_m)
    outside = np.flatnonzero(np.abs(second_order_response(eta, lateral_m, slope, k_p, k_v))
                             > tolerance_m)
    return 0.0 if len(outside) == 0 else float(eta[min(outside[-1] + 1, len(eta) - 1)])


def return_criterion(lateral_m, distance_m, alpha, release: int, *, k_p: float, k_v: float,
                     margin_m: float = 1.0, floor_m: float = 0.02,
                     steady_factor: float = 2.0) -> ReturnCriterion:
    """The return criterion of one run (see ReturnCriterion).

    Args:
        lateral_m, distance_m, alpha: y (m), travel along the path (m) and the elastic
            factor per controller tick.
        release: index of the first tick after the last elastic one.
        k_p, k_v: the run's lateral gains.
        margin_m: added to the designed settle distance (m).
        floor_m, steady_factor: see :func:`return_tolerance`.
    """
    steady = steady_tracking_error(lateral_m, distance_m, alpha)
    tolerance = return_tolerance(steady, floor_m=floor_m, factor=steady_factor)
    y0 = float(np.asarray(lateral_m, dtype=float)[release])
    slope = lateral_slope_at(lateral_m, distance_m, release)
    settle = designed_settle_distance(y0, slope, k_p=k_p, k_v=k_v, tolerance_m=tolerance)
    return ReturnCriterion(settle + margin_m, tolerance, steady, y0, slope, k_p, k_v)
