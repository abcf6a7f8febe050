"""Wheel odometry as weighted least squares over every wheel constraint, with fault flags.

Each sample period the fusion differences cumulative encoder angles (rad) against the
previous accepted sample, so a dropped message loses no distance: the next interval is
simply longer. The unknown is the body displacement ``xi = (dx, dy, dtheta)`` over the
interval in exponential coordinates (the twist times dt). For a constant body twist every
body-fixed point moves with a constant body-frame velocity, so each wheel constraint is
*exactly* linear in xi:

- a rolling row (glide wheel or drive wheel): ``u_i . (xi_xy + xi_theta z x r_i) = R d_angle``;
- a no-lateral-slip row (steered wheel at its measured angle, or the wheelchair axle):
  ``l_i . (xi_xy + xi_theta z x r_i) = 0``.

The weighted solution gives xi, its covariance ``(A^T W A)^-1`` from the encoder noise
model, and residuals. The pose is advanced with the SE(2) exponential (exact arc
integration) and its covariance propagated to first order.

Fault rule (Scooter, more rows than unknowns): the weighted residual sum J follows a
chi-square law with ``rows - 3`` degrees of freedom on healthy data, so ``J`` above the
quantile for ``fault_false_alarm_probability`` marks the sample as inconsistent. The
suspect is the constraint whose removal lowers J the most, accepted only when the reduced
set passes its own test (dof - 1) and no other single removal also does (else ambiguous).
A fault is *declared* after ``fault_persistence_samples`` consecutive inconsistent samples,
so with independent noise the declared false-alarm rate is about p ** persistence. Naming
needs two faults to leave different residual patterns; when they nearly coincide (a glide
wheel that barely rolls leaves the other two only each other to disagree with; driving
straight, glide wheel 1 and a front-wheel skid look alike) the fault is flagged but no wheel
is named. The noise model is conservative (a steering angle averaged over the interval is
charged the full single-reading variance), so healthy data fails the test less often than p.
The wheelchair's three rows determine xi exactly, so it has no redundancy to test.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry, glide_wheel_rows
from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.rejection import Rejection, RejectionKind
from epc_ros.core.units import NS_PER_S

__all__ = [
    "WheelchairGeometry",
    "OdometryParameters",
    "OdometryUpdate",
    "EncoderCountTracker",
    "WheelchairOdometry",
    "ScooterOdometry",
    "wheel_speeds_from_twist",
    "twist_from_wheel_speeds",
    "pose_after_displacement",
    "pose_after_displacement_floats",
    "displacement_between",
    "displacement_floats",
    "chi_square_survival",
    "chi_square_threshold",
]

FloatArray = npt.NDArray[np.float64]



@parameter_schema
class WheelchairGeometry:
    """The wheelchair's drive geometry and outline (base frame at the axle midpoint M)."""

    wheel_radius_m: float = parameter(
        0.17, unit="m", minimum=0.0, exclusive_minimum=True, description="Drive wheel radius."
    )
    track_width_m: float = parameter(
        0.56,
        unit="m",
        minimum=0.0,
        exclusive_minimum=True,
        description="Distance between the two drive wheels' contact points.",
    )
    footprint_length_m: float = parameter(
        1.1,
        unit="m",
        minimum=0.0,
        exclusive_minimum=True,
        description="Length of the rectangular outline used for obstacle checks.",
    )
    footprint_width_m: float = parameter(
        0.68,
        unit="m",
        minimum=0.0,
        exclusive_minimum=True,
        description="Width of the rectangular outline used for obstacle checks.",
    )
    reference_point_from_rear_m: float = parameter(
        0.3,
        unit="m",
        minimum=0.0,
        description="How far the reference point M (axle midpoint) lies ahead of the "
        "outline's rear edge.",
    )

    def __post_init__(self) -> None:
        if self.reference_point_from_rear_m > self.footprint_length_m:
            raise ValueError(
                "WheelchairGeometry.reference_point_from_rear_m must be <= footprint_length_m "
                f"({self.footprint_length_m!r}), got {self.reference_point_from_rear_m!r}"
            )

    def footprint_vertices(self) -> FloatArray:
        """Outline corners ``(4, 2)`` (m, base frame, counter-clockwise from front-right)."""
        front = self.footprint_length_m - self.reference_point_from_rear_m
        rear = -self.reference_point_from_rear_m
        half = 0.5 * self.footprint_width_m
        return np.array([[front, -half], [front, half], [rear, half], [rear, -half]])

    def wheel_positions(self) -> FloatArray:
        """Drive wheel contact points ``(2, 2)``: left (+y) then right (m, base frame)."""
        half = 0.5 * self.track_width_m
        return np.array([[0.0, half], [0.0, -half]])


def wheel_speeds_from_twist(
    geometry: WheelchairGeometry, speed_mps: float, yaw_rate_rad_per_s: float
) -> tuple[float, float]:
    """Drive wheel angular speeds for a unicycle motion (thesis eq. 2.3.4).

    Args:
        geometry: the wheelchair geometry.
        speed_mps: forward speed of M (m/s).
        yaw_rate_rad_per_s: yaw rate (rad/s, CCW +).

    Returns:
        ``(left, right)`` wheel angular speeds (rad/s, + rolls forward).
    """
    half = 0.5 * geometry.track_width_m
    left = (speed_mps - yaw_rate_rad_per_s * half) / geometry.wheel_radius_m
    right = (speed_mps + yaw_rate_rad_per_s * half) / geometry.wheel_radius_m
    return left, right


def twist_from_wheel_speeds(
    geometry: WheelchairGeometry, left_rad_per_s: float, right_rad_per_s: float
) -> tuple[float, float]:
    """Forward speed (m/s) and yaw rate (rad/s) from the drive wheels' angular speeds."""
    radius = geometry.wheel_radius_m
    speed = 0.5 * radius * (left_rad_per_s + right_rad_per_s)
    yaw_rate = radius * (right_rad_per_s - left_rad_per_s) / geometry.track_width_m
    return speed, yaw_rate


@parameter_schema
class OdometryParameters:
    """Noise model, plausibility limits and fault test of the odometry fusion."""

    encoder_increment_std_rad: float = parameter(
        1e-3,
        unit="rad",
        minimum=0.0,
        exclusive_minimum=True,
        description="Standard deviation of one wheel's angle increment between consecutive "
        "samples (quantisation and noise; a 4096-count encoder gives about 6e-4).",
    )
    lateral_slip_std_mps: float = parameter(
        0.005,
        unit="m/s",
        minimum=0.0,
        exclusive_minimum=True,
        description="Standard deviation of a rolling wheel's lateral slip velocity, the "
        "uncertainty of each no-lateral-slip constraint.",
    )
    steering_angle_std_rad: float = parameter(
        0.005,
        unit="rad",
        minimum=0.0,
        description="Standard deviation of a measured steering angle (Scooter).",
    )
    max_wheel_speed_rad_per_s: float = parameter(
        100.0,
        unit="rad/s",
        minimum=0.0,
        exclusive_minimum=True,
        description="Encoder increments implying a faster wheel are rejected as glitches.",
    )
    max_sample_gap_s: float = parameter(
        0.5,
        unit="s",
        minimum=0.0,
        exclusive_minimum=True,
        description="Longer intervals are still integrated (no distance is lost) but are "
        "left out of the fault test, whose constant-twist model they stretch too far.",
    )
    fault_false_alarm_probability: float = parameter(
        1e-3,
        minimum=0.0,
        maximum=0.5,
        exclusive_minimum=True,
        description="Per-sample probability that healthy data fails the chi-square residual "
        "test (sets the test threshold).",
    )
    fault_persistence_samples: int = parameter(
        3,
        minimum=1,
        description="Consecutive inconsistent samples needed to declare a wheel fault.",
    )
    exclude_suspect_constraint: bool = parameter(
        True,
        description="On an inconsistent sample with an identified suspect, fuse without it.",
    )
    rebaseline_after_rejections: int = parameter(
        5,
        minimum=1,
        description="After this many consecutive rejected (finite) samples the newest one "
        "becomes the new baseline, accepting the loss of that interval's distance.",
    )
    encoder_counts_per_revolution: int = parameter(
        0,
        minimum=0,
        description="Wheelchair drive encoders: counts per wheel revolution of readings that "
        "are whole counts (floor); the angle is then tracked inside the count "
        "(EncoderCountTracker). 0: the readings are taken as exact angles.",
    )
    encoder_speed_time_constant_s: float = parameter(
        0.05,
        unit="s",
        minimum=0.0,
        exclusive_minimum=True,
        description="Smoothing time constant of the wheel speed the count tracker predicts "
        "with (only with encoder_counts_per_revolution > 0).",
    )


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class OdometryUpdate:
    """The outcome of one odometry sample.

    Attributes:
        ok: True when this sample's interval was fused; False for rejected data (the state
            did not advance) and for the first sample, which only sets the baseline.
        reason: why the sample was rejected, or a note on an accepted one ('' otherwise).
        stamp_ns: the sample's stamp (ns).
        pose: ``(x_m, y_m, yaw_rad)`` of M in the odometry frame.
        twist: ``(v_x, v_y, omega)`` at M over the last fused interval (m/s, m/s, rad/s,
            base frame).
        pose_covariance: 3x3 covariance of ``pose``.
        twist_covariance: 3x3 covariance of ``twist``.
        residuals: each constraint's residual divided by its standard deviation (empty when
            the sample was not fused).
        chi_square: the weighted residual sum J of the fused constraints.
        chi_square_threshold: the test threshold for this sample (inf when not testable).
        is_inconsistent: this sample failed the residual test.
        is_fault_detected: the test has failed on enough consecutive samples.
        suspect_constraint: index (into ``constraint_labels``) of the constraint whose
            removal explains the inconsistency, or None.
        suspect_wheel: the glide (or drive) wheel index when the suspect is a rolling
            constraint, else None.
        is_suspect_excluded: the fused estimate left the suspect constraint out.
        rejection: the kind of refusal for rejected data; None when fused and for the first
            sample (which only sets the baseline).
    """

    ok: bool
    reason: str
    stamp_ns: int
    pose: FloatArray
    twist: FloatArray
    pose_covariance: FloatArray
    twist_covariance: FloatArray
    residuals: FloatArray
    chi_square: float
    chi_square_threshold: float
    is_inconsistent: bool
    is_fault_detected: bool
    suspect_constraint: int | None
    suspect_wheel: int | None
    is_suspect_excluded: bool
    rejection: RejectionKind | None = None


def _exp_coefficients(theta: float) -> tuple[float, float, float, float]:
    """sin(t)/t, (1 - cos t)/t and their derivatives, without a singularity at t = 0."""
    if abs(theta) < 1e-3:
        t2 = theta * theta
        return (
            1.0 - t2 / 6.0 + t2 * t2 / 120.0,
            theta / 2.0 - theta * t2 / 24.0,
            -theta / 3.0 + theta * t2 / 30.0,
            0.5 - t2 / 8.0,
        )
    sin_t, cos_t = math.sin(theta), math.cos(theta)
    return (
        sin_t / theta,
        (1.0 - cos_t) / theta,
        (theta * cos_t - sin_t) / (theta * theta),
        (theta * sin_t - 1.0 + cos_t) / (theta * theta),
    )


def pose_after_displacement(pose: npt.ArrayLike, displacement: npt.ArrayLike) -> FloatArray:
    """Apply a body displacement, exactly as a constant twist over the interval would.

    Args:
        pose: ``(x_m, y_m, yaw_rad)`` in the world (odometry) frame.
        displacement: ``xi = (dx_m, dy_m, dyaw_rad)``, the body twist times the interval,
            in the base frame at the start of the interval (exponential coordinates).

    Returns:
        The new pose ``pose * exp(xi)``; the yaw is not wrapped (continuous).
    """
    return np.array(pose_after_displacement_floats(
        np.asarray(pose, dtype=float).reshape(3).tolist(),
        np.asarray(displacement, dtype=float).reshape(3).tolist()))


def pose_after_displacement_floats(pose: Sequence[float], displacement: Sequence[float]
                                   ) -> tuple[float, float, float]:
    """:func:`pose_after_displacement` on plain floats (for per-step callers: no arrays)."""
    x, y, yaw = pose
    dx, dy, dyaw = displacement
    sinc, cosc, _, _ = _exp_coefficients(dyaw)
    forward = sinc * dx - cosc * dy
    left = cosc * dx + sinc * dy
    cos_y, sin_y = math.cos(yaw), math.sin(yaw)
    return (x + cos_y * forward - sin_y * left, y + sin_y * forward + cos_y * left, yaw + dyaw)


def displacement_between(pose_from: npt.ArrayLike, pose_to: npt.ArrayLike) -> FloatArray:
    """The body displacement xi with ``pose_after_displacement(pose_from, xi) == pose_to``.

    The SE(2) logarithm; the yaw change is taken as given (not wrapped), so turns of more
    than pi within one interval are kept.
    """
    x0, y0, yaw0 = np.asarray(pose_from, dtype=float).reshape(3).tolist()
    x1, y1, yaw1 = np.asarray(pose_to, dtype=float).reshape(3).tolist()
    return np.array(displacement_floats((x0, y0, yaw0), (x1, y1, yaw1)))


def displacement_floats(pose_from: tuple[float, float, float],
                        pose_to: tuple[float, float, float]) -> tuple[float, float, float]:
    """:func:`displacement_between` on plain floats (for per-step callers: no arrays)."""
    x0, y0, yaw0 = pose_from
    x1, y1, yaw1 = pose_to
    cos_y, sin_y = math.cos(yaw0), math.sin(yaw0)
    forward = cos_y * (x1 - x0) + sin_y * (y1 - y0)
    left = -sin_y * (x1 - x0) + cos_y * (y1 - y0)
    dyaw = yaw1 - yaw0
    sinc, cosc, _, _ = _exp_coefficients(dyaw)
    norm = sinc * sinc + cosc * cosc
    return ((sinc * forward + cosc * left) / norm, (-cosc * forward + sinc * left) / norm, dyaw)


Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float],
                tuple[float, float, float]]
"""A 3x3 matrix as its rows of plain floats."""


def _pose_jacobians(pose: FloatArray, displacement: FloatArray) -> tuple[FloatArray, FloatArray]:
    """d(pose * exp(xi)) / d pose and / d xi as arrays (:func:`_pose_jacobian_floats`)."""
    by_pose, by_displacement = _pose_jacobian_floats(
        float(pose[2]), np.asarray(displacement, dtype=float).reshape(3).tolist())
    return np.array(by_pose), np.array(by_displacement)


def _pose_jacobian_floats(yaw: float, displacement: Sequence[float]) -> tuple[Matrix3, Matrix3]:
    """d(pose * exp(xi)) / d pose and / d xi at heading ``yaw`` (rad) of the pose, as rows
    of floats (3x3, once per sample: numpy's per-call cost would dominate)."""
    dx, dy, dyaw = displacement
    sinc, cosc, dsinc, dcosc = _exp_coefficients(dyaw)
    cos_y, sin_y = math.cos(yaw), math.sin(yaw)
    # The displacement in the base frame, then rotated into the world.
    forward, left = sinc * dx - cosc * dy, cosc * dx + sinc * dy
    world_x, world_y = cos_y * forward - sin_y * left, sin_y * forward + cos_y * left
    by_pose = ((1.0, 0.0, -world_y), (0.0, 1.0, world_x), (0.0, 0.0, 1.0))
    # d(forward, left) / d(dx, dy, dyaw), then rotated as the displacement is.
    forward_by_dyaw, left_by_dyaw = dsinc * dx - dcosc * dy, dcosc * dx + dsinc * dy
    row_x = (cos_y * sinc - sin_y * cosc, cos_y * -cosc - sin_y * sinc,
             cos_y * forward_by_dyaw - sin_y * left_by_dyaw)
    row_y = (sin_y * sinc + cos_y * cosc, sin_y * -cosc + cos_y * sinc,
             sin_y * forward_by_dyaw + cos_y * left_by_dyaw)
    return by_pose, (row_x, row_y, (0.0, 0.0, 1.0))


def _propagated_pose_covariance(pose_covariance: FloatArray, yaw: float,
                                displacement: Sequence[float],
                                displacement_covariance: FloatArray) -> FloatArray:
    """The covariance of ``pose * exp(xi)`` to first order, symmetrized: J_p P J_p^T +
    J_xi C J_xi^T with the Jacobians of :func:`_pose_jacobian_floats` at the pose's heading
    ``yaw`` (rad), P the pose's and C the displacement's 3x3 covariance.

    In plain floats on the Jacobians' shape (numpy's ten calls cost ~20 us a sample, the
    arithmetic a few): J_p is the identity but for its last column (-w_y, w_x, 1), and both
    Jacobians' last row is (0, 0, 1), so the products by their ones and zeros, which are
    exact, are left out; the rest is summed as numpy's ``(J @ M) @ J.T`` sums it.
    """
    by_pose, by_displacement = _pose_jacobian_floats(yaw, displacement)
    shear_x, shear_y = by_pose[0][2], by_pose[1][2]  # -w_y, w_x
    (u0, u1, u2), (v0, v1, v2), _ = by_displacement
    (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = pose_covariance.tolist()
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = displacement_covariance.tolist()
    # J_p P, then (J_p P) J_p^T
    a00, a01, a02 = p00 + shear_x * p20, p01 + shear_x * p21, p02 + shear_x * p22
    a10, a11, a12 = p10 + shear_y * p20, p11 + shear_y * p21, p12 + shear_y * p22
    # J_xi C
    b00 = u0 * c00 + u1 * c10 + u2 * c20
    b01 = u0 * c01 + u1 * c11 + u2 * c21
    b02 = u0 * c02 + u1 * c12 + u2 * c22
    b10 = v0 * c00 + v1 * c10 + v2 * c20
    b11 = v0 * c01 + v1 * c11 + v2 * c21
    b12 = v0 * c02 + v1 * c12 + v2 * c22
    # the sum t of (J_p P) J_p^T and (J_xi C) J_xi^T, entry by entry
    t00 = (a00 + a02 * shear_x) + (b00 * u0 + b01 * u1 + b02 * u2)
    t01 = (a01 + a02 * shear_y) + (b00 * v0 + b01 * v1 + b02 * v2)
    t02 = a02 + b02
    t10 = (a10 + a12 * shear_x) + (b10 * u0 + b11 * u1 + b12 * u2)
    t11 = (a11 + a12 * shear_y) + (b10 * v0 + b11 * v1 + b12 * v2)
    t12 = a12 + b12
    t20 = (p20 + p22 * shear_x) + (c20 * u0 + c21 * u1 + c22 * u2)
    t21 = (p21 + p22 * shear_y) + (c20 * v0 + c21 * v1 + c22 * v2)
    t22 = p22 + c22
    s01, s02, s12 = 0.5 * (t01 + t10), 0.5 * (t02 + t20), 0.5 * (t12 + t21)
    return np.array([[0.5 * (t00 + t00), s01, s02], [s01, 0.5 * (t11 + t11), s12],
                     [s02, s12, 0.5 * (t22 + t22)]])


def chi_square_survival(value: float, dof: int) -> float:
    """P(X > value) for a chi-square variable with ``dof`` degrees of freedom (closed form)."""
    if dof < 1:
        raise ValueError(f"dof must be >= 1, got {dof!r}")
    if value <= 0.0:
        return 1.0
    half = 0.5 * value
    if dof % 2 == 0:
        term, total = 1.0, 1.0
        for k in range(1, dof // 2):
            term *= half / k
            total += term
        return min(1.0, math.exp(-half) * total)
    total = math.erfc(math.sqrt(half))
    term = math.sqrt(half) * 2.0 / math.sqrt(math.pi)
    for k in range((dof - 1) // 2):
        total += math.exp(-half) * term
        term *= half / (k + 1.5)
    return min(1.0, total)


def chi_square_threshold(dof: int, probability: float) -> float:
    """The value that a chi-square variable with ``dof`` degrees of freedom exceeds with
    ``probability`` (bisection on :func:`chi_square_survival`).

    Raises:
        ValueError: for ``dof < 1`` or a probability outside (0, 1).
    """
    if not 0.0 < probability < 1.0:
        raise ValueError(f"probability must be in (0, 1), got {probability!r}")
    if dof < 1:
        raise ValueError(f"dof must be >= 1, got {dof!r}")
    low, high = 0.0, 1.0
    while chi_square_survival(high, dof) > probability:
        high *= 2.0
    for _ in range(200):
        middle = 0.5 * (low + high)
        if chi_square_survival(middle, dof) > probability:
            low = middle
        else:
            high = middle
        if high - low < 1e-12 * high:
            break
    return 0.5 * (low + high)


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    """Sum of a_i b_i, in order (plain floats)."""
    total = 0.0
    for left, right in zip(a, b):
        total += left * right
    return total


@dataclasses.dataclass(frozen=True, slots=True)
class _Solution:
    displacement: FloatArray
    covariance: FloatArray
    residuals: FloatArray
    chi_square: float


_PINV_RCOND = 1e-15
"""numpy's default relative cutoff of ``pinv`` (1.26 and 2.x alike)."""


@dataclasses.dataclass(frozen=True, slots=True)
class _Factorization:
    """What a weighted solve needs of the rows and variances alone (not of the measurement)."""

    weights: FloatArray  # 1 / sigma per row
    solver: FloatArray  # (3, rows): weighted measurement -> displacement
    covariance: FloatArray  # (3, 3), symmetric
    # weights and solver as plain floats, for the per-sample solve
    weight_floats: tuple[float, ...]
    solver_floats: tuple[tuple[float, ...], ...]


def _factorize(rows: FloatArray, variances: FloatArray) -> _Factorization:
    """The weighted least-squares solver of ``rows`` and its covariance: what ``lstsq(A, b)``
    and ``pinv(A.T @ A)`` give (A the rows scaled by 1/sigma), from one thin SVD of A instead
    of two decompositions. A's singular values s decide both: the displacement keeps
    s > eps * max(M, N) * s_max (lstsq's rcond=None), the covariance keeps
    s^2 > 1e-15 * s_max^2 (pinv's cutoff on the singular values of A.T @ A, which are s^2),
    so a rank-deficient set (a named wheel left out) gets the same minimum-norm answer."""
    weights = 1.0 / np.sqrt(variances)
    weighted_rows = rows * weights[:, None]
    u, singular, vt = np.linalg.svd(weighted_rows, full_matrices=False)
    largest = singular[0] if singular.size else 0.0
    solved = singular > np.finfo(float).eps * max(weighted_rows.shape) * largest
    inverse = np.divide(1.0, singular, out=np.zeros_like(singular), where=solved)
    squared = singular * singular
    kept = squared > _PINV_RCOND * (largest * largest)
    inverse_squared = np.divide(1.0, squared, out=np.zeros_like(squared), where=kept)
    covariance = (vt.T * inverse_squared) @ vt
    solver = (vt.T * inverse) @ u.T
    factorization = _Factorization(weights=weights, solver=solver,
                                   covariance=0.5 * (covariance + covariance.T),
                                   weight_floats=tuple(weights.tolist()),
                                   solver_floats=tuple(tuple(row) for row in solver.tolist()))
    for array in (factorization.weights, factorization.solver, factorization.covariance):
        array.setflags(write=False)  # shared by every solution of a cached factorization
    return factorization


def _solve_factorized(factorization: _Factorization, rows: FloatArray,
                      measured: FloatArray) -> _Solution:
    """The weighted solution of one measurement with a factorization of its rows: the
    displacement ``solver @ (b w)``, the residuals ``(b - A x) w`` (w = 1 / sigma) and their
    sum of squares. In plain floats: a few rows, every sample."""
    weights = factorization.weight_floats
    measured_floats = measured.tolist()
    displacement = _factorized_displacement(factorization, measured_floats)
    normalised = [(value - _dot(row, displacement)) * weight
                  for row, value, weight in zip(rows.tolist(), measured_floats, weights)]
    return _Solution(displacement=np.array(displacement), covariance=factorization.covariance,
                     residuals=np.array(normalised), chi_square=_dot(normalised, normalised))


def _factorized_displacement(factorization: _Factorization,
                             measured: list[float]) -> list[float]:
    """The displacement ``solver @ (b w)`` of :func:`_solve_factorized` alone (floats; m, m,
    rad), for callers that need no residuals."""
    weighted = [value * weight for value, weight in zip(measured, factorization.weight_floats)]
    return [_dot(row, weighted) for row in factorization.solver_floats]


_FLOAT_SOLVE_MAX_CONDITION = 1e4
"""Largest bound ``trace(N)^3 / det(N)`` on the condition number of the normal matrix
``N = A.T @ A`` (A the weighted rows) that :func:`_solve_floats` accepts. It bounds cond(N)
from above (lambda_max <= trace, lambda_min >= det / trace^2), so every singular value s of A
then has s^2 >= 1e-4 s_max^2: far above the cutoffs :func:`_factorize` applies (lstsq's
s > eps * rows * s_max, pinv's s^2 > 1e-15 s_max^2), which therefore keep all three, and its
answer is the plain inverse. The normal equations' rounding, about cond(N) * eps, stays near
1e-12 relative. (The Scooter's six rows have cond(N) ~ 12, the bound ~ 100.)"""


def _solve_floats(rows: FloatArray, measured: FloatArray,
                  variances: FloatArray) -> _Solution | None:
    """:func:`_factorize` and :func:`_solve_factorized` for one measurement in plain floats
    through the 3x3 normal equations, for rows that change every sample (the Scooter's
    steering rows: an SVD per sample costs more than the rest of the update); None where the
    conditioning test above does not accept them (the caller takes the SVD)."""
    if rows.ndim != 2 or rows.shape[1] != 3:
        return None
    row_floats = rows.tolist()
    measured_floats = measured.tolist()
    weights = [1.0 / math.sqrt(variance) for variance in variances.tolist()]
    n00 = n01 = n02 = n11 = n12 = n22 = 0.0
    c0 = c1 = c2 = 0.0  # A.T @ (weighted measurement)
    for (r0, r1, r2), value, weight in zip(row_floats, measured_floats, weights):
        w2 = weight * weight
        n00 += w2 * r0 * r0
        n01 += w2 * r0 * r1
        n02 += w2 * r0 * r2
        n11 += w2 * r1 * r1
        n12 += w2 * r1 * r2
        n22 += w2 * r2 * r2
        c0 += w2 * r0 * value
        c1 += w2 * r1 * value
        c2 += w2 * r2 * value
    # inverse of N by cofactors (symmetric)
    i00 = n11 * n22 - n12 * n12
    i01 = n02 * n12 - n01 * n22
    i02 = n01 * n12 - n02 * n11
    det = n00 * i00 + n01 * i01 + n02 * i02
    trace = n00 + n11 + n22
    if not (math.isfinite(det) and math.isfinite(trace) and det > 0.0
            and trace * trace * trace <= _FLOAT_SOLVE_MAX_CONDITION * det):
        return None
    i11 = n00 * n22 - n02 * n02
    i12 = n01 * n02 - n00 * n12
    i22 = n00 * n11 - n01 * n01
    i00, i01, i02, i11, i12, i22 = (value / det for value in (i00, i01, i02, i11, i12, i22))
    x0 = i00 * c0 + i01 * c1 + i02 * c2
    x1 = i01 * c0 + i11 * c1 + i12 * c2
    x2 = i02 * c0 + i12 * c1 + i22 * c2
    residuals = [(value - (r0 * x0 + r1 * x1 + r2 * x2)) * weight
                 for (r0, r1, r2), value, weight in zip(row_floats, measured_floats, weights)]
    return _Solution(displacement=np.array([x0, x1, x2]),
                     covariance=np.array([[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]]),
                     residuals=np.array(residuals),
                     chi_square=sum(value * value for value in residuals))


_FACTORIZATION_CACHE_SIZE = 16
"""Factorizations kept per odometry: a fixed sample period makes the wheelchair's rows and
variances the same every sample (and the Scooter's glide-wheel set), so the SVD runs once."""


@dataclasses.dataclass(frozen=True, slots=True)
class _Diagnosis:
    solution: _Solution
    threshold: float
    is_inconsistent: bool
    suspect: int | None
    is_excluded: bool


class _ConstraintOdometry:
    """State and bookkeeping shared by both vehicles; subclasses supply the constraints."""

    def __init__(self, params: OdometryParameters, wheel_count: int, labels: Sequence[str]):
        self._params = params
        self._wheel_count = wheel_count
        self._rolling_labels = tuple(labels)
        self._pose = np.zeros(3)
        self._pose_covariance = np.zeros((3, 3))
        self._twist = np.zeros(3)
        self._twist_covariance = np.zeros((3, 3))
        self._stamp_ns: int | None = None
        self._positions: FloatArray | None = None
        self._steering: FloatArray | None = None
        self._rejections = 0
        self._inconsistent_streak = 0
        self._thresholds: dict[int, float] = {}
        self._factorizations: dict[tuple[bytes, bytes], _Factorization] = {}

    @property
    def pose(self) -> FloatArray:
        """``(x_m, y_m, yaw_rad)`` of M in the odometry frame."""
        return self._pose.copy()

    @property
    def pose_covariance(self) -> FloatArray:
        """3x3 covariance of :attr:`pose`."""
        return self._pose_covariance.copy()

    def reset(
        self, pose: npt.ArrayLike = (0.0, 0.0, 0.0), covariance: npt.ArrayLike | None = None
    ) -> None:
        """Restart from ``pose`` (its 3x3 covariance, default zero); the next sample re-baselines.

        Raises:
            ValueError: for a non-finite pose or a covariance that is not 3x3 and finite.
        """
        new_pose = np.asarray(pose, dtype=float).reshape(3)
        new_covariance = np.zeros((3, 3)) if covariance is None else np.asarray(covariance, float)
        if not np.all(np.isfinite(new_pose)):
            raise ValueError(f"pose must be finite, got {pose!r}")
        if new_covariance.shape != (3, 3) or not np.all(np.isfinite(new_covariance)):
            raise ValueError(f"covariance must be a finite 3x3 matrix, got {covariance!r}")
        self._pose = new_pose
        self._pose_covariance = new_covariance.copy()
        self._twist = np.zeros(3)
        self._twist_covariance = np.zeros((3, 3))
        self._stamp_ns = None
        self._positions = None
        self._steering = None
        self._rejections = 0
        self._inconsistent_streak = 0

    # Subclass interface ------------------------------------------------------------------

    def _constraints(
        self, increments: FloatArray, steering: FloatArray | None, dt_s: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, tuple[str, ...]]:
        raise NotImplementedError

    # Shared machinery --------------------------------------------------------------------

    def _solve(self, rows: FloatArray, measured: FloatArray, variances: FloatArray) -> _Solution:
        """Weighted least squares of ``rows`` (:func:`_factorize`) for one measurement, the
        factorization reused while rows and variances repeat."""
        return _solve_factorized(self._factorization(rows, variances), rows, measured)

    def _factorization(self, rows: FloatArray, variances: FloatArray) -> _Factorization:
        """:func:`_factorize` of ``rows`` and ``variances``, cached while they repeat."""
        key = (rows.tobytes(), variances.tobytes())
        factorization = self._factorizations.get(key)
        if factorization is None:
            if len(self._factorizations) >= _FACTORIZATION_CACHE_SIZE:
                self._factorizations.clear()
            factorization = self._factorizations[key] = _factorize(rows, variances)
        return factorization

    def _threshold(self, dof: int) -> float:
        if dof < 1:
            return math.inf
        if dof not in self._thresholds:
            self._thresholds[dof] = chi_square_threshold(
                dof, self._params.fault_false_alarm_probability
            )
        return self._thresholds[dof]

    def _result(
        self,
        ok: bool,
        reason: str,
        stamp_ns: int,
        *,
        diagnosis: _Diagnosis | None = None,
        labels: tuple[str, ...] = (),
        rejection: RejectionKind | None = None,
    ) -> OdometryUpdate:
        suspect = None if diagnosis is None else diagnosis.suspect
        wheel = None
        if suspect is not None and labels[suspect] in self._rolling_labels:
            wheel = self._rolling_labels.index(labels[suspect])
        return OdometryUpdate(
            ok=ok,
            reason=reason,
            stamp_ns=stamp_ns,
            pose=self._pose.copy(),
            twist=self._twist.copy(),
            pose_covariance=self._pose_covariance.copy(),
            twist_covariance=self._twist_covariance.copy(),
            residuals=np.zeros(0) if diagnosis is None else diagnosis.solution.residuals,
            chi_square=0.0 if diagnosis is None else diagnosis.solution.chi_square,
            chi_square_threshold=math.inf if diagnosis is None else diagnosis.threshold,
            is_inconsistent=False if diagnosis is None else diagnosis.is_inconsistent,
            is_fault_detected=self._inconsistent_streak >= self._params.fault_persistence_samples,
            suspect_constraint=suspect,
            suspect_wheel=wheel,
            is_suspect_excluded=False if diagnosis is None else diagnosis.is_excluded,
            rejection=rejection,
        )

    def _reject(
        self, kind: RejectionKind, reason: str, stamp_ns: int, positions: FloatArray | None,
        steering: FloatArray | None,
    ) -> OdometryUpdate:
        self._rejections += 1
        if positions is not None and self._rejections >= self._params.rebaseline_after_rejections:
            self._stamp_ns, self._positions, self._steering = stamp_ns, positions, steering
            self._rejections = 0
            reason += (
                f"; re-baselined after {self._params.rebaseline_after_rejections} consecutive "
                "rejections (the distance over that interval is lost)"
            )
        return self._result(False, reason, stamp_ns, rejection=kind)

    def _diagnose(
        self, rows: FloatArray, measured: FloatArray, variances: FloatArray, *, is_testable: bool
    ) -> _Diagnosis:
        full = self._solve(rows, measured, variances)
        dof = len(rows) - 3
        threshold = self._threshold(dof) if is_testable else math.inf
        if not full.chi_square > threshold:
            return _Diagnosis(full, threshold, False, None, False)
        reduced_threshold = self._threshold(dof - 1)
        candidates: list[tuple[float, int, _Solution]] = []
        for index in range(len(rows)):
            keep = np.arange(len(rows)) != index
            if np.linalg.matrix_rank(rows[keep], tol=1e-9) < 3:
                continue
            reduced = self._solve(rows[keep], measured[keep], variances[keep])
            candidates.append((reduced.chi_square, index, reduced))
        candidates.sort(key=lambda item: item[0])
        explained = [item for item in candidates if item[0] <= reduced_threshold]
        if len(explained) != 1:
            return _Diagnosis(full, threshold, True, None, False)
        _, suspect, reduced = explained[0]
        if not self._params.exclude_suspect_constraint:
            return _Diagnosis(full, threshold, True, suspect, False)
        residuals = np.insert(reduced.residuals, suspect, full.residuals[suspect])
        excluded = dataclasses.replace(reduced, residuals=residuals, chi_square=full.chi_square)
        return _Diagnosis(excluded, threshold, True, suspect, True)

    def _update(
        self, stamp_ns: object, wheel_positions_rad: object, steering_angles_rad: object
    ) -> OdometryUpdate:
        if not _is_integer(stamp_ns):
            return self._result(False, f"stamp_ns must be an integer, got {stamp_ns!r}", -1,
                                rejection=RejectionKind.MALFORMED)
        stamp = int(stamp_ns)
        try:
            positions = np.asarray(wheel_positions_rad, dtype=float).reshape(-1)
            steering = (
                None
                if steering_angles_rad is None
                else np.asarray(steering_angles_rad, dtype=float).reshape(-1)
            )
        except (TypeError, ValueError) as err:
            return self._result(False, f"wheel data is not numeric: {err}", stamp,
                                rejection=RejectionKind.MALFORMED)
        if positions.size != self._wheel_count:
            return self._result(
                False,
                f"expected {self._wheel_count} wheel positions, got {positions.size}",
                stamp,
                rejection=RejectionKind.MALFORMED,
            )
        if not all(math.isfinite(value) for value in positions.tolist()):
            return self._result(False, f"non-finite wheel position in {positions.tolist()}", stamp,
                                rejection=RejectionKind.NON_FINITE)
        if steering is not None:
            problem = self._check_steering(steering)
            if problem is not None:
                return self._result(False, problem.text, stamp, rejection=problem.kind)
        if self._stamp_ns is None or self._positions is None:
            self._stamp_ns, self._positions, self._steering = stamp, positions, steering
            self._rejections = 0
            return self._result(False, "first sample: baseline set, no interval fused yet", stamp)
        if stamp <= self._stamp_ns:
            return self._reject(
                RejectionKind.OUT_OF_ORDER,
                f"stamp {stamp} ns is not after the previous accepted stamp {self._stamp_ns} ns",
                stamp,
                positions,
                steering,
            )
        dt_s = (stamp - self._stamp_ns) / NS_PER_S
        # A few wheels: plain floats (the same operations as the array form).
        increment_floats = [now - before for now, before in
                            zip(positions.tolist(), self._positions.tolist())]
        increments = np.array(increment_floats)
        speeds = [abs(value) / dt_s for value in increment_floats]
        fastest = max(range(len(speeds)), key=speeds.__getitem__)  # the first, as argmax
        if speeds[fastest] > self._params.max_wheel_speed_rad_per_s:
            return self._reject(
                RejectionKind.IMPLAUSIBLE,
                f"wheel {fastest} moved {increments[fastest]:.6g} rad in {dt_s:.6g} s "
                f"({speeds[fastest]:.6g} rad/s > max_wheel_speed_rad_per_s "
                f"{self._params.max_wheel_speed_rad_per_s:g})",
                stamp,
                positions,
                steering,
            )
        interval_steering = None
        if steering is not None and self._steering is not None:
            # Rows are pi-periodic in the angle, so average along the shorter axle turn
            # (float % takes the divisor's sign, as np.mod).
            interval_steering = np.array([
                before + 0.5 * ((now - before + 0.5 * math.pi) % math.pi - 0.5 * math.pi)
                for now, before in zip(steering.tolist(), self._steering.tolist())])
        rows, measured, variances, labels = self._constraints(increments, interval_steering, dt_s)
        is_testable = dt_s <= self._params.max_sample_gap_s
        diagnosis = self._diagnose(rows, measured, variances, is_testable=is_testable)
        if diagnosis.is_inconsistent:
            self._inconsistent_streak += 1
        elif is_testable:
            self._inconsistent_streak = 0
        displacement_floats, covariance = self._pose_step(diagnosis, rows, measured, variances)
        pose_floats = self._pose.tolist()
        self._pose_covariance = _propagated_pose_covariance(
            self._pose_covariance, pose_floats[2], displacement_floats, covariance)
        self._pose = np.array(pose_after_displacement_floats(pose_floats, displacement_floats))
        self._twist = np.array(displacement_floats) / dt_s
        self._twist_covariance = covariance / (dt_s * dt_s)
        self._stamp_ns, self._positions, self._steering = stamp, positions, steering
        self._rejections = 0
        reason = ""
        if not is_testable:
            reason = (
                f"interval of {dt_s:.6g} s exceeds max_sample_gap_s "
                f"{self._params.max_sample_gap_s:g}: integrated, not fault-tested"
            )
        return self._result(True, reason, stamp, diagnosis=diagnosis, labels=labels)

    def _check_steering(self, steering: FloatArray) -> Rejection | None:
        return Rejection(RejectionKind.MALFORMED, "this vehicle has no steering angles")

    def _pose_step(
        self, diagnosis: _Diagnosis, rows: FloatArray, measured: FloatArray,
        variances: FloatArray,
    ) -> tuple[list[float], FloatArray]:
        """The displacement the pose advances by, ``(dx m, dy m, dyaw rad)`` in the body
        frame at the interval's start, and its 3x3 covariance: the fused one (subclasses
        may choose)."""
        return diagnosis.solution.displacement.tolist(), diagnosis.solution.covariance


class EncoderCountTracker:
    """Wheel angles inside their encoder counts, from whole-count readings.

    A reading n (floor convention, resolution q = 2 pi / counts) says only that the angle is
    in [n q, (n + 1) q). Taken as it is, its error is uniform over one count and, at the tens
    of counts a wheel turns per sample, independent from sample to sample: the heading
    r (right - left) / b then carries white noise, and the position, which integrates the
    heading over the distance driven, a random walk whose steps are what a second
    difference of y(s) sees. The wheel's angle is smooth over a sample period, so the
    tracker predicts it from its previous estimate at the tracked speed,
        predicted = estimate + speed * dt,
    and keeps the prediction where the reading allows it: estimate = clip(predicted,
    n q, (n + 1) q). The estimate is never outside the count the encoder reads (so never more
    than one count off, as the raw reading), and it follows the reading's interval rather
    than its noise. The speed is the estimate's steps smoothed with time constant
    tau_v: speed += (1 - exp(-dt / tau_v)) ((new - old) / dt - speed). The first reading
    (and any after a reset) starts at the middle of its count with zero speed.

    Units: angles in rad, speeds in rad/s, stamps in integer ns.
    """

    def __init__(self, counts_per_revolution: int, speed_time_constant_s: float):
        if counts_per_revolution <= 0:
            raise ValueError(f"counts_per_revolution must be > 0, got {counts_per_revolution}")
        self._resolution = 2.0 * math.pi / counts_per_revolution
        self._speed_time_constant_s = float(speed_time_constant_s)
        self.reset()

    def reset(self) -> None:
        """Forget the track: the next reading starts it again."""
        self._stamp_ns: int | None = None
        self._shape: tuple[int, ...] | None = None
        # The estimates and speeds of the readings in order (plain floats: a wheel pair
        # every sample, where numpy's per-call cost would be most of the update).
        self._estimate: list[float] = []
        self._speed: list[float] = []

    def update(self, stamp_ns: int, readings_rad: FloatArray) -> FloatArray:
        """The tracked angles for whole-count ``readings_rad`` at ``stamp_ns`` (rad), in the
        readings' shape."""
        readings = np.asarray(readings_rad, dtype=float)
        resolution = self._resolution
        lows = readings.reshape(-1).tolist()
        if (self._stamp_ns is None or self._shape is None or stamp_ns <= self._stamp_ns
                or self._shape != readings.shape):
            estimate = [low + 0.5 * resolution for low in lows]
            self._speed = [0.0] * len(lows)
        else:
            dt_s = (stamp_ns - self._stamp_ns) / NS_PER_S
            smoothing = 1.0 - math.exp(-dt_s / self._speed_time_constant_s)
            estimate, speeds = [], []
            for low, before, speed in zip(lows, self._estimate, self._speed):
                # clip(predicted, low, low + resolution), as np.clip spells it
                now = min(max(before + speed * dt_s, low), low + resolution)
                estimate.append(now)
                speeds.append(speed + smoothing * ((now - before) / dt_s - speed))
            self._speed = speeds
        self._stamp_ns, self._shape, self._estimate = int(stamp_ns), readings.shape, estimate
        return np.array(estimate).reshape(readings.shape)


class WheelchairOdometry(_ConstraintOdometry):
    """Differential-drive odometry from the two drive-wheel encoders.

    Constraints: the left and right rolling rows and the axle's no-lateral-slip row, three
    rows for three unknowns, so the fit is exact and the residual test never applies.
    """

    def __init__(self, geometry: WheelchairGeometry, params: OdometryParameters | None = None):
        super().__init__(params or OdometryParameters(), 2, ("rolling[left]", "rolling[right]"))
        self._geometry = geometry
        half = 0.5 * geometry.track_width_m
        self._rows = np.array([[1.0, 0.0, -half], [1.0, 0.0, half], [0.0, 1.0, 0.0]])
        counts = self._params.encoder_counts_per_revolution
        self._counts = (EncoderCountTracker(counts, self._params.encoder_speed_time_constant_s)
                        if counts > 0 else None)

    def reset(self, pose: npt.ArrayLike = (0.0, 0.0, 0.0),
              covariance: npt.ArrayLike | None = None) -> None:
        """Restart from ``pose`` (see the base class); the count tracker starts again too."""
        super().reset(pose, covariance)
        if self._counts is not None:
            self._counts.reset()

    @property
    def constraint_labels(self) -> tuple[str, ...]:
        """Names of the constraint rows, in the order of ``OdometryUpdate.residuals``."""
        return ("rolling[left]", "rolling[right]", "lateral[axle]")

    def update(self, stamp_ns: int, wheel_positions_rad: npt.ArrayLike) -> OdometryUpdate:
        """Fuse one sample; never raises for bad data.

        Args:
            stamp_ns: sample stamp (integer ns), strictly increasing.
            wheel_positions_rad: cumulative ``(left, right)`` wheel angles (rad, + forward).

        Returns:
            An :class:`OdometryUpdate`; ``ok`` is False with a ``reason`` for rejected data.
            With ``encoder_counts_per_revolution`` > 0 the angles fused are the count
            tracker's (:class:`EncoderCountTracker`), each within the count read.
        """
        if self._counts is not None:
            readings = _finite_pair(stamp_ns, wheel_positions_rad)
            if readings is not None:  # malformed data goes on as it is, to be rejected
                wheel_positions_rad = self._counts.update(int(stamp_ns), readings)
        return self._update(stamp_ns, wheel_positions_rad, None)

    def _constraints(
        self, increments: FloatArray, steering: FloatArray | None, dt_s: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, tuple[str, ...]]:
        radius = self._geometry.wheel_radius_m
        rolling_var = (radius * self._params.encoder_increment_std_rad) ** 2
        lateral_var = (self._params.lateral_slip_std_mps * dt_s) ** 2
        measured = np.array([radius * increments[0], radius * increments[1], 0.0])
        variances = np.array([rolling_var, rolling_var, lateral_var])
        return self._rows, measured, variances, self.constraint_labels


def _is_integer(value: object) -> bool:
    """An integral stamp, not a bool (a plain int decided without the ABC check's ~1 us)."""
    return type(value) is int or (not isinstance(value, bool)
                                  and isinstance(value, numbers.Integral))


def _finite_pair(stamp_ns: object, positions: object) -> FloatArray | None:
    """Two finite wheel angles with an integer stamp, or None (for the rejection path)."""
    if not _is_integer(stamp_ns):
        return None
    try:
        values = np.asarray(positions, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    if values.size != 2 or not (math.isfinite(values[0]) and math.isfinite(values[1])):
        return None
    return values


class ScooterOdometry(_ConstraintOdometry):
    """Scooter odometry from the glide-wheel encoders and the measured steering angles.

    Constraints: one rolling row per glide wheel and, when steering angles are given, one
    no-lateral-slip row per steering wheel at its measured angle (the mean over the
    interval). With three of each there are six rows for three unknowns, so the residuals
    carry information and a stuck or slipping glide wheel can be flagged and named. The pose
    advances by the glide wheels alone (see ``_pose_step``): the steering rows detect.
    """

    def __init__(self, geometry: ScooterGeometry, params: OdometryParameters | None = None):
        glide_count = len(geometry.glide_wheel_angles_rad)
        labels = tuple(f"rolling[{index}]" for index in range(glide_count))
        super().__init__(params or OdometryParameters(), glide_count, labels)
        self._geometry = geometry
        self._glide_rows = glide_wheel_rows(
            geometry.glide_wheel_positions(), geometry.glide_wheel_angles()
        )
        # The glide rows are fixed: lstsq(rows, b) is this matrix times b (lstsq's cutoff).
        self._glide_solver = np.linalg.pinv(
            self._glide_rows, rcond=np.finfo(float).eps * max(self._glide_rows.shape))
        self._steering_positions = geometry.steering_wheel_positions()
        self._glide_row_floats = [tuple(row) for row in self._glide_rows.tolist()]
        self._glide_solver_floats = [tuple(row) for row in self._glide_solver.tolist()]
        self._steering_position_floats = [tuple(row) for row in
                                          self._steering_positions.tolist()]
        self._constraint_labels = self._rolling_labels + tuple(
            f"lateral[{index}]" for index in range(len(self._steering_positions)))

    @property
    def constraint_labels(self) -> tuple[str, ...]:
        """Names of all constraint rows when steering angles are given."""
        return self._constraint_labels

    def update(
        self,
        stamp_ns: int,
        wheel_positions_rad: npt.ArrayLike,
        steering_angles_rad: npt.ArrayLike | None = None,
    ) -> OdometryUpdate:
        """Fuse one sample; never raises for bad data.

        Args:
            stamp_ns: sample stamp (integer ns), strictly increasing.
            wheel_positions_rad: cumulative glide-wheel angles ``(G,)`` (rad, + along each
                wheel's mount direction).
            steering_angles_rad: measured steering angles ``(N,)`` (rad, relative to body x),
                or None to fuse the glide wheels alone (no redundancy, no fault test).

        Returns:
            An :class:`OdometryUpdate`; ``ok`` is False with a ``reason`` for rejected data.
        """
        return self._update(stamp_ns, wheel_positions_rad, steering_angles_rad)

    def _pose_step(
        self, diagnosis: _Diagnosis, rows: FloatArray, measured: FloatArray,
        variances: FloatArray,
    ) -> tuple[list[float], FloatArray]:
        """The glide wheels own the pose: they roll on a load-free plastic tyre that does
        not slip, while the steering wheels' tyres carry the push and slip sideways, so
        their no-slip rows would bias the pose. The steering rows only test the glide
        wheels (the chi-square test above); when a glide wheel is named and excluded, the
        rest of the set (two glide wheels and the steering rows) carries the pose."""
        glide = len(self._glide_rows)
        if diagnosis.is_excluded and diagnosis.suspect is not None and diagnosis.suspect < glide:
            return super()._pose_step(diagnosis, rows, measured, variances)
        if len(rows) == glide:
            return super()._pose_step(diagnosis, rows, measured, variances)
        # The glide rows alone (_solve's cached factorization); only the displacement and
        # its covariance are needed, not the residuals.
        factorization = self._factorization(rows[:glide], variances[:glide])
        return (_factorized_displacement(factorization, measured[:glide].tolist()),
                factorization.covariance)

    def _solve(self, rows: FloatArray, measured: FloatArray, variances: FloatArray) -> _Solution:
        """Sets with steering rows are new every sample (the angles move): solved in floats
        where well conditioned (:func:`_solve_floats`), not cached; the glide rows alone, the
        same every sample, through the cached factorization."""
        if len(rows) > len(self._glide_rows):
            solution = _solve_floats(rows, measured, variances)
            if solution is not None:
                return solution
        return super()._solve(rows, measured, variances)

    def _check_steering(self, steering: FloatArray) -> Rejection | None:
        count = len(self._steering_positions)
        if steering.size != count:
            return Rejection(RejectionKind.MALFORMED,
                             f"expected {count} steering angles, got {steering.size}")
        if not all(math.isfinite(angle) for angle in steering.tolist()):
            return Rejection(RejectionKind.NON_FINITE,
                             f"non-finite steering angle in {steering.tolist()}")
        return None

    def _constraints(
        self, increments: FloatArray, steering: FloatArray | None, dt_s: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, tuple[str, ...]]:
        # Plain floats: a handful of rows, built every sample (test_odometry_fusion checks
        # the numbers).
        radius = self._geometry.glide_wheel_radius_m
        measured_floats = [radius * value for value in increments.tolist()]
        rolling_var = (radius * self._params.encoder_increment_std_rad) ** 2
        if steering is None:
            return (self._glide_rows, np.array(measured_floats),
                    np.array([rolling_var] * len(measured_floats)), self._rolling_labels)
        # The angle noise moves a lateral row by |wheel displacement| * angle error, so its
        # variance needs the displacement, taken from the glide wheels alone.
        dx, dy, dyaw = (_dot(row, measured_floats) for row in self._glide_solver_floats)
        slip_var = (self._params.lateral_slip_std_mps * dt_s) ** 2
        angle_std = self._params.steering_angle_std_rad
        lateral_rows, lateral_var = [], []
        for (x, y), angle in zip(self._steering_position_floats, steering.tolist()):
            cos_a, sin_a = math.cos(angle), math.sin(angle)
            lateral_rows.append((-sin_a, cos_a, x * cos_a + y * sin_a))
            lateral_var.append(slip_var + (angle_std * math.hypot(dx - dyaw * y,
                                                                  dy + dyaw * x)) ** 2)
        return (
            np.array(self._glide_row_floats + lateral_rows),
            np.array(measured_floats + [0.0] * len(lateral_rows)),
            np.array([rolling_var] * len(measured_floats) + lateral_var),
            self.constraint_labels,
        )
