"""Thesis section 3.1's requirements and Fig. 5.8's comparison, by closed-loop simulation.

Pinned: the wheelchair on a straight line at 1 m/s, k_p = 1, k_v = 2, k_f = 1, joystick
units (F_m = 1, D_m = 10, threshold 0.15), F_perp by method 3 unless stated.
"""

import math

import numpy as np
import pytest

from epc_ros.core.control.elastic import (
    DampingScaling,
    ElasticParameters,
    NormalInputMethod,
    elastic_factor,
    steady_deviation,
)
from epc_ros.core.control.wheelchair_control import WheelchairControlParameters
from epc_ros.core.geometry.path_geometry import StraightLine
from epc_ros.core.sim.operator_model import LateralPush, OperatorScript, operator_input
from epc_ros.core.sim.simulation import (
    constant_speed,
    second_order_response,
    simulate_wheelchair,
)

LINE = StraightLine(length_m=200.0)
# The spring saturation and the turn limits are set beyond what these runs reach, so the
# law is the plain one (each test that relies on it asserts that no limiter engaged).
# The thesis's law: its damping scaled by 1 - alpha (eq. 3.2.1).
CONTROL = WheelchairControlParameters(k_p=1.0, k_v=2.0, k_f=1.0, max_restoring_deviation_m=20.0,
                                      max_turn_rate_rad_s=3.0,
                                      max_lateral_acceleration_mps2=3.0,
                                      elastic_damping=DampingScaling.ONE_MINUS_ALPHA)
JOYSTICK = ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0, max_distance_m=10.0)


def run_constant_input(lateral, *, method=NormalInputMethod.PROJECTED, duration_s=25.0,
                       start=(0.0, 0.0, 0.0)):
    return simulate_wheelchair(
        LINE, initial_pose=start, duration_s=duration_s, speed=constant_speed(1.0),
        user_input=lambda t, s: (1.0, lateral), control=CONTROL, elastic=JOYSTICK,
        method=method, step_s=0.02)


def test_guided_mode_tracks_the_path():
    run = simulate_wheelchair(LINE, initial_pose=(0.0, 0.8, 0.3), duration_s=15.0,
                              speed=constant_speed(1.0), control=CONTROL, step_s=0.01)
    settled = run.eta_m[:, 0] > 10.0
    assert np.abs(run.lateral_m[settled, 0]).max() < 0.01
    assert np.abs(run.heading_error_rad[settled, 0]).max() < math.radians(1.0)


def test_no_deviation_below_the_threshold():
    run = run_constant_input(0.14)
    assert np.all(run.alpha == 0.0)
    assert np.abs(run.lateral_m).max() < 1e-12


@pytest.mark.parametrize("lateral", [0.25, 0.5, 0.8, 1.2])
def test_the_vehicle_settles_at_the_unique_steady_deviation(lateral):
    expected = steady_deviation(lateral, JOYSTICK, k_p=CONTROL.k_p, k_f=CONTROL.k_f)
    run = run_constant_input(lateral, duration_s=40.0)
    assert run.lateral_m[-1, 0] == pytest.approx(expected, rel=1e-3)
    assert abs(run.heading_error_rad[-1, 0]) < 5e-3


def test_larger_input_gives_larger_deviation():
    finals = [run_constant_input(lateral, duration_s=30.0).lateral_m[-1, 0]
              for lateral in (0.2, 0.4, 0.6, 0.9)]
    assert np.all(np.diff(finals) > 0.0)
    mirrored = run_constant_input(-0.6, duration_s=30.0).lateral_m[-1, 0]
    assert mirrored == pytest.approx(-finals[2], rel=1e-6)


def test_the_input_influence_falls_with_distance_so_a_gradient_is_felt():
    # The same input from farther away bends the path less.
    near = elastic_factor(0.6, np.array([0.0, 0.5, 1.0, 2.0, 4.0]), JOYSTICK)
    assert np.all(np.diff(near) < 0.0)
    # Held off the path, the same input has less authority than it had on the path.
    for force in (0.3, 0.6, 0.9):
        deviation = steady_deviation(force, JOYSTICK, k_p=1.0, k_f=1.0)
        assert elastic_factor(force, deviation, JOYSTICK) < elastic_factor(force, 0.0, JOYSTICK)


def test_return_to_the_path_after_release():
    script = OperatorScript(forward_input=1.0, pushes=(
        LateralPush(start_s_m=3.0, end_s_m=9.0, magnitude=0.7, ramp_m=0.5),))

    def user_input(t, s):
        sample = operator_input(script, t, s)
        return sample.forward, sample.lateral

    run = simulate_wheelchair(LINE, initial_pose=(0.0, 0.0, 0.0), duration_s=20.0,
                              speed=constant_speed(1.0), user_input=user_input,
                              control=CONTROL, elastic=JOYSTICK, step_s=0.01)
    y = run.lateral_m[:, 0]
    assert y.max() > 0.5                                     # the push deformed the path
    # Once alpha is 0 for good, the return is the guided linear system from that state.
    elastic = np.flatnonzero(run.alpha[:, 0] > 0.0)
    release = elastic[-1] + 1
    assert run.s_m[release, 0] < 9.0
    assert np.all(run.limits[release:, 0] == 0)
    eta = run.eta_m[release:, 0] - run.eta_m[release, 0]
    slope0 = math.tan(run.heading_error_rad[release, 0])
    reference = second_order_response(eta, y[release], slope0, CONTROL.k_p, CONTROL.k_v)
    assert np.abs(y[release:] - reference).max() < 1e-3
    assert abs(y[-1]) < 1e-3


def test_fig_5_8_method_1_deviates_far_more_than_method_3():
    """A constant lateral input 0.6 with forward input 1: method 1 feeds the vehicle's own
    turning back into F_perp (the forward input gains a normal component as it turns), so
    it runs away; method 3 settles at its fixed point."""
    method_1 = run_constant_input(0.6, method=NormalInputMethod.PATH_NORMAL)
    method_3 = run_constant_input(0.6, method=NormalInputMethod.PROJECTED)
    max_1 = np.abs(method_1.lateral_m).max()
    max_3 = np.abs(method_3.lateral_m).max()
    assert max_1 >= 2.0 * max_3
    fixed_point = steady_deviation(0.6, JOYSTICK, k_p=1.0, k_f=1.0)
    assert abs(method_3.lateral_m[-1, 0] - fixed_point) <= 0.05 * fixed_point
