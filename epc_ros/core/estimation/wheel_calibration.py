"""Each drive wheel's radius and the track width, from wheel angles against an independent pose.

Commands against encoders cannot see the geometry (a wheel 2 % larger turns as far as the
other for the same command); a pose measured independently of the wheels (ground truth, a
localization) can. Over an interval j the wheels turn by (dl_j, dr_j) rad while the pose of
the base frame (the axle midpoint M) moves by the body displacement (ds_j along its
heading, dyaw_j) (:func:`odometry_fusion.displacement_between`, exact for a constant twist).

The odometry's kinematics (:func:`odometry_fusion.twist_from_wheel_speeds`, with the
interval's angles in place of speeds) are linear in each wheel's radius, so with (s, w) that
function on a wheelchair of unit radius and unit track:

    ds_j          = r_l s(dl_j, 0) + r_r s(0, dr_j)
    b dyaw_j      = r_l w(dl_j, 0) + r_r w(0, dr_j)

Both are linear in x = (r_l, r_r, b) and both in metres, so one linear least squares fits
all three; no derivative of any signal is taken. They separate only when the wheels turn at
varying ratios: driven straight (dl = dr throughout) ds gives r_l + r_r, and the pose's drift
gives (r_r - r_l) / b, two equations for three unknowns. A parameter is reported only when
the run excited it: the drive covered ``MIN_DISTANCE_M`` (ratio) or turned ``MIN_TURN_RAD`` in
total (track), and the fit's standard error (from the residual and the normal matrix, which
an unexcited direction makes near-singular) is at most ``MAX_RELATIVE_ERROR`` of the value;
otherwise None, never a guess.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry, twist_from_wheel_speeds

__all__ = ["MAX_RELATIVE_ERROR", "MIN_DISTANCE_M", "MIN_TURN_RAD", "WheelGeometryFit",
           "fit_wheel_geometry"]

MIN_DISTANCE_M = 1.0
"""Distance (m, summed |ds|) the drive must cover for the radius ratio to count as excited."""
MIN_TURN_RAD = 1.0
"""Total turning (rad, summed |dyaw|) the drive must do for the track width to count."""
MAX_RELATIVE_ERROR = 0.005
"""Largest standard error of a fitted value, relative to it, for it to be reported."""

_UNIT = WheelchairGeometry(wheel_radius_m=1.0, track_width_m=1.0)


@dataclasses.dataclass(frozen=True, slots=True)
class WheelGeometryFit:
    """The fitted geometry, and what the run excited.

    left_radius_m, right_radius_m: the wheels' effective rolling radii (m).
    radius_ratio: right / left radius, or None when the run did not excite it.
    track_width_m: the effective track width (m), or None when the run did not excite it.
    distance_m, turned_rad: the drive's summed |ds| (m) and |dyaw| (rad).
    ratio_error, track_error: the standard errors relative to the values.
    intervals: pose intervals used.
    """

    left_radius_m: float
    right_radius_m: float
    radius_ratio: float | None
    track_width_m: float | None
    distance_m: float
    turned_rad: float
    ratio_error: float
    track_error: float
    intervals: int


def fit_wheel_geometry(left_turned_rad: npt.ArrayLike, right_turned_rad: npt.ArrayLike,
                       forward_m: npt.ArrayLike, yaw_change_rad: npt.ArrayLike
                       ) -> WheelGeometryFit:
    """Fit (r_l, r_r, b) to per-interval wheel angles and pose displacements (module docstring).

    Args:
        left_turned_rad, right_turned_rad: each wheel's angle change per interval (rad,
            + rolls forward).
        forward_m: the pose's displacement along its heading per interval (m).
        yaw_change_rad: the pose's yaw change per interval (rad, CCW +).

    Raises:
        ValueError: fewer than 4 intervals, or arrays of different lengths.
    """
    left = np.asarray(left_turned_rad, dtype=float)
    right = np.asarray(right_turned_rad, dtype=float)
    forward = np.asarray(forward_m, dtype=float)
    yaw = np.asarray(yaw_change_rad, dtype=float)
    if not left.shape == right.shape == forward.shape == yaw.shape or left.size < 4:
        raise ValueError(f"need >= 4 intervals of equal length, got {left.size}, {right.size}, "
                         f"{forward.size}, {yaw.size}")
    zeros = np.zeros_like(left)
    forward_of_left, yaw_of_left = twist_from_wheel_speeds(_UNIT, left, zeros)
    forward_of_right, yaw_of_right = twist_from_wheel_speeds(_UNIT, zeros, right)
    rows = np.vstack([np.column_stack([forward_of_left, forward_of_right, zeros]),
                      np.column_stack([-yaw_of_left, -yaw_of_right, yaw])])
    measured = np.concatenate([forward, zeros])
    solution, *_ = np.linalg.lstsq(rows, measured, rcond=None)
    r_left, r_right, track = (float(value) for value in solution)
    misfit = rows @ solution - measured
    variance = float(misfit @ misfit) / max(measured.size - 3, 1)
    # rcond near machine precision: an unexcited direction must show as a huge variance,
    # not be projected away as a pseudo-inverse would by default.
    covariance = variance * np.linalg.pinv(rows.T @ rows, rcond=1e-15)
    ratio = r_right / r_left
    gradient = np.array([-r_right / r_left**2, 1.0 / r_left, 0.0])  # of the ratio, delta method
    ratio_error = float(np.sqrt(max(gradient @ covariance @ gradient, 0.0))) / abs(ratio)
    track_error = float(np.sqrt(max(covariance[2, 2], 0.0))) / abs(track) if track else np.inf
    distance = float(np.sum(np.abs(forward)))
    turned = float(np.sum(np.abs(yaw)))
    ratio_seen = distance >= MIN_DISTANCE_M and ratio_error <= MAX_RELATIVE_ERROR
    track_seen = turned >= MIN_TURN_RAD and track_error <= MAX_RELATIVE_ERROR
    return WheelGeometryFit(left_radius_m=r_left, right_radius_m=r_right,
                            radius_ratio=ratio if ratio_seen else None,
                            track_width_m=track if track_seen else None,
                            distance_m=distance, turned_rad=turned, ratio_error=ratio_error,
                            track_error=float(track_error), intervals=int(left.size))
