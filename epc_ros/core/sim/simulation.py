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
import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from epc_ros.core.control.elastic import (
    ElasticParameters,
    NormalInputMethod,
    elastic_factor,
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
    ScooterControlParameters,
    scooter_law,
)
from epc_ros.core.control.wheelchair_control import WheelchairControlParameters, wheelchair_law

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
    orientation: OrientationProfile | None = None,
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
        orientation: theta_d(s); default: body aligned with the path.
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
