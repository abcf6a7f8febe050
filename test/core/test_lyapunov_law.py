"""The Lyapunov path law (lyapunov_control): the claims of its module docstring, by simulation.

The closed loop is integrated in the Frenet frame (s-dot = v cos(theta)/d, y-dot = v sin(theta),
theta-dot = w - c s-dot, c = c(s) from the path), by RK4 with the law evaluated at every stage:
the continuous-time system the proof is about, not the sampled controller. The turn-rate and
lateral-acceleration limits are set out of reach (a limit breaks V-dot <= 0, the docstring
says so); d's clamp never acts (asserted).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from epc_ros.core.control.controller import (
    ControllerParameters,
    ElasticPathController,
    IntentSample,
    Mode,
    PoseSample,
    ReasonCode,
)
from epc_ros.core.control.elastic import ElasticParameters, elastic_factor, steady_deviation
from epc_ros.core.control.lyapunov_control import (
    lyapunov_function,
    lyapunov_law,
    lyapunov_turn_acceleration,
)
from epc_ros.core.control.path_following import FrenetState, LimitFlag, PathLaw
from epc_ros.core.control.wheelchair_control import WheelchairControlParameters, wheelchair_law
from epc_ros.core.geometry.path_geometry import Circle, SineWave, StraightLine

# config/wheelchair.yaml's gains; limits out of reach (see the module docstring).
PARAMS = WheelchairControlParameters(k_p=4.0, k_v=4.0, k_f=8.0, max_restoring_deviation_m=2.5,
                                     max_turn_rate_rad_s=1e3,
                                     max_lateral_acceleration_mps2=1e6)
SURFACE = ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0, max_distance_m=1.6)

# c_max: the circle's 1/R; the sine's A (2 pi/lambda)^2 = 0.274 /m.
PATHS = {
    "line": (StraightLine(length_m=400.0), 1.0 / 3.0),
    "circle_r5": (Circle(center_xy=(0.0, 5.0), radius_m=5.0, start_angle_rad=-math.pi / 2),
                  0.2),
    "sine": (SineWave(amplitude_m=1.0, wavelength_m=12.0, length_x_m=400.0),
             1.0 * (2.0 * math.pi / 12.0) ** 2),
}


class CurvatureTable:
    """c(s) and g(s) of a path, sampled every millimetre once and interpolated: the Frenet
    equations hold for any c(s), and sampling the path at every RK stage would cost most of
    the run."""

    def __init__(self, path, length_m=60.0):
        self.nodes = np.linspace(0.0, length_m, int(length_m * 1000) + 1)
        sample = path.sample(self.nodes)
        self.curvature = np.broadcast_to(np.asarray(sample.curvature_per_m, dtype=float),
                                         self.nodes.shape)
        self.rate = np.broadcast_to(np.asarray(sample.curvature_rate_per_m2, dtype=float),
                                    self.nodes.shape)

    def state(self, s, y, theta):
        return FrenetState(s_m=s, lateral_m=y, heading_error_rad=theta,
                           curvature_per_m=np.interp(s, self.nodes, self.curvature),
                           curvature_rate_per_m2=np.interp(s, self.nodes, self.rate),
                           tangent_rad=np.zeros_like(s))


def rates(table, law_function, s, y, theta, *, speed_mps, force, surface, params):
    """(s-dot, y-dot, theta-dot, eta-dot, V-dot, limits) under the law."""
    state = table.state(s, y, theta)
    alpha = (np.zeros_like(y) if surface is None
             else np.asarray(elastic_factor(force, np.abs(y), surface)))
    command = law_function(state, np.full_like(y, speed_mps), force, alpha, params)
    c = state.curvature_per_m
    s_rate = speed_mps * np.cos(theta) / (1.0 - c * y)
    y_rate = speed_mps * np.sin(theta)
    theta_rate = np.asarray(command.turn_rate_rad_s) - c * s_rate
    limit = params.max_restoring_deviation_m
    v_rate = params.k_p * np.clip(y, -limit, limit) * y_rate + theta * theta_rate
    return s_rate, y_rate, theta_rate, np.abs(s_rate), v_rate, np.asarray(command.limits)


def simulate(path, y0, theta0, *, law, speed_mps=1.0, force=0.0, surface=None,
             params=PARAMS, distance_m=15.0, step_s=0.01):
    """RK4 in the Frenet frame, arrays over cases (``force`` too). Returns per step
    (eta, y, theta, V-dot at the step's state, limits)."""
    table = _TABLES.setdefault(id(path), CurvatureTable(path))
    y = np.array(y0, dtype=float)
    theta = np.array(theta0, dtype=float)
    force = np.broadcast_to(np.asarray(force, dtype=float), y.shape).copy()
    s = np.zeros_like(y)
    eta = np.zeros_like(y)
    law_function = lyapunov_law if law is PathLaw.LYAPUNOV else wheelchair_law
    options = {"speed_mps": speed_mps, "force": force, "surface": surface, "params": params}
    history = []
    while True:
        k1 = rates(table, law_function, s, y, theta, **options)
        history.append((eta.copy(), y.copy(), theta.copy(), k1[4], k1[5]))
        if np.min(eta) >= distance_m:
            break
        k2 = rates(table, law_function, s + 0.5 * step_s * k1[0], y + 0.5 * step_s * k1[1],
                   theta + 0.5 * step_s * k1[2], **options)
        k3 = rates(table, law_function, s + 0.5 * step_s * k2[0], y + 0.5 * step_s * k2[1],
                   theta + 0.5 * step_s * k2[2], **options)
        k4 = rates(table, law_function, s + step_s * k3[0], y + step_s * k3[1],
                   theta + step_s * k3[2], **options)
        s, y, theta, eta = (value + step_s / 6.0 * (a + 2.0 * b + 2.0 * c + e)
                            for value, a, b, c, e in zip((s, y, theta, eta), k1[:4], k2[:4],
                                                         k3[:4], k4[:4]))
        theta = (theta + math.pi) % (2.0 * math.pi) - math.pi
    return tuple(np.array(column) for column in zip(*history))


_TABLES: dict[int, CurvatureTable] = {}


ANGLES = np.radians([45.0, -45.0, 120.0, -120.0])


@pytest.mark.parametrize("name", sorted(PATHS))
def test_v_never_increases_from_far_and_crossed_starts(name):
    path, c_max = PATHS[name]
    # Both sides of the path, 0.8 / c_max away (the line: 2.4 m, past the 2.5 m saturation
    # for the circle's 4 m), at +-45 and +-120 deg.
    y0 = np.repeat([0.8 / c_max, -0.8 / c_max], len(ANGLES))
    theta0 = np.tile(ANGLES, 2)
    eta, y, theta, v_rate, limits = simulate(path, y0, theta0, law=PathLaw.LYAPUNOV)
    assert not np.any(limits & int(LimitFlag.CURVATURE_SINGULARITY))
    # At every step's state: V-dot = -k_v |v| theta^2 <= 0, to rounding.
    np.testing.assert_allclose(v_rate, -PARAMS.k_v * 1.0 * theta**2, rtol=0.0, atol=1e-9)
    value = np.asarray(lyapunov_function(y, theta, stiffness=PARAMS.k_p,
                                         saturation_m=PARAMS.max_restoring_deviation_m))
    # and from step to step (RK4's own error included).
    assert np.max(np.diff(value, axis=0)) <= 1e-9
    # It converges: V at 15 m is a thousandth of where it started.
    assert np.all(value[-1] < 1e-3 * value[0])


def test_v_never_increases_reversing():
    path, _ = PATHS["line"]
    eta, y, theta, v_rate, _ = simulate(path, [1.0, -1.0],
                                        [math.radians(150.0), math.radians(-170.0)],
                                        law=PathLaw.LYAPUNOV, speed_mps=-0.5, distance_m=10.0)
    np.testing.assert_allclose(v_rate, -PARAMS.k_v * 0.5 * theta**2, rtol=0.0, atol=1e-9)
    value = np.asarray(lyapunov_function(y, theta, stiffness=PARAMS.k_p,
                                         saturation_m=PARAMS.max_restoring_deviation_m))
    assert np.max(np.diff(value, axis=0)) <= 1e-9
    assert np.all(value[-1] < 1e-3 * value[0])


@pytest.mark.parametrize("name", sorted(PATHS))
def test_small_transients_follow_the_linear_loop(name):
    # y(0) = +-1 cm, theta = 0 (y' = 0): y'' + k_v y' + k_p y = 0 with k_p = k_v = 4 (a
    # double root at -2): y = y0 (1 + 2 eta) exp(-2 eta).
    path, _ = PATHS[name]
    y0 = np.array([0.01, -0.01])
    eta, y, _, _, _ = simulate(path, y0, [0.0, 0.0], law=PathLaw.LYAPUNOV, distance_m=6.0)
    linear = y0 * (1.0 + 2.0 * eta) * np.exp(-2.0 * eta)
    assert np.max(np.abs(y - linear)) <= 0.02 * 0.01


@pytest.mark.parametrize("name", ["line", "circle_r5"])
def test_steady_deviation_is_the_linearizing_laws(name):
    path, _ = PATHS[name]
    forces = np.array([0.3, -0.6, 1.0])
    results = {}
    for law in PathLaw:
        _, y, _, _, limits = simulate(path, np.zeros(3), np.zeros(3), law=law, force=forces,
                                      surface=SURFACE, distance_m=20.0, step_s=0.02)
        assert not np.any(limits & int(LimitFlag.NO_AUTHORITY | LimitFlag.DEVIATION))
        results[law] = y[-1]
        # settled: the last metre moves y by under 0.1 %
        assert np.all(np.abs(y[-1] - y[-100]) < 1e-3 * np.abs(y[-1]))
    np.testing.assert_allclose(results[PathLaw.LYAPUNOV], results[PathLaw.LINEARIZING],
                               rtol=0.01)
    if name == "line":
        expected = [steady_deviation(force, SURFACE, k_p=PARAMS.k_p, k_f=PARAMS.k_f,
                                     saturation_m=PARAMS.max_restoring_deviation_m)
                    for force in forces]
        np.testing.assert_allclose(results[PathLaw.LYAPUNOV], expected, rtol=0.01)


def test_it_needs_no_reaching_law():
    # Perpendicular to the path, where the linearizing law hands over to its reaching law,
    # this law still commands a turn toward the path and flags nothing.
    state = FrenetState(s_m=0.0, lateral_m=0.5, heading_error_rad=math.pi / 2,
                        curvature_per_m=0.0, curvature_rate_per_m2=0.0, tangent_rad=0.0)
    command = lyapunov_law(state, 1.0, 0.0, 0.0, PARAMS)
    assert command.limits == 0
    assert command.turn_rate_rad_s < 0.0
    linearizing = wheelchair_law(state, 1.0, 0.0, 0.0, WheelchairControlParameters())
    assert linearizing.limits & int(LimitFlag.NO_AUTHORITY)


@pytest.mark.parametrize("y, theta, c, g, v, a, force, alpha", [
    (0.3, 0.4, 0.2, 0.05, 0.8, 0.3, 0.0, 0.0),
    (-0.2, -0.9, -0.3, 0.1, 0.5, -0.4, 0.6, 0.4),
    (0.1, 2.5, 0.1, -0.02, -0.4, 0.2, -0.5, 0.3),
    (0.05, 1e-6, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
])
def test_turn_acceleration_is_the_rate_of_the_law_along_the_motion(y, theta, c, g, v, a, force,
                                                                   alpha):
    # A path of constant curvature rate g (c(s) = c + g s) and v(t) = v + a t: the law's w
    # along the motion it designs, differenced centrally, is the chain rule's w-dot (the
    # turn-rate limits out of reach: where one acts the lead is left out).
    params = PARAMS

    def state_at(s, y_, theta_):
        return FrenetState(s_m=s, lateral_m=y_, heading_error_rad=theta_,
                           curvature_per_m=c + g * s, curvature_rate_per_m2=g, tangent_rad=0.0)

    def turn(t, pose):
        return float(lyapunov_law(state_at(*pose), v + a * t, force, alpha,
                                  params).turn_rate_rad_s)

    def advance(t, pose, h):
        def rates(tt, p):
            s, y_, theta_ = p
            speed = v + a * tt
            d = 1.0 - (c + g * s) * y_
            s_rate = speed * math.cos(theta_) / d
            return np.array([s_rate, speed * math.sin(theta_),
                             turn(tt, p) - (c + g * s) * s_rate])
        k1 = rates(t, pose)
        k2 = rates(t + h / 2, pose + h / 2 * k1)
        k3 = rates(t + h / 2, pose + h / 2 * k2)
        k4 = rates(t + h, pose + h * k3)
        return pose + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    pose = np.array([0.0, y, theta])
    h = 1e-4
    numeric = (turn(h, advance(0.0, pose, h)) - turn(-h, advance(0.0, pose, -h))) / (2 * h)
    analytic = lyapunov_turn_acceleration(
        state_at(*pose), speed_mps=v, acceleration_mps2=a, turn_rate_rad_s=turn(0.0, pose),
        normal_input=force, alpha=alpha, params=params)
    assert analytic == pytest.approx(numeric, rel=1e-5, abs=1e-7)


def test_the_scooter_refuses_the_lyapunov_law_and_unknown_names_are_refused():
    with pytest.raises(ValueError, match="Scooter.*linearizing"):
        ControllerParameters(vehicle="scooter", law="lyapunov")
    with pytest.raises(ValueError, match="linearizing.*lyapunov"):
        ControllerParameters(law="pure_pursuit")
    assert ControllerParameters(law="lyapunov").law is PathLaw.LYAPUNOV
    assert ControllerParameters().law is PathLaw.LINEARIZING


def test_switching_the_law_while_moving_waits_for_a_neutral_input():
    path = StraightLine(length_m=50.0)
    controller = ElasticPathController(ControllerParameters(), path=path)
    pushing = IntentSample(0, 1.0, 1.0, 0.0, 0.0, True)
    neutral = IntentSample(0, 0.0, 0.0, 0.0, 0.0, True)

    def tick(k, intent):
        return controller.step(k * 10_000_000, PoseSample(k * 10_000_000, 0.01 * k, 0.1, 0.0,
                                                          0.5),
                               dataclasses.replace(intent, stamp_ns=k * 10_000_000))

    tick(0, neutral)
    assert tick(1, pushing).mode is Mode.GUIDED
    controller.update_parameters(params=ControllerParameters(law="lyapunov"))
    stopped = tick(2, pushing)
    assert stopped.mode is Mode.STOPPED
    assert stopped.reason_code is ReasonCode.WAITING_FOR_NEUTRAL
    tick(3, neutral)
    moving = tick(4, pushing)
    assert moving.mode is Mode.GUIDED and moving.speed_mps > 0.0
    # The same parameters again are no switch: motion goes on.
    controller.update_parameters(params=ControllerParameters(law="lyapunov"))
    assert tick(5, pushing).mode is Mode.GUIDED
