"""The elastic law's ingredients: the user's input normal to the path, and the elastic factor.

The elastic factor alpha weighs the user's input against the path's restoring action
(thesis eqs. 3.2.2 and 4.4.3). Two changes from the thesis, both argued in README:

* Sign: the thesis writes ``u = ... - alpha * F``; here the input enters as
  ``+ alpha * k_f * F_perp`` with F_perp > 0 toward +y (left of the path), so pushing left
  moves the vehicle left.
* Threshold: instead of the indicator ``I{|F| > threshold}`` (which makes alpha jump from 0
  to the clamped surface, about 0.5 near the path, and chatter under tremor at the
  threshold) alpha is the surface times a ramp from 0 at the threshold to 1 at
  ``threshold + ramp``. Above that, it is the thesis's surface exactly. So alpha takes any
  value in [0, alpha_max]: on the ramp it is below alpha_min.

This threshold is the only one: the input nodes zero small inputs (a deadzone, a deadband)
but pass larger ones unchanged, so it acts on the input the person applies.

The steady state on a line, (1 - alpha) k_p y = alpha k_f F, gives the feel (README "Elastic
feel"): with D_m = k_f F_m / k_p the input that holds y is F = (k_p / k_f) y (alpha = 1/2),
a larger D_m makes the compliance dy/dF grow with y, a smaller one makes it fall.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable

import numpy as np

from epc_ros.core.parameters import parameter, parameter_schema

__all__ = [
    "NormalInputMethod",
    "ElasticParameters",
    "normal_input",
    "elastic_factor",
    "steady_deviation",
    "hold_input",
    "NoEquilibriumError",
    "DampingScaling",
    "damping_factor",
    "DAMPING_CODES",
    "normal_input_float",
    "elastic_factor_float",
    "elastic_surface",
    "damping_factor_float",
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
    *,
    heading_cos_sin: tuple | None = None,
) -> np.ndarray | float:
    """The input normal to the path, F_perp, positive toward +y (left of the path).

    Args:
        forward_input: input along the base frame's x axis (N, or joystick units).
        lateral_input: input along the base frame's y axis, + = left (same units).
        heading_error_rad: vehicle heading minus path tangent angle (rad). The path's left
            normal, seen in the base frame, is (sin(theta), cos(theta)).
        method: which of the three constructions to use.
        heading_cos_sin: (cos, sin) of the heading error where the caller has them (arrays,
            as ``wheelchair_law`` takes them); None: computed here. Floats ignore it.

    Returns:
        F_perp in the input's units (same shape as the inputs).
    """
    theta = heading_error_rad
    if isinstance(theta, float) and isinstance(forward_input, (float, int)) and isinstance(
            lateral_input, (float, int)):
        # One vehicle: float arithmetic (numpy's overhead per call exceeds the arithmetic).
        if method not in _NORMAL_INPUT_CODES:
            raise ValueError(f"unknown normal input method {method!r}")
        return normal_input_float(float(forward_input), float(lateral_input), theta,
                                  math.cos(theta), math.sin(theta), int(method))
    if method is NormalInputMethod.VEHICLE_NORMAL:
        return lateral_input + 0.0 * theta
    if method is NormalInputMethod.PROJECTED:
        return lateral_input * (np.cos(theta) if heading_cos_sin is None else heading_cos_sin[0])
    if method is NormalInputMethod.PATH_NORMAL:
        cos_theta, sin_theta = ((np.cos(theta), np.sin(theta)) if heading_cos_sin is None
                                else heading_cos_sin)
        return forward_input * sin_theta + lateral_input * cos_theta
    raise ValueError(f"unknown normal input method {method!r}")


_NORMAL_INPUT_CODES = frozenset(int(method) for method in NormalInputMethod)


def normal_input_float(forward_input: float, lateral_input: float, heading_error_rad: float,
                       cos_theta: float, sin_theta: float, method_code: int) -> float:
    """:func:`normal_input` for one vehicle in floats, given cos and sin of the heading error
    theta: the float path's arithmetic, which the batch simulator's compiled kernel runs too
    (floats and ints only, so that it compiles; ``method_code`` is int(NormalInputMethod),
    checked by the caller)."""
    if method_code == 1:  # PATH_NORMAL
        return forward_input * sin_theta + lateral_input * cos_theta
    if method_code == 2:  # VEHICLE_NORMAL
        return lateral_input + 0.0 * heading_error_rad
    return lateral_input * cos_theta  # PROJECTED


class DampingScaling(str, enum.Enum):
    """How the elastic factor scales the restoring damping k_v (the spring always gets 1 - a).

    The closed loop while elastic is y'' + delta(a) k_v y' + (1 - a) k_p y = a k_f F, so its
    damping ratio is delta(a) k_v / (2 sqrt((1 - a) k_p)).
    """

    ONE_MINUS_ALPHA = "one_minus_alpha"
    """delta = 1 - a, as the thesis writes it (eq. 3.2.1): the damping ratio falls as
    sqrt(1 - a), so the loop overshoots while elastic."""
    UNSCALED = "unscaled"
    """delta = 1 (the default): the ratio rises as 1/sqrt(1 - a) for a constant a. alpha
    also falls with |y|, which stiffens the loop by |d alpha/dy| (k_p y + k_f F): with
    D_m = 0.8 k_f F_m / k_p only this keeps the elastic step response within 1 %."""
    SQRT_ONE_MINUS_ALPHA = "sqrt_one_minus_alpha"
    """delta = sqrt(1 - a): the ratio stays k_v / (2 sqrt(k_p)) for a constant a (the
    stiffening above still makes it overshoot, about 7 % in wheelchair_methods_method2)."""


def damping_factor(alpha, scaling: DampingScaling):
    """delta(alpha), the factor on the restoring damping k_v y' (see DampingScaling).

    Args:
        alpha: the elastic factor in [0, 1] (float or array).
        scaling: the rule.

    Returns:
        delta, same shape as alpha.
    """
    scaling = DampingScaling(scaling)
    if isinstance(alpha, (float, int)):
        return damping_factor_float(float(alpha), DAMPING_CODES[scaling])
    if scaling is DampingScaling.ONE_MINUS_ALPHA:
        return 1.0 - alpha
    if scaling is DampingScaling.UNSCALED:
        return 1.0 + 0.0 * alpha
    return np.sqrt(np.maximum(1.0 - np.asarray(alpha, dtype=float), 0.0))


DAMPING_CODES = {DampingScaling.ONE_MINUS_ALPHA: 0, DampingScaling.UNSCALED: 1,
                 DampingScaling.SQRT_ONE_MINUS_ALPHA: 2}
"""DampingScaling as the integers the float kernels take (a compiled kernel takes no enum)."""


def damping_factor_float(alpha: float, damping_code: int) -> float:
    """:func:`damping_factor` for a float alpha, the rule as ``DAMPING_CODES`` numbers it."""
    if damping_code == 0:
        return 1.0 - alpha
    if damping_code == 1:
        return 1.0 + 0.0 * alpha
    return math.sqrt(max(1.0 - alpha, 0.0))


class NoEquilibriumError(ValueError):
    """A constant input that the saturated spring cannot hold: the deviation grows for ever."""


@parameter_schema
class ElasticParameters:
    """The elastic factor's surface (eq. 3.2.2) for one input channel."""

    threshold: float = parameter(
        5.0, unit="input", minimum=0.0,
        description="|input| below which the path is rigid (alpha = 0): 5 N for force, "
        "about 0.15 for a joystick axis, 5 N*m for torque (the only elastic threshold; "
        "the input node's deadzone and deadband pass larger inputs unchanged)",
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
        description="lower clamp of the surface: the user can always deform a little "
        "(alpha on the threshold ramp is below it)",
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
        alpha in [0, alpha_max] (below alpha_min only on the threshold ramp), same shape
        as the inputs.
    """
    if isinstance(input_value, (float, int)) and isinstance(distance_m, (float, int)):
        # One vehicle: float arithmetic, the same steps as below.
        return elastic_factor_float(float(input_value), float(distance_m),
                                    elastic_surface(params))
    magnitude = np.abs(input_value)
    surface = 0.5 * ((magnitude / params.max_input) ** 2
                     - (np.asarray(distance_m) / params.max_distance_m) ** 2 + 1.0)
    clamped = np.clip(surface, params.alpha_min, params.alpha_max)
    ramp = np.clip((magnitude - params.threshold) / params.ramp, 0.0, 1.0)
    alpha = clamped * ramp
    return float(alpha) if np.ndim(alpha) == 0 else alpha


def elastic_surface(params: ElasticParameters) -> tuple[float, float, float, float, float,
                                                         float]:
    """The surface's numbers as :func:`elastic_factor_float` takes them: (threshold, ramp,
    max_input, max_distance_m, alpha_min, alpha_max)."""
    return (float(params.threshold), float(params.ramp), float(params.max_input),
            float(params.max_distance_m), float(params.alpha_min), float(params.alpha_max))


def elastic_factor_float(input_value: float, distance_m: float,
                         surface: tuple[float, float, float, float, float, float]) -> float:
    """:func:`elastic_factor` for one input in floats, the surface as :func:`elastic_surface`
    gives it: the float path's arithmetic, which the batch simulator's compiled kernel runs
    too (floats and tuples only, so that it compiles)."""
    threshold, ramp, max_input, max_distance_m, alpha_min, alpha_max = surface
    magnitude = abs(input_value)
    value = 0.5 * ((magnitude / max_input) ** 2 - (distance_m / max_distance_m) ** 2 + 1.0)
    clamped = min(max(value, alpha_min), alpha_max)
    rising = min(max((magnitude - threshold) / ramp, 0.0), 1.0)
    return clamped * rising


def steady_deviation(
    input_value: float,
    params: ElasticParameters,
    *,
    k_p: float,
    k_f: float,
    saturation_m: float = math.inf,
    tolerance_m: float = 1e-12,
) -> float:
    """The steady deviation y* under a constant normal input on a straight path.

    Solves (1 - alpha(F, y)) * k_p * sat(y) = alpha(F, y) * k_f * F by bisection, sat
    limiting |y| at ``saturation_m`` (the laws' ``max_restoring_deviation_m``). The left side
    never falls as |y| grows and the right side never rises, so a root is unique; it exists
    unless far from the path, where alpha is alpha_min times the ramp, the input still
    beats the saturated spring: alpha k_f |F| >= (1 - alpha) k_p saturation_m.

    Args:
        input_value: F_perp (input units).
        params: the elastic surface.
        k_p: the restoring gain (1/m^2).
        k_f: the input gain (1/(input*m)).
        saturation_m: |y| beyond which the spring stops growing (m; inf = never).
        tolerance_m: bisection stops when the bracket is narrower than this.

    Returns:
        y* in m, with the sign of F.

    Raises:
        ValueError: alpha_max >= 1 (no restoring force).
        NoEquilibriumError: no equilibrium at this input (the message names the input).
    """
    if params.alpha_max >= 1.0:
        raise ValueError("steady_deviation needs alpha_max < 1 (no restoring force otherwise)")
    if not saturation_m > 0.0:
        raise ValueError(f"saturation_m must be > 0, got {saturation_m!r}")
    magnitude = abs(float(input_value))
    far_alpha = float(elastic_factor(magnitude, math.inf, params))
    if (magnitude > 0.0 and math.isfinite(saturation_m)
            and far_alpha * k_f * magnitude >= (1.0 - far_alpha) * k_p * saturation_m):
        raise NoEquilibriumError(
            f"no equilibrium at input {input_value!r}: far from the path alpha*k_f*|F| = "
            f"{far_alpha * k_f * magnitude:.6g} exceeds (1-alpha)*k_p*y_sat = "
            f"{(1.0 - far_alpha) * k_p * saturation_m:.6g}")

    def excess(y: float) -> float:
        alpha = elastic_factor(magnitude, y, params)
        return (1.0 - alpha) * k_p * min(y, saturation_m) - alpha * k_f * magnitude

    if excess(0.0) >= 0.0:
        return 0.0
    return math.copysign(_increasing_root(excess, 1.0, tolerance_m), float(input_value))


def hold_input(
    deviation_m: float,
    params: ElasticParameters,
    *,
    k_p: float,
    k_f: float,
    saturation_m: float = math.inf,
    tolerance: float = 1e-12,
) -> float:
    """F_hold(y): the constant normal input that holds the vehicle at deviation y on a line.

    The inverse of :func:`steady_deviation`: solves alpha(F, y) k_f F = (1 - alpha(F, y))
    k_p sat(y) for F by bisection (the left side grows with F, the right side falls). Its
    slope's inverse dy/dF_hold is the compliance the person feels at y.

    Args:
        deviation_m: y (m); the result has its sign.
        params, k_p, k_f, saturation_m: as for :func:`steady_deviation`.
        tolerance: bisection stops when the bracket is narrower than this (input units,
            relative above 1).

    Returns:
        F_hold in input units (0 at y = 0, the threshold just above it).
    """
    if not k_f > 0.0:
        raise ValueError(f"hold_input needs k_f > 0, got {k_f!r}")
    distance = abs(float(deviation_m))
    if distance == 0.0:
        return 0.0
    spring = k_p * min(distance, saturation_m)

    def shortfall(force: float) -> float:
        alpha = elastic_factor(force, distance, params)
        return alpha * k_f * force - (1.0 - alpha) * spring

    return math.copysign(
        _increasing_root(shortfall, max(params.threshold + params.ramp, 1e-9), tolerance),
        float(deviation_m))


def _increasing_root(function: Callable[[float], float], first_high: float,
                     tolerance: float) -> float:
    """The x >= 0 where ``function`` (negative at 0, rising through 0 once) crosses 0, by
    bisection: the bracket doubles from ``first_high`` until the function is >= 0 there,
    then halves to ``tolerance`` (relative above 1)."""
    low, high = 0.0, first_high
    while function(high) < 0.0:
        high *= 2.0
    while high - low > tolerance * max(1.0, high):
        middle = 0.5 * (low + high)
        if function(middle) < 0.0:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)
