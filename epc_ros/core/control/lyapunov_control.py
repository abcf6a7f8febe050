"""The wheelchair's second path law: Samson's Lyapunov-based path follower (Micaelli & Samson).

Notation as in ``path_following``; the law's gains are the linearizing law's k_p, k_v
(``WheelchairControlParameters``), here written k_2 = k_p, k_3 = k_v.

The law. With sat(y) the spring saturation at Y = ``max_restoring_deviation_m``, the elastic
spring P = (1 - alpha) k_2 sat(y) - alpha k_f F_perp and the damping D = delta(alpha) k_3
(delta from ``elastic_damping``; alpha = 0 gives P = k_2 sat(y), D = k_3):

    w = v c cos(theta)/d - v P sin(theta)/theta - D |v| theta

(sin(theta)/theta = 1 at theta = 0). Without input and inside the saturation this is the
published law, w = v c cos(theta)/d - k_2 v y sin(theta)/theta - k_3 |v| theta.

What was checked (and what ``test/core/test_lyapunov_law.py`` proves numerically):

1. The Lyapunov function. Take the unicycle kinematics (eq. 2.3.6) s-dot = v cos(theta)/d,
   y-dot = v sin(theta), theta-dot = w - c s-dot. For constant alpha and F_perp let
   Psi(y) = integral from y* to y of P (y* where P = 0; Psi >= 0 since P never falls with y)
   and V = Psi(y) + theta^2/2. Then
       V-dot = P y-dot + theta theta-dot = P v sin(theta) + theta (w - c v cos(theta)/d)
             = P v sin(theta) - v P sin(theta) - D |v| theta^2 = -D |v| theta^2 <= 0:
   the path's own rotation c s-dot cancels exactly, on any path, at any speed sign. With
   alpha = 0 and |y| <= Y, V = k_2 y^2/2 + theta^2/2, the function the issue states.
   Conditions: d > 0 (the Frenet frame exists) and theta taken in (-pi, pi]. Both hold on a
   sublevel set: V < k_2/(2 c_max^2) keeps |y| < 1/c_max, so d = 1 - c y > 0 wherever
   |c| <= c_max (with Y >= 1/c_max); and if also V < pi^2/2, |theta| < pi is never reached,
   so theta never wraps (V is continuous at the wrap anyway: theta^2 is the same at +-pi).
   V-dot = 0 only at theta = 0, where theta-dot = -v P: so theta stays 0 only on P = 0,
   and (LaSalle, v bounded away from 0) the state converges to y = y*, theta = 0.
2. First order. In path length eta (' = d/d(eta), eta-dot = |s-dot|), y' = d tan(theta) s'
   and theta' = theta-dot/|s-dot|. Near the path (y, theta small, d = 1 + O(y)):
   y' = theta s' + O(2) and theta' = -s' P - D theta + O(2), since w/|s-dot| - c s' =
   -s' P sin(theta)/theta d/cos(theta) - D theta d/cos(theta) (s' = sign(v) near theta = 0).
   Then y'' = s' theta' + O(2) = -P - D s' theta = -P - D y' + O(2):
       y'' + D y' + (1 - alpha) k_2 y = alpha k_f F_perp,
   the linearizing law's closed loop (k_2 = k_p, k_3 = k_v) to first order, moving forward
   or backward.
3. The elastic form's steady state. On a line (c = 0) at rest in the Frenet frame
   (theta = 0, y constant) w = -v P must be 0: (1 - alpha) k_p sat(y) = alpha k_f F_perp,
   the linearizing law's steady deviation (``elastic.steady_deviation``), for every alpha
   surface, since alpha enters both laws at the same (F_perp, |y|).

Guards: the law is defined for every theta, so it needs no reaching law and never sets
NO_AUTHORITY. Kept: d clamped at ``min_distance_factor`` (CURVATURE_SINGULARITY; the c s-dot
cancellation then no longer holds), the spring saturation (DEVIATION), the turn-rate and
lateral-acceleration limits (TURN_RATE, LATERAL_ACCELERATION). While a guard acts V-dot <= 0
is not guaranteed; each is flagged in ``limits`` as for the linearizing law.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from epc_ros.core.control.elastic import DampingScaling, damping_factor
from epc_ros.core.control.path_following import (
    FrenetState,
    LimitFlag,
    distance_factor_and_sign_scalar,
    safe_distance_factor,
    scalar_or_array,
    travel_sign,
)
from epc_ros.core.control.wheelchair_control import (
    WheelchairCommand,
    WheelchairControlParameters,
    limit_turn_rate,
)

__all__ = ["lyapunov_law", "lyapunov_function", "lyapunov_turn_acceleration", "sinc"]

_SMALL_ANGLE_RAD = 1e-4
"""Below this |theta| sin(theta)/theta and its slope take their series (1 - t^2/6, -t/3):
the quotient's rounding error would exceed the series' truncation error."""


def sinc(theta_rad: Any) -> Any:
    """sin(theta)/theta (1 at 0), floats or arrays."""
    if isinstance(theta_rad, float):
        if abs(theta_rad) < _SMALL_ANGLE_RAD:
            return 1.0 - theta_rad * theta_rad / 6.0
        return math.sin(theta_rad) / theta_rad
    theta = np.asarray(theta_rad, dtype=float)
    small = np.abs(theta) < _SMALL_ANGLE_RAD
    safe = np.where(small, 1.0, theta)
    return np.where(small, 1.0 - theta * theta / 6.0, np.sin(safe) / safe)


def _sinc_slope(theta: float) -> float:
    """d/d(theta) of sin(theta)/theta."""
    if abs(theta) < _SMALL_ANGLE_RAD:
        return -theta / 3.0
    return (theta * math.cos(theta) - math.sin(theta)) / (theta * theta)


def lyapunov_function(lateral_m: Any, heading_error_rad: Any, *, stiffness: float,
                      saturation_m: float = math.inf, offset_m: float = 0.0,
                      spring_factor: float = 1.0) -> Any:
    """V = Psi(y) + theta^2/2 (module docstring), floats or arrays.

    Args:
        lateral_m: y (m). heading_error_rad: theta (rad).
        stiffness: k_2 (1/m^2). saturation_m: Y, where the spring stops growing (m).
        offset_m: y*, the equilibrium under a constant input (m; 0 without input).
        spring_factor: 1 - alpha (constant).

    Returns:
        V (dimensionless): k (Phi(y) - Phi(y*) - sat(y*) (y - y*)) + theta^2/2 with
        k = spring_factor * stiffness and Phi(y) = integral of sat from 0 to y.
    """
    def phi(value: Any) -> Any:
        magnitude = np.abs(value)
        inside = np.minimum(magnitude, saturation_m)
        return 0.5 * inside * inside + saturation_m * np.maximum(magnitude - saturation_m, 0.0)

    y = np.asarray(lateral_m, dtype=float)
    star_spring = float(np.clip(offset_m, -saturation_m, saturation_m))
    spring = spring_factor * stiffness * (phi(y) - phi(offset_m) - star_spring * (y - offset_m))
    value = spring + 0.5 * np.asarray(heading_error_rad, dtype=float) ** 2
    return scalar_or_array(value)


def lyapunov_law(
    state: FrenetState,
    speed_mps: Any,
    normal_input: Any,
    alpha: Any,
    params: WheelchairControlParameters,
) -> WheelchairCommand:
    """The Lyapunov-based path follower's turn rate for a unicycle (module docstring).

    Args:
        state: the tracked point's Frenet state on the guiding path.
        speed_mps: v, forward speed (m/s; < 0 reversing).
        normal_input: F_perp (input units, + toward +y).
        alpha: the elastic factor alpha_1 (0 = guided).
        params: gains (k_2 = k_p, k_3 = k_v, k_f) and guards.

    Returns:
        The command; ``u`` is the y'' the law gives to first order, -P - D y' (1/m).
        Vectorized like ``wheelchair_law``, with a float fast path for one vehicle.
    """
    values = (state.lateral_m, state.heading_error_rad, state.curvature_per_m, speed_mps,
              normal_input, alpha)
    if all(isinstance(value, (float, int)) and not isinstance(value, bool) for value in values):
        floats = [float(value) for value in values]
        return _lyapunov_law_scalar(*floats, params=params)
    y = np.asarray(state.lateral_m, dtype=float)
    theta = np.asarray(state.heading_error_rad, dtype=float)
    c = np.asarray(state.curvature_per_m, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    cos_theta = np.cos(theta)
    d, clamped = safe_distance_factor(c, y, params.min_distance_factor)
    sign = travel_sign(v, cos_theta)
    limits = np.where(clamped, int(LimitFlag.CURVATURE_SINGULARITY), 0)
    error_limit = params.max_restoring_deviation_m
    limits = limits | np.where(np.abs(y) > error_limit, int(LimitFlag.DEVIATION), 0)
    spring = ((1.0 - alpha) * params.k_p * np.clip(y, -error_limit, error_limit)
              - alpha * params.k_f * np.asarray(normal_input, dtype=float))
    damping = damping_factor(alpha, DampingScaling(params.elastic_damping)) * params.k_v
    turn_rate = (v * c * cos_theta / d - v * spring * sinc(theta)
                 - damping * np.abs(v) * theta)
    safe_cos = np.where(np.abs(cos_theta) < 1e-6, np.copysign(1e-6, cos_theta), cos_theta)
    slope = np.clip(np.sin(theta) / safe_cos * d * sign, -1e6, 1e6)
    turn_rate, limits = limit_turn_rate(turn_rate, v, limits, params)
    return WheelchairCommand(turn_rate_rad_s=scalar_or_array(turn_rate),
                             u=scalar_or_array(-spring - damping * slope),
                             lateral_slope=scalar_or_array(slope),
                             limits=scalar_or_array(limits, int))


_CURVATURE_SINGULARITY = int(LimitFlag.CURVATURE_SINGULARITY)
_DEVIATION = int(LimitFlag.DEVIATION)
_TURN_RATE = int(LimitFlag.TURN_RATE)
_LATERAL_ACCELERATION = int(LimitFlag.LATERAL_ACCELERATION)


def _lyapunov_law_scalar(y: float, theta: float, c: float, v: float, f_perp: float,
                         alpha: float, *, params: WheelchairControlParameters
                         ) -> WheelchairCommand:
    """``lyapunov_law`` for one vehicle in float arithmetic: the same steps and guards."""
    cos_theta = math.cos(theta)
    d, clamped, sign = distance_factor_and_sign_scalar(c, y, v, cos_theta,
                                                       params.min_distance_factor)
    limits = _CURVATURE_SINGULARITY if clamped else 0
    error_limit = params.max_restoring_deviation_m
    if abs(y) > error_limit:
        limits |= _DEVIATION
    spring = ((1.0 - alpha) * params.k_p * min(max(y, -error_limit), error_limit)
              - alpha * params.k_f * f_perp)
    damping = damping_factor(alpha, params.elastic_damping) * params.k_v
    turn_rate = v * c * cos_theta / d - v * spring * sinc(theta) - damping * abs(v) * theta
    safe_cos = math.copysign(1e-6, cos_theta) if abs(cos_theta) < 1e-6 else cos_theta
    slope = min(max(math.sin(theta) / safe_cos * d * sign, -1e6), 1e6)
    max_rate = params.max_turn_rate_rad_s
    limited = min(max(turn_rate, -max_rate), max_rate)
    if limited != turn_rate:
        limits |= _TURN_RATE
    speed = abs(v)
    capped = limited
    if speed > 0.0:
        lateral_cap = params.max_lateral_acceleration_mps2 / max(speed, 1e-9)
        capped = min(max(limited, -lateral_cap), lateral_cap)
        if capped != limited:
            limits |= _LATERAL_ACCELERATION
    return WheelchairCommand(turn_rate_rad_s=capped, u=-spring - damping * slope,
                             lateral_slope=slope, limits=limits)


def lyapunov_turn_acceleration(state: FrenetState, *, speed_mps: float,
                               acceleration_mps2: float, turn_rate_rad_s: float,
                               normal_input: float, alpha: float,
                               params: WheelchairControlParameters) -> float:
    """w_d-dot of :func:`lyapunov_law` along the unicycle kinematics (for the lag lead).

    With A = c C/d - P sinc(theta) - D sign(v) theta (so w = v A), C = cos(theta),
    S = sin(theta), and the motion designed (w = ``turn_rate_rad_s``):
        s-dot = v C/d, y-dot = v S, theta-dot = w - c s-dot, c-dot = g s-dot,
        d-dot = -(c-dot y + c y-dot), P-dot = (1 - alpha) k_2 y-dot [|y| < Y],
        A-dot = c-dot C/d - c S theta-dot/d - c C d-dot/d^2 - P-dot sinc(theta)
                - P sinc'(theta) theta-dot - D sign(v) theta-dot,
        w_d-dot = v-dot A + v A-dot
    (alpha and F_perp held over the tick, as for the linearizing law's lead).

    Args:
        state: the Frenet state (one vehicle, floats).
        speed_mps: v (m/s). acceleration_mps2: v-dot (m/s^2).
        turn_rate_rad_s: the law's w at this state (rad/s).
        normal_input: F_perp. alpha: alpha_1. params: the law's gains.

    Returns:
        w_d-dot (rad/s^2).
    """
    y, theta = float(state.lateral_m), float(state.heading_error_rad)
    c, g = float(state.curvature_per_m), float(state.curvature_rate_per_m2)
    v, a = float(speed_mps), float(acceleration_mps2)
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    d, _, _ = distance_factor_and_sign_scalar(c, y, v, cos_t, params.min_distance_factor)
    error_limit = params.max_restoring_deviation_m
    spring = ((1.0 - alpha) * params.k_p * min(max(y, -error_limit), error_limit)
              - alpha * params.k_f * normal_input)
    damping = damping_factor(alpha, params.elastic_damping) * params.k_v
    speed_sign = 1.0 if v > 0.0 else -1.0 if v < 0.0 else 0.0
    s_rate = v * cos_t / d
    y_rate = v * sin_t
    theta_rate = turn_rate_rad_s - c * s_rate
    c_rate = g * s_rate
    d_rate = -(c_rate * y + c * y_rate)
    spring_rate = (1.0 - alpha) * params.k_p * y_rate if abs(y) < error_limit else 0.0
    gain = c * cos_t / d - spring * sinc(theta) - damping * speed_sign * theta
    gain_rate = (c_rate * cos_t / d - c * sin_t * theta_rate / d - c * cos_t * d_rate / d**2
                 - spring_rate * sinc(theta) - spring * _sinc_slope(theta) * theta_rate
                 - damping * speed_sign * theta_rate)
    return float(a * gain + v * gain_rate)
