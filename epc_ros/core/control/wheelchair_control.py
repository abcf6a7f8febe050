"""The wheelchair's (unicycle's) elastic path controller: turn rate from the Frenet state.

Kinematics (thesis eq. 2.3.6), with d = 1 - c*y:
    s-dot = v cos(theta) / d,   y-dot = v sin(theta),   theta_m-dot = w.
In path length eta (eta-dot = |s-dot|, s' = sign(v cos(theta)/d)):
    y'  = tan(theta) * d * s'                                          (eq. 2.4.1)
    y'' = w d^2 / (v cos^3 theta) - c d (1 + sin^2 theta)/cos^2 theta - g y tan(theta)
                                                                          (eq. 2.4.2)
Solving y'' = u for w gives the linearizing turn rate (eq. 2.4.3), written here with every
1/cos(theta) cancelled so that it stays finite at theta = +-90 deg:
    w = v [u cos^3(theta)/d^2 + c cos(theta) (1 + sin^2 theta)/d + g y sin(theta) cos^2(theta)/d^2]
and the elastic auxiliary input (eq. 3.2.1, sign fixed so that pushing left moves left):
    u = -(1 - alpha) k_p y - delta(alpha) k_v y' + alpha k_f F_perp,
delta = 1 - alpha in the thesis, 1 by default (``elastic_damping``, ``elastic.DampingScaling``).
With alpha = 0 the closed loop is y'' + k_v y' + k_p y = 0 in eta, whatever v(t).

Guards (each flagged in ``limits``): d clamped away from 0 near the centre of curvature;
where |cos(theta)| is small the law has no authority (y' is unbounded and w -> 0, so the
vehicle would drive perpendicular to the path for ever): a reaching law then turns the
heading toward an approach angle of at most ``max_approach_angle_rad``; the spring term
k_p*y is saturated at ``max_restoring_deviation_m`` so that far from the path the vehicle
approaches along a bounded slope instead of turning perpendicular to it; finally the turn
rate is limited by ``max_turn_rate_rad_s`` and by the lateral acceleration |v w|.

Lag compensation (:func:`compensate_drive_lag`). The law is exact when the base turns at
the commanded rate; a real drive lags. Model: each wheel speed omega_i follows its command
through tau * omega_i-dot = omega_i_cmd - omega_i, with |omega_i-dot| <= A. The map
(v, w) -> (omega_L, omega_R) is linear and constant, so v and w lag alike:
tau v-dot = v_cmd - v and tau w-dot = w_cmd - w. The closed loop in eta sees only the
curvature of the motion, kappa = w / v (y'' above is a function of kappa and the state), so
the design holds when w(t) = v(t) kappa_d(state(t)) with v the speed the base really has.
The speed lags too, so it matters: with w compensated against the commanded speed v_d, the
base drives kappa_d v_d / v, too sharp while it speeds up (v < v_d), just when the loop
converges. Two cures: invert the speed lag as well (v_cmd = v_d + tau v_d-dot), or evaluate
the law at the speed the base has. The controller's speed profile is jerk-limited only on
the way up: its acceleration drops to 0 in one tick when the target is reached, so the
inverse v_cmd would step by tau * a there, which the driver's rate limits clip. Hence the
second: the controller runs the drive model on its own speed commands (the commanded speed
held over each tick, solved exactly), evaluates the law at that speed v with v-dot =
(v_cmd - v)/tau, leaves the speed command as it is and commands w_cmd = w_d + tau w_d-dot.
Inverting the lag this way leaves the error e = w - w_d with tau e-dot = -e: zero from rest,
and it stays zero. w_d-dot = v-dot kappa_d + v kappa_d-dot, kappa_d-dot by the chain rule
along the unicycle kinematics under the motion designed (w = w_d), never from a difference
across ticks:
    s-dot = v cos(theta)/d,  y-dot = v sin(theta),  theta-dot = w_d - c s-dot,
    c-dot = g s-dot,  g-dot = h s-dot (h = dg/ds),  d-dot = -(c-dot y + c y-dot),
    y'-dot = s' (d-dot tan(theta) + d theta-dot / cos^2(theta)),
    u-dot = -(1 - alpha) k_p y-dot [|y| < max_restoring_deviation_m] - delta k_v y'-dot,
and with C = cos(theta), S = sin(theta):
    kappa_d-dot = u-dot C^3/d^2 - 3 u C^2 S theta-dot/d^2 - 2 u C^3 d-dot/d^3
                + c-dot C (1 + S^2)/d + c S (1 - 3 S^2) theta-dot/d - c C (1 + S^2) d-dot/d^2
                + (g-dot y + g y-dot) S C^2/d^2 + g y C (C^2 - 2 S^2) theta-dot/d^2
                - 2 g y S C^2 d-dot/d^3.
alpha and F_perp are held over the tick (their rates are the person's, not the vehicle's).
The turn-rate lead is left out where the linearizing law is not what commands the turn
(reaching law, turn-rate or lateral-acceleration limit, clamped d).
Saturation: the motion asks each wheel for (v-dot -+ w_d-dot b/2)/r; the drive gives at most
A (its lag saturates once |omega_cmd - omega| > tau A), so |w_d-dot| is capped at
2 (A r - |v-dot|)/b in the lead and LimitFlag.DRIVE_ACCELERATION is set. With tau = 0 the
caller skips all of this: the command is the law's at the commanded speed, bit for bit.

The command hold. The controller samples the state at t_k = k T (T = 1/control_rate_hz)
and its command is held until the next tick, so over [t_k, t_k + T] the drive is fed
w_cmd(t_k) = w_cmd(t) - (t - t_k) w_cmd-dot + O(T^2): on average over the tick the command the
drive sees is w_cmd(t - T/2), the zero-order hold's delay of half a period (its transfer
function (1 - e^{-sT})/(sT) = e^{-sT/2} (1 + O(s^2 T^2))). The drive in Laplace terms is
1/(1 + tau s); what makes drive(hold(w_cmd)) = w_d to first order in s is
w_cmd = (1 + tau s)(1 + s T/2) w_d = w_d + (tau + T/2) w_d-dot + O(s^2). So the lead's time
constant is tau + T/2 (``hold_delay_s`` = T/2, from the caller; 0 leaves the lead tau w_d-dot
as it was before the hold was accounted for). The speed needs no such term: the drive model
the law is evaluated at already solves the held speed command exactly over each tick.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from epc_ros.core.control.elastic import (
    DAMPING_CODES,
    DampingScaling,
    damping_factor,
    damping_factor_float,
)
from epc_ros.core.control.path_following import (
    FrenetState,
    LimitFlag,
    approach_direction,
    check_approach_angle,
    distance_factor_and_sign_scalar,
    elastic_auxiliary_input,
    flag_where,
    linearizing_curvature,
    safe_distance_factor,
    scalar_or_array,
    travel_sign,
    wrap_angle,
)
from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
from epc_ros.core.parameters import parameter, parameter_schema

__all__ = [
    "WheelchairControlParameters",
    "WheelchairCommand",
    "wheelchair_law",
    "wheelchair_law_float",
    "wheelchair_law_gains",
    "DriveParameters",
    "DriveCommand",
    "compensate_drive_lag",
    "limit_turn_rate",
]


@parameter_schema
class WheelchairControlParameters:
    """Gains and guards of the wheelchair's path controller."""

    k_p: float = parameter(
        1.0, unit="1/m^2", minimum=0.0, exclusive_minimum=True,
        description="restoring stiffness k_p of y'' + k_v y' + k_p y = 0 (in path length)",
    )
    k_v: float = parameter(
        2.0, unit="1/m", minimum=0.0, exclusive_minimum=True,
        description="restoring damping k_v of y'' + k_v y' + k_p y = 0 (in path length)",
    )
    k_f: float = parameter(
        1.0, unit="1/(input*m)", minimum=0.0,
        description="input gain k_f: how strongly F_perp bends the path (1/m per joystick "
        "unit, 1/(N*m) per newton)",
    )
    max_turn_rate_rad_s: float = parameter(
        1.5, unit="rad/s", minimum=0.0, exclusive_minimum=True,
        description="turn-rate limit |w|",
    )
    max_lateral_acceleration_mps2: float = parameter(
        1.5, unit="m/s^2", minimum=0.0, exclusive_minimum=True,
        description="comfort limit on the centripetal acceleration |v w|",
    )
    min_distance_factor: float = parameter(
        0.1, minimum=0.0, maximum=1.0, exclusive_minimum=True,
        description="floor of d = 1 - c*y: guards the centre of curvature",
    )
    min_authority_cos: float = parameter(
        0.2, minimum=0.0, maximum=0.9, exclusive_minimum=True,
        description="|cos(theta)| below which the linearizing law has no authority and the "
        "reaching law turns the vehicle back toward the path",
    )
    max_approach_angle_rad: float = parameter(
        1.0, unit="rad", minimum=0.0, maximum=1.3, exclusive_minimum=True,
        description="steepest approach angle the reaching law aims for (must be inside the "
        "region where the linearizing law has authority)",
    )
    reaching_gain_per_m: float = parameter(
        3.0, unit="1/m", minimum=0.0, exclusive_minimum=True,
        description="heading gain of the reaching law: turn rate = gain * |v| * heading error",
    )
    max_restoring_deviation_m: float = parameter(
        2.0, unit="m", minimum=0.0, exclusive_minimum=True,
        description="|y| beyond which the spring term k_p*y stops growing (bounded approach "
        "slope k_p/k_v * this far from the path); set it beyond the deviation at full input",
    )
    elastic_damping: DampingScaling = parameter(
        DampingScaling.UNSCALED,
        description="how alpha scales the damping k_v: one_minus_alpha (the thesis: "
        "overshoots while elastic), unscaled, or sqrt_one_minus_alpha (keeps the damping "
        "ratio k_v/(2 sqrt(k_p)))",
    )

    def __post_init__(self) -> None:
        check_approach_angle("WheelchairControlParameters", self.max_approach_angle_rad,
                             self.min_authority_cos)


@dataclasses.dataclass(frozen=True, slots=True)
class WheelchairCommand:
    """One evaluation of the law (floats, or arrays over N vehicles).

    Attributes:
        turn_rate_rad_s: w, the commanded yaw rate (rad/s, + = CCW).
        u: the auxiliary input y'' asked of the closed loop (1/m).
        lateral_slope: y' = dy/d(eta) (dimensionless; clipped to +-1e6 at theta = +-90 deg).
        limits: LimitFlag bits (int) of the guards that acted.
    """

    turn_rate_rad_s: np.ndarray | float
    u: np.ndarray | float
    lateral_slope: np.ndarray | float
    limits: np.ndarray | int


def wheelchair_law(
    state: FrenetState,
    speed_mps,
    normal_input,
    alpha,
    params: WheelchairControlParameters,
    *,
    heading_cos_sin=None,
) -> WheelchairCommand:
    """The elastic path controller's turn rate for a unicycle.

    Args:
        state: the tracked point's Frenet state on the guiding path.
        speed_mps: v, forward speed of the reference point (m/s; < 0 reversing).
        normal_input: F_perp (input units, + toward +y), from ``elastic.normal_input``.
        alpha: the elastic factor alpha_1 (0 = guided).
        params: gains and guards.
        heading_cos_sin: (cos, sin) of ``state.heading_error_rad`` where the caller has them
            (arrays: the batch simulator turns them without transcendentals, to an ulp);
            None: computed here. Floats ignore it (the float fast path computes its own).

    Returns:
        The command and the guards that acted. Vectorized: every argument may be an array
        over N vehicles (broadcast together).
    """
    if _all_floats(state.lateral_m, state.heading_error_rad, state.curvature_per_m,
                   state.curvature_rate_per_m2, speed_mps, normal_input, alpha):
        return _wheelchair_law_scalar(float(state.lateral_m), float(state.heading_error_rad),
                                      float(state.curvature_per_m),
                                      float(state.curvature_rate_per_m2), float(speed_mps),
                                      float(normal_input), float(alpha), params)
    y = np.asarray(state.lateral_m, dtype=float)
    theta = np.asarray(state.heading_error_rad, dtype=float)
    c = np.asarray(state.curvature_per_m, dtype=float)
    g = np.asarray(state.curvature_rate_per_m2, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    if heading_cos_sin is None:
        cos_theta, sin_theta = np.cos(theta), np.sin(theta)
    else:
        cos_theta, sin_theta = (np.asarray(value, dtype=float) for value in heading_cos_sin)
    d, clamped = safe_distance_factor(c, y, params.min_distance_factor)
    sign = travel_sign(v, cos_theta)
    limits = flag_where(clamped, LimitFlag.CURVATURE_SINGULARITY)

    # y' = tan(theta) d s'; bounded where cos(theta) = 0 (the reaching law takes over there).
    near_zero = np.abs(cos_theta) < 1e-6
    safe_cos = (np.where(near_zero, np.copysign(1e-6, cos_theta), cos_theta) if near_zero.any()
                else cos_theta)
    slope = np.clip(sin_theta / safe_cos * d * sign, -1e6, 1e6)
    scaling = DampingScaling(params.elastic_damping)
    u, saturated = elastic_auxiliary_input(
        y, slope, normal_input, alpha, stiffness=params.k_p,
        damping=params.k_v if scaling is DampingScaling.ONE_MINUS_ALPHA else 0.0,
        input_gain=params.k_f, error_limit=params.max_restoring_deviation_m)
    if scaling is DampingScaling.UNSCALED:
        u = u - params.k_v * slope  # delta = 1: the same numbers as 1.0 * k_v * slope
    elif scaling is not DampingScaling.ONE_MINUS_ALPHA:
        u = u - damping_factor(alpha, scaling) * params.k_v * slope
    limits = limits | flag_where(saturated, LimitFlag.DEVIATION)
    turn_rate = v * linearizing_curvature(y, theta, c, g, d, u,
                                          direction_cos_sin=(cos_theta, sin_theta))

    # Reaching law where the linearizing law has no authority.
    no_authority = np.abs(cos_theta) < params.min_authority_cos
    if np.any(no_authority):
        reach = _reaching_turn_rate(v, y, theta, c, d, sign, params, cos_theta=cos_theta)
        turn_rate = np.where(no_authority, reach, turn_rate)
        limits = limits | flag_where(no_authority, LimitFlag.NO_AUTHORITY)

    turn_rate, limits = limit_turn_rate(turn_rate, v, limits, params)
    return WheelchairCommand(
        turn_rate_rad_s=scalar_or_array(turn_rate),
        u=scalar_or_array(u),
        lateral_slope=scalar_or_array(slope),
        limits=scalar_or_array(limits, int),
    )


def _all_floats(*values) -> bool:
    for value in values:
        if not isinstance(value, (float, int)) or isinstance(value, bool):
            return False
    return True


_CURVATURE_SINGULARITY = int(LimitFlag.CURVATURE_SINGULARITY)
_DEVIATION = int(LimitFlag.DEVIATION)
_NO_AUTHORITY = int(LimitFlag.NO_AUTHORITY)
_TURN_RATE = int(LimitFlag.TURN_RATE)
_LATERAL_ACCELERATION = int(LimitFlag.LATERAL_ACCELERATION)
_ONE_MINUS_ALPHA_CODE = DAMPING_CODES[DampingScaling.ONE_MINUS_ALPHA]


def _wheelchair_law_scalar(y: float, theta: float, c: float, g: float, v: float,
                           f_perp: float, alpha: float,
                           params: WheelchairControlParameters) -> WheelchairCommand:
    """``wheelchair_law`` for one vehicle in float arithmetic: the same steps and guards
    (numpy's overhead per call would cost more than the arithmetic; tests compare both)."""
    turn_rate, u, slope, limits = wheelchair_law_float(
        y, theta, math.cos(theta), math.sin(theta), c, g, v, f_perp, alpha,
        _gains_of(params))
    return WheelchairCommand(turn_rate_rad_s=turn_rate, u=u, lateral_slope=slope,
                             limits=limits)


WheelchairLawGains = tuple[float, float, float, float, float, float, float, float, float,
                           float, int]
"""The law's parameters as :func:`wheelchair_law_float` takes them (wheelchair_law_gains)."""


def wheelchair_law_gains(params: WheelchairControlParameters) -> WheelchairLawGains:
    """(k_p, k_v, k_f, max_turn_rate_rad_s, max_lateral_acceleration_mps2,
    min_distance_factor, min_authority_cos, max_approach_angle_rad, reaching_gain_per_m,
    max_restoring_deviation_m, the elastic damping's DAMPING_CODES number)."""
    return (float(params.k_p), float(params.k_v), float(params.k_f),
            float(params.max_turn_rate_rad_s), float(params.max_lateral_acceleration_mps2),
            float(params.min_distance_factor), float(params.min_authority_cos),
            float(params.max_approach_angle_rad), float(params.reaching_gain_per_m),
            float(params.max_restoring_deviation_m),
            DAMPING_CODES[DampingScaling(params.elastic_damping)])


_last_gains: tuple[Any, WheelchairLawGains | None] = (None, None)


def _gains_of(params: WheelchairControlParameters) -> WheelchairLawGains:
    """``wheelchair_law_gains(params)``, kept for the last params seen (a controller ticks on
    one params object; its eleven reads and conversions would cost ~1.5 us a tick). One
    tuple read and replaced whole, so concurrent callers never pair other params' gains."""
    global _last_gains
    cached_params, gains = _last_gains
    if cached_params is not params or gains is None:
        gains = wheelchair_law_gains(params)
        _last_gains = (params, gains)
    return gains


def wheelchair_law_float(y: float, theta: float, cos_theta: float, sin_theta: float, c: float,
                         g: float, v: float, f_perp: float, alpha: float,
                         gains: WheelchairLawGains) -> tuple[float, float, float, int]:
    """The law for one vehicle in floats: (w (rad/s), u (1/m), y', limits).

    The float path's arithmetic (``wheelchair_law`` on floats), given cos and sin of the
    heading error theta; the batch simulator's compiled kernel runs this very function, so
    it takes floats, ints and a tuple only (``wheelchair_law_gains``) and calls only float
    helpers. Arguments as for ``wheelchair_law``.
    """
    (k_p, k_v, k_f, max_rate, max_lateral_acceleration, min_distance_factor,
     min_authority_cos, max_approach_angle, reaching_gain, error_limit, damping_code) = gains
    d, clamped, sign = distance_factor_and_sign_scalar(c, y, v, cos_theta, min_distance_factor)
    limits = _CURVATURE_SINGULARITY if clamped else 0
    safe_cos = math.copysign(1e-6, cos_theta) if abs(cos_theta) < 1e-6 else cos_theta
    slope = min(max(sin_theta / safe_cos * d * sign, -1e6), 1e6)
    spring_error = min(max(y, -error_limit), error_limit)
    if abs(y) > error_limit:
        limits |= _DEVIATION
    if damping_code == _ONE_MINUS_ALPHA_CODE:
        u = -(1.0 - alpha) * (k_p * spring_error + k_v * slope) + alpha * k_f * f_perp
    else:
        u = (-(1.0 - alpha) * k_p * spring_error
             - damping_factor_float(alpha, damping_code) * k_v * slope
             + alpha * k_f * f_perp)
    turn_rate = v * (u * cos_theta**3 / d**2
                     + c * cos_theta * (1.0 + sin_theta**2) / d
                     + g * y * sin_theta * cos_theta**2 / d**2)
    if abs(cos_theta) < min_authority_cos:
        wanted_slope = -(k_p / k_v) * spring_error
        max_slope = math.tan(max_approach_angle)
        target = math.atan2(min(max(wanted_slope / d, -max_slope), max_slope), sign)
        if v < 0.0:
            target = target + math.pi
        path_rate = c * v * cos_theta / d
        error = (target - theta + math.pi) % (2.0 * math.pi) - math.pi
        turn_rate = path_rate + reaching_gain * abs(v) * error
        limits |= _NO_AUTHORITY
    limited = min(max(turn_rate, -max_rate), max_rate)
    if limited != turn_rate:
        limits |= _TURN_RATE
    speed = abs(v)
    if speed > 0.0:
        lateral_cap = max_lateral_acceleration / max(speed, 1e-9)
        capped = min(max(limited, -lateral_cap), lateral_cap)
        if capped != limited:
            limits |= _LATERAL_ACCELERATION
    else:
        capped = limited
    return capped, u, slope, limits


def _reaching_turn_rate(v, y, theta, c, d, sign, params, *, cos_theta=None):
    """Turn toward a bounded approach angle, on top of the path's own rotation c*s-dot
    (``cos_theta``: cos(theta) where the caller has it; None: computed here)."""
    target = approach_direction(
        v, y, d, sign, stiffness=params.k_p, damping=params.k_v,
        error_limit=params.max_restoring_deviation_m,
        max_approach_angle_rad=params.max_approach_angle_rad)
    path_rate = c * v * (np.cos(theta) if cos_theta is None else cos_theta) / d
    return path_rate + params.reaching_gain_per_m * np.abs(v) * wrap_angle(target - theta)


def limit_turn_rate(turn_rate: Any, v: Any, limits: Any,
                    params: WheelchairControlParameters) -> tuple[Any, Any]:
    """Clip w at max_turn_rate_rad_s, then at max_lateral_acceleration_mps2 / |v| (arrays);
    returns (w, limits with TURN_RATE / LATERAL_ACCELERATION set where each acted)."""
    max_rate = params.max_turn_rate_rad_s
    limited = np.clip(turn_rate, -max_rate, max_rate)
    limits = limits | flag_where(limited != turn_rate, LimitFlag.TURN_RATE)
    speed = np.abs(v)
    lateral_cap = params.max_lateral_acceleration_mps2 / np.maximum(speed, 1e-9)
    standing = speed <= 0.0
    if np.any(standing):
        lateral_cap = np.where(standing, np.inf, lateral_cap)
    capped = np.clip(limited, -lateral_cap, lateral_cap)
    limits = limits | flag_where(capped != limited, LimitFlag.LATERAL_ACCELERATION)
    return capped, limits


@parameter_schema
class DriveParameters:
    """The controller's model of the wheelchair's drive (what its lag compensation inverts)."""

    time_constant_s: float = parameter(
        0.15, unit="s", minimum=0.0, maximum=2.0,
        description="first-order lag of each drive wheel's speed behind its command "
        "(0: no lag compensation, the law's command as it is)",
    )
    max_wheel_acceleration_rad_per_s2: float = parameter(
        6.0, unit="rad/s^2", minimum=0.0, exclusive_minimum=True,
        description="largest wheel angular acceleration the drive delivers; the lag "
        "compensation's lead is saturated there (LimitFlag.DRIVE_ACCELERATION)",
    )
    compensate_command_hold: bool = parameter(
        True,
        description="lead by tau + T/2 instead of tau: the controller's command is held for "
        "its period T, which delays it by T/2 on average (only with time_constant_s > 0)",
    )


@dataclasses.dataclass(frozen=True, slots=True)
class DriveCommand:
    """The turn-rate command for a lagging drive.

    Attributes:
        turn_rate_rad_s: w_cmd = w_d + (tau + T/2) w_d-dot (rad/s, + = CCW), w_d-dot
            saturated (T/2 the command hold's delay, module docstring).
        turn_acceleration_rad_s2: w_d-dot as the kinematics ask it (rad/s^2, unsaturated).
        limits: LimitFlag.DRIVE_ACCELERATION when the lead was saturated, else 0.
    """

    turn_rate_rad_s: float
    turn_acceleration_rad_s2: float
    limits: int


_TURN_LEAD_BLOCKERS = (_NO_AUTHORITY | _TURN_RATE | _LATERAL_ACCELERATION
                       | _CURVATURE_SINGULARITY)
_DRIVE_ACCELERATION = int(LimitFlag.DRIVE_ACCELERATION)


def compensate_drive_lag(
    state: FrenetState,
    command: WheelchairCommand,
    *,
    speed_mps: float,
    acceleration_mps2: float,
    alpha: float,
    curvature_acceleration_per_m3: float,
    params: WheelchairControlParameters,
    drive: DriveParameters,
    geometry: WheelchairGeometry,
    hold_delay_s: float = 0.0,
    turn_acceleration_rad_s2: float | None = None,
) -> DriveCommand:
    """The turn rate that makes a lagging drive turn as the law designed (module docstring).

    Args:
        state: the Frenet state the law was evaluated at (one vehicle, floats).
        command: :func:`wheelchair_law`'s output at that state and at ``speed_mps``.
        speed_mps: v, the base's speed by the drive model (m/s).
        acceleration_mps2: v-dot, the base's acceleration by the drive model (m/s^2).
        alpha: the elastic factor alpha_1 the law used (held over the tick).
        curvature_acceleration_per_m3: h = dg/ds of the path at s (1/m^3).
        params: the law's gains and guards. drive: the drive model (tau, A).
        geometry: wheel radius r and track width b (m).
        hold_delay_s: the command hold's mean delay, T/2 for a command held one control
            period T (s); the lead is (tau + hold_delay_s) w_d-dot (module docstring).
        turn_acceleration_rad_s2: w_d-dot of another law that made ``command``
            (``lyapunov_control.lyapunov_turn_acceleration``); None: the linearizing law's.

    Returns:
        The turn-rate command with its lead, and the saturation bit.
    """
    v = float(speed_mps)
    a = float(acceleration_mps2)
    turn_rate = float(command.turn_rate_rad_s)
    if int(command.limits) & _TURN_LEAD_BLOCKERS:
        return DriveCommand(turn_rate_rad_s=turn_rate, turn_acceleration_rad_s2=0.0, limits=0)
    if turn_acceleration_rad_s2 is not None:
        turn_acceleration = float(turn_acceleration_rad_s2)
    else:
        turn_acceleration = _turn_acceleration(
            float(state.lateral_m), float(state.heading_error_rad),
            float(state.curvature_per_m), float(state.curvature_rate_per_m2),
            float(curvature_acceleration_per_m3), v, a, turn_rate, float(command.u),
            float(alpha), params)
    # Wheel accelerations (a -+ w-dot b/2)/r within +-A: |w-dot| <= 2 (A r - |a|)/b.
    radius, track = geometry.wheel_radius_m, geometry.track_width_m
    reachable = max(2.0 * (drive.max_wheel_acceleration_rad_per_s2 * radius - abs(a)) / track,
                    0.0)
    limits = 0
    delivered = turn_acceleration
    if abs(turn_acceleration) > reachable:
        delivered = math.copysign(reachable, turn_acceleration)
        limits = _DRIVE_ACCELERATION
    lead_s = drive.time_constant_s + hold_delay_s
    return DriveCommand(turn_rate_rad_s=turn_rate + lead_s * delivered,
                        turn_acceleration_rad_s2=turn_acceleration, limits=limits)


def _turn_acceleration(y: float, theta: float, c: float, g: float, h: float, v: float,
                       a: float, turn_rate: float, u: float, alpha: float,
                       params: WheelchairControlParameters) -> float:
    """w_d-dot = a kappa_d + v kappa_d-dot along the kinematics (module docstring)."""
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    d, _, sign = distance_factor_and_sign_scalar(c, y, v, cos_t, params.min_distance_factor)
    s_rate = v * cos_t / d
    y_rate = v * sin_t
    theta_rate = turn_rate - c * s_rate
    c_rate = g * s_rate
    g_rate = h * s_rate
    d_rate = -(c_rate * y + c * y_rate)
    slope_rate = sign * (d_rate * sin_t / cos_t + d * theta_rate / cos_t**2)
    spring_rate = y_rate if abs(y) <= params.max_restoring_deviation_m else 0.0
    if params.elastic_damping is DampingScaling.ONE_MINUS_ALPHA:
        u_rate = -(1.0 - alpha) * (params.k_p * spring_rate + params.k_v * slope_rate)
    else:
        u_rate = (-(1.0 - alpha) * params.k_p * spring_rate
                  - damping_factor(alpha, params.elastic_damping) * params.k_v * slope_rate)
    d2, d3 = d * d, d * d * d
    cos2, cos3, sin2 = cos_t * cos_t, cos_t**3, sin_t * sin_t
    kappa = u * cos3 / d2 + c * cos_t * (1.0 + sin2) / d + g * y * sin_t * cos2 / d2
    kappa_rate = (u_rate * cos3 / d2 - 3.0 * u * cos2 * sin_t * theta_rate / d2
                  - 2.0 * u * cos3 * d_rate / d3
                  + c_rate * cos_t * (1.0 + sin2) / d
                  + c * sin_t * (1.0 - 3.0 * sin2) * theta_rate / d
                  - c * cos_t * (1.0 + sin2) * d_rate / d2
                  + (g_rate * y + g * y_rate) * sin_t * cos2 / d2
                  + g * y * cos_t * (cos2 - 2.0 * sin2) * theta_rate / d2
                  - 2.0 * g * y * sin_t * cos2 * d_rate / d3)
    return a * kappa + v * kappa_rate
