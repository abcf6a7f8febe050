"""The Scooter's orientation modes (OrientationProfile.mode), proven in closed loop.

Continuous-time kinematic simulation (law at every RK4 stage, world-frame kinematics, real
projection), as in test_closed_loop_proofs: with alpha = 0 and no guard engaged, theta~ obeys
theta~'' + k_v theta~' + k_p theta~ = 0 in eta (k_p = 1, k_v = 2) in the world-fixed mode, so the
body heading settles on the wanted world heading while M follows a circle; in the free mode
the body stops turning relative to the path without torque and a torque turns it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epc_ros.core.control.controller import (
    Mode,
)
from epc_ros.core.control.path_following import FrenetState, wrap_angle
from epc_ros.core.control.scooter_control import (
    OrientationMode,
    OrientationProfile,
    ScooterControlParameters,
    orientation_reference,
    scooter_law,
)
from epc_ros.core.geometry.path_geometry import Circle, StraightLine, WaypointPath
from epc_ros.core.sim.simulation import constant_speed, second_order_response, simulate_scooter

from helpers.switching import assert_a_switch_while_moving_waits_for_neutral

CIRCLE = Circle(center_xy=(0.0, 3.0), radius_m=3.0, start_angle_rad=-math.pi / 2)


def test_world_fixed_holds_a_heading_while_m_follows_a_circle():
    heading = 0.4
    orientation = OrientationProfile(mode="world_fixed", world_heading_rad=heading)
    run = simulate_scooter(CIRCLE, initial_pose=(0.0, 0.0, 0.0), duration_s=12.0,
                           speed=constant_speed(0.6), orientation=orientation, step_s=0.01)
    assert np.all(run.limits == 0)
    # theta~ = yaw - world heading from the start on (it is the body's world error).
    np.testing.assert_allclose(run.orientation_error_rad[:, 0],
                               wrap_angle(run.yaw_rad[:, 0] - heading), atol=1e-9)
    eta = run.eta_m[:, 0]
    # At the start: phi = sigma = 0, so theta~' = 0 (the body does not turn).
    expected = second_order_response(eta, -heading, 0.0, 1.0, 2.0)
    assert np.max(np.abs(run.orientation_error_rad[:, 0] - expected)) < 1e-3
    assert np.max(np.abs(run.lateral_m[:, 0])) < 1e-6
    # After a quarter turn of the circle the body points at the world heading (the linear
    # loop's remainder, 0.4 (1 + 2 eta) e^(-eta) = 2.4 mrad at eta = 7.2 m).
    assert abs(run.yaw_rad[-1, 0] - heading) < 3e-3
    assert eta[-1] > 0.25 * 2.0 * math.pi * 3.0


def test_free_keeps_the_angle_to_the_path_without_torque_and_a_torque_turns_it():
    params = ScooterControlParameters()
    free = OrientationProfile(mode="free")
    line = StraightLine(length_m=40.0)

    def torque(t, s):
        on = (s > 2.0) & (s < 4.0)
        return 0.0 * s, 0.0 * s, np.where(on, 8.0, 0.0)

    # Starting 0.3 rad off the path tangent, turning at sigma = 0: no spring pulls it back.
    run = simulate_scooter(line, initial_pose=(0.0, 0.0, 0.3),
                           initial_front_wheel_angle_rad=-0.3, duration_s=18.0,
                           speed=constant_speed(0.6), orientation=free, user_input=torque,
                           control=params, step_s=0.01)
    s = run.s_m[:, 0]
    theta = run.orientation_error_rad[:, 0]
    before = s < 2.0
    np.testing.assert_allclose(theta[before], 0.3, atol=1e-6)
    # The torque turned it: theta~'' + k_v theta~' = k_tau tau over 2 m (psi = 0 on a line,
    # so eta = s), then theta~' decays: the linear prediction at s = 6 m.
    k_v, push = params.k_v_orientation, params.k_tau * 8.0
    rate_at_4 = push / k_v * (1.0 - math.exp(-2.0 * k_v))
    at_4 = 0.3 + push / k_v * (2.0 - (1.0 - math.exp(-2.0 * k_v)) / k_v)
    at_6 = at_4 + rate_at_4 / k_v * (1.0 - math.exp(-2.0 * k_v))
    after = s > 6.0
    assert theta[after][0] == pytest.approx(at_6, abs=2e-3)
    assert at_6 > 0.45
    # ...and once released it stops turning relative to the path: theta~' -> 0, no return.
    late = s > 9.0
    assert np.ptp(theta[late]) < 1e-3
    assert np.max(np.abs(run.lateral_m[:, 0])) < 1e-3


def test_the_float_fast_path_agrees_in_every_mode():
    rng = np.random.default_rng(7)
    params = ScooterControlParameters()
    headed = WaypointPath([[0.0, 0.0], [8.0, 1.0], [16.0, 0.0], [24.0, 0.0]],
                          headings_rad=[0.0, 0.5, -0.4, 0.1])
    for mode in OrientationMode:
        orientation = orientation_reference(
            OrientationProfile(mode=mode, world_heading_rad=0.7, offset_rad=0.1), headed)
        for _ in range(50):
            state = FrenetState(s_m=float(rng.uniform(0, 20)), lateral_m=float(rng.normal(0, 1)),
                                heading_error_rad=float(rng.uniform(-3, 3)),
                                curvature_per_m=float(rng.normal(0, 0.3)),
                                curvature_rate_per_m2=float(rng.normal(0, 0.2)),
                                tangent_rad=float(rng.uniform(-3, 3)))
            inputs = dict(front_wheel_angle_rad=float(rng.normal(0, 0.5)),
                          curvature_per_m=float(rng.normal(0, 0.5)),
                          speed_mps=float(rng.normal(0.5, 0.5)),
                          normal_input=float(rng.normal(0, 20)),
                          torque_input=float(rng.normal(0, 8)),
                          alpha_translation=float(rng.uniform(0, 0.9)),
                          alpha_rotation=float(rng.uniform(0, 0.9)))
            scalar = scooter_law(state, **inputs, orientation=orientation, params=params)
            arrays = FrenetState(*(np.array([getattr(state, f)]) for f in (
                "s_m", "lateral_m", "heading_error_rad", "curvature_per_m",
                "curvature_rate_per_m2", "tangent_rad")))
            vector = scooter_law(arrays, **{k: np.array([v]) for k, v in inputs.items()},
                                 orientation=orientation, params=params)
            for field in ("front_wheel_rate_rad_s", "curvature_rate_per_m_s", "u_theta",
                          "orientation_error_rad", "orientation_slope"):
                np.testing.assert_allclose(getattr(scalar, field),
                                           np.asarray(getattr(vector, field))[0],
                                           rtol=1e-12, atol=1e-9, err_msg=f"{mode} {field}")


def test_an_unknown_mode_is_refused_and_a_switch_while_moving_waits_for_neutral():
    with pytest.raises(ValueError, match="path_relative.*world_fixed.*free"):
        OrientationProfile(mode="waypoint")
    assert OrientationProfile().mode is OrientationMode.PATH_RELATIVE
    controller, tick, pushing = assert_a_switch_while_moving_waits_for_neutral(
        lambda controller: controller.update_parameters(
            orientation=OrientationProfile(mode="world_fixed")))
    # The same mode again is no switch.
    controller.update_parameters(orientation=OrientationProfile(mode="world_fixed"))
    assert tick(5, pushing).mode is Mode.GUIDED
