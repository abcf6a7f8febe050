"""What both vehicles' path-following laws share: Frenet state, travel sign, limit flags.

Notation (module-wide): s is arc length along the guiding path (m), y the signed distance
from it (m, + = left), theta the heading error (rad), c = c_c(s) the path curvature (1/m),
g = dc/ds (1/m^2) and d = 1 - c*y the distance factor. eta is the path length travelled
(eta-dot = |s-dot|) and ' = d/d(eta): the laws are designed in eta so that the closed loop
is the same linear system whatever the speed profile.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

import numpy as np

__all__ = [
    "PathLaw",
    "LimitFlag",
    "check_approach_angle",
    "FrenetState",
    "frenet_state",
    "wrap_angle",
    "travel_sign",
    "safe_distance_factor",
    "distance_factor_and_sign_scalar",
    "linearizing_curvature",
    "elastic_auxiliary_input",
    "flag_where",
    "scalar_or_array",
    "approach_direction",
]


class PathLaw(str, enum.Enum):
    """Which law turns the wheelchair toward its path (the Scooter has only the first)."""

    LINEARIZING = "linearizing"
    """Input-output linearization: y'' = u exactly (``wheelchair_control``, eq. 2.4.3)."""
    LYAPUNOV = "lyapunov"
    """Samson's Lyapunov-based follower: V-dot = -k_v |v| theta^2 on any path, and the
    linearizing law's closed loop to first order (``lyapunov_control``)."""


class LimitFlag(enum.IntFlag):
    """Which guard or saturation acted on a tick (matches ElasticState.LIMIT_* bits).

    DEVIATION (128) and DRIVE_ACCELERATION (256) have no LIMIT_* constant in
    ElasticState.msg (its interface is frozen); ``limits_engaged`` is a uint32 and carries
    them all the same. DRIVE_ACCELERATION: the wheelchair's lag compensation would have
    needed more wheel acceleration than the drive delivers, so its lead was saturated.
    """

    NONE = 0
    TURN_RATE = 1
    LATERAL_ACCELERATION = 2
    STEERING_ANGLE = 4
    STEERING_RATE = 8
    SPEED = 16
    CURVATURE_SINGULARITY = 32
    NO_AUTHORITY = 64
    DEVIATION = 128
    DRIVE_ACCELERATION = 256


@dataclasses.dataclass(frozen=True, slots=True)
class FrenetState:
    """A pose seen from the guiding path (floats, or arrays over N vehicles).

    Attributes:
        s_m: arc length of the projection (m), unwrapped on closed paths.
        lateral_m: y, signed distance from the path (m), + = left.
        heading_error_rad: theta = vehicle heading - path tangent angle, wrapped to (-pi, pi].
        curvature_per_m: c_c at s (1/m).
        curvature_rate_per_m2: g_c = dc_c/ds at s (1/m^2).
        tangent_rad: the path's tangent angle at s (rad, world frame).
    """

    s_m: np.ndarray | float
    lateral_m: np.ndarray | float
    heading_error_rad: np.ndarray | float
    curvature_per_m: np.ndarray | float
    curvature_rate_per_m2: np.ndarray | float
    tangent_rad: np.ndarray | float


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray | float:
    """Wrap an angle to [-pi, pi)."""
    if isinstance(angle_rad, float):
        return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi
    wrapped = (np.asarray(angle_rad) + math.pi) % (2.0 * math.pi) - math.pi
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def frenet_state(path, x_m, y_m, yaw_rad, *, s_hint_m=None) -> FrenetState:
    """Project a world pose (path frame) onto ``path`` (a GuidePath) and form the Frenet state.

    Args:
        path: the guiding path.
        x_m, y_m: position of the tracked point in the path's frame (m).
        yaw_rad: heading of the vehicle body in the path's frame (rad).
        s_hint_m: the previous arc length, for the warm-started local projection.
    """
    projection = path.project(x_m, y_m, s_hint_m=s_hint_m)
    sample = projection.sample
    if isinstance(yaw_rad, float) and isinstance(sample.tangent_rad, float):
        heading_error = wrap_angle(yaw_rad - sample.tangent_rad)
    else:
        heading_error = wrap_angle(np.asarray(yaw_rad) - sample.tangent_rad)
    return FrenetState(
        s_m=projection.s_m,
        lateral_m=projection.lateral_m,
        heading_error_rad=heading_error,
        curvature_per_m=sample.curvature_per_m,
        curvature_rate_per_m2=sample.curvature_rate_per_m2,
        tangent_rad=sample.tangent_rad,
    )


def travel_sign(speed_mps, direction_cos) -> np.ndarray:
    """s' = sign(v*cos(theta)/d) with d > 0: +1 when progressing along s, -1 when backing.

    At v = 0 (or cos = 0) the sign is the one the vehicle would have moving forward, and +1
    when even that is undefined, so that y' and the laws stay defined at standstill.
    """
    moving = np.sign(np.asarray(speed_mps) * direction_cos)
    if np.ndim(moving) and moving.all():
        return moving  # the common case: every vehicle moves (np.where costs ~10 numpy ops)
    forward = np.sign(direction_cos)
    return np.where(moving != 0, moving, np.where(forward != 0, forward, 1.0))


def safe_distance_factor(curvature_per_m, lateral_m, minimum: float):
    """d = 1 - c*y, clamped below at ``minimum`` > 0; and whether the clamp acted.

    d -> 0 at the path's centre of curvature, where the Frenet frame is undefined and every
    law divides by d. A true nearest-point projection always has d > 0, so the clamp only
    acts within ``minimum / |c|`` of the centre.
    """
    distance_factor = 1.0 - np.asarray(curvature_per_m) * lateral_m
    engaged = distance_factor < minimum
    return np.maximum(distance_factor, minimum), engaged


def distance_factor_and_sign_scalar(curvature_per_m: float, lateral_m: float,
                                    speed_mps: float, direction_cos: float,
                                    minimum: float) -> tuple[float, bool, float]:
    """:func:`safe_distance_factor` and :func:`travel_sign` for one vehicle in floats (the
    laws' scalar fast paths): (d clamped at ``minimum``, whether the clamp acted, sign)."""
    distance_factor = 1.0 - curvature_per_m * lateral_m
    engaged = distance_factor < minimum
    if engaged:
        distance_factor = minimum
    moving = speed_mps * direction_cos
    sign = (1.0 if moving > 0.0 else -1.0 if moving < 0.0
            else 1.0 if direction_cos > 0.0 else -1.0 if direction_cos < 0.0 else 1.0)
    return distance_factor, engaged, sign


def linearizing_curvature(lateral_m, direction_rad, curvature_per_m, curvature_rate_per_m2,
                          distance_factor, u, *, direction_cos_sin=None):
    """Curvature the tracked point's own path must have so that y'' = u in path length.

    With psi the angle between the point's velocity and the path tangent (the wheelchair's
    theta; the Scooter's theta + front_wheel_angle), and kappa the curvature of the point's
    path, y'' = kappa d^2/cos^3(psi) - c d (1 + sin^2 psi)/cos^2(psi) - g y tan(psi)
    (eqs. 2.4.2 and 4.3.2). Solved for kappa, with the 1/cos(psi) factors cancelled so the
    result stays finite at psi = +-90 deg:
        kappa = u cos^3/d^2 + c cos (1 + sin^2)/d + g y sin cos^2/d^2.

    Args:
        lateral_m: y (m). direction_rad: psi (rad). curvature_per_m: c (1/m).
        curvature_rate_per_m2: g (1/m^2). distance_factor: d = 1 - c*y (> 0).
        u: the wanted y'' (1/m).
        direction_cos_sin: (cos(psi), sin(psi)) when the caller has them already (the same
            numbers, not computed twice); None: computed here.

    Returns:
        kappa (1/m); the wheelchair's turn rate is v * kappa (eq. 2.4.3).
    """
    if direction_cos_sin is None:
        cos_psi = np.cos(direction_rad)
        sin_psi = np.sin(direction_rad)
    else:
        cos_psi, sin_psi = direction_cos_sin
    d = distance_factor
    # Powers as products: numpy computes an array's x**3 by pow() per element (~25x a
    # multiplication); the results differ from pow's by an ulp at most.
    cos_squared = cos_psi * cos_psi
    d_squared = d * d
    return (u * (cos_squared * cos_psi) / d_squared
            + curvature_per_m * cos_psi * (1.0 + sin_psi * sin_psi) / d
            + curvature_rate_per_m2 * lateral_m * sin_psi * cos_squared / d_squared)


def elastic_auxiliary_input(error, error_slope, user_input, alpha, *, stiffness, damping,
                            input_gain, error_limit=math.inf):
    """The elastic PD law: -(1 - alpha)(k_p sat(e) + k_v e') + alpha k_f input (eq. 3.2.1).

    The sign of the input term is + (the thesis prints -): an input toward +e moves the
    output toward +e. ``sat`` limits the spring term at ``error_limit``.

    Args:
        error: the output e (y in m, or the orientation error in rad).
        error_slope: e' = de/d(eta).
        user_input: F_perp or the handle torque (input units).
        alpha: the elastic factor in [0, 1).
        stiffness, damping, input_gain: k_p, k_v, k_f.

    Returns:
        (e'' wanted, whether the spring saturation acted).
    """
    spring_error = np.clip(error, -error_limit, error_limit)
    saturated = np.abs(error) > error_limit
    # damping = 0 (the callers that scale the damping themselves): the term is 0 for every
    # finite slope, and the slopes are clipped finite, so it is left out.
    restoring = (stiffness * spring_error if damping == 0.0
                 else stiffness * spring_error + damping * error_slope)
    wanted = -(1.0 - alpha) * restoring + alpha * input_gain * user_input
    return wanted, saturated


def flag_where(mask, flag: LimitFlag):
    """``np.where(mask, int(flag), 0)`` as an integer array (or numpy integer for a 0-d
    mask): a guard's bit where it acted. A multiplication, ~5x cheaper than np.where."""
    return np.asarray(mask) * int(flag)


def scalar_or_array(value: Any, kind: type = float) -> Any:
    """A 0-d result as a Python scalar of ``kind``; arrays unchanged."""
    array = np.asarray(value)
    return kind(array) if array.ndim == 0 else array


def approach_direction(speed_mps, lateral_m, distance_factor, sign, *, stiffness, damping,
                       error_limit, max_approach_angle_rad):
    """Where a reaching law should point psi (velocity direction minus tangent) to rejoin.

    The aim is the slope the saturated linear law settles to far from the path,
    y' = -(k_p/k_v) sat(y), no steeper than ``max_approach_angle_rad``, in the direction of
    travel along the path ``sign``. Returned as the heading-like angle psi, turned by pi
    when reversing (v < 0), so ``wrap(target - psi)`` is the correction to apply (rad).
    """
    wanted_slope = -(stiffness / damping) * np.clip(lateral_m, -error_limit, error_limit)
    max_slope = math.tan(max_approach_angle_rad)
    motion_angle = np.arctan2(np.clip(wanted_slope / distance_factor, -max_slope, max_slope),
                              sign)
    return np.where(np.asarray(speed_mps) < 0.0, motion_angle + math.pi, motion_angle)


def check_approach_angle(schema: str, max_approach_angle_rad: float,
                         min_authority_cos: float) -> None:
    """A law's cross-field rule: its largest approach angle must leave it authority.

    Raises:
        ValueError: cos(max_approach_angle_rad) <= min_authority_cos (names ``schema``).
    """
    if math.cos(max_approach_angle_rad) <= min_authority_cos:
        raise ValueError(
            f"{schema}.max_approach_angle_rad ({max_approach_angle_rad}) must keep cos(angle) "
            f"above min_authority_cos ({min_authority_cos})"
        )
