"""The Scooter's elastic path controller: front-wheel angle and curvature rates.

The tracked point M is the front steering wheel. Its velocity has speed v (signed, + along
the front wheel's rolling direction) and direction theta_m + phi, where phi is the front
wheel angle relative to the body x axis; the body turns at theta_m-dot = v * sigma, sigma
being the curvature set by where the wheels' axles meet (thesis eq. 4.2.1). With
psi = theta + phi (velocity direction minus path tangent) and d = 1 - c*y:
    s-dot = v cos(psi)/d,   y-dot = v sin(psi),   theta-dot = v sigma - c s-dot.
M's own path has curvature kappa = sigma + phi-dot / v, and in path length eta
    y''       = kappa d^2/cos^3 psi - c d (1 + sin^2 psi)/cos^2 psi - g y tan psi   (4.3.2)
    theta~'   = s' (sigma d / cos psi - (c + c_d))
    theta~''  = sigma-dot d^2/(v cos^2 psi) - (g + g_d) + sigma B,                  (4.3.3)
    B         = -g y/cos psi - 2 c d sin psi/cos^2 psi + kappa d^2 sin psi/cos^3 psi,
with theta~ = theta - theta_d(s) the orientation error and c_d, g_d the first and second
derivatives of the desired orientation theta_d(s). Two rates linearize both outputs:
    phi-dot   = v (kappa* - sigma),   kappa* from ``linearizing_curvature`` with u_y
    sigma-dot = v cos^2 psi / d^2 (u_theta + g + g_d - sigma B)                      (4.3.4)
so that y'' = u_y and theta~'' = u_theta, with the elastic PD laws of eqs. 4.4.1-4.4.2
(input signs fixed, as for the wheelchair; the damping terms scaled by delta(alpha), by
default 1, see ``elastic.DampingScaling``). B is evaluated with the curvature kappa that the
rate-limited phi-dot actually produces, so the orientation loop stays exact while the
translation loop is saturated.

Where |cos psi| is small neither rate has authority: the front wheel is turned toward a
bounded approach angle (a reaching law) and sigma is held.
"""

from __future__ import annotations

import dataclasses
import enum
import math

import numpy as np

from epc_ros.core.control.elastic import DampingScaling, damping_factor
from epc_ros.core.control.path_following import (
    FrenetState,
    LimitFlag,
    approach_direction,
    check_approach_angle,
    distance_factor_and_sign_scalar,
    elastic_auxiliary_input,
    linearizing_curvature,
    safe_distance_factor,
    scalar_or_array,
    travel_sign,
    wrap_angle,
)
from epc_ros.core.geometry.heading_profile import HeadingProfile
from epc_ros.core.parameters import parameter, parameter_schema

__all__ = [
    "OrientationMode",
    "UserControls",
    "OrientationProfile",
    "OrientationReference",
    "WaypointOrientation",
    "orientation_reference",
    "ScooterControlParameters",
    "ScooterCommand",
    "scooter_law",
    "integrate_steering",
    "steer_toward",
    "steering_nearest",
]


class OrientationMode(str, enum.Enum):
    """Where the desired body orientation theta_d(s) comes from (relative to the path)."""

    PATH_RELATIVE = "path_relative"
    """offset + amplitude sin(...) relative to the path tangent (``OrientationProfile``)."""
    WORLD_FIXED = "world_fixed"
    """A fixed heading in the path frame (a car door carried at one heading):
    theta_d(s) = world_heading - theta_c(s), so c_d = -c_c and g_d = -g_c."""
    FREE = "free"
    """No orientation spring: u_theta = -k_v,theta theta~' + k_tau tau about the
    path-relative reference, so without torque the body stops turning relative to it and a
    torque turns it (alpha_2 = 1 would also remove the damping)."""
    WAYPOINT_HEADINGS = "waypoint_headings"
    """The heading the path gives per waypoint (a waypoints path with ``headings_rad``),
    a C2 spline theta_w(s): theta_d(s) = theta_w(s) - theta_c(s), c_d = theta_w' - c_c,
    g_d = theta_w'' - g_c (``WaypointOrientation``). A path without headings is refused
    in this mode."""


class UserControls(str, enum.Enum):
    """What the person's handle wrench may deform (the thesis simulator's options, 5.1)."""

    BOTH = "both"
    """The push moves the front wheel's path (alpha_1) and the twist the body (alpha_2)."""
    FRONT_WHEEL = "front_wheel"
    """"Control front wheel": only the push deforms (y elastic); the twist is ignored and
    the orientation loop holds theta~ on theta_d(s) rigidly."""
    CURVATURE = "curvature"
    """"Control curvature": only the twist deforms (theta~ elastic); the push is ignored and
    the front wheel holds y on the path rigidly."""


@parameter_schema
class OrientationProfile:
    """The desired body orientation relative to the path, theta_d(s) (rad).

    theta_d(s) = offset + amplitude * sin(2 pi s / wavelength + phase): constant when the
    amplitude is 0 (the usual case: body aligned with the path plus an offset). ``mode``
    (OrientationMode) replaces it by a world-fixed heading, or frees the orientation.
    """

    mode: OrientationMode = parameter(
        OrientationMode.PATH_RELATIVE,
        description="path_relative (offset + sinusoid), world_fixed (world_heading_rad in "
        "the path frame), free (no orientation spring: a torque turns the body, which "
        "then keeps its angle to the path) or waypoint_headings (the path's headings_rad, "
        "refused while the path gives none); changing it while moving stops until the "
        "input is neutral",
    )
    world_heading_rad: float = parameter(
        0.0, unit="rad", minimum=-math.pi, maximum=math.pi,
        description="world_fixed: the body heading wanted, in the path's frame",
    )

    offset_rad: float = parameter(
        0.0, unit="rad", minimum=-math.pi, maximum=math.pi,
        description="constant desired orientation of the body relative to the path",
    )
    amplitude_rad: float = parameter(
        0.0, unit="rad", minimum=-math.pi, maximum=math.pi,
        description="amplitude of a sinusoidal desired orientation along the path",
    )
    wavelength_m: float = parameter(
        10.0, unit="m", minimum=0.0, exclusive_minimum=True,
        description="wavelength of the sinusoidal desired orientation",
    )
    phase_rad: float = parameter(
        0.0, unit="rad", minimum=-2.0 * math.pi, maximum=2.0 * math.pi,
        description="phase of the sinusoidal desired orientation at s = 0",
    )

    def evaluate_on_path(self, state: FrenetState):
        """(theta_d, c_d, g_d) at a Frenet state (floats or arrays), in every mode but
        waypoint_headings, whose reference needs the path (:func:`orientation_reference`)."""
        if self.mode is OrientationMode.WAYPOINT_HEADINGS:
            raise ValueError("orientation mode waypoint_headings takes its reference from "
                             "the path: use orientation_reference(profile, path)")
        if self.mode is OrientationMode.WORLD_FIXED:
            return (wrap_angle(self.world_heading_rad - state.tangent_rad),
                    -state.curvature_per_m, -state.curvature_rate_per_m2)
        return self.evaluate(state.s_m)

    def evaluate(self, s_m):
        """(theta_d in rad, c_d = d theta_d/ds in rad/m, g_d = d^2 theta_d/ds^2 in rad/m^2)
        of the path-relative profile (the reference of the path_relative and free modes)."""
        k = 2.0 * math.pi / self.wavelength_m
        if isinstance(s_m, float):
            phase = k * s_m + self.phase_rad
            sin_phase = math.sin(phase)
            return (self.offset_rad + self.amplitude_rad * sin_phase,
                    self.amplitude_rad * k * math.cos(phase),
                    -self.amplitude_rad * k * k * sin_phase)
        phase = k * np.asarray(s_m, dtype=float) + self.phase_rad
        theta_d = self.offset_rad + self.amplitude_rad * np.sin(phase)
        c_d = self.amplitude_rad * k * np.cos(phase)
        g_d = -self.amplitude_rad * k * k * np.sin(phase)
        return scalar_or_array(theta_d), scalar_or_array(c_d), scalar_or_array(g_d)


@dataclasses.dataclass(frozen=True)
class WaypointOrientation:
    """The reference of the ``waypoint_headings`` mode: the path's per-waypoint headings.

    theta_d(s) = theta_w(s) - theta_c(s) (wrapped), c_d = theta_w'(s) - c_c(s) and
    g_d = theta_w''(s) - g_c(s), from the path's :class:`HeadingProfile` theta_w. Used in
    place of an :class:`OrientationProfile` by :func:`scooter_law` (build it with
    :func:`orientation_reference`)."""

    headings: HeadingProfile
    mode: OrientationMode = OrientationMode.WAYPOINT_HEADINGS

    def evaluate_on_path(self, state: FrenetState):
        """(theta_d, c_d, g_d) at a Frenet state (floats or arrays)."""
        heading, rate, acceleration = self.headings.evaluate(state.s_m)
        return (wrap_angle(heading - state.tangent_rad),
                rate - state.curvature_per_m, acceleration - state.curvature_rate_per_m2)


OrientationReference = OrientationProfile | WaypointOrientation


def orientation_reference(profile: OrientationProfile, path) -> OrientationReference:
    """What :func:`scooter_law` takes for ``profile`` on ``path`` (a GuidePath or None).

    Raises:
        ValueError: the mode is waypoint_headings and the path gives no headings (a
            waypoints path without ``headings_rad``, or no path): the reason, to refuse the
            path or the mode with.
    """
    if profile.mode is not OrientationMode.WAYPOINT_HEADINGS:
        return profile
    headings = None if path is None else path.heading_profile
    if headings is None:
        raise ValueError("orientation.mode waypoint_headings needs a waypoints path with "
                         "headings_rad (one world heading per waypoint); "
                         + ("there is no path" if path is None else
                            f"this {path.kind.value} path gives none"))
    return WaypointOrientation(headings)


@parameter_schema
class ScooterControlParameters:
    """Gains and guards of the Scooter's path controller."""

    k_p_lateral: float = parameter(
        1.0, unit="1/m^2", minimum=0.0, exclusive_minimum=True,
        description="stiffness of y'' + k_v y' + k_p y = 0 (in path length)",
    )
    k_v_lateral: float = parameter(
        2.0, unit="1/m", minimum=0.0, exclusive_minimum=True,
        description="damping of y'' + k_v y' + k_p y = 0 (in path length)",
    )
    k_p_orientation: float = parameter(
        1.0, unit="1/m^2", minimum=0.0, exclusive_minimum=True,
        description="stiffness of the orientation error loop (in path length)",
    )
    k_v_orientation: float = parameter(
        2.0, unit="1/m", minimum=0.0, exclusive_minimum=True,
        description="damping of the orientation error loop (in path length)",
    )
    k_f: float = parameter(
        0.02, unit="1/(N*m)", minimum=0.0,
        description="gain of the normal force F_perp in u_y",
    )
    k_tau: float = parameter(
        0.02, unit="rad/(N*m^3)", minimum=0.0,
        description="gain of the handle torque in u_theta",
    )
    max_front_wheel_angle_rad: float = parameter(
        2.0, unit="rad", minimum=0.0, maximum=math.pi, exclusive_minimum=True,
        description="|front_wheel_angle| limit",
    )
    max_front_wheel_rate_rad_s: float = parameter(
        3.0, unit="rad/s", minimum=0.0, exclusive_minimum=True,
        description="front wheel steering rate limit",
    )
    max_curvature_per_m: float = parameter(
        2.0, unit="1/m", minimum=0.0, exclusive_minimum=True,
        description="|sigma| limit (body turn rate = v * sigma)",
    )
    max_curvature_rate_per_m_s: float = parameter(
        5.0, unit="1/(m*s)", minimum=0.0, exclusive_minimum=True,
        description="|sigma-dot| limit",
    )
    min_distance_factor: float = parameter(
        0.1, minimum=0.0, maximum=1.0, exclusive_minimum=True,
        description="floor of d = 1 - c*y: guards the centre of curvature",
    )
    min_authority_cos: float = parameter(
        0.2, minimum=0.0, maximum=0.9, exclusive_minimum=True,
        description="|cos(psi)| below which the reaching law steers the front wheel",
    )
    max_approach_angle_rad: float = parameter(
        1.0, unit="rad", minimum=0.0, maximum=1.3, exclusive_minimum=True,
        description="steepest approach angle the reaching law aims for",
    )
    reaching_gain_per_m: float = parameter(
        3.0, unit="1/m", minimum=0.0, exclusive_minimum=True,
        description="front-wheel gain of the reaching law: rate = gain * |v| * error",
    )
    max_restoring_deviation_m: float = parameter(
        2.0, unit="m", minimum=0.0, exclusive_minimum=True,
        description="|y| beyond which the spring term k_p*y stops growing; set it beyond "
        "the deviation at full input",
    )
    elastic_damping: DampingScaling = parameter(
        DampingScaling.UNSCALED,
        description="how alpha_1 and alpha_2 scale the damping terms: one_minus_alpha (the "
        "thesis: overshoots while elastic), unscaled, or sqrt_one_minus_alpha (keeps the "
        "damping ratios)",
    )
    max_steering_inconsistency: float = parameter(
        0.1, minimum=0.0, maximum=1.0, exclusive_minimum=True,
        description="measured steering angles further than this from any rigid motion (e.g. "
        "the splay pose) give no (phi, sigma) to integrate from: the command starts from M "
        "rolling along the path tangent instead",
    )

    user_controls: UserControls = parameter(
        UserControls.BOTH,
        description="what the handle may deform: both, front_wheel (the push moves y; the "
        "twist is ignored, theta~ held) or curvature (the twist turns the body; the push is "
        "ignored, y held); changing it while moving stops until the input is neutral",
    )

    brake_deceleration_fraction: float = parameter(
        0.5, minimum=0.0, maximum=1.0, exclusive_minimum=True,
        description="a Scooter stop follows a speed profile braking at this fraction of the "
        "controller's max_deceleration_mps2, the wheels splayed by as much as keeps M on it "
        "(the headroom absorbs the tracking error)",
    )
    splay_integral_gain_per_m: float = parameter(
        4.0, unit="1/m", minimum=0.0, maximum=1000.0,
        description="a Scooter stop's splay fraction integrates the excess of M's speed over "
        "the stop profile: this much per metre M runs ahead of it (and back as it falls "
        "behind), so the drag settles wherever the push behind it needs",
    )
    splay_proportional_gain_s_per_m: float = parameter(
        1.0, unit="s/m", minimum=0.0, maximum=1000.0,
        description="and adds this much splay fraction per m/s of that excess (the quick "
        "part of the brake)",
    )

    def __post_init__(self) -> None:
        check_approach_angle("ScooterControlParameters", self.max_approach_angle_rad,
                             self.min_authority_cos)


@dataclasses.dataclass(frozen=True, slots=True)
class ScooterCommand:
    """One evaluation of the Scooter's law (floats, or arrays over N vehicles).

    Attributes:
        front_wheel_rate_rad_s: phi-dot (rad/s), after the rate limit.
        curvature_rate_per_m_s: sigma-dot (1/(m*s)), after the rate limit.
        u_y: wanted y'' (1/m). u_theta: wanted orientation_error'' (rad/m^2).
        lateral_slope: y'. orientation_error_rad: theta~ (rad). orientation_slope: theta~'.
        limits: LimitFlag bits (int).
    """

    front_wheel_rate_rad_s: np.ndarray | float
    curvature_rate_per_m_s: np.ndarray | float
    u_y: np.ndarray | float
    u_theta: np.ndarray | float
    lateral_slope: np.ndarray | float
    orientation_error_rad: np.ndarray | float
    orientation_slope: np.ndarray | float
    limits: np.ndarray | int


def scooter_law(
    state: FrenetState,
    *,
    front_wheel_angle_rad,
    curvature_per_m,
    speed_mps,
    normal_input,
    torque_input,
    alpha_translation,
    alpha_rotation,
    orientation: OrientationReference,
    params: ScooterControlParameters,
) -> ScooterCommand:
    """Rates of front_wheel_angle and sigma that make y'' = u_y and theta~'' = u_theta.

    Args:
        state: Frenet state of the front wheel M; its heading error is the body's
            (theta_m - theta_c).
        front_wheel_angle_rad: measured phi (rad). curvature_per_m: measured sigma (1/m).
        speed_mps: v of M along the front wheel's rolling direction (m/s, signed).
        normal_input: F_perp (N, + toward +y). torque_input: handle torque (N*m, + = CCW).
        alpha_translation, alpha_rotation: alpha_1 and alpha_2.
        orientation: where theta_d(s) comes from: an OrientationProfile, or the path's
            headings (:func:`orientation_reference`).
        params: gains and guards.
    """
    scalar_inputs = (state.s_m, state.lateral_m, state.heading_error_rad,
                     state.curvature_per_m, state.curvature_rate_per_m2,
                     front_wheel_angle_rad, curvature_per_m, speed_mps, normal_input,
                     torque_input, alpha_translation, alpha_rotation)
    if all(isinstance(value, (float, int)) and not isinstance(value, bool)
           for value in scalar_inputs):
        return _scooter_law_scalar(*(float(value) for value in scalar_inputs),
                                   orientation, params, float(state.tangent_rad))
    y = np.asarray(state.lateral_m, dtype=float)
    c = np.asarray(state.curvature_per_m, dtype=float)
    g = np.asarray(state.curvature_rate_per_m2, dtype=float)
    phi = np.asarray(front_wheel_angle_rad, dtype=float)
    sigma = np.asarray(curvature_per_m, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    theta_d, c_d, g_d = orientation.evaluate_on_path(state)
    orientation_error = wrap_angle(np.asarray(state.heading_error_rad) - theta_d)

    psi = np.asarray(state.heading_error_rad, dtype=float) + phi
    cos_psi, sin_psi = np.cos(psi), np.sin(psi)
    safe_cos = np.where(np.abs(cos_psi) < 1e-6, np.copysign(1e-6, cos_psi), cos_psi)
    d, clamped = safe_distance_factor(c, y, params.min_distance_factor)
    sign = travel_sign(v, cos_psi)
    limits = np.where(clamped, int(LimitFlag.CURVATURE_SINGULARITY), 0)

    lateral_slope = np.clip(sin_psi / safe_cos * d * sign, -1e6, 1e6)
    scaling = DampingScaling(params.elastic_damping)
    thesis = scaling is DampingScaling.ONE_MINUS_ALPHA
    u_y, saturated = elastic_auxiliary_input(
        y, lateral_slope, normal_input, alpha_translation,
        stiffness=params.k_p_lateral, damping=params.k_v_lateral if thesis else 0.0,
        input_gain=params.k_f, error_limit=params.max_restoring_deviation_m)
    if not thesis:
        u_y = u_y - (damping_factor(np.asarray(alpha_translation, dtype=float), scaling)
                     * params.k_v_lateral * lateral_slope)
    limits = limits | np.where(saturated, int(LimitFlag.DEVIATION), 0)
    wanted_curvature = linearizing_curvature(y, psi, c, g, d, u_y)
    front_rate = v * (wanted_curvature - sigma)

    no_authority = np.abs(cos_psi) < params.min_authority_cos
    if np.any(no_authority):
        target = approach_direction(
            v, y, d, sign, stiffness=params.k_p_lateral, damping=params.k_v_lateral,
            error_limit=params.max_restoring_deviation_m,
            max_approach_angle_rad=params.max_approach_angle_rad)
        # psi-dot = v sigma + phi-dot - c s-dot; aim psi-dot at the reaching correction.
        reach = (params.reaching_gain_per_m * np.abs(v) * wrap_angle(target - psi)
                 - v * sigma + c * v * cos_psi / d)
        front_rate = np.where(no_authority, reach, front_rate)
        limits = limits | np.where(no_authority, int(LimitFlag.NO_AUTHORITY), 0)

    max_front_rate = params.max_front_wheel_rate_rad_s
    limited_front_rate = np.clip(front_rate, -max_front_rate, max_front_rate)
    rate_limited = limited_front_rate != front_rate

    # Curvature of M's path that the applied phi-dot really gives (kappa* at standstill).
    moving = np.abs(v) > 1e-9
    applied_curvature = np.where(
        moving, sigma + limited_front_rate / np.where(moving, v, 1.0), wanted_curvature)
    orientation_slope = sign * (sigma * d / safe_cos - (c + c_d))
    if orientation.mode is OrientationMode.FREE:
        u_theta = (-params.k_v_orientation * orientation_slope
                   + params.k_tau * np.asarray(torque_input, dtype=float))
    else:
        u_theta, _ = elastic_auxiliary_input(
            orientation_error, orientation_slope, torque_input, alpha_rotation,
            stiffness=params.k_p_orientation,
            damping=params.k_v_orientation if thesis else 0.0, input_gain=params.k_tau)
        if not thesis:
            u_theta = u_theta - (damping_factor(np.asarray(alpha_rotation, dtype=float),
                                                scaling)
                                 * params.k_v_orientation * orientation_slope)
    coupling = (-g * y / safe_cos - 2.0 * c * d * sin_psi / safe_cos**2
                + applied_curvature * d**2 * sin_psi / safe_cos**3)
    curvature_rate = v * cos_psi**2 / d**2 * (u_theta + g + g_d - sigma * coupling)
    curvature_rate = np.where(no_authority, 0.0, curvature_rate)
    max_curvature_rate = params.max_curvature_rate_per_m_s
    limited_curvature_rate = np.clip(curvature_rate, -max_curvature_rate, max_curvature_rate)
    rate_limited = rate_limited | (limited_curvature_rate != curvature_rate)
    limits = limits | np.where(rate_limited, int(LimitFlag.STEERING_RATE), 0)

    return ScooterCommand(
        front_wheel_rate_rad_s=scalar_or_array(limited_front_rate),
        curvature_rate_per_m_s=scalar_or_array(limited_curvature_rate),
        u_y=scalar_or_array(u_y),
        u_theta=scalar_or_array(u_theta),
        lateral_slope=scalar_or_array(lateral_slope),
        orientation_error_rad=scalar_or_array(orientation_error),
        orientation_slope=scalar_or_array(orientation_slope),
        limits=scalar_or_array(limits, int),
    )


_CURVATURE_SINGULARITY = int(LimitFlag.CURVATURE_SINGULARITY)
_DEVIATION = int(LimitFlag.DEVIATION)
_NO_AUTHORITY = int(LimitFlag.NO_AUTHORITY)
_STEERING_RATE = int(LimitFlag.STEERING_RATE)
_STEERING_ANGLE = int(LimitFlag.STEERING_ANGLE)


def _wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def _clip(value: float, limit: float) -> float:
    return -limit if value < -limit else limit if value > limit else value


def _scooter_law_scalar(s: float, y: float, theta: float, c: float, g: float, phi: float,
                        sigma: float, v: float, f_perp: float, torque: float, alpha_1: float,
                        alpha_2: float, orientation: OrientationReference,
                        params: ScooterControlParameters,
                        tangent: float = 0.0) -> ScooterCommand:
    """``scooter_law`` for one vehicle in float arithmetic: the same steps and guards
    (numpy's overhead per call would cost more than the arithmetic; tests compare both)."""
    if orientation.mode is OrientationMode.WORLD_FIXED:
        theta_d, c_d, g_d = _wrap(orientation.world_heading_rad - tangent), -c, -g
    elif orientation.mode is OrientationMode.WAYPOINT_HEADINGS:
        heading, rate, acceleration = orientation.headings.evaluate(s)
        theta_d, c_d, g_d = _wrap(heading - tangent), rate - c, acceleration - g
    else:
        k = 2.0 * math.pi / orientation.wavelength_m
        phase = k * s + orientation.phase_rad
        sin_phase = math.sin(phase)
        theta_d = orientation.offset_rad + orientation.amplitude_rad * sin_phase
        c_d = orientation.amplitude_rad * k * math.cos(phase)
        g_d = -orientation.amplitude_rad * k * k * sin_phase
    orientation_error = _wrap(theta - theta_d)

    psi = theta + phi
    cos_psi, sin_psi = math.cos(psi), math.sin(psi)
    safe_cos = math.copysign(1e-6, cos_psi) if abs(cos_psi) < 1e-6 else cos_psi
    d, clamped, sign = distance_factor_and_sign_scalar(c, y, v, cos_psi,
                                                       params.min_distance_factor)
    limits = _CURVATURE_SINGULARITY if clamped else 0

    lateral_slope = _clip(sin_psi / safe_cos * d * sign, 1e6)
    error_limit = params.max_restoring_deviation_m
    spring_error = _clip(y, error_limit)
    if abs(y) > error_limit:
        limits |= _DEVIATION
    scaling = params.elastic_damping
    thesis = scaling is DampingScaling.ONE_MINUS_ALPHA
    if thesis:
        u_y = (-(1.0 - alpha_1) * (params.k_p_lateral * spring_error
                                   + params.k_v_lateral * lateral_slope)
               + alpha_1 * params.k_f * f_perp)
    else:
        u_y = (-(1.0 - alpha_1) * params.k_p_lateral * spring_error
               - damping_factor(alpha_1, scaling) * params.k_v_lateral * lateral_slope
               + alpha_1 * params.k_f * f_perp)
    wanted_curvature = (u_y * cos_psi**3 / d**2
                        + c * cos_psi * (1.0 + sin_psi**2) / d
                        + g * y * sin_psi * cos_psi**2 / d**2)
    front_rate = v * (wanted_curvature - sigma)

    no_authority = abs(cos_psi) < params.min_authority_cos
    if no_authority:
        wanted_slope = -(params.k_p_lateral / params.k_v_lateral) * spring_error
        max_slope = math.tan(params.max_approach_angle_rad)
        target = math.atan2(_clip(wanted_slope / d, max_slope), sign)
        if v < 0.0:
            target = target + math.pi
        front_rate = (params.reaching_gain_per_m * abs(v) * _wrap(target - psi)
                      - v * sigma + c * v * cos_psi / d)
        limits |= _NO_AUTHORITY

    limited_front_rate = _clip(front_rate, params.max_front_wheel_rate_rad_s)
    rate_limited = limited_front_rate != front_rate

    applied_curvature = (sigma + limited_front_rate / v if abs(v) > 1e-9
                         else wanted_curvature)
    orientation_slope = sign * (sigma * d / safe_cos - (c + c_d))
    if orientation.mode is OrientationMode.FREE:
        u_theta = -params.k_v_orientation * orientation_slope + params.k_tau * torque
    elif thesis:
        u_theta = (-(1.0 - alpha_2) * (params.k_p_orientation * orientation_error
                                       + params.k_v_orientation * orientation_slope)
                   + alpha_2 * params.k_tau * torque)
    else:
        u_theta = (-(1.0 - alpha_2) * params.k_p_orientation * orientation_error
                   - damping_factor(alpha_2, scaling) * params.k_v_orientation
                   * orientation_slope
                   + alpha_2 * params.k_tau * torque)
    coupling = (-g * y / safe_cos - 2.0 * c * d * sin_psi / safe_cos**2
                + applied_curvature * d**2 * sin_psi / safe_cos**3)
    curvature_rate = v * cos_psi**2 / d**2 * (u_theta + g + g_d - sigma * coupling)
    if no_authority:
        curvature_rate = 0.0
    limited_curvature_rate = _clip(curvature_rate, params.max_curvature_rate_per_m_s)
    if rate_limited or limited_curvature_rate != curvature_rate:
        limits |= _STEERING_RATE
    return ScooterCommand(
        front_wheel_rate_rad_s=limited_front_rate, curvature_rate_per_m_s=limited_curvature_rate,
        u_y=u_y, u_theta=u_theta, lateral_slope=lateral_slope,
        orientation_error_rad=orientation_error, orientation_slope=orientation_slope,
        limits=limits)


def integrate_steering(
    measured_front_wheel_angle_rad,
    measured_curvature_per_m,
    command: ScooterCommand,
    period_s: float,
    params: ScooterControlParameters,
):
    """The next commanded (front_wheel_angle, sigma), integrated from the MEASURED values.

    Integrating from what the wheels really did, not from the last command, means a rate
    limit downstream cannot wind the command up.

    Returns:
        (front_wheel_angle_rad, curvature_per_m, limits): limits has STEERING_ANGLE set
        where the angle or curvature limit clipped the result.
    """
    angle = measured_front_wheel_angle_rad + command.front_wheel_rate_rad_s * period_s
    curvature = measured_curvature_per_m + command.curvature_rate_per_m_s * period_s
    if isinstance(angle, float) and isinstance(curvature, float) and isinstance(
            command.limits, int):
        limited_angle = _clip(angle, params.max_front_wheel_angle_rad)
        limited_curvature = _clip(curvature, params.max_curvature_per_m)
        clipped = limited_angle != angle or limited_curvature != curvature
        return (limited_angle, limited_curvature,
                command.limits | (_STEERING_ANGLE if clipped else 0))
    limited_angle = np.clip(angle, -params.max_front_wheel_angle_rad,
                            params.max_front_wheel_angle_rad)
    limited_curvature = np.clip(curvature, -params.max_curvature_per_m,
                                params.max_curvature_per_m)
    clipped = (limited_angle != angle) | (limited_curvature != curvature)
    limits = np.asarray(command.limits) | np.where(clipped, int(LimitFlag.STEERING_ANGLE), 0)
    return (scalar_or_array(limited_angle), scalar_or_array(limited_curvature),
            scalar_or_array(limits, int))


def steer_toward(
    measured_front_wheel_angle_rad: float,
    measured_curvature_per_m: float,
    target_front_wheel_angle_rad: float,
    target_curvature_per_m: float,
    period_s: float,
    params: ScooterControlParameters,
) -> tuple[float, float, int]:
    """One period's step of (phi, sigma) straight toward a target, within the rate limits.

    Both move by the same fraction of the way, the largest that keeps phi-dot within
    ``max_front_wheel_rate_rad_s`` and sigma-dot within ``max_curvature_rate_per_m_s``, so
    they arrive together; integrated from the MEASURED values by ``integrate_steering``.
    Every (phi, sigma) is one rigid motion, so each command puts all axles through one ICR
    (the driver's rate limit per wheel keeps them so in between:
    ``driver_logic.rate_limited_steering``). Each rate clipped alone instead, sigma (the
    faster) arrives first and the ICR then swings around M at 1/sigma, across a rear wheel
    if one lies near that circle, which must then turn by about half a turn.

    Args:
        measured_front_wheel_angle_rad, measured_curvature_per_m: (phi, sigma) now (rad,
            1/m), written nearest the last command (``steering_nearest``).
        target_front_wheel_angle_rad, target_curvature_per_m: where to go (rad, 1/m).
        period_s: the control period (s, > 0).
        params: the rate and angle limits.

    Returns:
        ``(front_wheel_angle_rad, curvature_per_m, limits)``: LimitFlag bits STEERING_RATE
        where a rate limit shortened the step, STEERING_ANGLE where an angle limit clipped it.
    """
    front_change = target_front_wheel_angle_rad - measured_front_wheel_angle_rad
    curvature_change = target_curvature_per_m - measured_curvature_per_m
    fraction = 1.0
    for change, rate in ((front_change, params.max_front_wheel_rate_rad_s),
                         (curvature_change, params.max_curvature_rate_per_m_s)):
        if abs(change) > rate * period_s:
            fraction = min(fraction, rate * period_s / abs(change))
    command = ScooterCommand(
        front_wheel_rate_rad_s=fraction * front_change / period_s,
        curvature_rate_per_m_s=fraction * curvature_change / period_s, u_y=0.0, u_theta=0.0,
        lateral_slope=0.0, orientation_error_rad=0.0, orientation_slope=0.0,
        limits=_STEERING_RATE if fraction < 1.0 else 0)
    angle, curvature, limits = integrate_steering(
        measured_front_wheel_angle_rad, measured_curvature_per_m, command, period_s, params)
    return float(angle), float(curvature), int(limits)


def steering_nearest(front_wheel_angle_rad: float, curvature_per_m: float, speed_mps: float,
                     reference_angle_rad: float) -> tuple[float, float, float]:
    """The one motion (phi, sigma, v) written with the front-wheel angle nearest a reference.

    A steered wheel's axle fixes phi only modulo pi: (phi + pi, -sigma, -v) is the same
    motion, the rolling direction and the speed's sign swapped (the body still turns at
    v * sigma). The measured joints give one of them, but the law reads M's travel from the
    pair: in the other one a forward push is a negative v, and its angle can sit past
    ``max_front_wheel_angle_rad`` where integrating phi-dot clips at the limit. Written
    nearest the angle the law last commanded, the state continues the law's own rolling
    direction whichever representative the steering motors took.

    Args:
        front_wheel_angle_rad: measured phi (rad, body frame). curvature_per_m: sigma (1/m).
        speed_mps: v of M along phi's rolling direction (m/s, signed).
        reference_angle_rad: the front-wheel angle last commanded (rad).

    Returns:
        (phi, sigma, v) with |phi - reference| <= pi/2.
    """
    half_turns = round((reference_angle_rad - front_wheel_angle_rad) / math.pi)
    if half_turns % 2 == 0:
        return front_wheel_angle_rad + half_turns * math.pi, curvature_per_m, speed_mps
    return front_wheel_angle_rad + half_turns * math.pi, -curvature_per_m, -speed_mps
