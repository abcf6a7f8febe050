"""The batch simulator's tabulated SAMPLED step compiled by numba: loops over N vehicles.

Only ``simulation`` imports this module, and only where numba is installed (no node does:
tested). It adds no equation of its own: the law, the elastic factor and the normal input
are the float paths' own functions (``wheelchair_law_float``, ``elastic_factor_float``,
``normal_input_float``) compiled here, and the projection, the RK stages and the pose
update are those of ``simulation._simulate_wheelchairs_tabulated`` written per vehicle, in
the same order of operations (tested against it to 1e-12 and against the projecting loop
to 1e-9). Why compiled: numpy's cost per operation on 10,000 floats times the ~400
operations a step needs left the loop at ~3 M vehicle-steps/s; here a step is six passes
over the vehicles (the projection; the law and the first RK stage; each other stage; the
pose update), v(t, s) and the input called between them, and each vehicle's numbers stay
in registers within a pass (README "Performance").

The kernels compile when first called in a process (~5 s here) and are not cached
(``cache=False``): nothing is written beside the installed sources. They divide as numpy
does (``error_model="numpy"``: a zero divisor gives inf or NaN, as in the numpy loop, instead
of raising).
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from epc_ros.core.control import elastic, path_following, wheelchair_control

__all__ = ["project", "law_and_first_stage", "stage", "update_pose", "SERIES"]

SERIES = ("x_m", "y_m", "yaw_rad", "s_m", "lateral_m", "heading_error_rad",
          "curvature_per_m", "eta_m", "speed_mps", "turn_rate_rad_s", "alpha",
          "normal_input", "u", "limits")
"""The rows of the series block, in the order the kernels write them."""

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def _compiled(function: Callable[..., Any], **helpers: Any) -> Any:
    """``function`` compiled in nopython mode, the float helpers it calls by name replaced by
    their compiled versions (numba resolves a function's globals when it compiles it)."""
    scope = dict(function.__globals__)
    scope.update(helpers)
    clone = types.FunctionType(function.__code__, scope, function.__name__,
                               function.__defaults__, function.__closure__)
    return numba.njit(cache=False, error_model="numpy")(clone)


_distance_factor_and_sign = _compiled(path_following.distance_factor_and_sign_scalar)
_wheelchair_law = _compiled(
    wheelchair_control.wheelchair_law_float,
    distance_factor_and_sign_scalar=_distance_factor_and_sign,
    damping_factor_float=_compiled(elastic.damping_factor_float))
_elastic_factor = _compiled(elastic.elastic_factor_float)
_normal_input = _compiled(elastic.normal_input_float)


@numba.njit(cache=False, error_model="numpy")
def _cell_of(s: float, start: float, inv_spacing: float, cells: int,
             closed: bool) -> tuple[int, float, bool]:
    """PathTable.cells_of for one arc length: (cell, fraction t, outside the table)."""
    position = (s - start) * inv_spacing
    if closed:
        position -= cells * math.floor(position * (1.0 / cells))
    cell = int(position)
    outside = (not closed) and (position < 0.0 or position >= cells)
    cell = min(max(cell, 0), cells - 1)
    return cell, position - cell, outside


@numba.njit(cache=False, error_model="numpy")
def _value(by_cell: FloatArray, quantity: int, cell: int, t: float) -> float:
    """PathTable.values for one quantity, cell and fraction (from PathTable.by_cell):
    Horner's rule in the same order."""
    result: float = by_cell[cell, quantity, 3] * t
    result += by_cell[cell, quantity, 2]
    result *= t
    result += by_cell[cell, quantity, 1]
    result *= t
    result += by_cell[cell, quantity, 0]
    return result


@numba.njit(cache=False, error_model="numpy")
def _small_angle(angle: float, cos_coefficients: np.ndarray,
                 sin_coefficients: np.ndarray) -> tuple[float, float]:
    """simulation._small_angle_cos_sin for one angle with the coefficients it chose
    (empty: the largest angle was beyond the polynomials, so math.cos and math.sin)."""
    count = len(cos_coefficients)
    if count == 0:
        return math.cos(angle), math.sin(angle)
    if count == 1:
        return 1.0, angle
    square = angle * angle
    cos = square * cos_coefficients[0]
    sin = square * sin_coefficients[0]
    for index in range(1, count):
        cos += cos_coefficients[index]
        sin += sin_coefficients[index]
        if index < count - 1:
            cos *= square
            sin *= square
    return cos, sin * angle


@numba.njit(cache=False, error_model="numpy")
def project(by_cell: FloatArray, start: float, inv_spacing: float, cells: int, closed: bool,
            step_limit: float, iterations: int, x: FloatArray, y: FloatArray,
            cos_yaw: FloatArray, sin_yaw: FloatArray, yaw: FloatArray, s: FloatArray,
            lateral: FloatArray, theta: FloatArray, cos_theta: FloatArray,
            sin_theta: FloatArray, curvature: FloatArray, curvature_rate: FloatArray,
            refused: BoolArray) -> int:
    """simulation._tabulated_frenet for every vehicle, in place: Newton from the hint in s
    to the projection, the Frenet state and cos, sin of theta. A vehicle outside the table,
    where the distance has no minimum, or whose step still exceeds ``step_limit`` (m) after
    ``iterations`` steps is marked in ``refused`` (its s left at the hint) for the caller to
    project. Returns how many."""
    count = 0
    for i in range(len(s)):
        position = s[i]
        refused[i] = True
        for _ in range(iterations):
            cell, t, outside = _cell_of(position, start, inv_spacing, cells, closed)
            offset_x = x[i] - _value(by_cell, 0, cell, t)
            offset_y = y[i] - _value(by_cell, 1, cell, t)
            tx = _value(by_cell, 2, cell, t)
            ty = _value(by_cell, 3, cell, t)
            c = _value(by_cell, 4, cell, t)
            step = offset_x * tx
            step += offset_y * ty
            normal = offset_y * tx
            normal -= offset_x * ty
            distance_factor = 1.0 - c * normal
            step /= distance_factor
            if outside or distance_factor <= 0.0:
                break
            if not abs(step) <= step_limit:
                position += step
                continue
            g = _value(by_cell, 5, cell, t)
            angle = _value(by_cell, 6, cell, t)
            turn = step * c
            angle += turn
            c += step * g
            corrected_x = tx - turn * ty
            ty += turn * tx
            tx = corrected_x
            s[i] = position + step
            lateral[i] = normal
            curvature[i] = c
            curvature_rate[i] = g
            cos_theta[i] = cos_yaw[i] * tx + sin_yaw[i] * ty
            sin_theta[i] = sin_yaw[i] * tx - cos_yaw[i] * ty
            heading = yaw[i] - angle
            heading -= np.rint(heading * (1.0 / (2.0 * math.pi))) * (2.0 * math.pi)
            theta[i] = heading
            refused[i] = False
            break
        if refused[i]:
            count += 1
    return count


@numba.njit(cache=False, error_model="numpy")
def law_and_first_stage(s: FloatArray, lateral: FloatArray, theta: FloatArray,
                        cos_theta: FloatArray, sin_theta: FloatArray, curvature: FloatArray,
                        curvature_rate: FloatArray, speed: FloatArray,
                        forward_input: FloatArray, lateral_input: FloatArray, has_input: bool,
                        method_code: int, surface: tuple[float, ...], gains: tuple[Any, ...],
                        hold: bool, held_turn_rate: FloatArray, x: FloatArray, y: FloatArray,
                        yaw: FloatArray, eta: FloatArray, row: FloatArray,
                        min_distance_factor: float, fraction: float, s_rate: FloatArray,
                        lateral_rate: FloatArray, heading_rate: FloatArray,
                        s_stage: FloatArray, start: float, inv_spacing: float, cells: int,
                        closed: bool) -> tuple[float, float, int]:
    """The law at every vehicle's Frenet state (normal input, elastic factor, the float
    law), its turn rate held where ``hold``; the sample written to ``row`` (SERIES order);
    the first RK stage's rates (s-dot, y-dot, theta-dot) and the next stage's s at
    ``fraction`` of the step. Returns (largest |fraction theta-dot|, largest |fraction w|
    of the held rate, how many next-stage s lie outside the table)."""
    largest_stage = 0.0
    largest_turn = 0.0
    outside = 0
    for i in range(len(s)):
        v = speed[i]
        f_perp = 0.0
        alpha = 0.0
        if has_input:
            f_perp = _normal_input(forward_input[i], lateral_input[i], theta[i],
                                   cos_theta[i], sin_theta[i], method_code)
            alpha = _elastic_factor(f_perp, abs(lateral[i]), surface)
        turn_rate, u, _, limits = _wheelchair_law(
            lateral[i], theta[i], cos_theta[i], sin_theta[i], curvature[i],
            curvature_rate[i], v, f_perp, alpha, gains)
        if hold:
            held_turn_rate[i] = turn_rate
        w = held_turn_rate[i]
        row[0, i] = x[i]
        row[1, i] = y[i]
        row[2, i] = yaw[i]
        row[3, i] = s[i]
        row[4, i] = lateral[i]
        row[5, i] = theta[i]
        row[6, i] = curvature[i]
        row[7, i] = eta[i]
        row[8, i] = v
        row[9, i] = w
        row[10, i] = alpha
        row[11, i] = f_perp
        row[12, i] = u
        row[13, i] = limits
        d = max(1.0 - curvature[i] * lateral[i], min_distance_factor)
        rate = v * cos_theta[i] / d
        s_rate[i] = rate
        lateral_rate[i] = v * sin_theta[i]
        heading_rate[i] = w - curvature[i] * rate
        s_stage[i] = s[i] + fraction * rate
        largest_stage = max(largest_stage, abs(fraction * heading_rate[i]))
        largest_turn = max(largest_turn, abs(fraction * w))
        if _cell_of(s_stage[i], start, inv_spacing, cells, closed)[2]:
            outside += 1
    return largest_stage, largest_turn, outside


@numba.njit(cache=False, error_model="numpy")
def stage(by_cell: FloatArray, start: float, inv_spacing: float, cells: int, closed: bool,
          fraction: float, s: FloatArray, lateral: FloatArray, cos_theta: FloatArray,
          sin_theta: FloatArray, held_turn_rate: FloatArray, s_stage: FloatArray,
          speed: FloatArray, cos_coefficients: FloatArray, sin_coefficients: FloatArray,
          given_curvature: FloatArray, min_distance_factor: float, lateral_rate: FloatArray,
          heading_rate: FloatArray, s_rate_out: FloatArray, lateral_rate_out: FloatArray,
          heading_rate_out: FloatArray, next_fraction: float) -> tuple[float, int]:
    """One RK stage of the Frenet state at ``fraction`` of the step, from the stage before's
    y-dot and theta-dot (its s, s_stage, already taken the speed at): the stage's rates
    (s-dot, y-dot, theta-dot) into the ``*_out`` arrays, c from the table or, where
    ``given_curvature`` is not NaN (off the table: the caller sampled the path), from it;
    and the next stage's s at ``next_fraction`` into s_stage. Returns (largest
    |next_fraction theta-dot|, how many next s lie outside the table)."""
    largest = 0.0
    outside = 0
    checked = len(given_curvature) > 0
    for i in range(len(s)):
        cos_turn, sin_turn = _small_angle(fraction * heading_rate[i], cos_coefficients,
                                          sin_coefficients)
        cos_stage = cos_theta[i] * cos_turn - sin_theta[i] * sin_turn
        sin_stage = sin_theta[i] * cos_turn + cos_theta[i] * sin_turn
        if checked and not math.isnan(given_curvature[i]):
            c = given_curvature[i]
        else:
            cell, t, _ = _cell_of(s_stage[i], start, inv_spacing, cells, closed)
            c = _value(by_cell, 4, cell, t)
        distance_factor = lateral[i] + fraction * lateral_rate[i]
        distance_factor *= c
        distance_factor = max(1.0 - distance_factor, min_distance_factor)
        v = speed[i]
        cos_stage *= v
        cos_stage /= distance_factor
        sin_stage *= v
        s_rate_out[i] = cos_stage
        lateral_rate_out[i] = sin_stage
        heading_rate_out[i] = held_turn_rate[i] - c * cos_stage
        s_stage[i] = s[i] + next_fraction * cos_stage
        largest = max(largest, abs(next_fraction * heading_rate_out[i]))
        if _cell_of(s_stage[i], start, inv_spacing, cells, closed)[2]:
            outside += 1
    return largest, outside


@numba.njit(cache=False, error_model="numpy")
def update_pose(step_s: float, x: FloatArray, y: FloatArray, yaw: FloatArray, eta: FloatArray,
                s: FloatArray, cos_yaw: FloatArray, sin_yaw: FloatArray,
                held_turn_rate: FloatArray, speed_1: FloatArray, speed_2: FloatArray,
                speed_3: FloatArray, speed_4: FloatArray, s_rate_1: FloatArray,
                s_rate_2: FloatArray, s_rate_3: FloatArray, s_rate_4: FloatArray,
                cos_coefficients: FloatArray, sin_coefficients: FloatArray,
                resync: bool) -> None:
    """RK4's combination of the stages for the pose (x, y, yaw under the held turn rate,
    the stage headings turned by half-step small angles), eta and s, in place; cos and sin
    of the new yaw turned too (or recomputed, ``resync``)."""
    sixth = step_s / 6.0
    half = 0.5 * step_s
    for i in range(len(x)):
        w = held_turn_rate[i]
        cos_turn, sin_turn = _small_angle(half * w, cos_coefficients, sin_coefficients)
        cos_mid = cos_yaw[i] * cos_turn - sin_yaw[i] * sin_turn
        sin_mid = sin_yaw[i] * cos_turn + cos_yaw[i] * sin_turn
        cos_end = cos_mid * cos_turn - sin_mid * sin_turn
        sin_end = sin_mid * cos_turn + cos_mid * sin_turn
        middle = speed_2[i] + speed_3[i]
        x[i] = x[i] + sixth * (speed_1[i] * cos_yaw[i] + 2.0 * (middle * cos_mid)
                               + speed_4[i] * cos_end)
        y[i] = y[i] + sixth * (speed_1[i] * sin_yaw[i] + 2.0 * (middle * sin_mid)
                               + speed_4[i] * sin_end)
        yaw[i] = yaw[i] + sixth * (w + 2.0 * w + 2.0 * w + w)
        eta[i] = eta[i] + sixth * (abs(s_rate_1[i]) + 2.0 * (abs(s_rate_2[i])
                                                             + abs(s_rate_3[i]))
                                   + abs(s_rate_4[i]))
        s[i] = s[i] + sixth * (s_rate_1[i] + 2.0 * (s_rate_2[i] + s_rate_3[i]) + s_rate_4[i])
        if resync:
            cos_yaw[i] = math.cos(yaw[i])
            sin_yaw[i] = math.sin(yaw[i])
        else:
            cos_yaw[i] = cos_end
            sin_yaw[i] = sin_end
