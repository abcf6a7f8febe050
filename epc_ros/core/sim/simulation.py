"""Deterministic offline simulation of both vehicles under the elastic path controller.

Fixed-step RK4, vectorized over N vehicles (every state array has a leading axis N; a
single vehicle is N = 1). Two timings:

* ``CONTINUOUS``: the law is evaluated at every RK4 stage, so the simulated closed loop is
  the continuous-time one the laws were designed for (used to prove them).
* ``SAMPLED``: the law is evaluated at the control rate and its output held (zero-order
  hold) in between, as the controller node does.

The vehicles are kinematic here (the wheelchair follows its commanded turn rate, the
Scooter's wheels follow their commanded rates); the plants with motor lag, tyre slip and a
passive, pushed Scooter live in ``plant_models`` and are used by the simulated graph.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from epc_ros.core.control.elastic import (
    ElasticParameters,
    NormalInputMethod,
    elastic_factor,
    elastic_surface,
    normal_input,
)
from epc_ros.core.control.path_following import (
    FrenetState,
    frenet_state,
    safe_distance_factor,
    wrap_angle,
)
from epc_ros.core.control.scooter_control import (
    OrientationProfile,
    OrientationReference,
    ScooterControlParameters,
    scooter_law,
)
from epc_ros.core.control.wheelchair_control import (
    WheelchairControlParameters,
    wheelchair_law,
    wheelchair_law_gains,
)
from epc_ros.core.geometry.path_table import PathTable, path_table

__all__ = [
    "ControlTiming",
    "WheelchairRun",
    "ScooterRun",
    "simulate_wheelchair",
    "simulate_scooter",
    "second_order_response",
    "constant_speed",
]

SpeedProfile = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""v(t, s): speed (m/s) of each vehicle at time t (s) and arc length s (m)."""
InputProfile = Callable[[np.ndarray, np.ndarray], tuple]
"""(t, s) -> (forward, lateral[, torque]) user input in the base frame (input units)."""


class ControlTiming(enum.Enum):
    """When the law is evaluated."""

    CONTINUOUS = "continuous"
    SAMPLED = "sampled"


def second_order_response(eta, y0: float, slope0: float, k_p: float, k_v: float):
    """Analytic solution of y'' + k_v y' + k_p y = 0 with y(0) = y0, y'(0) = slope0.

    Args:
        eta: path length travelled (m), scalar or array.
        k_p: stiffness (1/m^2) > 0. k_v: damping (1/m) > 0.

    Returns:
        y(eta), same shape as eta. Under-, critically and over-damped cases.
    """
    eta = np.asarray(eta, dtype=float)
    half_damping = 0.5 * k_v
    discriminant = half_damping**2 - k_p
    decay = np.exp(-half_damping * eta)
    if abs(discriminant) < 1e-12:
        return decay * (y0 + (slope0 + half_damping * y0) * eta)
    if discriminant < 0.0:
        omega = math.sqrt(-discriminant)
        return decay * (y0 * np.cos(omega * eta)
                        + (slope0 + half_damping * y0) / omega * np.sin(omega * eta))
    root = math.sqrt(discriminant)
    fast, slow = -half_damping - root, -half_damping + root
    b = (slope0 - fast * y0) / (slow - fast)
    a = y0 - b
    return a * np.exp(fast * eta) + b * np.exp(slow * eta)


def _rk4_step(derivative, t: float, state: np.ndarray, h: float, *, first=None) -> np.ndarray:
    """One classical RK4 step; ``first`` is derivative(t, state) when already known."""
    k1 = derivative(t, state) if first is None else first
    k2 = derivative(t + 0.5 * h, state + 0.5 * h * k1)
    k3 = derivative(t + 0.5 * h, state + 0.5 * h * k2)
    k4 = derivative(t + h, state + h * k3)
    return state + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _steps(duration_s: float, step_s: float, control_period_s: float, timing: ControlTiming):
    if not (step_s > 0.0 and math.isfinite(step_s)):
        raise ValueError(f"step_s must be > 0, got {step_s!r}")
    if not (duration_s > 0.0 and math.isfinite(duration_s)):
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    substeps = 1
    if timing is ControlTiming.SAMPLED:
        ratio = control_period_s / step_s
        substeps = round(ratio)
        if substeps < 1 or abs(ratio - substeps) > 1e-9:
            raise ValueError(
                f"control_period_s ({control_period_s}) must be a whole multiple of step_s "
                f"({step_s})")
    return int(round(duration_s / step_s)), substeps


_BATCH_CHUNK = 16_384
"""Most vehicles one vectorized pass simulates; more are split into passes of this many."""


def _as_column(values, count: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(values, dtype=float), (count,)).copy()


@dataclasses.dataclass(frozen=True, slots=True)
class WheelchairRun:
    """Time series of a wheelchair run; arrays of shape (steps + 1, N).

    time_s (steps + 1,); x_m, y_m, yaw_rad: pose of the reference point (path frame);
    s_m, lateral_m, heading_error_rad, curvature_per_m: Frenet state; eta_m: path length
    travelled; speed_mps; turn_rate_rad_s: command applied over the following step;
    alpha, normal_input, u; limits: LimitFlag bits acting at that sample.
    """

    time_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray
    s_m: np.ndarray
    lateral_m: np.ndarray
    heading_error_rad: np.ndarray
    curvature_per_m: np.ndarray
    eta_m: np.ndarray
    speed_mps: np.ndarray
    turn_rate_rad_s: np.ndarray
    alpha: np.ndarray
    normal_input: np.ndarray
    u: np.ndarray
    limits: np.ndarray


def simulate_wheelchair(
    path,
    *,
    initial_pose: tuple,
    duration_s: float,
    speed: SpeedProfile,
    user_input: InputProfile | None = None,
    control: WheelchairControlParameters | None = None,
    elastic: ElasticParameters | None = None,
    method: NormalInputMethod = NormalInputMethod.PROJECTED,
    step_s: float = 0.001,
    control_period_s: float = 0.01,
    timing: ControlTiming = ControlTiming.CONTINUOUS,
) -> WheelchairRun:
    """Simulate N unicycles on one guiding path.

    Args:
        path: a GuidePath.
        initial_pose: (x_m, y_m, yaw_rad), scalars or arrays of shape (N,).
        duration_s: simulated time (s).
        speed: v(t, s) (m/s).
        user_input: (t, s) -> (forward, lateral) input; None = no input (guided).
        control, elastic, method: the controller's parameters.
        step_s: integration step (s). control_period_s: ZOH period in SAMPLED timing.
        timing: CONTINUOUS or SAMPLED.
    """
    control = control or WheelchairControlParameters()
    elastic = elastic or ElasticParameters()
    steps, substeps = _steps(duration_s, step_s, control_period_s, timing)
    count = max(np.size(value) for value in initial_pose)
    if count > _BATCH_CHUNK:
        # Vehicles do not interact: simulate them in chunks whose arrays stay in the CPU's
        # caches (1.5x faster per vehicle at N = 100,000 here), then join the series.
        columns = [_as_column(value, count) for value in initial_pose]
        runs = [simulate_wheelchair(
            path, initial_pose=tuple(column[start:start + _BATCH_CHUNK] for column in columns),
            duration_s=duration_s, speed=speed, user_input=user_input, control=control,
            elastic=elastic, method=method, step_s=step_s, control_period_s=control_period_s,
            timing=timing) for start in range(0, count, _BATCH_CHUNK)]
        return WheelchairRun(time_s=runs[0].time_s, **{
            field: np.concatenate([getattr(run, field) for run in runs], axis=1)
            for field in WheelchairRun.__dataclass_fields__ if field != "time_s"})
    if count == 1:
        return _simulate_one_wheelchair(
            path, tuple(float(np.asarray(value).reshape(-1)[0]) for value in initial_pose),
            steps=steps, substeps=substeps, step_s=step_s, timing=timing, speed=speed,
            user_input=user_input, control=control, elastic=elastic, method=method)
    state = np.stack([_as_column(value, count) for value in initial_pose] + [np.zeros(count)],
                     axis=1)
    if timing is ControlTiming.SAMPLED:
        table = path_table(path)
        if table is not None:
            kernels = _compiled_kernels()
            loop = (_simulate_wheelchairs_tabulated if kernels is None
                    else functools.partial(_simulate_wheelchairs_compiled, kernels))
            return loop(path, table, state, steps=steps, substeps=substeps, step_s=step_s,
                        speed=speed, user_input=user_input, control=control,
                        elastic=elastic, method=method)
    s_hint = np.asarray(path.project(state[:, 0], state[:, 1]).s_m, dtype=float)

    def stage_rates(t, pose):
        """The state derivative at an RK stage: with the law (CONTINUOUS), or under the
        held turn rate (SAMPLED), where the law's output would not be used."""
        if timing is not ControlTiming.SAMPLED:
            return evaluate(t, pose)[5]
        frenet = frenet_state(path, pose[:, 0], pose[:, 1], pose[:, 2], s_hint_m=s_hint)
        v = np.broadcast_to(np.asarray(speed(t, frenet.s_m), dtype=float), (count,))
        d, _ = safe_distance_factor(frenet.curvature_per_m, frenet.lateral_m,
                                    control.min_distance_factor)
        s_rate = v * np.cos(frenet.heading_error_rad) / d
        return np.stack([v * np.cos(pose[:, 2]), v * np.sin(pose[:, 2]), held_turn_rate,
                         np.abs(s_rate)], axis=1)

    def evaluate(t, pose):
        """The law at one state; its state derivative under the command then applied."""
        frenet = frenet_state(path, pose[:, 0], pose[:, 1], pose[:, 2], s_hint_m=s_hint)
        v = np.broadcast_to(np.asarray(speed(t, frenet.s_m), dtype=float), (count,))
        if user_input is None:
            f_perp = np.zeros(count)
            alpha = np.zeros(count)
        else:
            forward, lateral = user_input(t, frenet.s_m)[:2]
            f_perp = np.broadcast_to(
                normal_input(forward, lateral, frenet.heading_error_rad, method), (count,))
            alpha = np.broadcast_to(
                elastic_factor(f_perp, np.abs(frenet.lateral_m), elastic), (count,))
        command = wheelchair_law(frenet, v, f_perp, alpha, control)
        turn_rate = (held_turn_rate if timing is ControlTiming.SAMPLED
                     else np.asarray(command.turn_rate_rad_s, dtype=float))
        d, _ = safe_distance_factor(frenet.curvature_per_m, frenet.lateral_m,
                                    control.min_distance_factor)
        s_rate = v * np.cos(frenet.heading_error_rad) / d
        rates = np.stack([v * np.cos(pose[:, 2]), v * np.sin(pose[:, 2]), turn_rate,
                          np.abs(s_rate)], axis=1)
        return frenet, v, f_perp, alpha, command, rates

    held_turn_rate = np.zeros(count)
    names = ("x_m", "y_m", "yaw_rad", "s_m", "lateral_m", "heading_error_rad",
             "curvature_per_m", "eta_m", "speed_mps", "turn_rate_rad_s", "alpha",
             "normal_input", "u", "limits")
    series = {name: np.empty((steps + 1, count)) for name in names}
    times = np.arange(steps + 1) * step_s

    for index in range(steps + 1):
        t = times[index]
        frenet, v, f_perp, alpha, command, rates = evaluate(t, state)
        if timing is ControlTiming.SAMPLED and index % substeps == 0:
            # The law at this very state, held from here on (the same evaluation).
            held_turn_rate = np.broadcast_to(
                np.asarray(command.turn_rate_rad_s, dtype=float), (count,)).copy()
            rates[:, 2] = held_turn_rate
        row = {
            "x_m": state[:, 0], "y_m": state[:, 1], "yaw_rad": state[:, 2],
            "s_m": frenet.s_m, "lateral_m": frenet.lateral_m,
            "heading_error_rad": frenet.heading_error_rad,
            "curvature_per_m": frenet.curvature_per_m, "eta_m": state[:, 3],
            "speed_mps": v, "turn_rate_rad_s": rates[:, 2], "alpha": alpha,
            "normal_input": f_perp, "u": command.u, "limits": command.limits,
        }
        for name, value in row.items():
            series[name][index] = value
        if index == steps:
            break
        s_hint = np.asarray(frenet.s_m, dtype=float)
        state = _rk4_step(stage_rates, t, state, step_s, first=rates)

    series["limits"] = series["limits"].astype(np.int64)
    return WheelchairRun(time_s=times, **series)


_POLYNOMIAL_ERROR = 1e-17
"""Truncation error allowed in the Taylor polynomials of cos and sin (a tenth of an ulp of
1): ``_small_angle_cos_sin`` takes as many terms as the largest angle needs."""
_MAX_POLYNOMIAL_ANGLE_RAD = 0.25
"""Largest |angle| (rad) turned by those polynomials; larger turns use np.cos and np.sin."""
_PROJECTION_STEP_LIMIT_M = 1e-9
"""A tabulated projection's Newton step (m) beyond which it iterates again; below it the
first-order correction of the geometry leaves errors of at most |step| |dg/ds| (in g)."""
_PROJECTION_ITERATIONS = 6
_RESYNC_STEPS = 32
"""Steps after which the propagated (cos, sin) of the heading are recomputed from it."""
_CURVATURE = 4  # the curvature's row in path_table.QUANTITIES


def _turned(cos_a: np.ndarray, sin_a: np.ndarray, cos_b: np.ndarray, sin_b: np.ndarray):
    """(cos, sin) of a + b from those of a and b."""
    return cos_a * cos_b - sin_a * sin_b, sin_a * cos_b + cos_a * sin_b


def _small_angle_coefficients(largest: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The Taylor coefficients of cos and sin that ``_small_angle_cos_sin`` evaluates for
    angles up to ``largest`` (rad), highest power first: as many terms as keep the first
    term left out (the series alternate, so it bounds the error) below _POLYNOMIAL_ERROR."""
    return _small_angle_coefficients_of(_terms_for(largest))


def _terms_for(largest: float) -> int:
    """How many Taylor terms of cos and sin keep the first one left out below
    _POLYNOMIAL_ERROR at ``largest`` (rad)."""
    terms = 1
    while largest ** (2 * terms) / math.factorial(2 * terms) > _POLYNOMIAL_ERROR:
        terms += 1  # cos through angle^(2 terms - 2); sin through angle^(2 terms - 1)
    return terms


def _small_angle_coefficients_of(terms: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The first ``terms`` Taylor coefficients of cos and sin in angle^2, highest first:
    (-1)^k / (2k)! and (-1)^k / (2k + 1)!."""
    powers = range(terms - 1, -1, -1)
    return (tuple((-1.0) ** power / math.factorial(2 * power) for power in powers),
            tuple((-1.0) ** power / math.factorial(2 * power + 1) for power in powers))


def _small_angle_cos_sin(angle: np.ndarray, largest: float) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of small angles (|angle| <= largest <= _MAX_POLYNOMIAL_ANGLE_RAD) by their
    Taylor polynomials (``_small_angle_coefficients``), to _POLYNOMIAL_ERROR, by Horner's
    rule in angle^2 from the highest kept term."""
    cos_coefficients, sin_coefficients = _small_angle_coefficients(largest)
    if len(cos_coefficients) == 1:
        return np.ones_like(angle), angle.copy()
    square = angle * angle
    cos = square * cos_coefficients[0]
    sin = square * sin_coefficients[0]
    last = len(cos_coefficients) - 1
    for index in range(1, last + 1):
        cos += cos_coefficients[index]
        sin += sin_coefficients[index]
        if index < last:
            cos *= square
            sin *= square
    sin *= angle
    return cos, sin


def _cos_sin_of_small(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of small angles: ``_small_angle_cos_sin``, np.cos and np.sin where the
    largest is beyond _MAX_POLYNOMIAL_ANGLE_RAD."""
    largest = float(np.max(np.abs(angle))) if len(angle) else 0.0
    if largest > _MAX_POLYNOMIAL_ANGLE_RAD:
        return np.cos(angle), np.sin(angle)
    return _small_angle_cos_sin(angle, largest)


def _turned_by(cos_a: np.ndarray, sin_a: np.ndarray, angle: np.ndarray):
    """(cos, sin) of a + angle for small angles."""
    return _turned(cos_a, sin_a, *_cos_sin_of_small(angle))


def _tabulated_frenet(path, table: PathTable, x: np.ndarray, y: np.ndarray,
                      cos_yaw: np.ndarray, sin_yaw: np.ndarray, s_hint: np.ndarray,
                      yaw: np.ndarray) -> tuple[FrenetState, np.ndarray, np.ndarray]:
    """The Frenet states of N poses by Newton's method on the tabulated path from s_hint
    (within ~1e-10 m of the projection: the s the RK step integrated), as ``frenet_state``
    gives them to the table's tolerance; and cos(theta), sin(theta).

    One Newton step s += (p - r).t / (1 - c y) from the hint; the geometry is then moved to
    the new s to first order (t += ds c n, the tangent angle += ds c, c += ds g; y and r
    change by O(ds^2)), and g is left (an error of at most |ds| |dg/ds|). Entries whose step
    exceeds _PROJECTION_STEP_LIMIT_M iterate again; entries outside the table, where the
    distance has no minimum (1 - c y <= 0), or still moving, are projected by the path itself.
    """
    s = s_hint.copy()
    pending = np.arange(len(s))
    refused = []
    geometry = np.empty(0)
    for iteration in range(_PROJECTION_ITERATIONS):
        cell, t, outside = table.cells_of(s if iteration == 0 else s[pending])
        values = table.values(cell, t)  # (7, n) in QUANTITIES order, overwritten below
        point_x, point_y, tx, ty, c, g, angle = values
        offset_x = np.subtract(x if iteration == 0 else x[pending], point_x, out=point_x)
        offset_y = np.subtract(y if iteration == 0 else y[pending], point_y, out=point_y)
        step = offset_x * tx
        step += offset_y * ty
        normal = offset_y * tx
        normal -= offset_x * ty
        distance_factor = np.multiply(c, normal, out=offset_x)
        np.subtract(1.0, distance_factor, out=distance_factor)
        step /= distance_factor
        if iteration == 0:
            settled_all = float(np.max(np.abs(step))) <= _PROJECTION_STEP_LIMIT_M
            bad_any = outside is not None or bool(np.min(distance_factor) <= 0.0)
        else:
            settled_all = bad_any = False
        if not (settled_all and not bad_any):
            settled = np.abs(step) <= _PROJECTION_STEP_LIMIT_M
            bad = distance_factor <= 0.0
            if outside is not None:
                bad |= outside
        # The geometry moved to s + step: rows 0 and 1 (spent) become the lateral offset and
        # the turned tangent's x, so that the block holds the projection's state.
        turn = np.multiply(step, c, out=offset_y)
        angle += turn
        np.multiply(step, g, out=distance_factor)
        c += distance_factor
        corrected_x = np.multiply(turn, ty, out=distance_factor)
        np.subtract(tx, corrected_x, out=corrected_x)
        turn *= tx
        ty += turn
        tx[...] = corrected_x
        offset_x[...] = normal
        if settled_all and not bad_any:
            s += step
            return _frenet_from(s, offset_x, tx, ty, c, g, angle, cos_yaw, sin_yaw, yaw)
        if iteration == 0:
            geometry = values.copy()
        accept = settled & ~bad
        index = pending[accept]
        s[index] += step[accept]
        geometry[:, index] = values[:, accept]
        refused.append(pending[bad])
        moving = ~settled & ~bad
        s[pending[moving]] += step[moving]
        pending = pending[moving]
        if len(pending) == 0:
            break
    refused.append(pending)
    fallback = np.concatenate(refused)
    lateral, tangent_x, tangent_y, curvature, rate, tangent = (
        geometry[0], geometry[2], geometry[3], geometry[4], geometry[5], geometry[6])
    if len(fallback):
        projection = path.project(x[fallback], y[fallback], s_hint_m=s_hint[fallback])
        sample = projection.sample
        s[fallback] = projection.s_m
        lateral[fallback] = projection.lateral_m
        tangent[fallback] = sample.tangent_rad
        tangent_x[fallback] = np.cos(tangent[fallback])
        tangent_y[fallback] = np.sin(tangent[fallback])
        curvature[fallback] = sample.curvature_per_m
        rate[fallback] = sample.curvature_rate_per_m2
    return _frenet_from(s, lateral, tangent_x, tangent_y, curvature, rate, tangent, cos_yaw,
                        sin_yaw, yaw)


_START_CANDIDATES = 4


def _tabulated_global_s(path, table: PathTable, x: np.ndarray, y: np.ndarray,
                        cos_yaw: np.ndarray, sin_yaw: np.ndarray, yaw: np.ndarray,
                        kernels=None) -> np.ndarray:
    """The s of N poses' closest points, without a hint: as the path's global search does
    (the nearest dense samples, each refined, the closest kept), from the table's nodes
    nearest each point, each refined by ``_tabulated_frenet`` (or ``_compiled_frenet``
    with the compiled ``kernels``)."""
    candidates = table.nearest_nodes(x, y, _START_CANDIDATES)
    best_s = np.empty(len(x))
    best_distance = np.full(len(x), np.inf)
    for column in range(candidates.shape[1]):
        hint = candidates[:, column].copy()
        frenet = (_tabulated_frenet(path, table, x, y, cos_yaw, sin_yaw, hint, yaw)[0]
                  if kernels is None
                  else _compiled_frenet(kernels, path, table, x, y, cos_yaw, sin_yaw, hint,
                                        yaw))
        distance = np.abs(frenet.lateral_m)
        closer = distance < best_distance
        best_s[closer] = frenet.s_m[closer]
        best_distance[closer] = distance[closer]
    return best_s


def _frenet_from(s, lateral, tx, ty, c, g, tangent, cos_yaw, sin_yaw, yaw):
    """The FrenetState of a tabulated projection (unit tangent (tx, ty) at the tangent angle
    ``tangent``, rad), with cos and sin of its heading error theta by the angle-difference
    identities; theta itself is yaw - tangent wrapped to [-pi, pi] (no arctan2)."""
    cos_theta = cos_yaw * tx
    cos_theta += sin_yaw * ty
    sin_theta = sin_yaw * tx
    sin_theta -= cos_yaw * ty
    theta = np.subtract(yaw, tangent)
    turns = np.multiply(theta, 1.0 / (2.0 * math.pi))
    np.rint(turns, out=turns)
    turns *= 2.0 * math.pi
    theta -= turns
    return FrenetState(s_m=s, lateral_m=lateral, heading_error_rad=theta, curvature_per_m=c,
                       curvature_rate_per_m2=g, tangent_rad=tangent), cos_theta, sin_theta


def _tabulated_curvature(path, table: PathTable, s: np.ndarray) -> np.ndarray:
    """c(s) from the table (from the path where s is outside it)."""
    cell, t, outside = table.cells_of(s)
    curvature = table.value(_CURVATURE, cell, t)
    if outside is not None:
        curvature[outside] = path.sample(s[outside]).curvature_per_m
    return curvature


def _simulate_wheelchairs_tabulated(
        path, table: PathTable, state: np.ndarray, *, steps: int,
        substeps: int, step_s: float, speed: SpeedProfile, user_input: InputProfile | None,
        control: WheelchairControlParameters, elastic: ElasticParameters,
        method: NormalInputMethod) -> WheelchairRun:
    """``simulate_wheelchair`` in SAMPLED timing for N > 1 vehicles on a tabulated path.

    The same pose, law and recording as the projecting loop, and RK4 of the same
    kinematics, computed without a transcendental function per vehicle and RK stage:

    * The law's Frenet state comes from one projection per step, Newton's method on the
      tabulated path (``_tabulated_frenet``) from the s integrated over the step before.
    * The RK stages need s only for v(t, s) and eta-dot = |s-dot|: the Frenet state
      (s, y, theta) is integrated with the pose by its own kinematics (eq. 2.3.6:
      s-dot = v cos(theta)/d, y-dot = v sin(theta), theta-dot = w - c s-dot), so a stage
      needs only c(s) from the table, and cos(theta), sin(theta) of the stage turned from
      the step's by a small angle (``_small_angle_cos_sin``).
    * The turn rate w is held over the step, so the stage headings are yaw + w h/2 and
      yaw + w h: their cos and sin are turned likewise, and those at the step's end carry
      over to the next step (recomputed every _RESYNC_STEPS steps, so rounding cannot
      accumulate).

    The law is ``wheelchair_law`` on arrays, as in the projecting loop.
    """
    count = len(state)
    h = step_s
    half = 0.5 * h
    sixth = h / 6.0
    min_distance_factor = control.min_distance_factor
    x, y, yaw, eta = (state[:, index].copy() for index in range(4))
    cos_yaw = np.cos(yaw)
    sin_yaw = np.sin(yaw)
    s = _tabulated_global_s(path, table, x, y, cos_yaw, sin_yaw, yaw)
    held_turn_rate = np.zeros(count)
    names = ("x_m", "y_m", "yaw_rad", "s_m", "lateral_m", "heading_error_rad",
             "curvature_per_m", "eta_m", "speed_mps", "turn_rate_rad_s", "alpha",
             "normal_input", "u", "limits")
    # One block for every series: numpy asks the kernel for huge pages for large blocks, so
    # first writes to it fault 512x less often than to separate arrays (here 10 % of a step).
    block = np.empty((len(names), steps + 1, count))
    series = dict(zip(names, block))
    times = np.arange(steps + 1) * step_s
    zeros = np.zeros(count)

    def speed_at(t, s_m):
        return np.broadcast_to(np.asarray(speed(t, s_m), dtype=float), (count,))

    def stage(t, fraction, s_rate, lateral_rate, heading_rate):
        """One RK stage of the Frenet state, ``fraction`` of the step from its start:
        (s-dot, y-dot, theta-dot, v) there."""
        s_stage = s + fraction * s_rate
        v_stage = speed_at(t, s_stage)
        cos_stage, sin_stage = _turned_by(cos_theta, sin_theta, fraction * heading_rate)
        curvature = _tabulated_curvature(path, table, s_stage)
        distance_factor = lateral + fraction * lateral_rate
        distance_factor *= curvature
        np.subtract(1.0, distance_factor, out=distance_factor)
        np.maximum(distance_factor, min_distance_factor, out=distance_factor)
        cos_stage *= v_stage
        cos_stage /= distance_factor
        sin_stage *= v_stage
        curvature *= cos_stage
        np.subtract(w, curvature, out=curvature)
        return cos_stage, sin_stage, curvature, v_stage

    for index in range(steps + 1):
        t = float(times[index])
        frenet, cos_theta, sin_theta = _tabulated_frenet(path, table, x, y, cos_yaw, sin_yaw,
                                                         s, yaw)
        s = frenet.s_m
        lateral = frenet.lateral_m
        v = speed_at(t, s)
        if user_input is None:
            f_perp = alpha = zeros
        else:
            forward, lateral_input = user_input(t, s)[:2]
            f_perp = np.broadcast_to(
                normal_input(forward, lateral_input, frenet.heading_error_rad, method,
                             heading_cos_sin=(cos_theta, sin_theta)), (count,))
            alpha = np.broadcast_to(elastic_factor(f_perp, np.abs(lateral), elastic),
                                    (count,))
        command = wheelchair_law(frenet, v, f_perp, alpha, control,
                                 heading_cos_sin=(cos_theta, sin_theta))
        if index % substeps == 0:
            held_turn_rate = np.broadcast_to(
                np.asarray(command.turn_rate_rad_s, dtype=float), (count,)).copy()
        row = {
            "x_m": x, "y_m": y, "yaw_rad": yaw, "s_m": s, "lateral_m": lateral,
            "heading_error_rad": frenet.heading_error_rad,
            "curvature_per_m": frenet.curvature_per_m, "eta_m": eta, "speed_mps": v,
            "turn_rate_rad_s": held_turn_rate, "alpha": alpha, "normal_input": f_perp,
            "u": command.u, "limits": command.limits,
        }
        for name, value in row.items():
            series[name][index] = value
        if index == steps:
            break
        # RK4 of the pose (x, y, yaw), eta and the Frenet state under the held turn rate w.
        w = held_turn_rate
        d1 = np.maximum(1.0 - frenet.curvature_per_m * lateral, min_distance_factor)
        s_rate_1 = v * cos_theta / d1
        lateral_rate_1 = v * sin_theta
        heading_rate_1 = w - frenet.curvature_per_m * s_rate_1
        s_rate_2, lateral_rate_2, heading_rate_2, v2 = stage(
            t + half, half, s_rate_1, lateral_rate_1, heading_rate_1)
        s_rate_3, lateral_rate_3, heading_rate_3, v3 = stage(
            t + half, half, s_rate_2, lateral_rate_2, heading_rate_2)
        s_rate_4, _, _, v4 = stage(t + h, h, s_rate_3, lateral_rate_3, heading_rate_3)
        cos_turn, sin_turn = _cos_sin_of_small(half * w)
        cos_mid, sin_mid = _turned(cos_yaw, sin_yaw, cos_turn, sin_turn)
        cos_end, sin_end = _turned(cos_mid, sin_mid, cos_turn, sin_turn)
        v23 = v2 + v3
        x = x + sixth * (v * cos_yaw + 2.0 * (v23 * cos_mid) + v4 * cos_end)
        y = y + sixth * (v * sin_yaw + 2.0 * (v23 * sin_mid) + v4 * sin_end)
        yaw = yaw + sixth * (w + 2.0 * w + 2.0 * w + w)
        eta = eta + sixth * (np.abs(s_rate_1) + 2.0 * (np.abs(s_rate_2) + np.abs(s_rate_3))
                             + np.abs(s_rate_4))
        s = s + sixth * (s_rate_1 + 2.0 * (s_rate_2 + s_rate_3) + s_rate_4)
        if (index + 1) % _RESYNC_STEPS == 0:
            cos_yaw, sin_yaw = np.cos(yaw), np.sin(yaw)
        else:
            cos_yaw, sin_yaw = cos_end, sin_end

    series["limits"] = series["limits"].astype(np.int64)
    return WheelchairRun(time_s=times, **series)


def _compiled_kernels():
    """``compiled_batch`` (the tabulated loop's step compiled by numba), or None where numba
    is not installed: then the numpy loop runs, the same step to 1e-10 at ~0.4x the rate."""
    try:
        from epc_ros.core.sim import compiled_batch
    except ImportError:
        return None
    return compiled_batch


@functools.lru_cache(maxsize=64)
def _coefficient_arrays(terms: int) -> tuple[np.ndarray, np.ndarray]:
    """The small-angle polynomials' coefficients for ``terms`` terms as arrays (0: none,
    the kernels then call cos and sin), as the compiled kernels take them."""
    if terms == 0:
        return np.empty(0), np.empty(0)
    cos_coefficients, sin_coefficients = _small_angle_coefficients_of(terms)
    return np.array(cos_coefficients), np.array(sin_coefficients)


def _polynomial_terms(largest: float) -> int:
    """How many terms ``_small_angle_cos_sin`` takes for angles up to ``largest`` (rad), 0
    beyond _MAX_POLYNOMIAL_ANGLE_RAD (where ``_cos_sin_of_small`` calls np.cos, np.sin)."""
    if largest > _MAX_POLYNOMIAL_ANGLE_RAD:
        return 0
    return _terms_for(largest)


def _compiled_frenet(kernels, path, table: PathTable, x: np.ndarray, y: np.ndarray,
                     cos_yaw: np.ndarray, sin_yaw: np.ndarray, s: np.ndarray, yaw: np.ndarray,
                     *, out: tuple[np.ndarray, ...] | None = None,
                     refused: np.ndarray | None = None) -> FrenetState:
    """``_tabulated_frenet`` by the compiled projection, s (the hints) moved to the
    projections in place; the vehicles it refuses by ``_tabulated_frenet`` itself (which
    hands them to the path). ``out``: the arrays (lateral, theta, cos theta, sin theta, c, g)
    to fill; ``refused``: a boolean work array. Returns the FrenetState of those arrays
    (tangent_rad left out: NaN); cos and sin of theta are out[2] and out[3]."""
    count = len(s)
    lateral, theta, cos_theta, sin_theta, curvature, curvature_rate = (
        np.empty((6, count)) if out is None else out)
    refused = np.empty(count, dtype=bool) if refused is None else refused
    if kernels.project(table.by_cell, table.start_m, 1.0 / table.spacing_m, table.cells,
                       table.closed, _PROJECTION_STEP_LIMIT_M, _PROJECTION_ITERATIONS, x, y,
                       cos_yaw, sin_yaw, yaw, s, lateral, theta, cos_theta, sin_theta,
                       curvature, curvature_rate, refused):
        chosen = np.flatnonzero(refused)
        frenet, chosen_cos, chosen_sin = _tabulated_frenet(
            path, table, x[chosen], y[chosen], cos_yaw[chosen], sin_yaw[chosen], s[chosen],
            yaw[chosen])
        s[chosen] = frenet.s_m
        lateral[chosen] = frenet.lateral_m
        theta[chosen] = frenet.heading_error_rad
        curvature[chosen] = frenet.curvature_per_m
        curvature_rate[chosen] = frenet.curvature_rate_per_m2
        cos_theta[chosen] = chosen_cos
        sin_theta[chosen] = chosen_sin
    return FrenetState(s_m=s, lateral_m=lateral, heading_error_rad=theta,
                       curvature_per_m=curvature, curvature_rate_per_m2=curvature_rate,
                       tangent_rad=np.full(count, np.nan))


def _curvature_off_table(path, table: PathTable, s: np.ndarray) -> np.ndarray:
    """c(s) from the path where s is outside the table, NaN elsewhere (the compiled stage
    looks those up in the table itself)."""
    _, _, outside = table.cells_of(s.copy())
    given = np.full(len(s), np.nan)
    if outside is not None:
        given[outside] = path.sample(s[outside]).curvature_per_m
    return given


def _simulate_wheelchairs_compiled(
        kernels, path, table: PathTable, state: np.ndarray, *, steps: int, substeps: int,
        step_s: float, speed: SpeedProfile, user_input: InputProfile | None,
        control: WheelchairControlParameters, elastic: ElasticParameters,
        method: NormalInputMethod) -> WheelchairRun:
    """``_simulate_wheelchairs_tabulated`` with each step's arithmetic in compiled loops over
    the vehicles (``kernels``: module ``compiled_batch``): the same projection, law (its float
    path), stages and update, in the same order; v(t, s) and the user input are still called
    once per stage with arrays. A vehicle the compiled projection refuses (off the table, no
    minimum, a Newton step that has not settled) is projected by ``_tabulated_frenet``, and a
    stage off the table takes c from the path, as the numpy loop does."""
    count = len(state)
    h = step_s
    half = 0.5 * h
    x, y, yaw, eta = (np.ascontiguousarray(state[:, index]) for index in range(4))
    cos_yaw = np.cos(yaw)
    sin_yaw = np.sin(yaw)
    s = _tabulated_global_s(path, table, x, y, cos_yaw, sin_yaw, yaw, kernels)
    frenet_arrays = tuple(np.empty((6, count)))
    lateral, theta, cos_theta, sin_theta, curvature, curvature_rate = frenet_arrays
    refused = np.zeros(count, dtype=bool)
    held_turn_rate = np.zeros(count)
    # rates[k]: (s-dot, y-dot, theta-dot) of RK stage k + 1.
    rates = np.empty((4, 3, count))
    s_stage = np.empty(count)
    block = np.empty((len(kernels.SERIES), steps + 1, count))  # one block: see the numpy loop
    times = np.arange(steps + 1) * step_s
    zeros = np.zeros(count)
    by_cell = table.by_cell
    cells = (table.start_m, 1.0 / table.spacing_m, table.cells, table.closed)
    gains = wheelchair_law_gains(control)
    surface = elastic_surface(elastic)
    min_distance_factor = control.min_distance_factor
    no_curvature = np.empty(0)
    stages = ((half, half, half), (half, h, half), (h, 0.0, h))  # fraction, next, time

    def as_column(value) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), (count,)))

    for index in range(steps + 1):
        t = float(times[index])
        _compiled_frenet(kernels, path, table, x, y, cos_yaw, sin_yaw, s, yaw,
                         out=frenet_arrays, refused=refused)
        v = as_column(speed(t, s))
        if user_input is None:
            forward = lateral_input = zeros
        else:
            forward, lateral_input = (as_column(value) for value in user_input(t, s)[:2])
        largest_stage, largest_turn, outside = kernels.law_and_first_stage(
            s, lateral, theta, cos_theta, sin_theta, curvature, curvature_rate, v, forward,
            lateral_input, user_input is not None, int(method), surface, gains,
            index % substeps == 0, held_turn_rate, x, y, yaw, eta, block[:, index, :],
            min_distance_factor, half, rates[0, 0], rates[0, 1], rates[0, 2], s_stage,
            *cells)
        if index == steps:
            break
        speeds = [v]
        for number, (fraction, next_fraction, offset) in enumerate(stages, start=1):
            v_stage = as_column(speed(t + offset, s_stage))
            speeds.append(v_stage)
            given = _curvature_off_table(path, table, s_stage) if outside else no_curvature
            cos_coefficients, sin_coefficients = _coefficient_arrays(
                _polynomial_terms(largest_stage))
            largest_stage, outside = kernels.stage(
                by_cell, *cells, fraction, s, lateral, cos_theta, sin_theta, held_turn_rate,
                s_stage, v_stage, cos_coefficients, sin_coefficients, given,
                min_distance_factor, rates[number - 1, 1], rates[number - 1, 2],
                rates[number, 0], rates[number, 1], rates[number, 2], next_fraction)
        cos_coefficients, sin_coefficients = _coefficient_arrays(_polynomial_terms(largest_turn))
        kernels.update_pose(h, x, y, yaw, eta, s, cos_yaw, sin_yaw, held_turn_rate, *speeds,
                            rates[0, 0], rates[1, 0], rates[2, 0], rates[3, 0],
                            cos_coefficients, sin_coefficients,
                            (index + 1) % _RESYNC_STEPS == 0)

    series = dict(zip(kernels.SERIES, block))
    series["limits"] = series["limits"].astype(np.int64)
    return WheelchairRun(time_s=times, **series)


def _simulate_one_wheelchair(path, pose: tuple[float, float, float], *, steps: int,
                             substeps: int, step_s: float, timing: ControlTiming,
                             speed: SpeedProfile, user_input: InputProfile | None,
                             control: WheelchairControlParameters, elastic: ElasticParameters,
                             method: NormalInputMethod) -> WheelchairRun:
    """``simulate_wheelchair`` for N = 1 in float arithmetic: the same steps in the same
    order (numpy's overhead per call would cost more than one vehicle's arithmetic; the
    tests compare a batch with single runs). In SAMPLED timing the RK stages skip the law,
    whose output is held there anyway."""
    sampled = timing is ControlTiming.SAMPLED
    min_distance_factor = control.min_distance_factor
    s_hint = float(path.project(pose[0], pose[1]).s_m)

    def speed_at(t: float, s: float) -> float:
        v = speed(t, s)
        return v if isinstance(v, float) else float(np.asarray(v, dtype=float))

    def evaluate(t: float, x: float, y: float, yaw: float):
        """The law at one state, and the state's derivative under the command applied."""
        frenet = frenet_state(path, x, y, yaw, s_hint_m=s_hint)
        v = speed_at(t, frenet.s_m)
        f_perp = alpha = 0.0
        if user_input is not None:
            forward, lateral = user_input(t, frenet.s_m)[:2]
            f_perp = float(normal_input(forward, lateral, frenet.heading_error_rad, method))
            alpha = float(elastic_factor(f_perp, abs(frenet.lateral_m), elastic))
        command = wheelchair_law(frenet, v, f_perp, alpha, control)
        turn_rate = held_turn_rate if sampled else float(command.turn_rate_rad_s)
        d = 1.0 - frenet.curvature_per_m * frenet.lateral_m
        d = d if d >= min_distance_factor else min_distance_factor
        s_rate = v * math.cos(frenet.heading_error_rad) / d
        rates = (v * math.cos(yaw), v * math.sin(yaw), turn_rate, abs(s_rate))
        return frenet, v, f_perp, alpha, command, rates

    def stage_rates(t: float, x: float, y: float, yaw: float) -> tuple:
        """The derivative at an RK stage; in SAMPLED timing without the (held) law."""
        if not sampled:
            return evaluate(t, x, y, yaw)[5]
        s, lateral, tangent, curvature = path.frenet_point(x, y, s_hint)
        v = speed_at(t, s)
        d = 1.0 - curvature * lateral
        d = d if d >= min_distance_factor else min_distance_factor
        s_rate = v * math.cos(wrap_angle(yaw - tangent)) / d
        return (v * math.cos(yaw), v * math.sin(yaw), held_turn_rate, abs(s_rate))

    names = ("x_m", "y_m", "yaw_rad", "s_m", "lateral_m", "heading_error_rad",
             "curvature_per_m", "eta_m", "speed_mps", "turn_rate_rad_s", "alpha",
             "normal_input", "u", "limits")
    rows: list[tuple] = []
    times = np.arange(steps + 1) * step_s
    state = (pose[0], pose[1], pose[2], 0.0)
    held_turn_rate = 0.0
    h = step_s
    for index in range(steps + 1):
        t = float(times[index])
        frenet, v, f_perp, alpha, command, rates = evaluate(t, *state[:3])
        if sampled and index % substeps == 0:
            held_turn_rate = float(command.turn_rate_rad_s)
            rates = (rates[0], rates[1], held_turn_rate, rates[3])
        rows.append((state[0], state[1], state[2], frenet.s_m, frenet.lateral_m,
                     frenet.heading_error_rad, frenet.curvature_per_m, state[3], v, rates[2],
                     alpha, f_perp, command.u, command.limits))
        if index == steps:
            break
        s_hint = frenet.s_m
        x, y, yaw, eta = state
        k1 = rates
        middle = t + 0.5 * h
        half = 0.5 * h
        k2 = stage_rates(middle, x + half * k1[0], y + half * k1[1], yaw + half * k1[2])
        k3 = stage_rates(middle, x + half * k2[0], y + half * k2[1], yaw + half * k2[2])
        k4 = stage_rates(t + h, x + h * k3[0], y + h * k3[1], yaw + h * k3[2])
        sixth = h / 6.0
        state = tuple(a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                      for a, b1, b2, b3, b4 in zip(state, k1, k2, k3, k4))
    columns = np.array(rows, dtype=float).T
    series = {name: columns[i][:, None].copy() for i, name in enumerate(names)}
    series["limits"] = series["limits"].astype(np.int64)
    return WheelchairRun(time_s=times, **series)


@dataclasses.dataclass(frozen=True, slots=True)
class ScooterRun:
    """Time series of a Scooter run; arrays of shape (steps + 1, N).

    x_m, y_m: front wheel M (path frame); yaw_rad: body heading; front_wheel_angle_rad,
    curvature_per_m: phi and sigma; s_m, lateral_m, heading_error_rad (body), direction_rad
    (psi = theta + phi), orientation_error_rad (theta~), eta_m, speed_mps, the rates
    applied, alpha_translation, alpha_rotation, u_y, u_theta, limits.
    """

    time_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray
    front_wheel_angle_rad: np.ndarray
    curvature_per_m: np.ndarray
    s_m: np.ndarray
    lateral_m: np.ndarray
    heading_error_rad: np.ndarray
    orientation_error_rad: np.ndarray
    eta_m: np.ndarray
    speed_mps: np.ndarray
    front_wheel_rate_rad_s: np.ndarray
    curvature_rate_per_m_s: np.ndarray
    alpha_translation: np.ndarray
    alpha_rotation: np.ndarray
    normal_input: np.ndarray
    u_y: np.ndarray
    u_theta: np.ndarray
    limits: np.ndarray


def _frenet_states(path, state: npt.NDArray[np.float64],
                   s_hint: npt.NDArray[np.float64]) -> FrenetState:
    """The Frenet states of N poses (columns x, y, yaw of ``state``), as arrays of N.

    One vehicle is projected through the path's float fast path (the same projection to
    1e-9, test/core/test_fast_paths.py), which numpy's per-call cost on arrays of one would
    otherwise make 3-4x slower; the law then runs on the same arrays either way.
    """
    if len(state) != 1:
        return frenet_state(path, state[:, 0], state[:, 1], state[:, 2], s_hint_m=s_hint)
    one = frenet_state(path, float(state[0, 0]), float(state[0, 1]), float(state[0, 2]),
                       s_hint_m=float(s_hint[0]))
    return FrenetState(**{field.name: np.array([float(getattr(one, field.name))])
                          for field in dataclasses.fields(FrenetState)})


def simulate_scooter(
    path,
    *,
    initial_pose: tuple,
    initial_front_wheel_angle_rad=0.0,
    initial_curvature_per_m=0.0,
    duration_s: float,
    speed: SpeedProfile,
    user_input: InputProfile | None = None,
    orientation: OrientationReference | None = None,
    control: ScooterControlParameters | None = None,
    elastic_translation: ElasticParameters | None = None,
    elastic_rotation: ElasticParameters | None = None,
    method: NormalInputMethod = NormalInputMethod.PROJECTED,
    step_s: float = 0.001,
    control_period_s: float = 0.01,
    timing: ControlTiming = ControlTiming.CONTINUOUS,
) -> ScooterRun:
    """Simulate N kinematic Scooters (front wheel tracked) on one guiding path.

    Args:
        initial_pose: (x_m, y_m, yaw_rad) of the front wheel M and the body.
        initial_front_wheel_angle_rad, initial_curvature_per_m: phi_0 and sigma_0.
        speed: v(t, s) of M along the front wheel's direction (m/s).
        user_input: (t, s) -> (forward, lateral, torque) handle input in the base frame
            (N, N, N*m); None = guided.
        orientation: theta_d(s) (a profile, or the path's headings through
            ``orientation_reference``); default: body aligned with the path.
        Others as for :func:`simulate_wheelchair`.
    """
    control = control or ScooterControlParameters()
    elastic_translation = elastic_translation or ElasticParameters()
    elastic_rotation = elastic_rotation or ElasticParameters(threshold=5.0, max_input=20.0)
    orientation = orientation or OrientationProfile()
    steps, substeps = _steps(duration_s, step_s, control_period_s, timing)
    count = max(np.size(value) for value in (*initial_pose, initial_front_wheel_angle_rad,
                                             initial_curvature_per_m))
    columns = [_as_column(value, count) for value in initial_pose]
    columns += [_as_column(initial_front_wheel_angle_rad, count),
                _as_column(initial_curvature_per_m, count), np.zeros(count)]
    state = np.stack(columns, axis=1)
    s_hint = np.asarray(path.project(state[:, 0], state[:, 1]).s_m, dtype=float)

    def evaluate(t, full):
        """The law at one state; its state derivative under the rates then applied."""
        frenet = _frenet_states(path, full, s_hint)
        v = np.broadcast_to(np.asarray(speed(t, frenet.s_m), dtype=float), (count,))
        zeros = np.zeros(count)
        if user_input is None:
            f_perp, torque, alpha_1, alpha_2 = zeros, zeros, zeros, zeros
        else:
            forward, lateral, torque = user_input(t, frenet.s_m)
            f_perp = np.broadcast_to(
                normal_input(forward, lateral, frenet.heading_error_rad, method), (count,))
            torque = np.broadcast_to(np.asarray(torque, dtype=float), (count,))
            distance = np.abs(frenet.lateral_m)
            alpha_1 = np.broadcast_to(elastic_factor(f_perp, distance, elastic_translation),
                                      (count,))
            alpha_2 = np.broadcast_to(elastic_factor(torque, distance, elastic_rotation),
                                      (count,))
        command = scooter_law(
            frenet, front_wheel_angle_rad=full[:, 3], curvature_per_m=full[:, 4],
            speed_mps=v, normal_input=f_perp, torque_input=torque,
            alpha_translation=alpha_1, alpha_rotation=alpha_2,
            orientation=orientation, params=control)
        if timing is ControlTiming.SAMPLED:
            steering_rates = held_rates
        else:
            steering_rates = np.stack(
                [np.broadcast_to(command.front_wheel_rate_rad_s, (count,)),
                 np.broadcast_to(command.curvature_rate_per_m_s, (count,))], axis=1)
        direction = full[:, 2] + full[:, 3]
        d, _ = safe_distance_factor(frenet.curvature_per_m, frenet.lateral_m,
                                    control.min_distance_factor)
        s_rate = v * np.cos(direction - frenet.tangent_rad) / d
        rates = np.stack([v * np.cos(direction), v * np.sin(direction), v * full[:, 4],
                          steering_rates[:, 0], steering_rates[:, 1], np.abs(s_rate)], axis=1)
        return frenet, v, f_perp, alpha_1, alpha_2, command, rates

    held_rates = np.zeros((count, 2))
    names = ("x_m", "y_m", "yaw_rad", "front_wheel_angle_rad", "curvature_per_m", "s_m",
             "lateral_m", "heading_error_rad", "orientation_error_rad", "eta_m", "speed_mps",
             "front_wheel_rate_rad_s", "curvature_rate_per_m_s", "alpha_translation",
             "alpha_rotation", "normal_input", "u_y", "u_theta", "limits")
    series = {name: np.empty((steps + 1, count)) for name in names}
    times = np.arange(steps + 1) * step_s

    for index in range(steps + 1):
        t = times[index]
        if timing is ControlTiming.SAMPLED and index % substeps == 0:
            command = evaluate(t, state)[5]
            held_rates = np.stack(
                [np.broadcast_to(command.front_wheel_rate_rad_s, (count,)),
                 np.broadcast_to(command.curvature_rate_per_m_s, (count,))], axis=1).copy()
        frenet, v, f_perp, alpha_1, alpha_2, command, rates = evaluate(t, state)
        row = {
            "x_m": state[:, 0], "y_m": state[:, 1], "yaw_rad": state[:, 2],
            "front_wheel_angle_rad": state[:, 3], "curvature_per_m": state[:, 4],
            "s_m": frenet.s_m, "lateral_m": frenet.lateral_m,
            "heading_error_rad": frenet.heading_error_rad,
            "orientation_error_rad": command.orientation_error_rad, "eta_m": state[:, 5],
            "speed_mps": v, "front_wheel_rate_rad_s": rates[:, 3],
            "curvature_rate_per_m_s": rates[:, 4], "alpha_translation": alpha_1,
            "alpha_rotation": alpha_2, "normal_input": f_perp, "u_y": command.u_y,
            "u_theta": command.u_theta, "limits": command.limits,
        }
        for name, value in row.items():
            series[name][index] = value
        if index == steps:
            break
        s_hint = np.asarray(frenet.s_m, dtype=float)
        state = _rk4_step(lambda t_, x_: evaluate(t_, x_)[6], t, state, step_s, first=rates)

    series["limits"] = series["limits"].astype(np.int64)
    return ScooterRun(time_s=times, **series)


def constant_speed(speed_mps: float) -> SpeedProfile:
    """v(t, s) = speed_mps for every vehicle (a float for one vehicle's float s)."""
    value = float(speed_mps)
    return lambda t, s: value if isinstance(s, float) else np.full(np.shape(s), value)
