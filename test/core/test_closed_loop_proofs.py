"""Proof by simulation: each law produces the linear dynamics it was designed for.

Conditions for every case here: no limiter or guard engages (asserted), v(t) > 0, the
tracked point starts 0.5 m from the path at +-45 deg, the path is a line, a circle of
radius >= 2 m or a sine with amplitude * wavenumber^2 <= 0.5 /m. Under them, with
alpha = 0, the output obeys y'' + k_v y' + k_p y = 0 in path length eta exactly; the
continuous-time simulation (law evaluated at every RK4 stage) must match the analytic
solution to 1e-3 m (it does to ~1e-9), whatever the speed profile.

Sampled at 100 Hz (zero-order hold), the held command differs from the continuous one by
at most T * |d(command)/dt| within a tick; through dy''/dw = d^2/(v cos^3 theta) this is
a forcing term on the linear loop, whose impulse response h has integral 1/k_p (critically
damped, h >= 0). So, to first order in T,
    |y_sampled(eta) - y_linear(eta)| <= (T / k_p) * sup_t(|w-dot| d^2 / (|v| |cos theta|^3)),
evaluated along the continuous trajectory, and likewise for the Scooter's two channels.
"""

import math

import numpy as np
import pytest

from epc_ros.core.control.scooter_control import OrientationProfile
from epc_ros.core.geometry.path_geometry import Circle, SineWave, StraightLine
from epc_ros.core.sim.simulation import (
    ControlTiming,
    constant_speed,
    second_order_response,
    simulate_scooter,
    simulate_wheelchair,
)

K_P, K_V = 1.0, 2.0
PERIOD_S = 0.01

PATHS = {
    "line": StraightLine(length_m=40.0),
    "circle_r2": Circle(center_xy=(0.0, 2.0), radius_m=2.0, start_angle_rad=-math.pi / 2),
    "circle_r3_clockwise": Circle(center_xy=(0.0, -3.0), radius_m=3.0,
                                  start_angle_rad=math.pi / 2, clockwise=True),
    "sine": SineWave(amplitude_m=0.5, wavelength_m=2 * math.pi, length_x_m=40.0),
}


def start_pose(path, lateral_m, heading_error_rad, s_m=0.0):
    sample = path.sample(s_m)
    normal = (-math.sin(sample.tangent_rad), math.cos(sample.tangent_rad))
    return (sample.x_m + lateral_m * normal[0], sample.y_m + lateral_m * normal[1],
            sample.tangent_rad + heading_error_rad)


def initial_slope(path, lateral_m, direction_rad, s_m=0.0):
    return math.tan(direction_rad) * (1.0 - path.sample(s_m).curvature_per_m * lateral_m)


HEADINGS = (math.pi / 4, -math.pi / 4)


@pytest.fixture(scope="module")
def wheelchair_runs():
    """Per path and starting heading (HEADINGS' order): (continuous, sampled) runs of one
    vehicle each. One vehicle takes the simulator's float path, 13x faster than a batch of
    two (numpy's per-call cost); test_wheelchair_batch_equals_one_by_one ties the batch to it."""
    runs = {}
    for name, path in PATHS.items():
        runs[name] = []
        for theta0 in HEADINGS:
            common = dict(initial_pose=start_pose(path, 0.5, theta0, s_m=1.0), duration_s=8.0,
                          speed=constant_speed(1.0), step_s=0.01)
            runs[name].append((
                simulate_wheelchair(path, **common),
                simulate_wheelchair(path, **common, timing=ControlTiming.SAMPLED,
                                    control_period_s=PERIOD_S),
            ))
    return runs


@pytest.mark.parametrize("name", PATHS)
@pytest.mark.parametrize("theta0", [math.pi / 4, -math.pi / 4], ids=["+45deg", "-45deg"])
def test_wheelchair_guided_is_the_designed_linear_system(wheelchair_runs, name, theta0):
    continuous, _ = wheelchair_runs[name][HEADINGS.index(theta0)]
    assert np.all(continuous.limits[:, 0] == 0), "a limiter engaged: the proof's condition fails"
    reference = second_order_response(
        continuous.eta_m[:, 0], 0.5, initial_slope(PATHS[name], 0.5, theta0, 1.0), K_P, K_V)
    error = np.abs(continuous.lateral_m[:, 0] - reference)
    assert error.max() < 1e-3
    assert error.max() < 1e-6          # in fact it is exact up to the integrator
    assert continuous.eta_m[-1, 0] > 6.5


@pytest.mark.parametrize("name", PATHS)
@pytest.mark.parametrize("theta0", [math.pi / 4, -math.pi / 4], ids=["+45deg", "-45deg"])
def test_wheelchair_sampled_at_100hz_stays_within_the_derived_bound(wheelchair_runs, name,
                                                                      theta0):
    continuous, sampled = wheelchair_runs[name][HEADINGS.index(theta0)]
    assert np.all(sampled.limits[:, 0] == 0)
    theta = continuous.heading_error_rad[:, 0]
    d = 1.0 - continuous.curvature_per_m[:, 0] * continuous.lateral_m[:, 0]
    turn_acceleration = np.gradient(continuous.turn_rate_rad_s[:, 0], continuous.time_s)
    sensitivity = d**2 / (np.abs(continuous.speed_mps[:, 0]) * np.abs(np.cos(theta)) ** 3)
    bound = PERIOD_S / K_P * np.max(np.abs(turn_acceleration) * sensitivity)
    reference = second_order_response(
        sampled.eta_m[:, 0], 0.5, initial_slope(PATHS[name], 0.5, theta0, 1.0), K_P, K_V)
    error = np.abs(sampled.lateral_m[:, 0] - reference).max()
    assert error <= bound
    assert error < 5e-3                 # what the bound means here: a few millimetres


def test_wheelchair_dynamics_hold_in_path_length_under_varying_and_reversed_speed():
    path = PATHS["sine"]
    for speed, theta0, direction_sign in (
            (lambda t, s: 0.4 + 0.3 * np.sin(2.0 * t) ** 2, 0.6, 1.0),
            (constant_speed(-0.8), 0.5, -1.0)):
        # Reversing: the heading points along +s, the motion along -s (s' = -1).
        pose = start_pose(path, 0.5, theta0, s_m=20.0)
        run = simulate_wheelchair(path, initial_pose=pose, duration_s=8.0, speed=speed,
                                  step_s=0.01)
        assert np.all(run.limits == 0)
        slope0 = initial_slope(path, 0.5, theta0, 20.0) * direction_sign
        reference = second_order_response(run.eta_m[:, 0], 0.5, slope0, K_P, K_V)
        assert np.abs(run.lateral_m[:, 0] - reference).max() < 1e-3


def test_wheelchair_batch_equals_one_by_one():
    path = PATHS["sine"]
    lateral = np.array([0.5, -0.3, 0.1])
    heading = np.array([0.6, -0.4, 0.0])
    poses = [start_pose(path, y, th, 2.0) for y, th in zip(lateral, heading)]
    batch = simulate_wheelchair(path, initial_pose=tuple(np.array(poses).T), duration_s=3.0,
                                speed=constant_speed(1.0), step_s=0.005)
    for index, pose in enumerate(poses):
        single = simulate_wheelchair(path, initial_pose=pose, duration_s=3.0,
                                     speed=constant_speed(1.0), step_s=0.005)
        np.testing.assert_allclose(batch.lateral_m[:, index], single.lateral_m[:, 0],
                                   atol=1e-12)


ORIENTATION = OrientationProfile(offset_rad=0.1, amplitude_rad=0.1, wavelength_m=6.0)


def scooter_speed(t, s):
    return 0.6 + 0.3 * np.sin(1.3 * t)


@pytest.mark.long_closed_loop
@pytest.mark.parametrize("name", PATHS)
@pytest.mark.parametrize("theta0", [math.pi / 4, -math.pi / 4], ids=["+45deg", "-45deg"])
def test_scooter_guided_is_two_designed_linear_systems(name, theta0):
    """y and theta~ each obey e'' + 2 e' + e = 0 in eta, under v(t) = 0.6 + 0.3 sin(1.3 t)."""
    path = PATHS[name]
    phi0, sigma0, y0, s0 = 0.1, 0.05, 0.5, 1.0
    pose = start_pose(path, y0, theta0, s_m=s0)
    common = dict(initial_pose=pose, initial_front_wheel_angle_rad=phi0,
                  initial_curvature_per_m=sigma0, duration_s=10.0, speed=scooter_speed,
                  orientation=ORIENTATION, step_s=0.01)
    continuous = simulate_scooter(path, **common)
    sampled = simulate_scooter(path, **common, timing=ControlTiming.SAMPLED,
                               control_period_s=PERIOD_S)
    assert np.all(continuous.limits == 0) and np.all(sampled.limits == 0)

    c0 = path.sample(continuous.s_m[0, 0]).curvature_per_m
    d0 = 1.0 - c0 * y0
    psi0 = theta0 + phi0
    _, c_d0, _ = ORIENTATION.evaluate(continuous.s_m[0, 0])
    orientation_slope0 = sigma0 * d0 / math.cos(psi0) - (c0 + c_d0)
    results = {}
    for label, run in (("continuous", continuous), ("sampled", sampled)):
        eta = run.eta_m[:, 0]
        y_ref = second_order_response(eta, y0, math.tan(psi0) * d0, K_P, K_V)
        theta_ref = second_order_response(eta, run.orientation_error_rad[0, 0],
                                          orientation_slope0, K_P, K_V)
        results[label] = (np.abs(run.lateral_m[:, 0] - y_ref).max(),
                          np.abs(run.orientation_error_rad[:, 0] - theta_ref).max())
    assert results["continuous"][0] < 1e-3 and results["continuous"][1] < 1e-3
    assert max(results["continuous"]) < 1e-6

    # Zero-order-hold bound, per channel, from the continuous trajectory.
    run = continuous
    path_curvature = path.sample(run.s_m[:, 0]).curvature_per_m
    d = 1.0 - path_curvature * run.lateral_m[:, 0]
    psi = run.heading_error_rad[:, 0] + run.front_wheel_angle_rad[:, 0]
    speed = np.abs(run.speed_mps[:, 0])
    front_acceleration = np.abs(np.gradient(run.front_wheel_rate_rad_s[:, 0], run.time_s))
    curvature_acceleration = np.abs(np.gradient(run.curvature_rate_per_m_s[:, 0],
                                                run.time_s))
    lateral_forcing = front_acceleration * d**2 / (speed * np.abs(np.cos(psi)) ** 3)
    orientation_forcing = (curvature_acceleration * d**2 / (speed * np.cos(psi) ** 2)
                           + np.abs(run.curvature_per_m[:, 0]) * d**2 * np.abs(np.sin(psi))
                           / np.abs(np.cos(psi)) ** 3 * front_acceleration / speed)
    lateral_bound = PERIOD_S / K_P * lateral_forcing.max()
    orientation_bound = PERIOD_S / K_P * orientation_forcing.max()
    assert results["sampled"][0] <= lateral_bound
    assert results["sampled"][1] <= orientation_bound
    assert results["sampled"][0] < 5e-3 and results["sampled"][1] < 5e-3
