"""Guiding-path geometry: smooth planar curves with arc length, curvature and projection.

Every path lives in its own world frame (x, y in m). Positions along it are arc lengths
``s`` (m) from its start. The tangent angle θ_c (rad), curvature c_c (1/m, positive when the
path turns left, i.e. counter-clockwise) and curvature rate g_c = dc_c/ds (1/m²) all come from
analytic derivatives of a smooth parametric curve r(u)::

    c = (x'y'' - y'x'') / |r'|³          g = (dc/du) / |r'|

never from finite differences over a polyline. The lateral offset y (m) of a point is signed,
positive to the LEFT of the path direction.

Arc length s(u) is tabulated once by Gauss–Legendre quadrature per parameter interval;
u(s) is a table lookup (bisection) followed by Newton's method, so evaluating or projecting
near a given s costs O(log n) in the number of intervals, independent of the path length.

Open paths continue beyond both ends as straight tangent lines (curvature 0, rate 0), so the
offset y and heading stay defined when the vehicle is before the start or past the end.
Closed paths wrap ``s`` modulo their length; projections onto them return *unwrapped* ``s``
(laps count up), continuous with the hint.

Kinds: :class:`StraightLine`, :class:`CircularArc`, :class:`Circle`, :class:`SineWave`,
:class:`FigureEight`, :class:`WaypointPath`. Each has ``spec()``, a plain dict that
:func:`path_from_spec` turns back into an identical path (stored in bags so a recording is
self-contained), and ``mirrored()``, the path reflected across the world x axis.
"""

from __future__ import annotations

import abc
import enum
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from epc_ros.core.geometry.heading_profile import HeadingProfile, HeadingProfileError

__all__ = [
    "FloatOrArray",
    "PathKind",
    "PathSpecError",
    "PathSample",
    "PathProjection",
    "GuidePath",
    "StraightLine",
    "CircularArc",
    "Circle",
    "SineWave",
    "FigureEight",
    "WaypointPath",
    "path_from_spec",
    "MIN_POINT_SPACING_M",
    "MIN_RELATIVE_SPEED",
    "MAX_TURN_PER_SEGMENT_RAD",
    "MAX_SEARCH_SAMPLES",
    "MAX_SINE_INTERVALS",
    "MAX_SPEC_MAGNITUDE",
]

FloatArray = npt.NDArray[np.float64]
FloatOrArray = float | FloatArray

#: Consecutive waypoints closer than this (m) are rejected as duplicates.
MIN_POINT_SPACING_M = 1e-6
#: Smallest admissible ds/du of a waypoint spline in its chord-length parameter u
#: (dimensionless, 1 for a straight segment). Below this the spline nearly stops: a cusp.
MIN_RELATIVE_SPEED = 0.1
#: Largest admissible total turning (integral of |c_c| ds, rad) between two consecutive
#: waypoints. Sharper turns make an interpolating spline overshoot into a loop.
MAX_TURN_PER_SEGMENT_RAD = 0.75 * math.pi
#: Largest global projection-search table (2 length / search spacing samples; a 1000 km
#: waypoint path at 0.5 m needs 4e6): a path needing more (absurd sizes or curvature, e.g.
#: from a path request) is refused when built, not at its first projection in a control tick.
MAX_SEARCH_SAMPLES = 10_000_000
#: Most quadrature intervals of a sine (16 per wavelength): its set-up time grows with them.
MAX_SINE_INTERVALS = 1_000_000
#: Largest magnitude of any number in a path spec (m for coordinates and lengths, rad for
#: angles): 1000 km. Beyond it squared distances lose all precision (1e300 overflows).
MAX_SPEC_MAGNITUDE = 1e6

_TWO_PI = 2.0 * math.pi
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(10)
_DEFAULT_WINDOW_M = 2.0  # half-width of the warm-started projection search (m)
_GLOBAL_SEARCH_BLOCK_ELEMENTS = 1 << 20  # points x dense samples per block of the unhinted search
_WINDOW_EXPANSIONS = 4  # doublings of the window before falling back to a global search
_FAST_BRACKET_M = 0.25
_FAST_NEWTON_ITERATIONS = 8
"""Half-width (m of arc length) of the bracket the warm-started Newton search tries first."""
_NEWTON_ITERATIONS = 40
_GL_NODES_PLUS_ONE = tuple(float(node + 1.0) for node in _GL_NODES)
_GL_WEIGHT_LIST = tuple(float(weight) for weight in _GL_WEIGHTS)
_PARAMETER_CACHE_SIZE = 8
_RECENT_PROJECTIONS = 4  # the same for arrays: (s, u) of the last few vectorized projections
"""Recent projections whose (s -> u) the scalar search remembers: a simulator's RK stages
are all hinted with the s of the step's start, a few projections back."""
_SETUP_CHUNK = 1 << 12  # quadrature intervals processed per vectorized block at set-up
_CLOSED_SWEEP_TOLERANCE_RAD = 1e-9
_ARC_TABLE_TOLERANCE_M = 1e-11
"""Largest error (m) of the tabulated s(u) against the quadrature, checked at set-up."""
_ARC_TABLE_MAX_CELLS = 1 << 18  # larger tables (very long splines) keep the quadrature
_ARC_TABLE_MIN_QUERIES = 64  # below this many points per call the quadrature is as cheap
_ARC_TABLE_CHECK_FRACTIONS = np.array([0.125, 0.25, 0.5, 0.75, 0.875])
# Where set-up evaluates each interval, as fractions of it: both ends, then the GL nodes.
_SETUP_FRACTIONS = np.concatenate([[0.0, 1.0], 0.5 * (_GL_NODES + 1.0)])


class PathKind(str, enum.Enum):
    """The ``kind`` of a path spec, as written in YAML and in bags."""

    LINE = "line"
    ARC = "arc"
    CIRCLE = "circle"
    SINE = "sine"
    FIGURE_EIGHT = "figure_eight"
    WAYPOINTS = "waypoints"


class PathSpecError(ValueError):
    """A path (or its spec) is invalid.

    Attributes:
        field: where in the spec the problem is, e.g. ``("points", 3)`` or ``("radius_m",)``;
            empty when it concerns the spec as a whole. Path files use it to name a line.
    """

    def __init__(self, message: str, *, field: tuple[str | int, ...] = ()) -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True, slots=True)
class PathSample:
    """The path at arc length s: floats, or numpy arrays of the shape of s.

    Attributes:
        x_m, y_m: position in the path's world frame (m).
        tangent_rad: tangent angle θ_c in the world frame (rad, from +x, CCW positive).
        curvature_per_m: c_c (1/m), positive when turning left.
        curvature_rate_per_m2: g_c = dc_c/ds (1/m²).
    """

    x_m: FloatOrArray
    y_m: FloatOrArray
    tangent_rad: FloatOrArray
    curvature_per_m: FloatOrArray
    curvature_rate_per_m2: FloatOrArray


@dataclass(frozen=True, slots=True)
class PathProjection:
    """The closest point of a path to a query point: floats, or arrays of the query's shape.

    Attributes:
        s_m: arc length of the closest point (m). Unwrapped on closed paths (continuous with
            the hint, so it counts up lap after lap); below 0 or above the length on open
            paths when the closest point lies on a straight extension.
        lateral_m: signed offset y of the query point from the path (m), positive to the left.
        sample: the path at ``s_m``.
    """

    s_m: FloatOrArray
    lateral_m: FloatOrArray
    sample: PathSample


def _finite_float(value: Any, name: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        raise PathSpecError(f"{name} must be a number, got {value!r}", field=(name,)) from err
    if not abs(number) <= MAX_SPEC_MAGNITUDE:
        raise PathSpecError(f"{name} must be finite and within ±{MAX_SPEC_MAGNITUDE:g}, "
                            f"got {value!r}", field=(name,))
    return number


def _positive_float(value: Any, name: str) -> float:
    number = _finite_float(value, name)
    if number <= 0.0:
        raise PathSpecError(f"{name} must be > 0, got {value!r}", field=(name,))
    return number


def _xy_pair(value: Any, name: str) -> tuple[float, float]:
    try:
        pair = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise PathSpecError(f"{name} must be an (x, y) pair in m, got {value!r}",
                            field=(name,)) from err
    if pair.shape != (2,):
        raise PathSpecError(f"{name} must be an (x, y) pair in m, got {value!r}",
                            field=(name,))
    if not np.all(np.abs(pair) <= MAX_SPEC_MAGNITUDE):
        raise PathSpecError(f"{name} must be finite and within ±{MAX_SPEC_MAGNITUDE:g} m, "
                            f"got {value!r}", field=(name,))
    return (float(pair[0]), float(pair[1]))


def _as_float_array(value: Any, name: str) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return array


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _rotate(local: FloatArray, cos_h: float, sin_h: float) -> FloatArray:
    out = np.empty_like(local)
    out[..., 0] = cos_h * local[..., 0] - sin_h * local[..., 1]
    out[..., 1] = sin_h * local[..., 0] + cos_h * local[..., 1]
    return out


def _frame_quantities(
    r1: FloatArray, r2: FloatArray, r3: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Tangent angle (rad), curvature (1/m) and curvature rate (1/m²) from r', r'', r'''."""
    speed_sq = _dot(r1, r1)
    speed = np.sqrt(speed_sq)
    cross12 = _cross(r1, r2)
    cross13 = _cross(r1, r3)  # d/du (x'y'' - y'x''): the x''y'' terms cancel
    tangent = np.arctan2(r1[..., 1], r1[..., 0])
    curvature = cross12 / (speed_sq * speed)
    curvature_rate = cross13 / (speed_sq * speed_sq) - 3.0 * cross12 * _dot(r1, r2) / (
        speed_sq * speed_sq * speed_sq
    )
    return tangent, curvature, curvature_rate


def _scalar_or_array(value: FloatArray, shape: tuple[int, ...], scalar: bool) -> FloatOrArray:
    return float(value.reshape(())) if scalar else value.reshape(shape)


class GuidePath(abc.ABC):
    """A smooth guiding path in its world frame, addressed by arc length s (m)."""

    @property
    @abc.abstractmethod
    def length_m(self) -> float:
        """Arc length of the path (m): of one lap for a closed path."""

    @property
    @abc.abstractmethod
    def is_closed(self) -> bool:
        """True for a loop: s is periodic with period ``length_m``."""

    @abc.abstractmethod
    def sample(self, s_m: FloatOrArray) -> PathSample:
        """The path at arc length ``s_m`` (m), a float or an array.

        Closed paths wrap s modulo the length. Open paths continue beyond [0, length] as
        straight tangent lines from their ends (curvature 0, curvature rate 0).

        Raises:
            ValueError: s is not finite.
        """

    @abc.abstractmethod
    def project(
        self, x_m: FloatOrArray, y_m: FloatOrArray, *, s_hint_m: FloatOrArray | None = None
    ) -> PathProjection:
        """The closest point of the path to (x_m, y_m) (m, world frame).

        Args:
            x_m, y_m: query position(s): floats, or arrays of one shape (e.g. N vehicles).
            s_hint_m: the previous projection's s (m), same shape. With a hint only a window
                around it is searched and the local distance minimum nearest to it is
                returned (so crossings of a figure-eight do not make s jump, and closed
                paths count laps). NaN entries, or None, mean "no hint": global search.

        Returns:
            s (unwrapped on closed paths), signed lateral offset (+ = left) and the sample.

        Raises:
            ValueError: a coordinate is not finite, or a hint is infinite.
        """

    def frenet_point(self, x_m: float, y_m: float,
                     s_hint_m: float) -> tuple[float, float, float, float]:
        """(s_m, lateral_m, tangent_rad, curvature_per_m) of one point's hinted projection
        (floats), as ``project`` gives them; curves skip building the PathProjection."""
        projection = self.project(x_m, y_m, s_hint_m=s_hint_m)
        return (float(projection.s_m), float(projection.lateral_m),
                float(projection.sample.tangent_rad), float(projection.sample.curvature_per_m))

    @abc.abstractmethod
    def prepare_search(self) -> None:
        """Do the one-off set-up of the unhinted (global) projection now, so that the first
        projection does not pay for it (for a curve: its dense samples). Calling it again
        does nothing."""

    @property
    def heading_profile(self) -> HeadingProfile | None:
        """The world heading wanted along the path, when the path gives one (waypoint
        paths with ``headings_rad``); None otherwise."""
        return None

    @abc.abstractmethod
    def is_past_end(self, s_m: FloatOrArray) -> bool | npt.NDArray[np.bool_]:
        """True where s >= length on an open path; always False on a closed path."""

    @abc.abstractmethod
    def spec(self) -> dict[str, Any]:
        """A plain, YAML/JSON-serializable dict that :func:`path_from_spec` turns back into
        an identical path."""

    @abc.abstractmethod
    def mirrored(self) -> GuidePath:
        """This path reflected across the world x axis (y -> -y): curvature flips sign."""

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GuidePath):
            return NotImplemented
        return type(self) is type(other) and self.spec() == other.spec()

    def __hash__(self) -> int:
        return hash(json.dumps(self.spec(), sort_keys=True))

    def __repr__(self) -> str:
        fields = ", ".join(f"{key}={value!r}" for key, value in self.spec().items()
                           if key != "kind")
        if len(fields) > 200:
            fields = fields[:200] + "..."
        return f"{type(self).__name__}({fields})"


class _CurvePath(GuidePath):
    """Shared machinery for a path given by a smooth parametric curve r(u), u in [u0, u1].

    Subclasses implement ``_curve_derivatives`` (for u within the domain; closed curves are
    wrapped into it before the call) and call ``_setup`` at the end of ``__init__``.
    """

    kind: ClassVar[PathKind]

    _u_breaks: FloatArray
    _s_breaks: FloatArray
    _u0: float
    _u1: float
    _u_period: float
    _length_m: float
    _closed: bool
    _unit_speed: bool
    _spacing_m: float
    _window_m: float
    _window_samples: int
    _start_point: FloatArray
    _start_tangent: FloatArray
    _end_point: FloatArray
    _end_tangent: FloatArray
    _interval_min_speed: FloatArray
    _interval_turning_rad: FloatArray
    _max_abs_curvature_per_m: float
    _dense_u: FloatArray | None
    _dense_points: FloatArray | None

    @abc.abstractmethod
    def _curve_derivatives(self, u: FloatArray, order: int, *,
                           interval: npt.NDArray[np.intp] | None = None) -> list[FloatArray]:
        """[r, r', ..., r^(order)] at u (within the domain), each of shape u.shape + (2,).

        ``interval`` (broadcastable to u) is the index of the ``_u_breaks`` interval holding
        each u, when the caller knows it: a spline then skips its own interval search.
        """

    def _curve_speed(self, u: FloatArray, *,
                     interval: npt.NDArray[np.intp] | None = None) -> FloatArray:
        """|r'(u)| at u within the domain (``interval`` as for ``_curve_derivatives``);
        kinds override it where the speed alone is cheaper than r and r'."""
        r1 = self._curve_derivatives(u, 1, interval=interval)[1]
        return np.sqrt(_dot(r1, r1))

    def _interval_derivatives(self, start: int, stop: int,
                              fractions: FloatArray) -> tuple[FloatArray, FloatArray]:
        """r' and r'' at ``a + fractions (b - a)`` of intervals [start, stop) of
        ``_u_breaks``: shapes (stop - start, len(fractions), 2)."""
        a = self._u_breaks[start:stop, None]
        b = self._u_breaks[start + 1:stop + 1, None]
        _, r1, r2 = self._curve_derivatives(a + (b - a) * fractions, 2,
                                            interval=np.arange(start, stop)[:, None])
        return r1, r2

    # ---------------------------------------------------------------- set-up
    def _setup(
        self, u_breaks: FloatArray, *, closed: bool, unit_speed: bool, spacing_m: float
    ) -> None:
        """Tabulate arc length at ``u_breaks`` and prepare the projection search.

        Args:
            u_breaks: increasing parameter values; the quadrature intervals (and, for a
                spline, its knots, so each interval is one polynomial piece).
            closed: the curve is periodic in u with period u_breaks[-1] - u_breaks[0].
            unit_speed: |r'(u)| = 1, so s = u - u0 and no quadrature is needed.
            spacing_m: coarse sampling step of the projection search (m): small enough that
                the distance to a nearby point has at most one minimum per step.
        """
        self._u_breaks = np.ascontiguousarray(u_breaks, dtype=np.float64)
        self._u0 = float(u_breaks[0])
        self._u1 = float(u_breaks[-1])
        self._u_period = self._u1 - self._u0
        self._closed = closed
        self._unit_speed = unit_speed
        n_intervals = len(u_breaks) - 1
        if unit_speed:
            self._s_breaks = self._u_breaks - self._u0
            self._interval_min_speed = np.ones(n_intervals)
            self._interval_turning_rad = np.zeros(n_intervals)
            self._max_abs_curvature_per_m = 0.0
        else:
            lengths = np.empty(n_intervals)
            min_speed = np.empty(n_intervals)
            turning = np.empty(n_intervals)
            max_curvature = 0.0
            for start in range(0, n_intervals, _SETUP_CHUNK):
                stop = min(start + _SETUP_CHUNK, n_intervals)
                a = self._u_breaks[start:stop, None]
                b = self._u_breaks[start + 1:stop + 1, None]
                half = 0.5 * (b - a)
                r1, r2 = self._interval_derivatives(start, stop, _SETUP_FRACTIONS)
                speed = np.sqrt(_dot(r1, r1))
                abs_cross = np.abs(_cross(r1, r2))
                inner = slice(2, None)
                lengths[start:stop] = half[:, 0] * (speed[:, inner] @ _GL_WEIGHTS)
                min_speed[start:stop] = speed.min(axis=1)
                with np.errstate(divide="ignore", invalid="ignore"):
                    turning[start:stop] = half[:, 0] * (
                        (abs_cross[:, inner] / speed[:, inner] ** 2) @ _GL_WEIGHTS)
                    curvature = abs_cross / speed**3
                if curvature.size:
                    max_curvature = max(max_curvature, float(np.nanmax(curvature)))
            self._s_breaks = np.concatenate([[0.0], np.cumsum(lengths)])
            self._interval_min_speed = min_speed
            self._interval_turning_rad = turning
            self._max_abs_curvature_per_m = max_curvature
        self._length_m = float(self._s_breaks[-1])
        if not (math.isfinite(self._length_m) and self._length_m >= MIN_POINT_SPACING_M):
            raise PathSpecError(f"path length {self._length_m!r} m is not finite and at "
                                f"least {MIN_POINT_SPACING_M:g} m")
        if self._max_abs_curvature_per_m > 0.0:  # resolve the tightest turn in the search
            spacing_m = min(spacing_m, 0.5 / self._max_abs_curvature_per_m)
        if not 2.0 * self._length_m <= MAX_SEARCH_SAMPLES * spacing_m:
            raise PathSpecError(
                f"path of {self._length_m:.6g} m with detail down to {spacing_m:.6g} m needs "
                f"more than {MAX_SEARCH_SAMPLES} projection samples")
        r_start, t_start = self._curve_derivatives(np.array([self._u0]), 1)
        r_end, t_end = self._curve_derivatives(np.array([self._u1]), 1)
        self._start_point = r_start[0]
        self._start_tangent = t_start[0] / math.hypot(*t_start[0])
        self._end_point = r_end[0]
        self._end_tangent = t_end[0] / math.hypot(*t_end[0])
        self._configure_search(spacing_m)

    def _configure_search(self, spacing_m: float) -> None:
        """Set the coarse step (m) of the projection search and size its window from it."""
        self._spacing_m = float(spacing_m)
        window = min(_DEFAULT_WINDOW_M, 16.0 * self._spacing_m)
        if self._closed:
            window = min(window, 0.5 * self._length_m)
        self._window_m = window
        self._window_samples = int(np.clip(2 * math.ceil(window / self._spacing_m) + 1, 9, 65))
        self._dense_u = None
        self._dense_points = None
        self._scalar_parameters: dict[float, float] = {}
        self._recent_projections: list[tuple[FloatArray, FloatArray]] = []
        self._interval_cache: tuple | None = None
        self._arc_table: tuple | bool | None = None  # None: not built yet; False: none
        self._fast_tolerance = 1e-12 * max(1.0, abs(self._u0), abs(self._u1))
        self._start_ray = (float(self._start_point[0]), float(self._start_point[1]),
                           float(self._start_tangent[0]), float(self._start_tangent[1]))
        self._end_ray = (float(self._end_point[0]), float(self._end_point[1]),
                         float(self._end_tangent[0]), float(self._end_tangent[1]))

    # ------------------------------------------------------ parameter <-> arc length
    def _wrap(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(u wrapped into [u0, u1), number of whole laps) for a closed curve."""
        laps = np.floor((u - self._u0) / self._u_period)
        wrapped = u - laps * self._u_period
        wrapped = np.clip(wrapped, self._u0, self._u1)
        return wrapped, laps

    def _derivatives(self, u: FloatArray, order: int) -> list[FloatArray]:
        """[r, ..., r^(order)] at any u: wrapped (closed) or extended by tangent lines (open)."""
        if self._closed:
            return self._curve_derivatives(self._wrap(u)[0], order)
        inside = np.clip(u, self._u0, self._u1)
        derivs = self._curve_derivatives(inside, order)
        before = u < self._u0
        after = u > self._u1
        if np.any(before) or np.any(after):
            for mask, point, tangent, u_end in (
                (before, self._start_point, self._start_tangent, self._u0),
                (after, self._end_point, self._end_tangent, self._u1),
            ):
                if not np.any(mask):
                    continue
                offset = (u[mask] - u_end)[:, None]
                derivs[0][mask] = point + offset * tangent
                if order >= 1:
                    derivs[1][mask] = tangent
                for higher in derivs[2:]:
                    higher[mask] = 0.0
        return derivs

    def _quadrature_arc_length(self, u: FloatArray) -> FloatArray:
        """s(u) for u within [u0, u1] (m) by 10-node Gauss-Legendre quadrature from the
        start of u's interval: the definition of s for curves that are not unit-speed."""
        n_intervals = len(self._u_breaks) - 1
        j = np.clip(np.searchsorted(self._u_breaks, u, side="right") - 1, 0, n_intervals - 1)
        a = self._u_breaks[j]
        half = 0.5 * (u - a)
        nodes = a[..., None] + half[..., None] * (_GL_NODES + 1.0)
        speed = self._curve_speed(nodes, interval=j[..., None])
        return self._s_breaks[j] + half * (speed @ _GL_WEIGHTS)

    def _build_arc_table(self) -> tuple | bool:
        """s and ds/du = |r'| at ``cells`` equal sub-steps of every quadrature interval, for
        cubic Hermite interpolation of s(u); False where no table of at most
        _ARC_TABLE_MAX_CELLS cells meets _ARC_TABLE_TOLERANCE_M.

        Hermite's error in a cell of width h is at most h^4/384 max|d4s/du4|, so it falls
        16x per halving; it is measured against the quadrature inside every cell (where it
        peaks) and the cells halved until it is below the tolerance. Cells never straddle
        an interval's end, where a spline's higher derivatives jump.
        """
        n_intervals = len(self._u_breaks) - 1
        cells = max(1, math.ceil(float(np.diff(self._s_breaks).max()) / 0.05))
        a = self._u_breaks[:-1, None]
        b = self._u_breaks[1:, None]
        while n_intervals * cells <= _ARC_TABLE_MAX_CELLS:
            table_u = a + (b - a) * (np.arange(cells + 1) / cells)
            table_u[:, -1] = self._u_breaks[1:]
            interval = np.repeat(np.arange(n_intervals), cells + 1)
            table_u = table_u.reshape(-1)
            table = (table_u, self._quadrature_arc_length(table_u),
                     self._curve_speed(table_u, interval=interval), cells)
            starts = table_u.reshape(n_intervals, cells + 1)[:, :-1, None]
            check_u = (starts + ((b - a) / cells)[:, :, None]
                       * _ARC_TABLE_CHECK_FRACTIONS).reshape(-1)
            error = np.abs(self._tabulated_arc_length(check_u, table)
                           - self._quadrature_arc_length(check_u))
            if float(error.max()) <= _ARC_TABLE_TOLERANCE_M:
                return table
            cells *= 2
        return False

    def _tabulated_arc_length(self, u: FloatArray, table: tuple) -> FloatArray:
        """s(u) for u within [u0, u1] (m) by cubic Hermite interpolation in ``table``."""
        table_u, table_s, table_speed, cells = table
        n_intervals = len(self._u_breaks) - 1
        j = np.searchsorted(self._u_breaks, u, side="right") - 1
        np.clip(j, 0, n_intervals - 1, out=j)
        a = self._u_breaks[j]
        cell = (u - a) / (self._u_breaks[j + 1] - a)
        cell *= cells
        k = cell.astype(np.intp)
        np.clip(k, 0, cells - 1, out=k)
        k += j * (cells + 1)
        u_low = table_u[k]
        width = table_u[k + 1] - u_low
        t = (u - u_low) / width
        s_low = table_s[k]
        delta = table_s[k + 1] - s_low
        slope_low = table_speed[k] * width
        slope_high = table_speed[k + 1] * width
        # The Hermite cubic in Horner form, D = s1 - s0 and m = h ds/du at the cell's ends:
        # s = s0 + t (m0 + t ((3 D - 2 m0 - m1) + t (m0 + m1 - 2 D))).
        quadratic = 3.0 * delta - 2.0 * slope_low - slope_high
        cubic = slope_low + slope_high - 2.0 * delta
        return s_low + t * (slope_low + t * (quadratic + t * cubic))

    def _arc_length_in_domain(self, u: FloatArray) -> FloatArray:
        """s(u) for u within [u0, u1] (m): for many points tabulated (within
        _ARC_TABLE_TOLERANCE_M of the quadrature), else by the quadrature."""
        if self._unit_speed:
            return u - self._u0
        if u.size >= _ARC_TABLE_MIN_QUERIES:
            if self._arc_table is None:
                self._arc_table = self._build_arc_table()
            if self._arc_table is not False:
                return self._tabulated_arc_length(u, self._arc_table)
        return self._quadrature_arc_length(u)

    def _arc_length(self, u: FloatArray) -> FloatArray:
        """s(u) for any u (m): unwrapped for closed curves, extended for open ones."""
        if self._closed:
            wrapped, laps = self._wrap(u)
            return laps * self._length_m + self._arc_length_in_domain(wrapped)
        s = self._arc_length_in_domain(np.clip(u, self._u0, self._u1))
        s = np.where(u < self._u0, u - self._u0, s)
        return np.where(u > self._u1, self._length_m + (u - self._u1), s)

    def _parameter_in_domain(self, s: FloatArray) -> FloatArray:
        """u(s) for s within [0, length]: bisection in the table, then Newton."""
        if self._unit_speed:
            return self._u0 + s
        n_intervals = len(self._u_breaks) - 1
        j = np.clip(np.searchsorted(self._s_breaks, s, side="right") - 1, 0, n_intervals - 1)
        a = self._u_breaks[j]
        b = self._u_breaks[j + 1]
        s_a = self._s_breaks[j]
        ds = self._s_breaks[j + 1] - s_a
        u = a + (s - s_a) / np.where(ds > 0.0, ds, 1.0) * (b - a)
        tolerance = 1e-13 * max(1.0, abs(self._u0), abs(self._u1))
        for _ in range(_NEWTON_ITERATIONS):
            half = 0.5 * (u - a)
            nodes = np.concatenate(
                [a[..., None] + half[..., None] * (_GL_NODES + 1.0), u[..., None]], axis=-1)
            speed = self._curve_speed(nodes, interval=j[..., None])
            s_u = s_a + half * (speed[..., :-1] @ _GL_WEIGHTS)
            step = (s_u - s) / speed[..., -1]
            u_next = np.clip(u - step, a, b)
            converged = bool(np.all(np.abs(u_next - u) <= tolerance))
            u = u_next
            if converged:
                break
        return u

    def _cached_parameter(self, s: FloatArray) -> FloatArray:
        """u(s), reusing a recent projection's result when s is exactly its output (a
        simulator's RK stages are all hinted with the s of the step's start)."""
        for last_s, last_u in reversed(self._recent_projections):
            if last_s.shape == s.shape and np.array_equal(last_s, s):
                return last_u.copy()
        return self._parameter(s)

    def _parameter(self, s: FloatArray) -> FloatArray:
        """u(s) for any s (m): unwrapped for closed curves, extended for open ones."""
        if self._closed:
            laps = np.floor(s / self._length_m)
            s_wrapped = np.clip(s - laps * self._length_m, 0.0, self._length_m)
            return laps * self._u_period + self._parameter_in_domain(s_wrapped)
        u = self._parameter_in_domain(np.clip(s, 0.0, self._length_m))
        u = np.where(s < 0.0, self._u0 + s, u)
        return np.where(s > self._length_m, self._u1 + (s - self._length_m), u)

    # ---------------------------------------------------------------- public API
    @property
    def length_m(self) -> float:
        return self._length_m

    @property
    def is_closed(self) -> bool:
        return self._closed

    @property
    def max_abs_curvature_per_m(self) -> float:
        """Largest |c_c| found at the quadrature nodes (1/m); 0 for unit-speed kinds."""
        return self._max_abs_curvature_per_m

    def _sample_at_parameter(self, u: FloatArray, shape: tuple[int, ...],
                             scalar: bool) -> PathSample:
        r, r1, r2, r3 = self._derivatives(u, 3)
        tangent, curvature, rate = _frame_quantities(r1, r2, r3)
        return PathSample(
            x_m=_scalar_or_array(r[..., 0], shape, scalar),
            y_m=_scalar_or_array(r[..., 1], shape, scalar),
            tangent_rad=_scalar_or_array(tangent, shape, scalar),
            curvature_per_m=_scalar_or_array(curvature, shape, scalar),
            curvature_rate_per_m2=_scalar_or_array(rate, shape, scalar),
        )

    def sample(self, s_m: FloatOrArray) -> PathSample:
        if isinstance(s_m, float) and math.isfinite(s_m):
            return self._sample_scalar(float(s_m))
        scalar = np.ndim(s_m) == 0
        s = _as_float_array(s_m, "s_m")
        shape = s.shape
        return self._sample_at_parameter(self._parameter(s.reshape(-1)), shape, scalar)

    def is_past_end(self, s_m: FloatOrArray) -> bool | npt.NDArray[np.bool_]:
        s = np.asarray(s_m, dtype=np.float64)
        past = np.zeros(s.shape, dtype=bool) if self._closed else s >= self._length_m
        return bool(past) if np.ndim(s_m) == 0 else past

    def project(
        self, x_m: FloatOrArray, y_m: FloatOrArray, *, s_hint_m: FloatOrArray | None = None
    ) -> PathProjection:
        if (isinstance(s_hint_m, float) and isinstance(x_m, float) and isinstance(y_m, float)
                and math.isfinite(s_hint_m) and math.isfinite(x_m) and math.isfinite(y_m)):
            fast = self._project_scalar(float(x_m), float(y_m), float(s_hint_m))
            if fast is not None:
                return fast
        scalar = np.ndim(x_m) == 0 and np.ndim(y_m) == 0 and (
            s_hint_m is None or np.ndim(s_hint_m) == 0)
        x = _as_float_array(x_m, "x_m")
        y = _as_float_array(y_m, "y_m")
        hint: FloatArray
        if s_hint_m is None:
            shape = np.broadcast_shapes(x.shape, y.shape)
            hint = np.full(shape, np.nan)
        else:
            hint = np.asarray(s_hint_m, dtype=np.float64)
            if np.any(np.isinf(hint)):
                raise ValueError(f"s_hint_m must be finite or NaN (no hint), got {s_hint_m!r}")
            shape = np.broadcast_shapes(x.shape, y.shape, hint.shape)
        points = np.stack(
            [np.broadcast_to(x, shape).reshape(-1), np.broadcast_to(y, shape).reshape(-1)],
            axis=-1)
        hint = np.broadcast_to(hint, shape).reshape(-1)
        u = np.empty(len(points))
        hinted = ~np.isnan(hint)
        unresolved = ~hinted
        if np.any(hinted):
            index = np.flatnonzero(hinted)
            u_local, found = self._local_search(points[index], hint[index])
            u[index] = u_local
            unresolved[index[~found]] = True
        if np.any(unresolved):
            index = np.flatnonzero(unresolved)
            u_global = self._global_search(points[index])
            if self._closed:
                # Unwrap to the lap nearest the hint (where there is one).
                hint_u = hint[index]
                s_global = self._arc_length(u_global)
                laps = np.where(np.isnan(hint_u), 0.0,
                                np.round((np.nan_to_num(hint_u) - s_global) / self._length_m))
                u_global = u_global + laps * self._u_period
            u[index] = u_global
        s = self._arc_length(u)
        # Remembered so that a later call, hinted with this very s, skips u(s).
        self._recent_projections.append((s, u))
        if len(self._recent_projections) > _RECENT_PROJECTIONS:
            del self._recent_projections[0]
        if scalar:
            self._remember_parameter(float(s[0]), float(u[0]))
        r, r1, r2, r3 = self._derivatives(u, 3)
        tangent, curvature, rate = _frame_quantities(r1, r2, r3)
        speed = np.sqrt(_dot(r1, r1))
        offset = points - r
        lateral = _cross(r1, offset) / speed  # (p - r) . n with n = left normal
        sample = PathSample(
            x_m=_scalar_or_array(r[..., 0], shape, scalar),
            y_m=_scalar_or_array(r[..., 1], shape, scalar),
            tangent_rad=_scalar_or_array(tangent, shape, scalar),
            curvature_per_m=_scalar_or_array(curvature, shape, scalar),
            curvature_rate_per_m2=_scalar_or_array(rate, shape, scalar),
        )
        return PathProjection(
            s_m=_scalar_or_array(s, shape, scalar),
            lateral_m=_scalar_or_array(lateral, shape, scalar),
            sample=sample,
        )

    # -------------------------------------------------------------- scalar fast path
    # One query point with a hint is the controller's case, and the scalar simulator's: the
    # warm-started Newton search of ``_local_search`` (same steps, same acceptance test) in
    # plain float arithmetic, since numpy's overhead per call (about 1 us an operation) costs
    # far more than one point's arithmetic. Where that search does not accept its result
    # the vectorized search decides, as before. test_path_geometry checks both agree.

    def _point_derivatives(self, u: float) -> tuple[float, ...]:
        """(x, y, x', y', x'', y'', x''', y''') at u within the domain, as floats.

        Kinds override this with float arithmetic; this default goes through numpy.
        """
        derivs = self._curve_derivatives(np.array([u]), 3)
        return tuple(float(value) for d in derivs for value in d[0])

    def _weighted_speed_sum(self, interval: tuple, start: float, half: float) -> float:
        """sum_i w_i |r'(start + half (x_i + 1))| over the Gauss-Legendre nodes x_i, all
        within ``interval`` (an entry of ``_scalar_interval``)."""
        total = 0.0
        for node, weight in zip(_GL_NODES_PLUS_ONE, _GL_WEIGHT_LIST):
            values = self._point_derivatives(start + half * node)
            total += math.sqrt(values[2] * values[2] + values[3] * values[3]) * weight
        return total

    def _interval_data(self, index: int) -> Any:
        """What ``_point_speed`` needs of quadrature interval ``index`` (a spline's piece)."""
        return None

    def _scalar_interval(self, u: float) -> tuple:
        """(index, u at its start, u at its end, s at its start, data) of the interval
        holding u in the domain; the last one found is kept (a vehicle stays in one)."""
        cached = self._interval_cache
        if cached is not None and cached[1] <= u < cached[2]:
            return cached
        last = len(self._u_breaks) - 2
        index = int(np.searchsorted(self._u_breaks, u, side="right")) - 1
        index = 0 if index < 0 else last if index > last else index
        cached = (index, float(self._u_breaks[index]), float(self._u_breaks[index + 1]),
                  float(self._s_breaks[index]), self._interval_data(index))
        self._interval_cache = cached
        return cached

    def _scalar_derivatives(self, u: float) -> tuple[float, ...]:
        """``_point_derivatives`` at any u: wrapped (closed) or on the end tangents (open)."""
        if self._closed:
            laps = math.floor((u - self._u0) / self._u_period)
            wrapped = u - laps * self._u_period
            return self._point_derivatives(min(max(wrapped, self._u0), self._u1))
        if u < self._u0:
            x, y, tx, ty = self._start_ray
            offset = u - self._u0
            return (x + offset * tx, y + offset * ty, tx, ty, 0.0, 0.0, 0.0, 0.0)
        if u > self._u1:
            x, y, tx, ty = self._end_ray
            offset = u - self._u1
            return (x + offset * tx, y + offset * ty, tx, ty, 0.0, 0.0, 0.0, 0.0)
        return self._point_derivatives(u)

    def _scalar_arc_length_in_domain(self, u: float) -> float:
        if self._unit_speed:
            return u - self._u0
        interval = self._scalar_interval(u)
        start = interval[1]
        half = 0.5 * (u - start)
        return interval[3] + half * self._weighted_speed_sum(interval, start, half)

    def _scalar_arc_length(self, u: float) -> float:
        """``_arc_length`` of one u (m)."""
        if self._closed:
            laps = math.floor((u - self._u0) / self._u_period)
            wrapped = min(max(u - laps * self._u_period, self._u0), self._u1)
            return laps * self._length_m + self._scalar_arc_length_in_domain(wrapped)
        if u < self._u0:
            return u - self._u0
        if u > self._u1:
            return self._length_m + (u - self._u1)
        return self._scalar_arc_length_in_domain(u)

    def _remember_parameter(self, s: float, u: float) -> None:
        remembered = self._scalar_parameters
        remembered[s] = u
        if len(remembered) > _PARAMETER_CACHE_SIZE:
            del remembered[next(iter(remembered))]

    def _scalar_parameter(self, s: float) -> float:
        """u(s) of one s: a recent projection's own u when s is its output, else u(s)."""
        u = self._scalar_parameters.get(s)
        if u is not None:
            return u
        if self._unit_speed and not self._closed:
            if s < 0.0:
                return self._u0 + s
            if s > self._length_m:
                return self._u1 + (s - self._length_m)
            return self._u0 + s
        return float(self._parameter(np.array([s]))[0])

    def _scalar_sample(self, u: float) -> PathSample:
        x, y, r1x, r1y, r2x, r2y, r3x, r3y = self._scalar_derivatives(u)
        speed_sq = r1x * r1x + r1y * r1y
        speed = math.sqrt(speed_sq)
        cross12 = r1x * r2y - r1y * r2x
        cross13 = r1x * r3y - r1y * r3x
        return PathSample(
            x_m=x, y_m=y, tangent_rad=math.atan2(r1y, r1x),
            curvature_per_m=cross12 / (speed_sq * speed),
            curvature_rate_per_m2=(cross13 / (speed_sq * speed_sq) - 3.0 * cross12
                                   * (r1x * r2x + r1y * r2y)
                                   / (speed_sq * speed_sq * speed_sq)))

    def _sample_scalar(self, s: float) -> PathSample:
        return self._scalar_sample(self._scalar_parameter(s))

    def _project_scalar(self, x: float, y: float, s_hint: float) -> PathProjection | None:
        """The fast path of ``_local_search`` for one point; None where it does not accept."""
        u = self._fast_parameter(x, y, s_hint)
        if u is None:
            return None
        s = self._scalar_arc_length(u)
        self._remember_parameter(s, u)
        rx, ry, r1x, r1y, r2x, r2y, r3x, r3y = self._scalar_derivatives(u)
        speed_sq = r1x * r1x + r1y * r1y
        speed = math.sqrt(speed_sq)
        cross12 = r1x * r2y - r1y * r2x
        cross13 = r1x * r3y - r1y * r3x
        sample = PathSample(
            x_m=rx, y_m=ry, tangent_rad=math.atan2(r1y, r1x),
            curvature_per_m=cross12 / (speed_sq * speed),
            curvature_rate_per_m2=(cross13 / (speed_sq * speed_sq) - 3.0 * cross12
                                   * (r1x * r2x + r1y * r2y)
                                   / (speed_sq * speed_sq * speed_sq)))
        lateral = (r1x * (y - ry) - r1y * (x - rx)) / speed
        return PathProjection(s_m=s, lateral_m=lateral, sample=sample)

    def frenet_point(self, x_m: float, y_m: float,
                     s_hint_m: float) -> tuple[float, float, float, float]:
        # The fast path of project() without its value objects (a simulator's RK stages
        # need only these four floats).
        u = None
        if math.isfinite(x_m) and math.isfinite(y_m) and math.isfinite(s_hint_m):
            u = self._fast_parameter(float(x_m), float(y_m), float(s_hint_m))
        if u is None:
            return super().frenet_point(x_m, y_m, s_hint_m)
        s = self._scalar_arc_length(u)
        self._remember_parameter(s, u)
        rx, ry, r1x, r1y, r2x, r2y, _, _ = self._scalar_derivatives(u)
        speed_sq = r1x * r1x + r1y * r1y
        speed = math.sqrt(speed_sq)
        return (s, (r1x * (y_m - ry) - r1y * (x_m - rx)) / speed, math.atan2(r1y, r1x),
                (r1x * r2y - r1y * r2x) / (speed_sq * speed))

    def _fast_parameter(self, x: float, y: float, s_hint: float) -> float | None:
        """u of the warm-started Newton search from the hint; None where not accepted."""
        u_hint = self._scalar_parameter(s_hint)
        u = u_hint
        tolerance = self._fast_tolerance
        # Newton converges quadratically here: once a step is below ~sqrt(tolerance) and a
        # hundredth of the one before, the next would be far below the tolerance, so it is
        # not taken (u then differs from the vectorized search's by < 1e-15).
        settled = 1e-2 * math.sqrt(tolerance)
        half_width = math.inf
        is_minimum = False
        step = previous_step = math.inf
        # Inside an open path's domain (the common case) skip the wrapping/extension step.
        u0, u1 = (math.inf, -math.inf) if self._closed else (self._u0, self._u1)
        point_derivatives = self._point_derivatives
        scalar_derivatives = self._scalar_derivatives
        for iteration in range(_FAST_NEWTON_ITERATIONS):
            rx, ry, r1x, r1y, r2x, r2y, _, _ = (
                point_derivatives(u) if u0 <= u <= u1 else scalar_derivatives(u))
            offset_x = rx - x
            offset_y = ry - y
            speed_sq = r1x * r1x + r1y * r1y
            if iteration == 0:
                half_width = _FAST_BRACKET_M / math.sqrt(speed_sq)
            gradient = offset_x * r1x + offset_y * r1y
            hessian = speed_sq + (offset_x * r2x + offset_y * r2y)
            is_minimum = hessian > 0.0
            step = gradient / hessian if is_minimum else 0.0
            if step < -half_width:
                step = -half_width
            elif step > half_width:
                step = half_width
            u = u - step
            size = abs(step)
            if size <= tolerance or (size <= settled and size <= 1e-2 * previous_step):
                break
            previous_step = size
        else:
            is_minimum = is_minimum and abs(step) <= 1e3 * tolerance
        if not (is_minimum and abs(u - u_hint) < half_width * (1.0 - 1e-6)):
            return None
        return u

    # ------------------------------------------------------------- projection search
    def _refine(self, points: FloatArray, u_center: FloatArray,
                half_width: FloatArray) -> FloatArray:
        """Minimize |r(u) - p|² for u in [u_center ± half_width]: safeguarded Newton.

        Newton steps on d/du ½|r - p|² = (r - p)·r', bisection on the sign of that
        derivative when a step would leave the shrinking bracket or the curvature of the
        distance is not positive.
        """
        u = u_center.copy()
        tolerance = 1e-13 * max(1.0, abs(self._u0), abs(self._u1), float(np.max(np.abs(u))))
        # Only the entries still moving iterate: a few bisecting ones need ~35 iterations,
        # most converge in a handful, and every iteration costs a curve evaluation.
        active = np.arange(len(u))
        points_active = points
        low = u_center - half_width
        high = u_center + half_width
        for _ in range(_NEWTON_ITERATIONS):
            u_active = u[active]
            r, r1, r2 = self._derivatives(u_active, 2)
            offset = r - points_active
            gradient = _dot(offset, r1)
            hessian = _dot(r1, r1) + _dot(offset, r2)
            low = np.where(gradient < 0.0, u_active, low)
            high = np.where(gradient > 0.0, u_active, high)
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = u_active - gradient / hessian
            usable = (hessian > 0.0) & (newton > low) & (newton < high)
            u_next = np.where(usable, newton, 0.5 * (low + high))
            u_next = np.where(gradient == 0.0, u_active, u_next)
            u[active] = u_next
            moving = np.abs(u_next - u_active) > tolerance
            if not bool(np.any(moving)):
                break
            active = active[moving]
            points_active = points_active[moving]
            low = low[moving]
            high = high[moving]
        return u

    def _local_search(self, points: FloatArray,
                      s_hint: FloatArray) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
        """Local minimum of the distance nearest the hint, in a window around it.

        Returns (u, found); entries not found (the distance keeps falling past the window
        even after it was widened) are left for the global search.
        """
        u_result = np.empty(len(points))
        found = np.zeros(len(points), dtype=bool)
        # Fast path, the common case of a vehicle that moved a little since the last tick:
        # Newton from the hint inside a short bracket. Accepted only where it converges
        # strictly inside the bracket to a minimum (positive curvature of the distance),
        # which is then the local minimum nearest the hint.
        u_hint = self._cached_parameter(s_hint)
        u_fast = u_hint.copy()
        half_width = np.full(len(points), np.inf)
        tolerance = 1e-12 * max(1.0, abs(self._u0), abs(self._u1))
        is_minimum = np.zeros(len(points), dtype=bool)
        # Stopped as the scalar search stops (see _project_scalar): at the tolerance, or once
        # every step is quadratically settled below ~sqrt(tolerance).
        settled = 1e-2 * math.sqrt(tolerance)
        previous_step = np.full(len(points), np.inf)
        for iteration in range(_FAST_NEWTON_ITERATIONS):
            r, r1, r2 = self._derivatives(u_fast, 2)
            offset = r - points
            if iteration == 0:
                half_width = _FAST_BRACKET_M / np.sqrt(_dot(r1, r1))
            gradient = _dot(offset, r1)
            hessian = _dot(r1, r1) + _dot(offset, r2)
            is_minimum = hessian > 0.0
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(is_minimum, gradient / hessian, 0.0)
            step = np.clip(step, -half_width, half_width)
            u_fast = u_fast - step
            size = np.abs(step)
            if bool(np.all((size <= tolerance)
                           | ((size <= settled) & (size <= 1e-2 * previous_step)))):
                break
            previous_step = size
        else:
            is_minimum &= np.abs(step) <= 1e3 * tolerance
        accepted = is_minimum & (np.abs(u_fast - u_hint) < half_width * (1.0 - 1e-6))
        u_result[accepted] = u_fast[accepted]
        found[accepted] = True
        pending = np.flatnonzero(~accepted)
        if len(pending) == 0:
            return u_result, found
        window = self._window_m
        samples = self._window_samples
        for _ in range(_WINDOW_EXPANSIONS + 1):
            whole_loop = self._closed and window >= 0.5 * self._length_m
            if whole_loop:
                window = 0.5 * self._length_m
            p = points[pending]
            s_h = s_hint[pending]
            u_h, u_low, u_high = np.split(
                self._parameter(np.concatenate([s_h, s_h - window, s_h + window])), 3)
            fraction = np.linspace(0.0, 1.0, samples)
            grid = u_low[:, None] + (u_high - u_low)[:, None] * fraction
            r = self._derivatives(grid, 0)[0]
            distance_sq = _dot(r - p[:, None, :], r - p[:, None, :])
            left = distance_sq[:, 1:-1] <= distance_sq[:, :-2]
            right = distance_sq[:, 1:-1] <= distance_sq[:, 2:]
            interior = np.zeros_like(distance_sq, dtype=bool)
            interior[:, 1:-1] = left & right
            has_interior = interior.any(axis=1)
            # Nearest interior minimum to the hint; else the nearer-to-p window edge.
            closeness = np.where(interior, np.abs(grid - u_h[:, None]), np.inf)
            best = np.argmin(closeness, axis=1)
            edge = np.where(distance_sq[:, 0] <= distance_sq[:, -1], 0, samples - 1)
            chosen = np.where(has_interior, best, edge)
            rows = np.arange(len(pending))
            step = (u_high - u_low) / (samples - 1)
            u_star = self._refine(p, grid[rows, chosen], step)
            # An edge candidate is a true minimum only if Newton stopped inside its bracket.
            inside = np.abs(u_star - grid[rows, chosen]) < step * (1.0 - 1e-9)
            ok = has_interior | inside | whole_loop
            u_result[pending[ok]] = u_star[ok]
            found[pending[ok]] = True
            pending = pending[~ok]
            if len(pending) == 0:
                break
            window *= 2.0
            samples = 2 * samples - 1
        return u_result, found

    def prepare_search(self) -> None:
        self._ensure_dense_samples()

    def _ensure_dense_samples(self) -> None:
        if self._dense_points is not None:
            return
        count = max(64, int(math.ceil(2.0 * self._length_m / self._spacing_m)) + 1)
        if self._closed:
            dense_u = self._u0 + self._u_period * np.arange(count) / count
        else:
            dense_u = np.linspace(self._u0, self._u1, count)
        self._dense_u = dense_u
        self._dense_points = self._derivatives(dense_u, 0)[0]

    def _nearest_dense_samples(self, points: FloatArray, neighbours: int
                               ) -> npt.NDArray[np.intp]:
        """The indices of the ``neighbours`` dense samples nearest each point, (n, k), in no
        particular order. By brute force over the samples, a block of points at a time: a
        path's few thousand samples take ~20 us a point, where a k-d tree cost scipy.spatial's
        import (~0.4 s of CPU) in every process that projects once without a hint (the
        operator, the controller on each new path)."""
        assert self._dense_points is not None
        dense = self._dense_points
        block = max(1, _GLOBAL_SEARCH_BLOCK_ELEMENTS // len(dense))
        index = np.empty((len(points), neighbours), dtype=np.intp)
        for start in range(0, len(points), block):
            chunk = points[start:start + block]
            distance_sq = (np.square(chunk[:, None, 0] - dense[None, :, 0])
                           + np.square(chunk[:, None, 1] - dense[None, :, 1]))
            if neighbours < len(dense):
                index[start:start + block] = np.argpartition(
                    distance_sq, neighbours - 1, axis=1)[:, :neighbours]
            else:
                index[start:start + block] = np.arange(len(dense))
        return index

    def _global_search(self, points: FloatArray) -> FloatArray:
        """Global closest point: nearest dense samples, refined, plus the end extensions."""
        self._ensure_dense_samples()
        assert self._dense_u is not None
        dense_u = self._dense_u
        neighbours = min(4, len(dense_u))
        index = self._nearest_dense_samples(points, neighbours)
        step = (self._u_period / len(dense_u) if self._closed
                else self._u_period / (len(dense_u) - 1))
        candidates = self._refine(
            np.repeat(points, neighbours, axis=0), dense_u[index].reshape(-1),
            np.full(index.size, step)).reshape(len(points), neighbours)
        if not self._closed:
            before = self._u0 + np.minimum(
                _dot(points - self._start_point, self._start_tangent), 0.0)
            after = self._u1 + np.maximum(
                _dot(points - self._end_point, self._end_tangent), 0.0)
            candidates = np.concatenate([candidates, before[:, None], after[:, None]], axis=1)
        r = self._derivatives(candidates, 0)[0]
        distance_sq = _dot(r - points[:, None, :], r - points[:, None, :])
        best = np.argmin(distance_sq, axis=1)
        u: FloatArray = candidates[np.arange(len(points)), best]
        if self._closed:
            u = self._wrap(u)[0]
        return u


# --------------------------------------------------------------------------- kinds
class StraightLine(_CurvePath):
    """A straight segment from ``start_xy`` along ``heading_rad`` for ``length_m``."""

    kind = PathKind.LINE

    def __init__(self, *, start_xy: Sequence[float] = (0.0, 0.0), heading_rad: float = 0.0,
                 length_m: float) -> None:
        """Args:
            start_xy: start point (m, world frame).
            heading_rad: direction of travel (rad, world frame).
            length_m: length (m), > 0.

        Raises:
            PathSpecError (a ValueError): a value is not finite, or the length is not > 0.
        """
        self._start_xy = _xy_pair(start_xy, "start_xy")
        self._heading_rad = _finite_float(heading_rad, "heading_rad")
        self._line_length_m = _positive_float(length_m, "length_m")
        self._direction = np.array([math.cos(self._heading_rad), math.sin(self._heading_rad)])
        self._direction_xy = (float(self._direction[0]), float(self._direction[1]))
        self._setup(np.array([0.0, self._line_length_m]), closed=False, unit_speed=True,
                    spacing_m=max(self._line_length_m / 8.0, 0.25))

    def _curve_derivatives(self, u: FloatArray, order: int, *,
                           interval: npt.NDArray[np.intp] | None = None) -> list[FloatArray]:
        r = np.asarray(self._start_xy) + u[..., None] * self._direction
        out = [r]
        if order >= 1:
            out.append(np.broadcast_to(self._direction, r.shape).copy())
        out.extend(np.zeros_like(r) for _ in range(order - 1))
        return out

    def _point_derivatives(self, u: float) -> tuple[float, ...]:
        dx, dy = self._direction_xy
        return (self._start_xy[0] + u * dx, self._start_xy[1] + u * dy, dx, dy,
                0.0, 0.0, 0.0, 0.0)

    def spec(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "start_xy": list(self._start_xy),
                "heading_rad": self._heading_rad, "length_m": self._line_length_m}

    def mirrored(self) -> StraightLine:
        return StraightLine(start_xy=(self._start_xy[0], -self._start_xy[1]),
                            heading_rad=-self._heading_rad, length_m=self._line_length_m)


class CircularArc(_CurvePath):
    """An arc of a circle; a full turn (|sweep| = 2π) makes a closed circle."""

    kind = PathKind.ARC

    def __init__(self, *, center_xy: Sequence[float], radius_m: float,
                 start_angle_rad: float, sweep_rad: float) -> None:
        """Args:
            center_xy: circle centre (m, world frame).
            radius_m: radius (m), > 0.
            start_angle_rad: polar angle of the start point about the centre (rad).
            sweep_rad: signed angle swept (rad): + = counter-clockwise (curvature +1/R),
                - = clockwise; 0 < |sweep| <= 2π, and |sweep| = 2π closes the circle.

        Raises:
            PathSpecError (a ValueError): a value is not finite, the radius is not > 0, or
                the sweep is 0 or more than a full turn.
        """
        self._center_xy = _xy_pair(center_xy, "center_xy")
        self._radius_m = _positive_float(radius_m, "radius_m")
        self._start_angle_rad = _finite_float(start_angle_rad, "start_angle_rad")
        self._sweep_rad = _finite_float(sweep_rad, "sweep_rad")
        magnitude = abs(self._sweep_rad)
        if magnitude == 0.0:
            raise PathSpecError("sweep_rad must be nonzero, got 0.0", field=("sweep_rad",))
        if magnitude > _TWO_PI + _CLOSED_SWEEP_TOLERANCE_RAD:
            raise PathSpecError(
                f"sweep_rad must be within [-2π, 2π] (a full circle at most), "
                f"got {self._sweep_rad!r}", field=("sweep_rad",))
        closed = magnitude >= _TWO_PI - _CLOSED_SWEEP_TOLERANCE_RAD
        self._sign = 1.0 if self._sweep_rad > 0.0 else -1.0
        arc_length = self._radius_m * (_TWO_PI if closed else magnitude)
        self._setup(np.array([0.0, arc_length]), closed=closed, unit_speed=True,
                    spacing_m=0.25 * self._radius_m)

    @property
    def radius_m(self) -> float:
        """Radius (m)."""
        return self._radius_m

    def _curve_derivatives(self, u: FloatArray, order: int, *,
                           interval: npt.NDArray[np.intp] | None = None) -> list[FloatArray]:
        radius = self._radius_m
        sign = self._sign
        angle = self._start_angle_rad + sign * u / radius
        radial = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        along = np.stack([-radial[..., 1], radial[..., 0]], axis=-1)  # radial turned +90°
        out = [np.asarray(self._center_xy) + radius * radial]
        if order >= 1:
            out.append(sign * along)
        if order >= 2:
            out.append(-radial / radius)
        if order >= 3:
            out.append(-sign * along / radius**2)
        return out

    def _point_derivatives(self, u: float) -> tuple[float, ...]:
        radius = self._radius_m
        sign = self._sign
        angle = self._start_angle_rad + sign * u / radius
        cos_a = math.cos(angle)
        sin_a = math.sin(angle)
        radius_sq = radius**2
        return (self._center_xy[0] + radius * cos_a, self._center_xy[1] + radius * sin_a,
                sign * -sin_a, sign * cos_a, -cos_a / radius, -sin_a / radius,
                -sign * -sin_a / radius_sq, -sign * cos_a / radius_sq)

    def spec(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "center_xy": list(self._center_xy),
                "radius_m": self._radius_m, "start_angle_rad": self._start_angle_rad,
                "sweep_rad": self._sweep_rad}

    def mirrored(self) -> CircularArc:
        return CircularArc(center_xy=(self._center_xy[0], -self._center_xy[1]),
                           radius_m=self._radius_m, start_angle_rad=-self._start_angle_rad,
                           sweep_rad=-self._sweep_rad)


class Circle(CircularArc):
    """A closed circle, counter-clockwise unless ``clockwise``."""

    kind = PathKind.CIRCLE

    def __init__(self, *, center_xy: Sequence[float] = (0.0, 0.0), radius_m: float,
                 start_angle_rad: float = 0.0, clockwise: bool = False) -> None:
        """Args:
            center_xy: centre (m, world frame).
            radius_m: radius (m), > 0.
            start_angle_rad: polar angle of the point where s = 0 (rad).
            clockwise: direction of travel (curvature -1/R when True, +1/R otherwise).

        Raises:
            PathSpecError (a ValueError): a value is not finite or the radius is not > 0.
        """
        if not isinstance(clockwise, (bool, np.bool_)):
            raise PathSpecError(f"clockwise must be true or false, got {clockwise!r}",
                                field=("clockwise",))
        self._clockwise = bool(clockwise)
        super().__init__(center_xy=center_xy, radius_m=radius_m,
                         start_angle_rad=start_angle_rad,
                         sweep_rad=-_TWO_PI if clockwise else _TWO_PI)

    def spec(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "center_xy": list(self._center_xy),
                "radius_m": self._radius_m, "start_angle_rad": self._start_angle_rad,
                "clockwise": self._clockwise}

    def mirrored(self) -> Circle:
        return Circle(center_xy=(self._center_xy[0], -self._center_xy[1]),
                      radius_m=self._radius_m, start_angle_rad=-self._start_angle_rad,
                      clockwise=not self._clockwise)


class SineWave(_CurvePath):
    """y = A sin(2πx/λ + phase) in a local frame at ``start_xy`` rotated by ``heading_rad``.

    The local x runs from 0 to ``length_x_m``; the path starts at local (0, A sin(phase)).
    """

    kind = PathKind.SINE

    def __init__(self, *, amplitude_m: float, wavelength_m: float, length_x_m: float,
                 start_xy: Sequence[float] = (0.0, 0.0), heading_rad: float = 0.0,
                 phase_rad: float = 0.0) -> None:
        """Args:
            amplitude_m: A (m), any finite value (negative mirrors the wave, 0 is a line).
            wavelength_m: λ (m), > 0.
            length_x_m: extent along the local x axis (m), > 0.
            start_xy: origin of the local frame (m, world frame).
            heading_rad: direction of the local x axis (rad, world frame).
            phase_rad: phase at local x = 0 (rad).

        Raises:
            PathSpecError (a ValueError): a value is not finite, or λ or the length is not > 0.
        """
        self._amplitude_m = _finite_float(amplitude_m, "amplitude_m")
        self._wavelength_m = _positive_float(wavelength_m, "wavelength_m")
        self._length_x_m = _positive_float(length_x_m, "length_x_m")
        self._start_xy = _xy_pair(start_xy, "start_xy")
        self._heading_rad = _finite_float(heading_rad, "heading_rad")
        self._phase_rad = _finite_float(phase_rad, "phase_rad")
        self._wavenumber = _TWO_PI / self._wavelength_m
        self._cos_h = math.cos(self._heading_rad)
        self._sin_h = math.sin(self._heading_rad)
        wavelengths = self._length_x_m / self._wavelength_m
        if not 16.0 * wavelengths <= MAX_SINE_INTERVALS:
            raise PathSpecError(
                f"a sine of {wavelengths:.6g} wavelengths needs more than {MAX_SINE_INTERVALS} "
                "quadrature intervals", field=("wavelength_m",))
        intervals = max(1, math.ceil(16.0 * wavelengths))
        spacing = self._wavelength_m / 16.0
        crest_curvature = abs(self._amplitude_m) * self._wavenumber**2
        if crest_curvature > 0.0:
            spacing = min(spacing, 0.5 / crest_curvature)
        self._setup(np.linspace(0.0, self._length_x_m, intervals + 1), closed=False,
                    unit_speed=self._amplitude_m == 0.0, spacing_m=spacing)

    def _curve_derivatives(self, u: FloatArray, order: int, *,
                           interval: npt.NDArray[np.intp] | None = None) -> list[FloatArray]:
        a = self._amplitude_m
        k = self._wavenumber
        phase = k * u + self._phase_rad
        sin_p = np.sin(phase)
        cos_h, sin_h = self._cos_h, self._sin_h

        def rotated(local_x, local_y: FloatArray) -> FloatArray:
            # _rotate of (local_x, local_y), local_x 1 or 0 for the derivatives, written
            # straight into one array (no stacking: this runs for every vehicle and stage).
            out = np.empty(u.shape + (2,))
            out[..., 0] = cos_h * local_x - sin_h * local_y
            out[..., 1] = sin_h * local_x + cos_h * local_y
            return out

        r = rotated(u, a * sin_p)
        r[..., 0] += self._start_xy[0]
        r[..., 1] += self._start_xy[1]
        out = [r]
        if order >= 1:
            cos_p = np.cos(phase)
            out.append(rotated(1.0, a * k * cos_p))
        if order >= 2:
            out.append(rotated(0.0, -a * k**2 * sin_p))
        if order >= 3:
            out.append(rotated(0.0, -a * k**3 * cos_p))
        return out

    def _point_derivatives(self, u: float) -> tuple[float, ...]:
        a = self._amplitude_m
        k = self._wavenumber
        phase = k * u + self._phase_rad
        sin_p = math.sin(phase)
        cos_p = math.cos(phase)
        c, s = self._cos_h, self._sin_h
        y0 = a * sin_p
        y1 = a * k * cos_p
        y2 = -a * k**2 * sin_p
        y3 = -a * k**3 * cos_p
        return (c * u - s * y0 + self._start_xy[0], s * u + c * y0 + self._start_xy[1],
                c * 1.0 - s * y1, s * 1.0 + c * y1, c * 0.0 - s * y2, s * 0.0 + c * y2,
                c * 0.0 - s * y3, s * 0.0 + c * y3)

    def _curve_speed(self, u: FloatArray, *,
                     interval: npt.NDArray[np.intp] | None = None) -> FloatArray:
        slope = (self._amplitude_m * self._wavenumber) * np.cos(
            self._wavenumber * u + self._phase_rad)
        return np.sqrt(1.0 + slope * slope)

    def _weighted_speed_sum(self, interval: tuple, start: float, half: float) -> float:
        ak = self._amplitude_m * self._wavenumber
        k = self._wavenumber
        phase = self._phase_rad
        cos = math.cos
        sqrt = math.sqrt
        total = 0.0
        for node, weight in zip(_GL_NODES_PLUS_ONE, _GL_WEIGHT_LIST):
            slope = ak * cos(k * (start + half * node) + phase)
            total += sqrt(1.0 + slope * slope) * weight
        return total

    def spec(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "amplitude_m": self._amplitude_m,
                "wavelength_m": self._wavelength_m, "length_x_m": self._length_x_m,
                "start_xy": list(self._start_xy), "heading_rad": self._heading_rad,
                "phase_rad": self._phase_rad}

    def mirrored(self) -> SineWave:
        return SineWave(amplitude_m=-self._amplitude_m, wavelength_m=self._wavelength_m,
                        length_x_m=self._length_x_m,
                        start_xy=(self._start_xy[0], -self._start_xy[1]),
                        heading_rad=-self._heading_rad, phase_rad=self._phase_rad)


class FigureEight(_CurvePath):
    """A closed, self-crossing lemniscate of Gerono: x = a sin t, y = ±(a/2) sin 2t.

    Local frame at ``center_xy`` rotated by ``heading_rad``; s = 0 at the crossing, leaving
    it at 45° to the local x axis. The curvature is smooth (analytic); it is 1/a at the lobe
    tips (local x = ±a) and tightest, about 4.79/a, near the tops and bottoms of the lobes.
    The crossing is passed at s = 0 and s = L/2, at right angles. L ≈ 6.0972 a.
    """

    kind = PathKind.FIGURE_EIGHT

    def __init__(self, *, half_length_m: float, center_xy: Sequence[float] = (0.0, 0.0),
                 heading_rad: float = 0.0, right_lobe_clockwise: bool = True) -> None:
        """Args:
            half_length_m: a (m), > 0: the figure spans 2a along local x and a across.
            center_xy: the crossing point (m, world frame).
            heading_rad: direction of the local x axis (rad, world frame).
            right_lobe_clockwise: the lobe at local x > 0 is driven clockwise (the other one
                counter-clockwise); False mirrors the figure about its local x axis.

        Raises:
            PathSpecError (a ValueError): a value is not finite or the size is not > 0.
        """
        self._half_length_m = _positive_float(half_length_m, "half_length_m")
        self._center_xy = _xy_pair(center_xy, "center_xy")
        self._heading_rad = _finite_float(heading_rad, "heading_rad")
        if not isinstance(right_lobe_clockwise, (bool, np.bool_)):
            raise PathSpecError(
                f"right_lobe_clockwise must be true or false, got {right_lobe_clockwise!r}",
                field=("right_lobe_clockwise",))
        self._right_lobe_clockwise = bool(right_lobe_clockwise)
        self._sigma = 1.0 if self._right_lobe_clockwise else -1.0
        self._cos_h = math.cos(self._heading_rad)
        self._sin_h = math.sin(self._heading_rad)
        self._setup(np.linspace(0.0, _TWO_PI, 129), closed=True, unit_speed=False,
                    spacing_m=self._half_length_m / 16.0)

    def _curve_derivatives(self, u: FloatArray, order: int, *,
                           interval: npt.NDArray[np.intp] | None = None) -> list[FloatArray]:
        a = self._half_length_m
        sigma = self._sigma
        sin_t, cos_t = np.sin(u), np.cos(u)
        sin_2t, cos_2t = np.sin(2.0 * u), np.cos(2.0 * u)
        local = [np.stack([a * sin_t, sigma * 0.5 * a * sin_2t], axis=-1)]
        if order >= 1:
            local.append(np.stack([a * cos_t, sigma * a * cos_2t], axis=-1))
        if order >= 2:
            local.append(np.stack([-a * sin_t, -2.0 * sigma * a * sin_2t], axis=-1))
        if order >= 3:
            local.append(np.stack([-a * cos_t, -4.0 * sigma * a * cos_2t], axis=-1))
        out = [_rotate(v, self._cos_h, self._sin_h) for v in local]
        out[0] += np.asarray(self._center_xy)
        return out

    def _point_derivatives(self, u: float) -> tuple[float, ...]:
        a = self._half_length_m
        sigma = self._sigma
        sin_t, cos_t = math.sin(u), math.cos(u)
        sin_2t, cos_2t = math.sin(2.0 * u), math.cos(2.0 * u)
        local = (a * sin_t, sigma * 0.5 * a * sin_2t, a * cos_t, sigma * a * cos_2t,
                 -a * sin_t, -2.0 * sigma * a * sin_2t, -a * cos_t, -4.0 * sigma * a * cos_2t)
        c, s = self._cos_h, self._sin_h
        return (c * local[0] - s * local[1] + self._center_xy[0],
                s * local[0] + c * local[1] + self._center_xy[1],
                c * local[2] - s * local[3], s * local[2] + c * local[3],
                c * local[4] - s * local[5], s * local[4] + c * local[5],
                c * local[6] - s * local[7], s * local[6] + c * local[7])

    def _curve_speed(self, u: FloatArray, *,
                     interval: npt.NDArray[np.intp] | None = None) -> FloatArray:
        a = self._half_length_m
        x1 = a * np.cos(u)
        y1 = (self._sigma * a) * np.cos(2.0 * u)
        return np.sqrt(x1 * x1 + y1 * y1)

    def _weighted_speed_sum(self, interval: tuple, start: float, half: float) -> float:
        a = self._half_length_m
        sigma_a = self._sigma * a
        cos = math.cos
        sqrt = math.sqrt
        total = 0.0
        for node, weight in zip(_GL_NODES_PLUS_ONE, _GL_WEIGHT_LIST):
            u = start + half * node
            x1 = a * cos(u)
            y1 = sigma_a * cos(2.0 * u)
            total += sqrt(x1 * x1 + y1 * y1) * weight
        return total

    def spec(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "half_length_m": self._half_length_m,
                "center_xy": list(self._center_xy), "heading_rad": self._heading_rad,
                "right_lobe_clockwise": self._right_lobe_clockwise}

    def mirrored(self) -> FigureEight:
        return FigureEight(half_length_m=self._half_length_m,
                           center_xy=(self._center_xy[0], -self._center_xy[1]),
                           heading_rad=-self._heading_rad,
                           right_lobe_clockwise=not self._right_lobe_clockwise)


class WaypointPath(_CurvePath):
    """A C4 quintic spline through waypoints, in the chord-length parameter.

    Open paths use natural end conditions (r'' = r'''' = 0), so the curvature is 0 at both
    ends and continues smoothly into the straight extensions; closed paths are periodic.
    The curvature is continuous (C2 in s) and its rate bounded everywhere.
    """

    kind = PathKind.WAYPOINTS
    _DEGREE = 5

    def __init__(self, points_xy: Any, *, closed: bool = False,
                 headings_rad: Any = None) -> None:
        """Args:
            points_xy: waypoints (m, world frame), shape (n, 2); n >= 2 (open) or 3 (closed).
                A closed path's last point must not repeat its first (closure is implied).
            closed: make a periodic loop through the points.
            headings_rad: optional, one world heading (rad) per waypoint: the body
                orientation wanted there (the Scooter's ``waypoint_headings`` orientation
                mode), a C2 spline in s (:class:`~epc_ros.core.geometry.heading_profile.
                HeadingProfile`). None: the path gives no orientation.

        Raises:
            PathSpecError (a ValueError, with ``field = ("points", i)`` where it concerns one
                point): too few points, a non-finite point, consecutive points closer than
                MIN_POINT_SPACING_M, or a smoothing that would make a cusp (ds/du below
                MIN_RELATIVE_SPEED) or a loop (more than MAX_TURN_PER_SEGMENT_RAD of turning
                between two waypoints); ``headings_rad`` not one finite number per point,
                or two consecutive headings nearly opposite (``field = ("headings_rad", i)``).
        """
        from scipy.interpolate import make_interp_spline  # deferred: scipy loads slowly

        if not isinstance(closed, (bool, np.bool_)):
            raise PathSpecError(f"closed must be true or false, got {closed!r}",
                                field=("closed",))
        self._closed_flag = bool(closed)
        try:
            points = np.array(points_xy, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise PathSpecError(f"points must be a list of [x, y] pairs in m: {err}",
                                field=("points",)) from err
        if points.ndim != 2 or points.shape[1] != 2:
            raise PathSpecError(
                f"points must be a list of [x, y] pairs in m, got an array of shape "
                f"{points.shape}", field=("points",))
        minimum = 3 if closed else 2
        if len(points) < minimum:
            raise PathSpecError(
                f"a{' closed' if closed else 'n open'} waypoint path needs at least "
                f"{minimum} points, got {len(points)}", field=("points",))
        bad = np.flatnonzero(~np.all(np.abs(points) <= MAX_SPEC_MAGNITUDE, axis=1))
        if len(bad):
            raise PathSpecError(f"point {bad[0]} must be finite and within "
                                f"±{MAX_SPEC_MAGNITUDE:g} m, got {points[bad[0]].tolist()}",
                                field=("points", int(bad[0])))
        chords = np.hypot(*np.diff(points, axis=0).T)
        short = np.flatnonzero(chords < MIN_POINT_SPACING_M)
        if len(short):
            i = int(short[0])
            raise PathSpecError(
                f"points {i} and {i + 1} are duplicates (consecutive points "
                f"{chords[i]:.3g} m apart, need >= {MIN_POINT_SPACING_M:g} m): "
                f"{points[i].tolist()}", field=("points", i + 1))
        if closed:
            closing = float(np.hypot(*(points[0] - points[-1])))
            if closing < MIN_POINT_SPACING_M:
                raise PathSpecError(
                    f"closed path: last point {len(points) - 1} repeats the first "
                    f"({closing:.3g} m apart); leave it out, closure is implied",
                    field=("points", len(points) - 1))
            knots_xy = np.vstack([points, points[:1]])
            chords = np.append(chords, closing)
        else:
            knots_xy = points
        self._points = points
        u_knots = np.concatenate([[0.0], np.cumsum(chords)])
        k = self._DEGREE
        if closed:
            bc: Any = "periodic"
        else:
            zeros = np.zeros(2)
            bc = ([(2, zeros), (4, zeros)], [(2, zeros), (4, zeros)])
        try:
            spline = make_interp_spline(u_knots, knots_xy, k=k, bc_type=bc)
        except (ValueError, np.linalg.LinAlgError) as err:
            raise PathSpecError(f"cannot smooth the points into a spline: {err}",
                                field=("points",)) from err
        # Piecewise-polynomial form, evaluated here by bisection + Horner: BSpline.__call__
        # locates a scalar's interval by a linear scan, O(n) on long paths.
        coefficients = np.empty((len(u_knots) - 1, k + 1, 2))
        left_ends = u_knots[:-1]
        for power in range(k + 1):
            coefficients[:, power, :] = spline(left_ends, nu=power) / math.factorial(power)
        self._coefficients = coefficients
        self._falling = [[float(math.perm(p, d)) for p in range(k + 1)] for d in range(4)]
        median_chord = float(np.median(chords))
        self._setup(u_knots, closed=closed, unit_speed=False, spacing_m=0.5 * median_chord)
        self._check_smoothing(len(points))
        self._headings = None if headings_rad is None else self._heading_profile(headings_rad)

    def _heading_profile(self, headings_rad: Any) -> HeadingProfile:
        try:
            headings = np.array(headings_rad, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise PathSpecError(f"headings_rad must be a list of numbers in rad: {err}",
                                field=("headings_rad",)) from err
        if headings.ndim != 1:
            raise PathSpecError(f"headings_rad must be a list of numbers in rad, got an "
                                f"array of shape {headings.shape}", field=("headings_rad",))
        bad = np.flatnonzero(~(np.abs(headings) <= MAX_SPEC_MAGNITUDE))
        if len(bad):
            raise PathSpecError(f"heading {bad[0]} must be finite and within "
                                f"±{MAX_SPEC_MAGNITUDE:g} rad, got {headings[bad[0]]}",
                                field=("headings_rad", int(bad[0])))
        try:
            return HeadingProfile(self.waypoint_arc_lengths_m, headings,
                                  closed=self._closed_flag, length_m=self.length_m)
        except HeadingProfileError as err:
            field: tuple[str | int, ...] = (("headings_rad",) if err.index is None
                                            else ("headings_rad", err.index))
            raise PathSpecError(str(err), field=field) from err

    @property
    def heading_profile(self) -> HeadingProfile | None:
        return self._headings

    def _check_smoothing(self, n_points: int) -> None:
        def segment(j: int) -> str:
            return f"between points {j} and {(j + 1) % n_points}"

        slow = np.flatnonzero(self._interval_min_speed < MIN_RELATIVE_SPEED)
        if len(slow):
            j = int(slow[0])
            raise PathSpecError(
                f"smoothing makes a cusp {segment(j)}: the spline nearly stops "
                f"(ds/du = {self._interval_min_speed[j]:.3g} < {MIN_RELATIVE_SPEED:g}); "
                f"move or remove points there", field=("points", j + 1))
        sharp = np.flatnonzero(~(self._interval_turning_rad <= MAX_TURN_PER_SEGMENT_RAD))
        if len(sharp):
            j = int(sharp[0])
            raise PathSpecError(
                f"smoothing makes a loop {segment(j)}: the spline turns "
                f"{math.degrees(self._interval_turning_rad[j]):.0f}° there (at most "
                f"{math.degrees(MAX_TURN_PER_SEGMENT_RAD):.0f}° between two points); "
                f"add points around the turn or widen it", field=("points", j + 1))

    @property
    def points_xy(self) -> FloatArray:
        """The waypoints (m, world frame), shape (n, 2) (a copy)."""
        return self._points.copy()

    @property
    def waypoint_arc_lengths_m(self) -> FloatArray:
        """Arc length s of each waypoint along the smoothed path (m), shape (n,)."""
        return self._s_breaks[: len(self._points)].copy()

    def _curve_derivatives(self, u: FloatArray, order: int, *,
                           interval: npt.NDArray[np.intp] | None = None) -> list[FloatArray]:
        breaks = self._u_breaks
        if interval is None:
            j = np.clip(np.searchsorted(breaks, u, side="right") - 1, 0, len(breaks) - 2)
        else:
            j = interval
        tau = (u - breaks[j])[..., None]
        coefficients = self._coefficients[j]  # (..., k + 1, 2), ascending powers of tau
        k = self._DEGREE
        out = []
        for d in range(order + 1):
            falling = self._falling[d]
            acc = coefficients[..., k, :] * falling[k]
            for power in range(k - 1, d - 1, -1):
                acc = acc * tau + coefficients[..., power, :] * falling[power]
            out.append(acc)
        return out

    def _interval_data(self, index: int) -> tuple[float, ...]:
        """Piece ``index``'s Horner coefficients a_p p!/(p-d)!, highest power p first, for
        x then y of each derivative order d = 0..3 (the products ``_curve_derivatives``
        forms, so both evaluate alike): 6 + 6, 5 + 5, 4 + 4, 3 + 3 values."""
        piece = self._coefficients[index].tolist()  # (k + 1) rows of (x, y)
        k = self._DEGREE
        values: list[float] = []
        for d in range(4):
            falling = self._falling[d]
            for axis in (0, 1):
                values.extend(piece[p][axis] * falling[p] for p in range(k, d - 1, -1))
        return tuple(values)

    def _point_derivatives(self, u: float) -> tuple[float, ...]:
        interval = self._scalar_interval(u)
        t = u - interval[1]
        (x5, x4, x3, x2, x1, x0, y5, y4, y3, y2, y1, y0,
         dx4, dx3, dx2, dx1, dx0, dy4, dy3, dy2, dy1, dy0,
         ddx3, ddx2, ddx1, ddx0, ddy3, ddy2, ddy1, ddy0,
         dddx2, dddx1, dddx0, dddy2, dddy1, dddy0) = interval[4]
        return (((((x5 * t + x4) * t + x3) * t + x2) * t + x1) * t + x0,
                ((((y5 * t + y4) * t + y3) * t + y2) * t + y1) * t + y0,
                (((dx4 * t + dx3) * t + dx2) * t + dx1) * t + dx0,
                (((dy4 * t + dy3) * t + dy2) * t + dy1) * t + dy0,
                ((ddx3 * t + ddx2) * t + ddx1) * t + ddx0,
                ((ddy3 * t + ddy2) * t + ddy1) * t + ddy0,
                (dddx2 * t + dddx1) * t + dddx0,
                (dddy2 * t + dddy1) * t + dddy0)

    def _weighted_speed_sum(self, interval: tuple, start: float, half: float) -> float:
        dx4, dx3, dx2, dx1, dx0, dy4, dy3, dy2, dy1, dy0 = interval[4][12:22]
        sqrt = math.sqrt
        total = 0.0
        for node, weight in zip(_GL_NODES_PLUS_ONE, _GL_WEIGHT_LIST):
            t = start + half * node - start
            dx = (((dx4 * t + dx3) * t + dx2) * t + dx1) * t + dx0
            dy = (((dy4 * t + dy3) * t + dy2) * t + dy1) * t + dy0
            total += sqrt(dx * dx + dy * dy) * weight
        return total

    def _curve_speed(self, u: FloatArray, *,
                     interval: npt.NDArray[np.intp] | None = None) -> FloatArray:
        # The r' pass of _curve_derivatives alone.
        breaks = self._u_breaks
        if interval is None:
            j = np.clip(np.searchsorted(breaks, u, side="right") - 1, 0, len(breaks) - 2)
        else:
            j = interval
        tau = (u - breaks[j])[..., None]
        coefficients = self._coefficients[j]
        k = self._DEGREE
        falling = self._falling[1]
        acc = coefficients[..., k, :] * falling[k]
        for power in range(k - 1, 0, -1):
            acc = acc * tau + coefficients[..., power, :] * falling[power]
        return np.sqrt(_dot(acc, acc))

    def _interval_derivatives(self, start: int, stop: int,
                              fractions: FloatArray) -> tuple[FloatArray, FloatArray]:
        # Fixed fractions of each piece: r^(d) = Δ^-d (a_p Δ^p) @ V_d, one matrix product.
        k = self._DEGREE
        width = np.diff(self._u_breaks[start:stop + 1])[:, None, None]
        scaled = self._coefficients[start:stop] * width ** np.arange(k + 1)[None, :, None]
        rows = scaled.transpose(0, 2, 1).reshape(-1, k + 1)  # (intervals * 2, k + 1)
        out = []
        for d in (1, 2):
            powers = np.arange(k + 1) - d
            vandermonde = np.where(
                powers[:, None] >= 0,
                np.array(self._falling[d])[:, None]
                * fractions[None, :] ** np.maximum(powers, 0)[:, None], 0.0)
            values = (rows @ vandermonde).reshape(len(width), 2, len(fractions))
            out.append(values.transpose(0, 2, 1) / width**d)
        return out[0], out[1]

    def spec(self) -> dict[str, Any]:
        spec: dict[str, Any] = {"kind": self.kind.value, "closed": self._closed_flag,
                                "points": self._points.tolist()}
        if self._headings is not None:
            spec["headings_rad"] = self._headings.headings_rad.tolist()
        return spec

    def mirrored(self) -> WaypointPath:
        return WaypointPath(
            self._points * np.array([1.0, -1.0]), closed=self._closed_flag,
            headings_rad=None if self._headings is None else -self._headings.headings_rad)


# --------------------------------------------------------------------------- specs
_NUMBER, _XY, _BOOL, _POINTS, _NUMBERS = "number", "xy", "bool", "points", "numbers"
_SCHEMAS: dict[PathKind, tuple[type[_CurvePath], dict[str, tuple[str, bool]]]] = {
    PathKind.LINE: (StraightLine, {"start_xy": (_XY, False), "heading_rad": (_NUMBER, False),
                                   "length_m": (_NUMBER, True)}),
    PathKind.ARC: (CircularArc, {"center_xy": (_XY, True), "radius_m": (_NUMBER, True),
                                 "start_angle_rad": (_NUMBER, True),
                                 "sweep_rad": (_NUMBER, True)}),
    PathKind.CIRCLE: (Circle, {"center_xy": (_XY, False), "radius_m": (_NUMBER, True),
                               "start_angle_rad": (_NUMBER, False),
                               "clockwise": (_BOOL, False)}),
    PathKind.SINE: (SineWave, {"amplitude_m": (_NUMBER, True), "wavelength_m": (_NUMBER, True),
                               "length_x_m": (_NUMBER, True), "start_xy": (_XY, False),
                               "heading_rad": (_NUMBER, False), "phase_rad": (_NUMBER, False)}),
    PathKind.FIGURE_EIGHT: (FigureEight, {"half_length_m": (_NUMBER, True),
                                          "center_xy": (_XY, False),
                                          "heading_rad": (_NUMBER, False),
                                          "right_lobe_clockwise": (_BOOL, False)}),
    PathKind.WAYPOINTS: (WaypointPath, {"points": (_POINTS, True), "closed": (_BOOL, False),
                                        "headings_rad": (_NUMBERS, False)}),
}


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


def _number_hint(value: Any) -> str:
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return " (a string: YAML 1.1 reads exponents without a dot, like 1e3, as text; " \
               "write 1.0e3)"
    return ""


def _check_field(name: str, tag: str, value: Any) -> None:
    if tag == _NUMBER:
        if not _is_number(value):
            raise PathSpecError(f"{name} must be a number, got {value!r}{_number_hint(value)}",
                                field=(name,))
    elif tag == _BOOL:
        if not isinstance(value, (bool, np.bool_)):
            raise PathSpecError(f"{name} must be true or false, got {value!r}", field=(name,))
    elif tag in (_XY, _NUMBERS):
        is_list = isinstance(value, (list, tuple, np.ndarray))
        if tag == _XY and not (is_list and len(value) == 2):
            raise PathSpecError(f"{name} must be an [x, y] pair in m, got {value!r}",
                                field=(name,))
        if not is_list:
            raise PathSpecError(f"{name} must be a list of numbers, got {value!r}",
                                field=(name,))
        for i, item in enumerate(value):
            if not _is_number(item):
                raise PathSpecError(
                    f"{name}[{i}] must be a number, got {item!r}{_number_hint(item)}",
                    field=(name, i))
    elif tag == _POINTS:
        if not isinstance(value, (list, tuple, np.ndarray)):
            raise PathSpecError(f"{name} must be a list of [x, y] pairs in m, got {value!r}",
                                field=(name,))
        for i, point in enumerate(value):
            if not (isinstance(point, (list, tuple, np.ndarray)) and len(point) == 2):
                raise PathSpecError(f"point {i} must be an [x, y] pair in m, got {point!r}",
                                    field=(name, i))
            for item in point:
                if not _is_number(item):
                    raise PathSpecError(
                        f"point {i} must hold two numbers, got {point!r}{_number_hint(item)}",
                        field=(name, i))


def path_from_spec(spec: Mapping[str, Any]) -> GuidePath:
    """Build the path a spec describes (the inverse of ``GuidePath.spec()``).

    Args:
        spec: a mapping with ``kind`` (a :class:`PathKind` value) and that kind's fields,
            named as the constructor's keyword arguments (``points`` for waypoints); fields
            with defaults may be left out.

    Raises:
        PathSpecError (a ValueError): not a mapping, unknown kind, missing, unknown or
            mistyped fields, or values the constructor rejects. ``field`` names the culprit.
    """
    if not isinstance(spec, Mapping):
        raise PathSpecError(f"a path spec must be a mapping with a 'kind', got {spec!r}")
    if "kind" not in spec:
        raise PathSpecError(
            f"a path spec needs a 'kind', one of {[kind.value for kind in PathKind]}")
    try:
        kind = PathKind(spec["kind"])
    except ValueError as err:
        raise PathSpecError(
            f"unknown path kind {spec['kind']!r}, expected one of "
            f"{[kind.value for kind in PathKind]}", field=("kind",)) from err
    cls, fields = _SCHEMAS[kind]
    for key in spec:
        if key != "kind" and key not in fields:
            raise PathSpecError(
                f"unknown field {key!r} for a {kind.value} path, expected {sorted(fields)}",
                field=(key,))
    arguments: dict[str, Any] = {}
    for name, (tag, required) in fields.items():
        if name not in spec:
            if required:
                raise PathSpecError(f"a {kind.value} path needs {name!r}")
            continue
        _check_field(name, tag, spec[name])
        arguments[name] = spec[name]
    if kind is PathKind.WAYPOINTS:
        return WaypointPath(arguments.pop("points"), **arguments)
    return cls(**arguments)
