"""Every singular or degenerate case of both laws, driven there on purpose."""

import math

import numpy as np
import pytest

from epc_ros.core.control.path_following import FrenetState, LimitFlag
from epc_ros.core.control.scooter_control import (
    OrientationProfile,
    ScooterControlParameters,
    integrate_steering,
    scooter_law,
)
from epc_ros.core.control.wheelchair_control import WheelchairControlParameters, wheelchair_law

WHEELCHAIR = WheelchairControlParameters()
SCOOTER = ScooterControlParameters()


def frenet(y=0.0, theta=0.0, c=0.0, g=0.0, s=0.0):
    return FrenetState(s_m=s, lateral_m=y, heading_error_rad=theta, curvature_per_m=c,
                       curvature_rate_per_m2=g, tangent_rad=0.0)


def scooter(state, *, phi=0.0, sigma=0.0, v=1.0, force=0.0, torque=0.0, a1=0.0, a2=0.0,
            params=SCOOTER):
    return scooter_law(state, front_wheel_angle_rad=phi, curvature_per_m=sigma, speed_mps=v,
                       normal_input=force, torque_input=torque, alpha_translation=a1,
                       alpha_rotation=a2, orientation=OrientationProfile(), params=params)


def test_wheelchair_on_the_path_goes_straight():
    command = wheelchair_law(frenet(), 1.0, 0.0, 0.0, WHEELCHAIR)
    assert command.turn_rate_rad_s == 0.0 and command.limits == 0


def test_wheelchair_at_the_centre_of_curvature_stays_finite_and_flags_it():
    for y in (2.0, 1.99, 2.5):          # radius 2 m: d = 1 - 0.5 y <= 0.005
        command = wheelchair_law(frenet(y=y, c=0.5), 1.0, 0.0, 0.0, WHEELCHAIR)
        assert math.isfinite(command.turn_rate_rad_s)
        assert command.limits & LimitFlag.CURVATURE_SINGULARITY
        assert abs(command.turn_rate_rad_s) <= WHEELCHAIR.max_turn_rate_rad_s


@pytest.mark.parametrize("theta", [math.pi / 2, -math.pi / 2, math.pi / 2 - 1e-9, 1.5])
def test_wheelchair_perpendicular_to_the_path_turns_back_toward_it(theta):
    y = 0.5
    command = wheelchair_law(frenet(y=y, theta=theta), 1.0, 0.0, 0.0, WHEELCHAIR)
    assert command.limits & LimitFlag.NO_AUTHORITY
    assert math.isfinite(command.turn_rate_rad_s)
    # Left of the path (y > 0), heading left (theta > 0) must turn right, and vice versa.
    assert command.turn_rate_rad_s * theta < 0 or (theta < 0 and command.turn_rate_rad_s > 0)
    if theta > 0:
        assert command.turn_rate_rad_s < -0.5


def test_wheelchair_without_the_guard_would_have_no_authority():
    """The linearizing law itself gives w -> 0 at theta = 90 deg: that is why the guard exists."""
    from epc_ros.core.control.path_following import linearizing_curvature
    kappa = linearizing_curvature(0.5, math.pi / 2, 0.0, 0.0, 1.0, -0.5)
    assert abs(kappa) < 1e-12


def test_wheelchair_at_standstill_does_not_turn():
    for theta in (0.0, 0.4, math.pi / 2):
        command = wheelchair_law(frenet(y=0.3, theta=theta), 0.0, 0.0, 0.0, WHEELCHAIR)
        assert command.turn_rate_rad_s == 0.0
        assert math.isfinite(command.u) and math.isfinite(command.lateral_slope)


def test_wheelchair_reversing_steers_the_rear_toward_the_path():
    # Backing along the path (v < 0, heading along +s): y' = tan(theta)*d*s' with s' = -1.
    command = wheelchair_law(frenet(y=0.5, theta=0.0), -1.0, 0.0, 0.0, WHEELCHAIR)
    assert command.lateral_slope == 0.0
    # u = -k_p y < 0 so the motion must bend right of its own direction: seen from the
    # heading (which points away from the motion) the yaw rate is positive.
    assert command.u == pytest.approx(-0.5)
    assert command.turn_rate_rad_s > 0.0


def test_wheelchair_far_from_the_path_saturates_the_spring():
    command = wheelchair_law(frenet(y=50.0, theta=-0.7), 1.0, 0.0, 0.0, WHEELCHAIR)
    assert command.limits & LimitFlag.DEVIATION
    assert abs(command.turn_rate_rad_s) <= WHEELCHAIR.max_turn_rate_rad_s
    # The saturated law is in equilibrium along the bounded approach slope -k_p/k_v * 2 m.
    slope = -WHEELCHAIR.k_p / WHEELCHAIR.k_v * WHEELCHAIR.max_restoring_deviation_m
    steady = wheelchair_law(frenet(y=50.0, theta=math.atan(slope)), 1.0, 0.0, 0.0, WHEELCHAIR)
    assert abs(steady.turn_rate_rad_s) < 1e-9


def test_wheelchair_turn_rate_and_lateral_acceleration_limits():
    hard = wheelchair_law(frenet(y=1.5, theta=0.6), 1.0, 0.0, 0.0, WHEELCHAIR)
    assert hard.limits & LimitFlag.TURN_RATE
    assert abs(hard.turn_rate_rad_s) == pytest.approx(WHEELCHAIR.max_turn_rate_rad_s)
    fast = wheelchair_law(frenet(y=0.6, theta=0.3), 2.0, 0.0, 0.0, WHEELCHAIR)
    assert fast.limits & LimitFlag.LATERAL_ACCELERATION
    assert abs(2.0 * fast.turn_rate_rad_s) == pytest.approx(
        WHEELCHAIR.max_lateral_acceleration_mps2)


def test_wheelchair_law_is_vectorized():
    ys = np.array([0.0, 0.5, -0.3, 2.0])
    thetas = np.array([0.0, 0.2, -1.55, 0.1])
    vector = wheelchair_law(frenet(y=ys, theta=thetas, c=0.5), 1.0, 0.0, 0.0, WHEELCHAIR)
    for index in range(4):
        scalar = wheelchair_law(frenet(y=ys[index], theta=thetas[index], c=0.5), 1.0, 0.0,
                                0.0, WHEELCHAIR)
        assert vector.turn_rate_rad_s[index] == pytest.approx(scalar.turn_rate_rad_s)
        assert vector.limits[index] == scalar.limits


def test_pushing_left_bends_the_wheelchair_left():
    command = wheelchair_law(frenet(), 1.0, 0.6, 0.5, WHEELCHAIR)
    assert command.u > 0 and command.turn_rate_rad_s > 0


def test_scooter_aligned_on_the_path_holds_still():
    command = scooter(frenet())
    assert command.front_wheel_rate_rad_s == 0.0 and command.curvature_rate_per_m_s == 0.0


def test_scooter_without_authority_steers_the_front_wheel_and_holds_sigma():
    command = scooter(frenet(y=0.4, theta=1.0), phi=0.5, sigma=0.1)   # psi = 1.5 rad
    assert command.limits & LimitFlag.NO_AUTHORITY
    assert command.curvature_rate_per_m_s == 0.0
    assert command.front_wheel_rate_rad_s < 0.0          # turns psi back toward the path
    # Already moving back along the path (psi = 1.65 rad): it keeps that direction of
    # travel and turns toward -s and -y, not through 90 deg again.
    backing = scooter(frenet(y=0.4, theta=1.0), phi=0.65, sigma=0.1)
    assert backing.limits & LimitFlag.NO_AUTHORITY
    assert backing.front_wheel_rate_rad_s > 0.0


def test_scooter_at_the_centre_of_curvature_stays_finite():
    command = scooter(frenet(y=2.0, c=0.5))
    assert command.limits & LimitFlag.CURVATURE_SINGULARITY
    assert math.isfinite(command.front_wheel_rate_rad_s)
    assert math.isfinite(command.curvature_rate_per_m_s)


def test_scooter_at_standstill_keeps_its_wheels():
    command = scooter(frenet(y=0.5, theta=0.3), phi=0.2, sigma=0.3, v=0.0)
    assert command.front_wheel_rate_rad_s == 0.0 and command.curvature_rate_per_m_s == 0.0


def test_scooter_rate_limits_engage_and_are_reported():
    command = scooter(frenet(y=1.5, theta=0.5), phi=0.3, sigma=0.8, v=2.0)
    assert command.limits & LimitFlag.STEERING_RATE
    assert abs(command.front_wheel_rate_rad_s) <= SCOOTER.max_front_wheel_rate_rad_s
    assert abs(command.curvature_rate_per_m_s) <= SCOOTER.max_curvature_rate_per_m_s


def test_scooter_steering_integrates_from_the_measured_angles():
    command = scooter(frenet(y=0.2), phi=0.0, sigma=0.0)
    angle, curvature, _ = integrate_steering(0.1, 0.0, command, 0.01, SCOOTER)
    assert angle == pytest.approx(0.1 + command.front_wheel_rate_rad_s * 0.01)
    # A measured angle at the limit: the command is clipped there and flagged.
    push = scooter(frenet(y=-1.0), phi=SCOOTER.max_front_wheel_angle_rad)
    angle, _, limits = integrate_steering(SCOOTER.max_front_wheel_angle_rad, 0.0,
                                          push, 0.5, SCOOTER)
    if push.front_wheel_rate_rad_s > 0:
        assert angle == SCOOTER.max_front_wheel_angle_rad
        assert limits & LimitFlag.STEERING_ANGLE


def test_scooter_torque_turns_the_body_counter_clockwise():
    command = scooter(frenet(), torque=8.0, a2=0.5)
    assert command.u_theta > 0 and command.curvature_rate_per_m_s > 0


# ---- closed-loop: each guard driven there in simulation, and the vehicle recovers ----------

def _simulate(path, pose, duration_s, speed=1.0):
    from epc_ros.core.sim.simulation import constant_speed, simulate_wheelchair
    return simulate_wheelchair(path, initial_pose=pose, duration_s=duration_s,
                               speed=constant_speed(speed), step_s=0.02)


def test_starting_perpendicular_to_the_path_rejoins_it():
    from epc_ros.core.geometry.path_geometry import StraightLine
    run = _simulate(StraightLine(length_m=60.0), (0.0, 0.0, math.pi / 2), 25.0)
    assert run.limits[0, 0] & LimitFlag.NO_AUTHORITY
    assert np.all(np.isfinite(run.lateral_m))
    assert abs(run.lateral_m[-1, 0]) < 0.01
    assert abs(run.heading_error_rad[-1, 0]) < math.radians(1.0)


def test_far_from_the_path_it_approaches_along_a_bounded_slope_and_rejoins():
    from epc_ros.core.geometry.path_geometry import StraightLine
    run = _simulate(StraightLine(length_m=80.0), (0.0, 8.0, 0.0), 40.0)
    limits = np.bitwise_or.reduce(run.limits[:, 0])
    assert limits & LimitFlag.DEVIATION
    far = np.abs(run.lateral_m[:, 0]) > 3.0
    # Never steeper than the designed approach (plus the reaching law's transient).
    assert np.abs(run.heading_error_rad[far, 0]).max() < WHEELCHAIR.max_approach_angle_rad + 0.1
    assert abs(run.lateral_m[-1, 0]) < 0.01


def test_near_the_centre_of_curvature_it_stays_finite_and_rejoins():
    from epc_ros.core.geometry.path_geometry import Circle
    circle = Circle(center_xy=(0.0, 2.0), radius_m=2.0, start_angle_rad=-math.pi / 2)
    run = _simulate(circle, (0.0, 1.9, 0.0), 30.0, speed=0.5)     # 0.1 m from the centre
    assert run.limits[0, 0] & LimitFlag.CURVATURE_SINGULARITY
    assert np.all(np.isfinite(run.lateral_m)) and np.all(np.isfinite(run.turn_rate_rad_s))
    assert abs(run.lateral_m[-1, 0]) < 0.02


def test_past_the_end_of_an_open_path_the_frenet_state_stays_defined():
    from epc_ros.core.geometry.path_geometry import StraightLine
    run = _simulate(StraightLine(length_m=5.0), (0.0, 0.3, 0.2), 12.0)
    assert run.s_m[-1, 0] > 10.0                       # well past the 5 m end
    assert np.all(np.isfinite(run.lateral_m)) and abs(run.lateral_m[-1, 0]) < 0.01


def test_before_the_start_of_an_open_path_reversing_and_returning_stay_defined():
    """Backing off the start of an open path (s < 0) and driving back: the controller keeps
    guiding on the path's extension, finite, with no end-of-path stop at the start."""
    from epc_ros.core.control.controller import (
        ControllerParameters,
        ElasticPathController,
        IntentSample,
        Mode,
        PoseSample,
    )
    from epc_ros.core.geometry.path_geometry import StraightLine

    controller = ElasticPathController(ControllerParameters(), path=StraightLine(length_m=10.0))
    x, y, yaw, period_ns = -0.5, 0.5, 0.0, 10_000_000
    controller.step(0, PoseSample(0, x, y, yaw, 0.0), IntentSample(0, 0.0, 0.0, 0.0, 0.0, True))
    outputs = []
    for tick in range(1, 1200):
        t = tick * period_ns
        demand = -1.0 if tick < 400 else 1.0                # reverse, then forward again
        output = controller.step(t, PoseSample(t, x, y, yaw, 0.0),
                                 IntentSample(t, demand, demand, 0.0, 0.0, True))
        outputs.append(output)
        x += output.speed_mps * math.cos(yaw) * 0.01
        y += output.speed_mps * math.sin(yaw) * 0.01
        yaw += output.turn_rate_rad_s * 0.01
    assert all(o.mode is Mode.GUIDED and not o.end_of_path for o in outputs)
    s = np.array([o.s_m for o in outputs])
    lateral = np.array([o.lateral_m for o in outputs])
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(lateral))
    assert s[399] < -1.0 and s[-1] > 0.0                 # backed off the start, came back
    assert abs(lateral[-1]) < 0.25 < abs(lateral[0])      # and is converging onto the path
