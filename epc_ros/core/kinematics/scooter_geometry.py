"""Scooter wheel geometry: rigid-motion velocity fields, steering angles, ICR and splay.

The base frame has x forward, y left, z up, yaw counter-clockwise positive; its origin is the
tracked point M, the front steering wheel. A planar rigid motion is a body twist
``(v_x, v_y, omega)`` at M in the base frame (m/s, m/s, rad/s); the control layer describes
it instead by the front wheel angle phi (direction of M's velocity relative to body x) and
the curvature sigma, with omega = v * sigma (thesis eq. 4.2.1).

A steering wheel rolls without lateral slip when its rolling direction is parallel to the
velocity of its contact point. Every wheel then has its axle line through the ICR, but the
functions here never form the ICR: they work with the velocity field itself, so a straight
motion (ICR at infinity, sigma = 0) is an ordinary case, not a limit. A wheel can roll
backwards, so a wheel angle is only defined modulo pi, and the representative nearest the
wheel's current angle is chosen to avoid half-turn flips.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from epc_ros.core.parameters import parameter, parameter_schema

__all__ = [
    "ScooterGeometry",
    "IcrEstimate",
    "MotionEstimate",
    "LimitedAngles",
    "point_velocity",
    "twist_from_motion",
    "nearest_axle_equivalent",
    "steering_angles_from_twist",
    "steering_angles_from_motion",
    "rigid_motion_constraint_matrix",
    "rigid_motion_inconsistency",
    "icr_from_steering",
    "motion_from_steering",
    "motion_from_twist",
    "icr_from_twist",
    "splay_angles",
    "is_immobilising",
    "glide_wheel_rows",
    "glide_wheel_twist",
    "limit_steering_angles",
    "limit_steering_rates",
    "length_scale_m",
    "clipped_angles",
    "WheelLayout",
    "motion_from_steering_floats",
    "glide_wheel_speed_mps",
    "steering_angles_from_motion_floats",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_DEG = math.pi / 180.0


def _points(flat: Sequence[float], name: str, owner: str) -> FloatArray:
    if len(flat) % 2 != 0:
        raise ValueError(f"{owner}.{name} must hold x, y pairs, got {len(flat)} numbers")
    return np.asarray(flat, dtype=float).reshape(-1, 2)


@parameter_schema
class ScooterGeometry:
    """Where the Scooter's wheels are and how far its steering motors may go.

    Point lists are flat ``(x0, y0, x1, y1, ...)`` tuples (ROS double arrays) in the base
    frame; use the accessor methods for ``(N, 2)`` arrays. The first steering wheel is the
    tracked point M and must sit at the base-frame origin.

    The steering angle limit defaults to +-3pi/2. A steering wheel needs only a range of pi
    to reach every axle direction (angles are equivalent modulo pi), but with exactly pi the
    wheel would have to swing back through a half turn whenever the direction it needs
    crosses the end of the range. A range of 3pi holds about three representatives of every
    direction, so the one nearest the current angle is almost always admissible; keeping it
    finite still protects the wiring that runs through the steering pivots.
    """

    steering_wheel_positions_m: tuple = parameter(
        (0.0, 0.0, -0.9, 0.35, -0.9, -0.35),
        unit="m",
        description="Steering wheel contact points (x, y pairs, base frame); the first is the "
        "tracked front wheel M at the origin.",
    )
    glide_wheel_positions_m: tuple = parameter(
        (-0.3, 0.25, -0.3, -0.25, -0.65, 0.0),
        unit="m",
        description="Glide (odometry) wheel contact points (x, y pairs, base frame).",
    )
    glide_wheel_angles_rad: tuple = parameter(
        (0.0, 60.0 * _DEG, 120.0 * _DEG),
        unit="rad",
        description="Fixed rolling direction of each glide wheel relative to body x.",
    )
    glide_wheel_radius_m: float = parameter(
        0.03,
        unit="m",
        minimum=0.0,
        exclusive_minimum=True,
        description="Radius of the glide wheels, which measure only their rolling component.",
    )
    steering_wheel_radius_m: float = parameter(
        0.1,
        unit="m",
        minimum=0.0,
        exclusive_minimum=True,
        description="Radius of the steering wheels (not used by the kinematics; for models "
        "and display).",
    )
    max_steering_angle_rad: float = parameter(
        1.5 * math.pi,
        unit="rad",
        minimum=0.5 * math.pi,
        description="Symmetric limit on each steering wheel angle relative to body x; at least "
        "pi/2 so every axle direction stays reachable.",
    )
    steering_rate_limit_rad_per_s: float = parameter(
        3.0,
        unit="rad/s",
        minimum=0.0,
        exclusive_minimum=True,
        description="Largest steering speed of each steering motor.",
    )
    footprint_polygon_m: tuple = parameter(
        (0.3, 0.0, -1.2, 0.7, -1.2, -0.7),
        unit="m",
        description="Vehicle outline for obstacle checks (x, y vertex pairs, base frame, "
        "counter-clockwise).",
    )

    def __post_init__(self) -> None:
        owner = type(self).__name__
        steering = _points(self.steering_wheel_positions_m, "steering_wheel_positions_m", owner)
        if len(steering) < 2:
            raise ValueError(
                f"{owner}.steering_wheel_positions_m needs at least two wheels, got "
                f"{self.steering_wheel_positions_m!r}"
            )
        if not np.allclose(steering[0], 0.0, atol=1e-12):
            raise ValueError(
                f"{owner}.steering_wheel_positions_m must start with the tracked front wheel "
                f"at the origin (0, 0), got {tuple(steering[0])!r}"
            )
        glide = _points(self.glide_wheel_positions_m, "glide_wheel_positions_m", owner)
        if len(glide) != len(self.glide_wheel_angles_rad):
            raise ValueError(
                f"{owner}.glide_wheel_angles_rad must have one angle per glide wheel "
                f"({len(glide)}), got {self.glide_wheel_angles_rad!r}"
            )
        if len(glide) < 3:
            raise ValueError(
                f"{owner}.glide_wheel_positions_m needs at least three wheels to observe a "
                f"planar twist, got {self.glide_wheel_positions_m!r}"
            )
        rows = glide_wheel_rows(glide, np.asarray(self.glide_wheel_angles_rad, dtype=float))
        if np.linalg.matrix_rank(rows, tol=1e-6) < 3:
            raise ValueError(
                f"{owner}.glide_wheel_angles_rad {self.glide_wheel_angles_rad!r} at "
                f"{self.glide_wheel_positions_m!r} cannot observe every planar twist"
            )
        footprint = _points(self.footprint_polygon_m, "footprint_polygon_m", owner)
        if len(footprint) < 3:
            raise ValueError(
                f"{owner}.footprint_polygon_m needs at least three vertices, got "
                f"{self.footprint_polygon_m!r}"
            )

    def steering_wheel_positions(self) -> FloatArray:
        """Steering wheel contact points, ``(N, 2)`` (m, base frame)."""
        return np.asarray(self.steering_wheel_positions_m, dtype=float).reshape(-1, 2)

    def steering_wheel_layout(self) -> WheelLayout:
        """The steering wheels' contact points and length scale as floats (cached)."""
        return _wheel_layout(tuple(self.steering_wheel_positions_m))

    def glide_wheel_positions(self) -> FloatArray:
        """Glide wheel contact points, ``(G, 2)`` (m, base frame)."""
        return np.asarray(self.glide_wheel_positions_m, dtype=float).reshape(-1, 2)

    def glide_wheel_angles(self) -> FloatArray:
        """Glide wheel rolling directions relative to body x, ``(G,)`` (rad)."""
        return np.asarray(self.glide_wheel_angles_rad, dtype=float)

    def footprint_vertices(self) -> FloatArray:
        """Footprint polygon vertices, ``(K, 2)`` (m, base frame)."""
        return np.asarray(self.footprint_polygon_m, dtype=float).reshape(-1, 2)


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class WheelLayout:
    """Wheel contact points in the plain-float form the per-sample paths take.

    Attributes:
        points_m: ``((x, y), ...)`` (m, base frame).
        length_scale_m: :func:`length_scale_m` of the points (m).
    """

    points_m: tuple[tuple[float, float], ...]
    length_scale_m: float

    @classmethod
    def of(cls, points: FloatArray) -> WheelLayout:
        """The layout of ``(N, 2)`` points (m, base frame)."""
        floats = points.tolist()
        return cls(tuple((x, y) for x, y in floats), length_scale_m(floats))


@functools.lru_cache(maxsize=16)
def _wheel_layout(positions_m: tuple) -> WheelLayout:
    """:class:`WheelLayout` of a flat ``(x0, y0, ...)`` tuple. Cached: a vehicle's wheels do
    not move, and converting them costs more than the per-sample arithmetic."""
    return WheelLayout.of(_points(positions_m, "steering_wheel_positions_m", "ScooterGeometry"))


def glide_wheel_rows(positions_m: FloatArray, angles_rad: FloatArray) -> FloatArray:
    """Rows mapping a twist at M to each glide wheel's rolling speed.

    Args:
        positions_m: glide wheel contact points ``(G, 2)`` (m, base frame).
        angles_rad: each wheel's rolling direction relative to body x ``(G,)`` (rad).

    Returns:
        ``(G, 3)``; row i times ``(v_x, v_y, omega)`` is ``u_i . (v + omega z x r_i)``, the
        speed (m/s) the wheel rolls at, i.e. its radius times its angular speed.
    """
    cos_a, sin_a = np.cos(angles_rad), np.sin(angles_rad)
    x, y = positions_m[:, 0], positions_m[:, 1]
    return np.column_stack([cos_a, sin_a, x * sin_a - y * cos_a])


def glide_wheel_twist(geometry: ScooterGeometry, increments_rad: npt.ArrayLike,
                      dt_s: float) -> FloatArray:
    """The constant body twist at M, ``(v_x, v_y, omega)`` (m/s, m/s, rad/s, base frame),
    that rolls the glide wheels by ``increments_rad`` (``(G,)``, rad) in ``dt_s`` (s > 0):
    the least-squares solution of ``glide_wheel_rows @ twist = radius * increments / dt``
    (exact for three wheels in general position). Raises ValueError on a singular layout."""
    return np.array(_glide_wheel_twist_floats(
        geometry, np.asarray(increments_rad, dtype=float).reshape(-1).tolist(), dt_s))


def glide_wheel_speed_mps(geometry: ScooterGeometry, increments_rad: Sequence[float],
                          dt_s: float) -> float:
    """The speed of M (m/s) of :func:`glide_wheel_twist` for float increments (rad), without
    its arrays (every joint-state sample). Raises ValueError as it does."""
    vx, vy, _ = _glide_wheel_twist_floats(
        geometry, [float(value) for value in increments_rad], dt_s)
    return math.hypot(vx, vy)


def _glide_wheel_twist_floats(geometry: ScooterGeometry, increments_rad: list[float],
                              dt_s: float) -> list[float]:
    """:func:`glide_wheel_twist` as floats (m/s, m/s, rad/s, base frame): the glide wheels'
    cached pseudo-inverse (3, G) times the rolled speeds ``radius * increment / dt`` (m/s)."""
    solver = _glide_solver(geometry.glide_wheel_positions_m, geometry.glide_wheel_angles_rad)
    if solver is None:
        raise ValueError("the glide wheels do not determine a twist")
    radius_m = geometry.glide_wheel_radius_m
    rolled = [radius_m * value / dt_s for value in increments_rad]
    if len(rolled) != len(solver[0]):
        raise ValueError(f"expected {len(solver[0])} glide-wheel increments, got {len(rolled)}")
    return [sum(weight * value for weight, value in zip(row, rolled)) for row in solver]


@functools.lru_cache(maxsize=16)
def _glide_solver(positions_m: tuple, angles_rad: tuple) -> tuple[tuple[float, ...], ...] | None:
    """``lstsq(rows, b, rcond=None)`` of the fixed glide rows as one (3, G) matrix (rows of
    floats): their pseudo-inverse with lstsq's cutoff (singular values up to
    eps * max(G, 3) * s_max dropped); None when that leaves rank < 3 (lstsq's rank).
    Cached: the layout is fixed, and an SVD per sample costs more than the product."""
    rows = glide_wheel_rows(_points(positions_m, "glide_wheel_positions_m", "ScooterGeometry"),
                            np.asarray(angles_rad, dtype=float))
    cutoff = np.finfo(float).eps * max(rows.shape)
    singular = np.linalg.svd(rows, compute_uv=False)
    if int(np.sum(singular > cutoff * singular[0])) < 3:
        return None
    return tuple(tuple(row) for row in np.linalg.pinv(rows, rcond=cutoff).tolist())


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class IcrEstimate:
    """Where the steering wheels' axle lines meet, as well as they can.

    Attributes:
        point_m: least-squares intersection of the axle lines (base frame, m), or None when
            the axles are parallel (ICR at infinity: a pure translation).
        residual_m: RMS distance from ``point_m`` to the axle lines (m); 0 when parallel.
            Meaningful when the ICR is near the vehicle; far away, use ``inconsistency``.
        inconsistency: smallest singular value of the scaled rigid-motion constraint matrix
            (dimensionless, 0 = the wheels agree on one rigid motion). Continuous in the
            angles, also through a straight motion.
    """

    point_m: FloatArray | None
    residual_m: float
    inconsistency: float


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class MotionEstimate:
    """The rigid motion that best matches measured steering angles.

    Attributes:
        front_wheel_angle_rad: phi, direction of M's velocity relative to body x, chosen
            within pi/2 of the reference angle.
        curvature_per_m: sigma = omega / v for that direction of travel (1/m); +-inf for a
            rotation about M itself.
        inconsistency: as in :class:`IcrEstimate`.
        unit_twist: the matching twist at M, scaled so that ``|(v_x, v_y, omega L)| = 1``
            with L the wheels' RMS distance from their centroid, oriented along phi.
    """

    front_wheel_angle_rad: float
    curvature_per_m: float
    inconsistency: float
    unit_twist: FloatArray


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class LimitedAngles:
    """Steering angles after a limit, with which wheels the limit changed.

    Attributes:
        angles_rad: the limited angles, one per wheel (rad).
        is_limited: True for each wheel whose angle the limit changed.
    """

    angles_rad: FloatArray
    is_limited: BoolArray

    @property
    def is_any_limited(self) -> bool:
        """True when the limit engaged on at least one wheel."""
        return bool(np.any(self.is_limited))


def _as_positions(positions_m: npt.ArrayLike) -> FloatArray:
    points = np.asarray(positions_m, dtype=float)
    if points.ndim == 1 and points.size % 2 == 0:
        points = points.reshape(-1, 2)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"wheel positions must have shape (N, 2), got {points.shape!r}")
    return points


def _as_angles(angles_rad: npt.ArrayLike, count: int, name: str) -> FloatArray:
    angles = np.asarray(angles_rad, dtype=float).reshape(-1)
    if angles.size != count:
        raise ValueError(f"{name} must have one angle per wheel ({count}), got {angles.size}")
    return angles


def point_velocity(twist: npt.ArrayLike, position_m: npt.ArrayLike) -> FloatArray:
    """Velocity of body-fixed points under a rigid motion.

    Args:
        twist: ``(v_x, v_y, omega)`` at the base origin M (m/s, m/s, rad/s, base frame).
        position_m: a point ``(2,)`` or points ``(N, 2)`` in the base frame (m).

    Returns:
        The velocity of each point, same shape as ``position_m`` (m/s, base frame):
        ``v + omega z x r``.
    """
    vx, vy, omega = (float(value) for value in np.asarray(twist, dtype=float).reshape(3))
    points = np.asarray(position_m, dtype=float)
    x, y = points[..., 0], points[..., 1]
    return np.stack([vx - omega * y, vy + omega * x], axis=-1)


def twist_from_motion(
    front_wheel_angle_rad: float, curvature_per_m: float, speed_mps: float
) -> FloatArray:
    """The twist at M for the control layer's (phi, sigma, v) description.

    Args:
        front_wheel_angle_rad: phi, direction of M's velocity relative to body x (rad).
        curvature_per_m: sigma (1/m), so that omega = v * sigma.
        speed_mps: v, signed speed of M along phi (m/s).

    Returns:
        ``(v cos phi, v sin phi, v sigma)`` (m/s, m/s, rad/s, base frame).
    """
    return np.array(
        [
            speed_mps * math.cos(front_wheel_angle_rad),
            speed_mps * math.sin(front_wheel_angle_rad),
            speed_mps * curvature_per_m,
        ]
    )


def nearest_axle_equivalent(
    angle_rad: npt.ArrayLike,
    reference_rad: npt.ArrayLike,
    *,
    angle_limit_rad: float | None = None,
) -> FloatArray:
    """The angle equal to ``angle_rad`` modulo pi that is nearest ``reference_rad``.

    A wheel rolling backwards along the same axle is equally consistent, so ``a`` and
    ``a + k pi`` describe the same constraint.

    Args:
        angle_rad: the wanted rolling direction(s) (rad).
        reference_rad: the current angle(s) (rad), broadcast against ``angle_rad``.
        angle_limit_rad: if given (>= pi/2), only representatives in
            ``[-angle_limit_rad, angle_limit_rad]`` are considered.

    Returns:
        The chosen representatives (rad).

    Raises:
        ValueError: if ``angle_limit_rad`` is below pi/2 (some directions unreachable).
    """
    angle = np.asarray(angle_rad, dtype=float)
    reference = np.asarray(reference_rad, dtype=float)
    turns = np.round((reference - angle) / math.pi)
    if angle_limit_rad is not None:
        if not angle_limit_rad >= 0.5 * math.pi - 1e-12:
            raise ValueError(f"angle_limit_rad must be >= pi/2, got {angle_limit_rad!r}")
        lowest = np.ceil((-angle_limit_rad - angle) / math.pi - 1e-12)
        highest = np.floor((angle_limit_rad - angle) / math.pi + 1e-12)
        turns = np.clip(turns, lowest, highest)
    return np.asarray(angle + math.pi * turns, dtype=float)


def steering_angles_from_twist(
    twist: npt.ArrayLike,
    positions_m: npt.ArrayLike,
    current_angles_rad: npt.ArrayLike,
    *,
    angle_limit_rad: float | None = None,
    stationary_ratio: float = 1e-9,
) -> FloatArray:
    """Steering angles whose rolling directions follow a rigid motion's velocity field.

    Args:
        twist: ``(v_x, v_y, omega)`` at M (m/s, m/s, rad/s, base frame).
        positions_m: wheel contact points ``(N, 2)`` (m, base frame).
        current_angles_rad: each wheel's present angle ``(N,)`` (rad); the result is the
            representative modulo pi nearest it.
        angle_limit_rad: optional steering angle limit (rad, >= pi/2) the choice respects.
        stationary_ratio: a wheel whose speed is below this fraction of the fastest wheel's
            is taken to sit at the ICR and keeps its current angle; all wheels keep theirs
            when the twist is zero.

    Returns:
        The steering angles ``(N,)`` (rad, relative to body x).
    """
    points = _as_positions(positions_m)
    current = _as_angles(current_angles_rad, len(points), "current_angles_rad")
    twist_floats = np.asarray(twist, dtype=float).reshape(3).tolist()
    point_floats, current_floats = points.tolist(), current.tolist()
    if _all_finite(twist_floats, current_floats, *point_floats):
        return np.array(_steering_angles_from_twist_floats(
            twist_floats, point_floats, current_floats, angle_limit_rad, stationary_ratio))
    return _steering_angles_from_twist_arrays(twist, points, current, angle_limit_rad,
                                              stationary_ratio)


def _all_finite(*groups: Sequence[float]) -> bool:
    return all(math.isfinite(value) for group in groups for value in group)


def _steering_angles_from_twist_floats(
    twist: Sequence[float], points: Sequence[Sequence[float]], current: Sequence[float],
    angle_limit_rad: float | None, stationary_ratio: float,
) -> list[float]:
    """:func:`steering_angles_from_twist` on finite floats: a few wheels cost less in plain
    arithmetic than in numpy calls (test_scooter_geometry compares the two paths)."""
    vx, vy, omega = twist
    velocities = [(vx - omega * y, vy + omega * x) for x, y in points]
    speeds = [math.hypot(u, v) for u, v in velocities]
    fastest = max(speeds) if speeds else 0.0
    if not fastest > 0.0:
        return list(current)
    if angle_limit_rad is not None and not angle_limit_rad >= 0.5 * math.pi - 1e-12:
        raise ValueError(f"angle_limit_rad must be >= pi/2, got {angle_limit_rad!r}")
    stationary = stationary_ratio * fastest
    return [
        reference if speed <= stationary
        else _nearest_axle_equivalent_float(math.atan2(v, u), reference, angle_limit_rad)
        for (u, v), speed, reference in zip(velocities, speeds, current)
    ]


def _nearest_axle_equivalent_float(angle: float, reference: float,
                                   angle_limit_rad: float | None) -> float:
    """:func:`nearest_axle_equivalent` for one finite angle, the limit (if any) already
    checked to be >= pi/2; round() rounds half to even as np.round does."""
    turns = float(round((reference - angle) / math.pi))
    if angle_limit_rad is not None:
        lowest = math.ceil((-angle_limit_rad - angle) / math.pi - 1e-12)
        highest = math.floor((angle_limit_rad - angle) / math.pi + 1e-12)
        turns = min(max(turns, lowest), highest)
    return angle + math.pi * turns


def _steering_angles_from_twist_arrays(
    twist: npt.ArrayLike, points: FloatArray, current: FloatArray,
    angle_limit_rad: float | None, stationary_ratio: float,
) -> FloatArray:
    """:func:`steering_angles_from_twist` in numpy (any values, NaN included)."""
    velocity = point_velocity(twist, points)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    fastest = float(np.max(speed)) if speed.size else 0.0
    if not fastest > 0.0:
        return current.copy()
    wanted = np.arctan2(velocity[:, 1], velocity[:, 0])
    chosen = nearest_axle_equivalent(wanted, current, angle_limit_rad=angle_limit_rad)
    at_icr = speed <= stationary_ratio * fastest
    return np.where(at_icr, current, chosen)


def steering_angles_from_motion(
    front_wheel_angle_rad: float,
    curvature_per_m: float,
    positions_m: npt.ArrayLike,
    current_angles_rad: npt.ArrayLike,
    *,
    angle_limit_rad: float | None = None,
) -> FloatArray:
    """Steering angles for the motion "M moves along phi at unit speed, omega = sigma".

    Each wheel's rolling direction is ``v_i = (cos phi, sin phi) + sigma z x r_i``, so all
    axles pass through the ICR ``(-sin phi, cos phi) / sigma`` without that point ever being
    computed: sigma = 0 gives parallel wheels with no special case.

    Args:
        front_wheel_angle_rad: phi (rad, relative to body x).
        curvature_per_m: sigma (1/m).
        positions_m: wheel contact points ``(N, 2)`` (m, base frame, M at the origin).
        current_angles_rad: present angles ``(N,)`` (rad) for the modulo-pi choice.
        angle_limit_rad: optional steering angle limit (rad, >= pi/2).

    Returns:
        The steering angles ``(N,)`` (rad).
    """
    points = _as_positions(positions_m)
    current = _as_angles(current_angles_rad, len(points), "current_angles_rad")
    return np.array(steering_angles_from_motion_floats(
        front_wheel_angle_rad, curvature_per_m, WheelLayout.of(points), current.tolist(),
        angle_limit_rad=angle_limit_rad))


def steering_angles_from_motion_floats(
    front_wheel_angle_rad: float,
    curvature_per_m: float,
    layout: WheelLayout,
    current_angles_rad: Sequence[float],
    *,
    angle_limit_rad: float | None = None,
) -> list[float]:
    """:func:`steering_angles_from_motion` on floats and a :class:`WheelLayout` (its body):
    the angles (rad) as a list, without arrays for finite values (every command)."""
    current = [float(angle) for angle in current_angles_rad]
    if len(current) != len(layout.points_m):
        raise ValueError(f"current_angles_rad must have one angle per wheel "
                         f"({len(layout.points_m)}), got {len(current)}")
    # twist_from_motion(phi, sigma, 1.0), whose products by 1.0 are exact
    twist = [math.cos(front_wheel_angle_rad), math.sin(front_wheel_angle_rad),
             float(curvature_per_m)]
    if _all_finite(twist, current, *layout.points_m):
        return _steering_angles_from_twist_floats(twist, layout.points_m, current,
                                                  angle_limit_rad, 1e-9)
    return _steering_angles_from_twist_arrays(
        np.array(twist), np.array(layout.points_m, dtype=float).reshape(-1, 2),
        np.array(current), angle_limit_rad, 1e-9).tolist()


def rigid_motion_constraint_matrix(
    angles_rad: npt.ArrayLike, positions_m: npt.ArrayLike
) -> FloatArray:
    """Each wheel's no-lateral-slip constraint on the twist at M, ``(N, 3)``.

    Row i is ``l_i^T [I | z x r_i]`` with ``l_i = (-sin a_i, cos a_i)`` the wheel's lateral
    direction, so ``C @ twist`` is the lateral slip velocity of each wheel (m/s).
    """
    points = _as_positions(positions_m)
    angles = _as_angles(angles_rad, len(points), "angles_rad")
    cos_a, sin_a = np.cos(angles), np.sin(angles)
    return np.column_stack([-sin_a, cos_a, points[:, 0] * cos_a + points[:, 1] * sin_a])


def length_scale_m(points: Sequence[Sequence[float]]) -> float:
    """The RMS distance of ``points`` (``(x, y)`` floats, m) from their centroid, or 1.0 when
    they coincide: the length that puts a twist's rotation on the scale of its translation.
    Plain floats, summed in the order numpy's mean would (a few wheels, every sample)."""
    count = len(points)
    if count == 0:
        return 1.0
    mean_x = sum(point[0] for point in points) / count
    mean_y = sum(point[1] for point in points) / count
    squared = sum((x - mean_x) ** 2 + (y - mean_y) ** 2 for x, y in points) / count
    scale = math.sqrt(squared)
    return scale if scale > 1e-9 else 1.0


def _scaled_rows(angles: FloatArray, points: FloatArray) -> tuple[list[tuple[float, ...]], float]:
    """:func:`rigid_motion_constraint_matrix` with its rotation column divided by the length
    scale, as rows of floats (its numpy form costs more than the SVD on three wheels)."""
    point_floats = points.tolist()
    scale = length_scale_m(point_floats)
    return _scaled_rows_floats(angles.tolist(), point_floats, scale), scale


def _scaled_rows_floats(angles: Sequence[float], points: Sequence[Sequence[float]],
                        scale: float) -> list[tuple[float, float, float]]:
    """The rows of :func:`_scaled_rows` from float angles (rad), points (m) and their
    length scale (m)."""
    rows = []
    for (x, y), angle in zip(points, angles):
        cos_a, sin_a = math.cos(angle), math.sin(angle)
        rows.append((-sin_a, cos_a, (x * cos_a + y * sin_a) / scale))
    return rows


def _scaled_svd(
    angles_rad: npt.ArrayLike, positions_m: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, float]:
    """Singular values (padded to three), V^T and the length scale of the scaled matrix."""
    points = _as_positions(positions_m)
    angles = _as_angles(angles_rad, len(points), "angles_rad")
    rows, scale = _scaled_rows(angles, points)
    constraint = np.array(rows, dtype=float).reshape(-1, 3)
    _, singular, vt = np.linalg.svd(constraint, full_matrices=True)
    padded = np.zeros(3)
    padded[: singular.size] = singular
    return padded, vt, scale


_CLOSED_FORM_MIN_GAP = 1e-3
"""Least gap ``(lambda_2 - lambda_3) / lambda_1`` between the eigenvalues of ``C.T @ C`` that
:func:`_least_singular_floats` accepts. Its null vector then carries a rounding error of
about eps * lambda_1 / gap <= 2e-13, as does LAPACK's singular vector (about eps * s_1 /
(s_2 - s_3), and s_2 - s_3 >= gap * s_1 / 2): the two agree to ~1e-12. Closer eigenvalues
(two wheels' rows alike, rank below two) go to the SVD, whose vector there is as arbitrary."""


def _least_singular_floats(
    rows: Sequence[tuple[float, ...]],
) -> tuple[float, tuple[float, float, float]] | None:
    """The smallest singular value of the (N, 3) matrix ``rows`` (N >= 3) and its right
    singular vector (unit, sign arbitrary as LAPACK's), in closed form: the least
    eigenvalue of the 3x3 ``G = C.T @ C`` (trigonometric formula), its eigenvector as the
    largest cross product of two rows of ``G - lambda_3 I``, and the singular value as
    ``|C v|`` (accurate near 0, where the square root of lambda_3 is not). None when the
    eigenvalues are too close (:data:`_CLOSED_FORM_MIN_GAP`) or a value is not finite."""
    if len(rows) < 3:
        return None
    g00 = g01 = g02 = g11 = g12 = g22 = 0.0
    for r0, r1, r2 in rows:
        g00 += r0 * r0
        g01 += r0 * r1
        g02 += r0 * r2
        g11 += r1 * r1
        g12 += r1 * r2
        g22 += r2 * r2
    mean = (g00 + g11 + g22) / 3.0
    b00, b11, b22 = g00 - mean, g11 - mean, g22 - mean
    off = g01 * g01 + g02 * g02 + g12 * g12
    spread = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0)
    if not (math.isfinite(spread) and spread > 0.0):
        return None
    det_b = (b00 * (b11 * b22 - g12 * g12) - g01 * (g01 * b22 - g12 * g02)
             + g02 * (g01 * g12 - b11 * g02))
    half_det = min(max(det_b / (2.0 * spread ** 3), -1.0), 1.0)
    angle = math.acos(half_det) / 3.0
    largest = mean + 2.0 * spread * math.cos(angle)
    least = mean + 2.0 * spread * math.cos(angle + 2.0 * math.pi / 3.0)
    middle = 3.0 * mean - largest - least
    if not middle - least >= _CLOSED_FORM_MIN_GAP * largest:
        return None
    a0 = (g00 - least, g01, g02)
    a1 = (g01, g11 - least, g12)
    a2 = (g02, g12, g22 - least)
    best, best_norm = (0.0, 0.0, 0.0), 0.0
    for u, w in ((a0, a1), (a0, a2), (a1, a2)):
        cross = (u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                 u[0] * w[1] - u[1] * w[0])
        norm = math.sqrt(cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2])
        if norm > best_norm:
            best, best_norm = cross, norm
    if not best_norm > 0.0:
        return None
    vector = (best[0] / best_norm, best[1] / best_norm, best[2] / best_norm)
    residual = math.sqrt(sum((r0 * vector[0] + r1 * vector[1] + r2 * vector[2]) ** 2
                             for r0, r1, r2 in rows))
    return residual, vector


def _least_singular(
    angles_rad: npt.ArrayLike, positions_m: npt.ArrayLike
) -> tuple[float, tuple[float, float, float], float]:
    """(smallest singular value, its right singular vector, length scale) of the scaled
    constraint matrix: closed form where it is accurate, else the SVD (``_scaled_svd``)."""
    points = _as_positions(positions_m)
    angles = _as_angles(angles_rad, len(points), "angles_rad")
    rows, scale = _scaled_rows(angles, points)
    least, vector = _least_singular_of_rows(rows)
    return least, vector, scale


def _least_singular_of_rows(
    rows: list[tuple[float, float, float]],
) -> tuple[float, tuple[float, float, float]]:
    """(smallest singular value, its right singular vector) of the scaled constraint rows:
    closed form where it is accurate, else the SVD (as ``_scaled_svd``, zero-padded to three
    singular values)."""
    closed = _least_singular_floats(rows)
    if closed is not None:
        return closed
    constraint = np.array(rows, dtype=float).reshape(-1, 3)
    _, singular, vt = np.linalg.svd(constraint, full_matrices=True)
    v0, v1, v2 = vt[2].tolist()
    return (float(singular[2]) if singular.size > 2 else 0.0), (v0, v1, v2)


def rigid_motion_inconsistency(angles_rad: npt.ArrayLike, positions_m: npt.ArrayLike) -> float:
    """How far steering angles are from admitting any rigid motion (dimensionless).

    The smallest singular value of the constraint matrix with its rotation column divided
    by the wheels' RMS distance from their centroid: 0 when some non-zero twist slips no
    wheel, about 1 when every motion makes the wheels slip as much as they move.
    """
    least, _, _ = _least_singular(angles_rad, positions_m)
    return max(0.0, least)


def icr_from_steering(angles_rad: npt.ArrayLike, positions_m: npt.ArrayLike) -> IcrEstimate:
    """Least-squares intersection of the wheels' axle lines.

    Args:
        angles_rad: measured steering angles ``(N,)`` (rad, relative to body x).
        positions_m: wheel contact points ``(N, 2)`` (m, base frame).

    Returns:
        An :class:`IcrEstimate`; ``point_m`` is None when the axles are parallel.
    """
    points = _as_positions(positions_m)
    angles = _as_angles(angles_rad, len(points), "angles_rad")
    inconsistency = rigid_motion_inconsistency(angles, points)
    normals = np.column_stack([np.cos(angles), np.sin(angles)])
    offsets = np.sum(normals * points, axis=1)
    singular = np.linalg.svd(normals, compute_uv=False)
    if singular.size < 2 or singular[1] <= 1e-9 * singular[0]:
        return IcrEstimate(point_m=None, residual_m=0.0, inconsistency=inconsistency)
    point, *_ = np.linalg.lstsq(normals, offsets, rcond=None)
    residual = float(np.sqrt(np.mean((normals @ point - offsets) ** 2)))
    return IcrEstimate(point_m=point, residual_m=residual, inconsistency=inconsistency)


def motion_from_steering(
    angles_rad: npt.ArrayLike,
    positions_m: npt.ArrayLike,
    *,
    reference_angle_rad: float | None = None,
) -> MotionEstimate:
    """The (phi, sigma) whose velocity field best matches measured steering angles.

    The twist is the constraint matrix's least-significant right singular vector, so it
    needs no ICR and is well defined for straight motion. The twist and its negative are the
    same motion travelled the other way, ``(phi + pi, -sigma)``; the one with phi within
    pi/2 of ``reference_angle_rad`` (default: the first wheel's angle, i.e. M's) is returned.

    Args:
        angles_rad: measured steering angles ``(N,)`` (rad).
        positions_m: wheel contact points ``(N, 2)`` (m, base frame, M at the origin).
        reference_angle_rad: direction of travel to prefer (rad).

    Returns:
        A :class:`MotionEstimate`.
    """
    points = _as_positions(positions_m)
    angles = _as_angles(angles_rad, len(points), "angles_rad")
    phi, sigma, inconsistency, twist = motion_from_steering_floats(
        angles.tolist(), WheelLayout.of(points), reference_angle_rad=reference_angle_rad)
    return MotionEstimate(
        front_wheel_angle_rad=phi,
        curvature_per_m=sigma,
        inconsistency=inconsistency,
        unit_twist=np.array(twist),
    )


def motion_from_steering_floats(
    angles_rad: Sequence[float],
    layout: WheelLayout,
    *,
    reference_angle_rad: float | None = None,
) -> tuple[float, float, float, tuple[float, float, float]]:
    """:func:`motion_from_steering` on float angles (rad) and a :class:`WheelLayout`, as
    ``(phi_rad, sigma_per_m, inconsistency, unit_twist)``; the one body of that function,
    without its arrays (every joint-state sample). Raises ValueError as it does."""
    if len(angles_rad) != len(layout.points_m):
        raise ValueError(f"angles_rad must have one angle per wheel ({len(layout.points_m)}), "
                         f"got {len(angles_rad)}")
    scale = layout.length_scale_m
    least, vector = _least_singular_of_rows(
        _scaled_rows_floats(angles_rad, layout.points_m, scale))
    reference = (float(angles_rad[0]) if reference_angle_rad is None
                 else float(reference_angle_rad))
    phi, sigma, twist = _motion_from_twist_floats(vector[0], vector[1], vector[2] / scale,
                                                  reference, scale)
    return phi, sigma, max(0.0, least), twist


def motion_from_twist(
    twist: npt.ArrayLike, *, reference_angle_rad: float, length_scale_m: float = 1.0
) -> tuple[float, float, FloatArray]:
    """The control layer's (phi, sigma) of a twist at M: the inverse of twist_from_motion.

    A twist and its negative set the same axles (the motion travelled the other way), so
    the one whose phi lies within pi/2 of ``reference_angle_rad`` is taken, and phi is
    written within pi of the reference (no 2 pi jumps).

    Args:
        twist: ``(v_x, v_y, omega)`` at M (m/s, m/s, rad/s, base frame), not zero.
        reference_angle_rad: the front-wheel angle to stay near (rad, body frame).
        length_scale_m: a rotation about M itself (sigma infinite) is one whose speed of M
            is below 1e-12 of ``|omega| * length_scale_m`` (m).

    Returns:
        ``(phi_rad, sigma_per_m, oriented_twist)``: sigma = omega / |v_M| of the twist
        oriented along phi (+-inf for a rotation about M, phi then the reference).
    """
    vx, vy, omega = np.asarray(twist, dtype=float).reshape(3).tolist()
    phi, sigma, oriented = _motion_from_twist_floats(vx, vy, omega, float(reference_angle_rad),
                                                     float(length_scale_m))
    return phi, sigma, np.array(oriented)


def _motion_from_twist_floats(
    vx: float, vy: float, omega: float, reference: float, length_scale: float
) -> tuple[float, float, tuple[float, float, float]]:
    """:func:`motion_from_twist` on floats (m/s, m/s, rad/s; rad; m)."""
    if vx * math.cos(reference) + vy * math.sin(reference) < 0.0:
        vx, vy, omega = -vx, -vy, -omega
    speed = math.hypot(vx, vy)
    if speed <= 1e-12 * abs(omega) * length_scale:
        phi = reference
        sigma = math.copysign(math.inf, omega)
    else:
        heading = math.atan2(vy, vx)
        phi = heading + 2.0 * math.pi * round((reference - heading) / (2.0 * math.pi))
        sigma = omega / speed
    return float(phi), float(sigma), (vx, vy, omega)


def icr_from_twist(twist: npt.ArrayLike) -> FloatArray | None:
    """Where a twist's velocity field vanishes, ``(-v_y, v_x) / omega`` (m, base frame).

    Args:
        twist: ``(v_x, v_y, omega)`` at M (m/s, m/s, rad/s, base frame).

    Returns:
        The ICR, or None for a translation (omega = 0: the ICR at infinity).
    """
    vx, vy, omega = (float(value) for value in np.asarray(twist, dtype=float).reshape(3))
    if omega == 0.0:
        return None
    return np.array([-vy / omega, vx / omega])


def splay_angles(
    positions_m: npt.ArrayLike,
    current_angles_rad: npt.ArrayLike | None = None,
    *,
    angle_limit_rad: float | None = None,
) -> FloatArray:
    """Steering angles that admit no rigid motion: each wheel rolls radially from the centroid.

    With ``d_i = r_i - c`` (c the centroid of the wheels, so ``sum d_i = 0``) every axle is
    the line ``d_i . (p - c) = |d_i|^2``. A common point q would give
    ``0 = sum d_i . q = sum |d_i|^2 > 0``, so no finite ICR exists; parallel axles would need
    every ``d_i`` parallel, i.e. collinear wheels. Hence for three or more non-collinear
    wheels the only twist that slips no wheel is zero and the passive vehicle cannot move.

    Args:
        positions_m: wheel contact points ``(N, 2)`` (m, base frame).
        current_angles_rad: present angles for the modulo-pi choice (default zeros).
        angle_limit_rad: optional steering angle limit (rad, >= pi/2).

    Returns:
        The splay angles ``(N,)`` (rad); a wheel at the centroid keeps its current angle.
    """
    points = _as_positions(positions_m)
    current = (
        np.zeros(len(points))
        if current_angles_rad is None
        else _as_angles(current_angles_rad, len(points), "current_angles_rad")
    )
    radial = points - points.mean(axis=0)
    wanted = np.arctan2(radial[:, 1], radial[:, 0])
    chosen = nearest_axle_equivalent(wanted, current, angle_limit_rad=angle_limit_rad)
    at_centroid = np.hypot(radial[:, 0], radial[:, 1]) <= 1e-9 * length_scale_m(points.tolist())
    return np.where(at_centroid, current, chosen)


def is_immobilising(
    angles_rad: npt.ArrayLike, positions_m: npt.ArrayLike, *, tolerance: float = 1e-3
) -> bool:
    """True when no rigid motion satisfies every wheel's no-slip constraint.

    Args:
        angles_rad: steering angles ``(N,)`` (rad).
        positions_m: wheel contact points ``(N, 2)`` (m, base frame).
        tolerance: the least :func:`rigid_motion_inconsistency` accepted as proof
            (dimensionless); the check is margin-aware, not a floating-point accident.
    """
    return rigid_motion_inconsistency(angles_rad, positions_m) > tolerance


def clipped_angles(angles_rad: Sequence[float], limit_rad: float) -> list[float]:
    """``np.clip(angles, -limit, limit)`` (rad) on plain floats, NaN kept: for the few wheels
    of a per-step caller, where np.clip's per-call cost is most of the work."""
    return [min(max(angle, -limit_rad), limit_rad) for angle in angles_rad]


def limit_steering_angles(angles_rad: npt.ArrayLike, max_angle_rad: float) -> LimitedAngles:
    """Clip steering angles to ``[-max_angle_rad, max_angle_rad]``.

    Args:
        angles_rad: wanted angles (rad).
        max_angle_rad: the symmetric limit (rad, > 0).

    Raises:
        ValueError: if ``max_angle_rad`` is not positive.
    """
    if not max_angle_rad > 0.0:
        raise ValueError(f"max_angle_rad must be > 0, got {max_angle_rad!r}")
    # Plain floats: a few wheels, every plant step (np.clip's per-call cost dominates).
    wanted = np.asarray(angles_rad, dtype=float).reshape(-1).tolist()
    limited = clipped_angles(wanted, max_angle_rad)
    return LimitedAngles(angles_rad=np.array(limited, dtype=float),
                         is_limited=np.array([new != old for new, old in zip(limited, wanted)],
                                             dtype=bool))


def limit_steering_rates(
    target_angles_rad: npt.ArrayLike,
    current_angles_rad: npt.ArrayLike,
    *,
    max_rate_rad_per_s: float,
    dt_s: float,
) -> LimitedAngles:
    """Move each wheel toward its target by at most ``max_rate_rad_per_s * dt_s``.

    Args:
        target_angles_rad: wanted angles (rad).
        current_angles_rad: present angles (rad), same length.
        max_rate_rad_per_s: steering speed limit (rad/s, > 0).
        dt_s: time step (s, >= 0).

    Raises:
        ValueError: for a non-positive rate, a negative step or mismatched lengths.
    """
    if not max_rate_rad_per_s > 0.0:
        raise ValueError(f"max_rate_rad_per_s must be > 0, got {max_rate_rad_per_s!r}")
    if not dt_s >= 0.0:
        raise ValueError(f"dt_s must be >= 0, got {dt_s!r}")
    target = np.asarray(target_angles_rad, dtype=float).reshape(-1)
    current = _as_angles(current_angles_rad, target.size, "current_angles_rad")
    step = max_rate_rad_per_s * dt_s
    # Plain floats, as limit_steering_angles.
    changes = [wanted - now for wanted, now in zip(target.tolist(), current.tolist())]
    limited = [now + min(max(change, -step), step)
               for now, change in zip(current.tolist(), changes)]
    return LimitedAngles(angles_rad=np.array(limited, dtype=float),
                         is_limited=np.array([abs(change) > step for change in changes],
                                             dtype=bool))
