"""The Scooter's free mode: its three wheels steered as a virtual caster under the handle wrench.

A caster chair goes where a free body would under the push. Model that body as viscous
damping expressed at the handle H: translational d_t (N*s/m) and rotational d_r
(N*m*s/rad), D = diag(d_t, d_t, d_r). Under the handle wrench W = (F_x, F_y, tau) (base
frame, tau about H) it takes the twist at H

    t_H = D^-1 W = (F_x / d_t, F_y / d_t, tau / d_r) = (v_H, omega).

The same rigid velocity field read at the base origin M (the front wheel; h = H - M, the
handle in the base frame) is

    v_M = v_H + omega z x (M - H) = (v_Hx + omega h_y, v_Hy - omega h_x),

and it vanishes at the ICR

    P = H + z x v_H / omega = H + (d_r / d_t) (z x F) / tau.

A pure torque turns the body about the handle (P = H); a pure force translates it along F
(omega = 0, P at infinity); both put P on the line through H normal to F, (d_r / d_t) |F| /
|tau| from H, on the side the torque turns toward. Only the direction of D^-1 W is used,
hence only the ratio d_r / d_t (a squared length): the wheels fix which rigid motion is
allowed, and how fast the Scooter moves along it is the person's doing, since a passive
vehicle sets no speed. Its (phi, sigma) description (``scooter_geometry.motion_from_twist``:
phi the direction of v_M, sigma = omega / |v_M|) puts every wheel's axle through P when the
driver turns it into angles (``steering_angles_from_motion``). The command moves there
straight in (phi, sigma), within the steering rate limits (``scooter_control.
steer_toward``), and the driver keeps each wheel within its motor's rate along the blend of
successive commands (``driver_logic.rate_limited_steering``): every step is one rigid
motion, all axles through one ICR.

Small inputs: the force's magnitude is reduced by ``force_threshold_n`` (its direction
kept) and the torque's by ``torque_threshold_nm``, each to no less than 0. The reduction is
continuous, so the wheels never jump as an input crosses its threshold, and a twist of the
handle with a force below the threshold turns the Scooter about the handle exactly.
"""

from __future__ import annotations

import enum
import math

import numpy as np
import numpy.typing as npt

from epc_ros.core.kinematics.scooter_geometry import motion_from_twist, point_velocity
from epc_ros.core.parameters import parameter, parameter_schema

__all__ = [
    "FreeModeLaw",
    "FreeModeParameters",
    "free_body_twist",
    "caster_steering_target",
]

FloatArray = npt.NDArray[np.float64]


class FreeModeLaw(str, enum.Enum):
    """How the Scooter's wheels are steered in MANUAL (free) mode."""

    CASTER = "caster"
    """A virtual caster: the allowed motion is the free body's under the handle wrench,
    the direction of D^-1 W (rotation about the handle under a twist)."""
    TRANSLATION = "translation"
    """The front wheel along the push, sigma = 0 (all wheels parallel): a pure translation,
    the handle torque ignored (the free mode before the caster)."""


@parameter_schema
class FreeModeParameters:
    """The Scooter's free (MANUAL) mode: the law and the free body it imitates."""

    law: FreeModeLaw = parameter(
        FreeModeLaw.CASTER,
        description="Scooter MANUAL mode: caster (the wheels allow the motion a free body "
        "damped at the handle takes under the handle wrench: a twist turns it about the "
        "handle) or translation (the front wheel along the push, no rotation); changing it "
        "while moving stops until the input is neutral",
    )
    translational_damping_n_s_per_m: float = parameter(
        40.0, unit="N*s/m", minimum=0.0, exclusive_minimum=True,
        description="d_t of the free body, at the handle (with d_r only the ratio d_r/d_t "
        "matters: the speed is the person's)",
    )
    rotational_damping_n_m_s_per_rad: float = parameter(
        10.0, unit="N*m*s/rad", minimum=0.0, exclusive_minimum=True,
        description="d_r of the free body, about the handle: force F and torque tau put the "
        "ICR (d_r/d_t)|F|/|tau| from the handle, normal to F",
    )
    force_threshold_n: float = parameter(
        5.0, unit="N", minimum=0.0,
        description="the handle force's magnitude is reduced by this (direction kept, not "
        "below 0) before it steers: a twist with a smaller force turns about the handle",
    )
    torque_threshold_nm: float = parameter(
        0.5, unit="N*m", minimum=0.0,
        description="the handle torque's magnitude is reduced by this (not below 0) before "
        "it steers; a torque above it also keeps the input from counting as neutral",
    )
    handle_position_m: tuple[float, float] = parameter(
        (-1.1, 0.0), unit="m",
        description="the handle point H (x, y, base frame) the user intent's torque is "
        "about (the input node's wrench.handle_position_m)",
    )

    def __post_init__(self) -> None:
        if len(self.handle_position_m) != 2:
            raise ValueError("FreeModeParameters.handle_position_m must be (x, y), got "
                             f"{self.handle_position_m!r}")


def _reduced(magnitude: float, threshold: float) -> float:
    """The share of an input of this magnitude left after its threshold, in [0, 1]."""
    if magnitude <= threshold:
        return 0.0
    return (magnitude - threshold) / magnitude


def free_body_twist(force_x_n: float, force_y_n: float, torque_nm: float,
                    params: FreeModeParameters) -> FloatArray:
    """The twist at M of the free body under the handle wrench (module docstring).

    Args:
        force_x_n, force_y_n: the handle force (N, base frame).
        torque_nm: the handle torque about the handle point (N*m, + = CCW).
        params: the body's damping, the thresholds and where the handle is.

    Returns:
        ``(v_x, v_y, omega)`` at M (m/s, m/s, rad/s, base frame), D^-1 W after the
        thresholds; zero when both inputs are within them. Its direction is the motion
        the wheels allow; its size is only the free body's, not the Scooter's speed.
    """
    force_share = _reduced(math.hypot(force_x_n, force_y_n), params.force_threshold_n)
    torque_share = _reduced(abs(torque_nm), params.torque_threshold_nm)
    handle_twist = (force_share * force_x_n / params.translational_damping_n_s_per_m,
                    force_share * force_y_n / params.translational_damping_n_s_per_m,
                    torque_share * torque_nm / params.rotational_damping_n_m_s_per_rad)
    # The field v(p) = v_H + omega z x (p - H) at p = M = 0 is the velocity of the point -H
    # of the field written at the origin.
    handle = np.asarray(params.handle_position_m, dtype=float)
    velocity = point_velocity(handle_twist, -handle)
    return np.array([velocity[0], velocity[1], handle_twist[2]])


def caster_steering_target(
    twist: npt.ArrayLike,
    *,
    reference_angle_rad: float,
    max_front_wheel_angle_rad: float,
    max_curvature_per_m: float,
) -> tuple[float, float, bool] | None:
    """The (phi, sigma) whose one allowed motion is a twist's, as the steering can hold it.

    Args:
        twist: ``(v_x, v_y, omega)`` at M (m/s, m/s, rad/s, base frame).
        reference_angle_rad: the front-wheel angle now (rad): of the two (phi, sigma) that
            set the same axles, ``(phi + pi, -sigma)`` the other, the one nearer it is taken,
            unless it lies beyond ``max_front_wheel_angle_rad`` (then the other, which lies
            within it when the limit is at least pi/2).
        max_front_wheel_angle_rad: |phi| limit (rad). max_curvature_per_m: |sigma| limit
            (1/m): an ICR nearer M than its inverse is held at that distance (a rotation
            about M itself: at that distance normal to the reference).

    Returns:
        ``(phi_rad, sigma_per_m, is_clipped)`` (is_clipped: sigma was limited), or None for
        a zero twist (nothing to steer toward).
    """
    vector = np.asarray(twist, dtype=float).reshape(3)
    if not np.any(vector):
        return None
    phi, sigma, _ = motion_from_twist(vector, reference_angle_rad=reference_angle_rad)
    if abs(phi) > max_front_wheel_angle_rad:
        phi, sigma = phi - math.copysign(math.pi, phi), -sigma
    clipped = abs(sigma) > max_curvature_per_m
    if clipped:
        sigma = math.copysign(max_curvature_per_m, sigma)
    return phi, sigma, clipped
