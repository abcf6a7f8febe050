"""The elastic law's ingredients: the user's input normal to the path, and the elastic factor.

The elastic factor alpha weighs the user's input against the path's restoring action
(thesis eqs. 3.2.2 and 4.4.3). Two changes from the thesis, both argued in README:

* Sign: the thesis writes ``u = ... - alpha * F``; here the input enters as
  ``+ alpha * k_f * F_perp`` with F_perp > 0 toward +y (left of the path), so pushing left
  moves the vehicle left.
* Threshold: instead of the indicator ``I{|F| > threshold}`` (which makes alpha jump from 0
  to 0.1 and chatter under tremor at the threshold) alpha rises linearly from 0 at the
  threshold to its clamped value at ``threshold + ramp``. Above that, it is the thesis's
  surface exactly. The ramp keeps the factor a pure, continuous function of its inputs.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from epc_ros.core.parameters import parameter, parameter_schema

__all__ = [
    "NormalInputMethod",
    "ElasticParameters",
    "normal_input",
    "elastic_factor",
    "steady_deviation",
]


class NormalInputMethod(enum.IntEnum):
    """How the input normal to the path is computed (numbered as in thesis section 5.3)."""

    PATH_NORMAL = 1
    """The whole input vector projected on the path's normal."""
    VEHICLE_NORMAL = 2
    """The input's lateral component in the vehicle frame, used as it is."""
    PROJECTED = 3
    """The vehicle-frame lateral component projected onto the path's normal (default)."""


def normal_input(
    forward_input: np.ndarray | float,
    lateral_input: np.ndarray | float,
    heading_error_rad: np.ndarray | float,
    method: NormalInputMethod,
) -> np.ndarray | float:
    """The input normal to the path, F_perp, positive toward +y (left of the path).

    Args:
        forward_input: input along the base frame's x axis (N, or joystick units).
        lateral_input: input along the base frame's y axis, + = left (same units).
        heading_error_rad: vehicle heading minus path tangent angle (rad). The path's left
            normal, seen in the base frame, is (sin(theta), cos(theta)).
        method: which of the three constructions to use.

    Returns:
        F_perp in the input's units (same shape as the inputs).
    """
    theta = heading_error_rad
    if isinstance(theta, float) and isinstance(forward_input, (float, int)) and isinstance(
            lateral_input, (float, int)):
        # One vehicle: float arithmetic (numpy's overhead per call exceeds the arithmetic).
        if method is NormalInputMethod.PATH_NORMAL:
            return forward_input * math.sin(theta) + lateral_input * math.cos(theta)
        if method is NormalInputMethod.VEHICLE_NORMAL:
            return lateral_input + 0.0 * theta
        if method is NormalInputMethod.PROJECTED:
            return lateral_input * math.cos(theta)
        raise ValueError(f"unknown normal input method {method!r}")
    if method is NormalInputMethod.PATH_NORMAL:
        return forward_input * np.sin(theta) + lateral_input * np.cos(theta)
    if method is NormalInputMethod.VEHICLE_NORMAL:
        return lateral_input + 0.0 * theta
    if method is NormalInputMethod.PROJECTED:
        return lateral_input * np.cos(theta)
    raise ValueError(f"unknown normal input method {method!r}")


@parameter_schema
class ElasticParameters:
    """The elastic factor's surface (eq. 3.2.2) for one input channel."""

    threshold: float = parameter(
        5.0, unit="input", minimum=0.0,
        description="|input| below which the path is rigid (alpha = 0): 5 N for force, "
        "about 0.15 for a joystick axis, 5 N*m for torque",
    )
    ramp: float = parameter(
        1.0, unit="input", minimum=0.0, exclusive_minimum=True,
        description="input span above the threshold over which alpha rises from 0 to its "
        "clamped value, so tremor at the threshold cannot make it chatter",
    )
    max_input: float = parameter(
        50.0, unit="input", minimum=0.0, exclusive_minimum=True,
        description="F_m: the input magnitude that makes the path fully elastic at y = 0",
    )
    max_distance_m: float = parameter(
        10.0, unit="m", minimum=0.0, exclusive_minimum=True,
        description="D_m: the distance from the path at which the input loses its influence",
    )
    alpha_min: float = parameter(
        0.1, minimum=0.0, maximum=1.0,
        description="lower clamp of alpha while elastic: the user can always deform a little",
    )
    alpha_max: float = parameter(
        0.9, minimum=0.0, maximum=1.0,
        description="upper clamp of alpha: the path always keeps some pull",
    )

    def __post_init__(self) -> None:
        if self.alpha_min > self.alpha_max:
            raise ValueError(
                f"ElasticParameters.alpha_min ({self.alpha_min}) must not exceed "
                f"alpha_max ({self.alpha_max})"
            )


def elastic_factor(
    input_value: np.ndarray | float,
    distance_m: np.ndarray | float,
    params: ElasticParameters,
) -> np.ndarray | float:
    """The elastic factor alpha for an input (F_perp or torque) at a distance from the path.

    alpha = clamp(((F/F_m)^2 - (D/D_m)^2 + 1) / 2, alpha_min, alpha_max) * ramp(|F|), where
    ramp is 0 below the threshold, 1 above threshold + ramp, linear between.

    Args:
        input_value: the input (its sign does not matter).
        distance_m: distance from the path, |y| (m).
        params: the surface.

    Returns:
        alpha in {0} or (0, alpha_max], same shape as the inputs.
    """
    if isinstance(input_value, (float, int)) and isinstance(distance_m, (float, int)):
        # One vehicle: float arithmetic, the same steps as below.
        magnitude_f = abs(float(input_value))
        surface_f = 0.5 * ((magnitude_f / params.max_input) ** 2
                           - (float(distance_m) / params.max_distance_m) ** 2 + 1.0)
        clamped_f = min(max(surface_f, params.alpha_min), params.alpha_max)
        ramp_f = min(max((magnitude_f - params.threshold) / params.ramp, 0.0), 1.0)
        return clamped_f * ramp_f
    magnitude = np.abs(input_value)
    surface = 0.5 * ((magnitude / params.max_input) ** 2
                     - (np.asarray(distance_m) / params.max_distance_m) ** 2 + 1.0)
    clamped = np.clip(surface, params.alpha_min, params.alpha_max)
    ramp = np.clip((magnitude - params.threshold) / params.ramp, 0.0, 1.0)
    alpha = clamped * ramp
    return float(alpha) if np.ndim(alpha) == 0 else alpha


def steady_deviation(
    input_value: float,
    params: ElasticParameters,
    *,
    k_p: float,
    k_f: float,
    tolerance_m: float = 1e-12,
) -> float:
    """The steady deviation y* under a constant normal input on a straight path.

    Solves (1 - alpha(F, y)) * k_p * y = alpha(F, y) * k_f * F by bisection. The left side
    grows with |y| and the right side shrinks, so the root exists and is unique (for
    F != 0 and alpha_max < 1); it has the sign of F.

    Args:
        input_value: F_perp (input units).
        params: the elastic surface.
        k_p: the restoring gain (1/m^2).
        k_f: the input gain (1/(input*m)).
        tolerance_m: bisection stops when the bracket is narrower than this.

    Returns:
        y* in m.
    """
    if params.alpha_max >= 1.0:
        raise ValueError("steady_deviation needs alpha_max < 1 (no restoring force otherwise)")

    def excess(y: float) -> float:
        alpha = elastic_factor(input_value, abs(y), params)
        return (1.0 - alpha) * k_p * y - alpha * k_f * input_value

    if excess(0.0) == 0.0:
        return 0.0
    sign = 1.0 if input_value > 0 else -1.0
    low, high = 0.0, 1.0
    while sign * excess(sign * high) < 0.0:
        high *= 2.0
    while high - low > tolerance_m:
        middle = 0.5 * (low + high)
        if sign * excess(sign * middle) < 0.0:
            low = middle
        else:
            high = middle
    return sign * 0.5 * (low + high)
