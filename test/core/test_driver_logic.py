"""Driver logic: wheel limits keep curvature, timeout braking, ICR steering, splay, schemas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from epc_ros.core.control import driver_logic
from epc_ros.core.control.driver_logic import (
    DriverParameters,
    InputParameters,
    JoystickMappingParameters,
    OdometryNodeParameters,
    StartupInterlock,
    SteeringDriver,
    WheelDriver,
    check_enable_button,
    limit_wheel_velocities,
    rate_limited_steering,
    wheel_velocity_bounds,
)
from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry, wheel_speeds_from_twist
from epc_ros.core.kinematics.scooter_geometry import (
    ScooterGeometry,
    clipped_angles,
    is_immobilising,
    rigid_motion_inconsistency,
    steering_angles_from_motion,
)

LIMITS = {"max_speed": 10.0, "max_acceleration": 8.0, "max_deceleration": 12.0}
NS = 1_000_000_000


def _ratio(pair):
    return pair[0] / pair[1]


# --- wheel limits ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "target",
    [(20.0, 10.0), (-30.0, 15.0), (12.0, 12.0), (0.0, 25.0)],
)
def test_speed_limit_scales_both_wheels_and_keeps_curvature(target):
    command = limit_wheel_velocities(target, (0.0, 0.0), 10.0, **LIMITS)
    assert command.is_speed_limited
    assert max(abs(command.left_rad_per_s), abs(command.right_rad_per_s)) == pytest.approx(10.0)
    # parallel to the target: same curvature
    cross = command.left_rad_per_s * target[1] - command.right_rad_per_s * target[0]
    assert cross == pytest.approx(0.0, abs=1e-9)


def test_acceleration_limit_keeps_the_target_curvature():
    command = limit_wheel_velocities((6.0, 3.0), (0.0, 0.0), 0.1, **LIMITS)
    assert command.is_acceleration_limited and command.is_curvature_kept
    assert_allclose(command.as_tuple(), (0.8, 0.4))  # the faster wheel at 8 rad/s^2 * 0.1 s


def test_slowing_down_stays_on_the_target_curvature_above_the_target_speed():
    command = limit_wheel_velocities((1.0, 0.5), (6.0, 3.0), 0.1, **LIMITS)
    assert command.is_curvature_kept
    assert_allclose(command.as_tuple(), (4.8, 2.4))  # decelerating at 12 rad/s^2


def test_braking_to_zero_follows_the_present_arc():
    command = limit_wheel_velocities((0.0, 0.0), (6.0, 3.0), 0.1, **LIMITS)
    assert command.is_curvature_kept
    assert_allclose(_ratio(command.as_tuple()), 2.0)
    assert command.left_rad_per_s == pytest.approx(4.8)


def test_reversing_the_turn_respects_the_limits_even_without_a_common_curvature():
    previous = (3.0, -3.0)
    command = limit_wheel_velocities((-3.0, 3.0), previous, 0.05, **LIMITS)
    assert not command.is_curvature_kept
    assert_allclose(command.as_tuple(), (2.4, -2.4))


def test_bounds_decelerate_through_zero_then_accelerate():
    low, high = wheel_velocity_bounds(1.2, 0.2, **LIMITS)
    # 0.1 s to stop at 12 rad/s^2, then 0.1 s of reverse acceleration at 8 rad/s^2
    assert low == pytest.approx(-0.8)
    assert high == pytest.approx(1.2 + 1.6)


@settings(max_examples=200, deadline=None)
@given(
    target=st.tuples(st.floats(-30, 30), st.floats(-30, 30)),
    previous=st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
    dt_s=st.floats(0.0, 0.3),
)
# Found by hypothesis under numpy 1.26 (CI, 2026-12-18): a tiny target scaled by 4096 carried
# its ~0 right wheel 1.9e-9 past a standing wheel's interval [0, 0].
@example(target=(0.000244140625, 4.547473508864641e-13), previous=(1.0, 0.0), dt_s=0.0)
def test_output_is_always_reachable_and_on_the_curvature_when_claimed(target, previous, dt_s):
    command = limit_wheel_velocities(target, previous, dt_s, **LIMITS)
    for value, before in zip(command.as_tuple(), previous):
        low, high = wheel_velocity_bounds(before, dt_s, **LIMITS)
        assert low <= value <= high
    if command.is_curvature_kept and any(target):
        cross = command.left_rad_per_s * target[1] - command.right_rad_per_s * target[0]
        assert abs(cross) <= 1e-9 * (1.0 + max(map(abs, target))) ** 2


def test_non_finite_target_is_refused():
    with pytest.raises(ValueError, match="finite"):
        limit_wheel_velocities((math.nan, 0.0), (0.0, 0.0), 0.1, **LIMITS)


# --- wheel driver and its timeout -----------------------------------------------------------


def test_wheel_driver_converts_twist_then_brakes_after_the_timeout():
    geometry = WheelchairGeometry()
    params = DriverParameters()
    driver = WheelDriver(geometry, params, start_ns=0)
    wanted = wheel_speeds_from_twist(geometry, 0.5, 0.2)
    time_ns = 0
    for _ in range(100):  # 1 s of 100 Hz commands: reaches the target
        command = driver.command(0.5, 0.2, time_ns=time_ns, received_ns=time_ns)
        time_ns += NS // 100
    assert_allclose(command.as_tuple(), wanted)
    last_ns = time_ns - NS // 100
    assert driver.tick(last_ns + NS // 10) is None  # 0.1 s: not yet
    timeout_ns = last_ns + round(params.command_timeout_s * NS)
    fastest = max(map(abs, wanted))
    braking = driver.stop_deceleration_rad_per_s2
    assert braking == pytest.approx(params.max_deceleration_mps2 / geometry.wheel_radius_m)
    stop_ns = timeout_ns + round(fastest / braking * NS)
    first = driver.tick(timeout_ns + NS // 50)
    assert first is not None and driver.is_timed_out
    # 20 ms after the timeout: exactly 20 ms of braking, not 0.27 s
    assert max(map(abs, first.as_tuple())) == pytest.approx(fastest - 0.02 * braking)
    assert _ratio(first.as_tuple()) == pytest.approx(_ratio(wanted))
    for tick_ns in range(timeout_ns + NS // 25, stop_ns - NS // 100, NS // 100):
        driver.tick(tick_ns)  # the ramp at the timer's rate (one step spans at most 0.25 s)
    assert max(map(abs, driver.tick(stop_ns - NS // 100).as_tuple())) > 0.0
    assert driver.tick(stop_ns + 1).as_tuple() == (0.0, 0.0)
    assert driver.timeout_count == 1
    driver.command(0.1, 0.0, time_ns=stop_ns + NS, received_ns=stop_ns + NS)
    assert not driver.is_timed_out


@pytest.mark.parametrize("wheel_deceleration", [8.0, 12.0, 40.0])
def test_the_timeout_brake_of_any_base_decelerates_the_tracked_point_at_a_max(
        wheel_deceleration):
    """A stronger base (a larger wheel deceleration limit) brakes no harder: the timeout
    ramp is a_max / wheel radius per wheel, so M decelerates at a_max (here 1.2 m/s^2, the
    controller's default), not at 12 rad/s^2 * 0.17 m = 2.0 m/s^2."""
    geometry = WheelchairGeometry()
    params = DriverParameters(max_wheel_deceleration_rad_per_s2=wheel_deceleration)
    driver = WheelDriver(geometry, params, start_ns=0)
    time_ns = 0
    for _ in range(200):
        driver.command(0.8, 0.0, time_ns=time_ns, received_ns=time_ns)
        time_ns += NS // 100
    speeds = []
    tick_ns = time_ns + round(params.command_timeout_s * NS)
    for _ in range(100):
        tick_ns += NS // 100
        left, right = driver.tick(tick_ns).as_tuple()
        speeds.append(0.5 * geometry.wheel_radius_m * (left + right))
    deceleration = -np.diff(speeds) / 0.01
    assert deceleration.max() <= params.max_deceleration_mps2 * (1.0 + 1e-9)
    assert deceleration.max() >= 0.99 * min(
        params.max_deceleration_mps2, wheel_deceleration * geometry.wheel_radius_m)
    assert speeds[-1] == 0.0


def test_wheel_driver_brakes_on_a_bad_command_and_rejects_nan():
    driver = WheelDriver(WheelchairGeometry(), DriverParameters(), start_ns=0)
    with pytest.raises(ValueError):
        driver.command(math.nan, 0.0, time_ns=0, received_ns=0)
    assert driver.brake(time_ns=0).as_tuple() == (0.0, 0.0)


# --- scooter steering -----------------------------------------------------------------------

SCOOTER = ScooterGeometry()
POSITIONS = SCOOTER.steering_wheel_positions()


@pytest.mark.parametrize(
    "phi, sigma",
    [(0.0, 0.0), (0.3, 0.5), (-0.4, -1.2), (1.2, 0.1), (0.0, 2.0)],
)
def test_steering_angles_meet_at_the_icr(phi, sigma):
    driver = SteeringDriver(SCOOTER, DriverParameters())
    driver.set_measured(np.zeros(3))
    output = driver.command(phi, sigma, immobilize=False, time_ns=0)
    # the first command starts at the measured pose (no time to move yet) ...
    assert_allclose(output.angles_rad, np.zeros(3))
    output = driver.command(phi, sigma, immobilize=False, time_ns=10 * NS)
    # ... and reaches a rigid-motion configuration with M moving along phi
    assert rigid_motion_inconsistency(output.angles_rad, POSITIONS) < 1e-9
    assert output.angles_rad[0] == pytest.approx(phi)


def test_angles_are_the_representative_nearest_the_measured_ones():
    driver = SteeringDriver(SCOOTER, DriverParameters())
    measured = np.array([math.pi - 0.05, math.pi + 0.1, math.pi])
    driver.set_measured(measured)
    driver.command(0.0, 0.0, immobilize=False, time_ns=0)
    output = driver.command(0.0, 0.0, immobilize=False, time_ns=NS)
    # rolling backwards along the same axle: pi, not a half-turn to 0
    assert_allclose(output.angles_rad, [math.pi] * 3)


def test_immobilize_gives_the_splay_pose():
    driver = SteeringDriver(SCOOTER, DriverParameters())
    driver.set_measured(np.zeros(3))
    driver.command(0.0, 0.0, immobilize=True, time_ns=0)
    output = driver.command(0.0, 0.0, immobilize=True, time_ns=10 * NS)
    assert output.is_splay
    assert is_immobilising(output.angles_rad, POSITIONS)


def test_rate_limit_bounds_each_step_and_keeps_the_icr_on_the_way():
    driver = SteeringDriver(SCOOTER, DriverParameters())
    driver.set_measured(np.zeros(3))
    step_ns = NS // 100
    time_ns = 0
    previous = driver.command(0.0, 0.0, immobilize=False, time_ns=time_ns).angles_rad
    max_step = SCOOTER.steering_rate_limit_rad_per_s * 0.01
    limited_steps = 0
    for _ in range(200):
        time_ns += step_ns
        output = driver.command(0.6, 0.8, immobilize=False, time_ns=time_ns)
        assert np.max(np.abs(output.angles_rad - previous)) <= max_step + 1e-9
        assert rigid_motion_inconsistency(output.angles_rad, POSITIONS) < 1e-6
        limited_steps += output.is_rate_limited
        previous = output.angles_rad
    assert limited_steps > 0
    target = steering_angles_from_motion(0.6, 0.8, POSITIONS, np.zeros(3))
    assert_allclose(previous, target, atol=1e-9)


def test_rate_limit_from_splay_moves_all_wheels_proportionally():
    start = np.array([0.5, -1.0, 1.0])
    target = np.zeros(3)
    angles, limited = rate_limited_steering(target, start, POSITIONS, max_step_rad=0.1)
    assert limited
    assert_allclose(angles, start * 0.9)


def test_angle_limit_is_respected():
    geometry = ScooterGeometry(max_steering_angle_rad=0.5 * math.pi)
    driver = SteeringDriver(geometry, DriverParameters())
    driver.set_measured(np.zeros(3))
    driver.command(1.5, 0.0, immobilize=False, time_ns=0)
    output = driver.command(1.5, -3.0, immobilize=False, time_ns=10 * NS)
    assert np.all(np.abs(output.angles_rad) <= 0.5 * math.pi + 1e-12)


def test_bad_steering_command_is_refused_and_hold_repeats():
    driver = SteeringDriver(SCOOTER, DriverParameters())
    driver.set_measured([0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="finite"):
        driver.command(math.nan, 0.0, immobilize=False, time_ns=0)
    assert_allclose(driver.hold(time_ns=0).angles_rad, [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="3 finite"):
        driver.set_measured([0.0, math.inf, 0.0])


# --- schemas, interlock, rejection names ------------------------------------------------------


@pytest.mark.parametrize(
    "schema, field, value",
    [
        (DriverParameters, "max_wheel_speed_rad_per_s", 0.0),
        (DriverParameters, "command_timeout_s", -1.0),
        (DriverParameters, "vehicle", "tricycle"),
        (InputParameters, "vehicle", "bike"),
        (JoystickMappingParameters, "enable_button", -2),
        (OdometryNodeParameters, "initial_x_m", math.nan),
    ],
)
def test_invalid_parameters_name_the_field(schema, field, value):
    with pytest.raises(ValueError, match=field):
        schema(**{field: value})


def test_joystick_axes_must_differ_and_a_required_button_must_be_mapped():
    with pytest.raises(ValueError, match="lateral_axis"):
        JoystickMappingParameters(forward_axis=0, lateral_axis=0)
    with pytest.raises(ValueError, match="joystick.enable_button"):
        check_enable_button(True, -1)
    check_enable_button(True, 0)
    check_enable_button(False, -1)


def test_interlock_needs_neutral_first_and_again_after_a_loss_or_a_deflected_release():
    interlock = StartupInterlock()
    sample = {"is_rejected": False, "is_released": False, "is_usable": True}
    assert not interlock.update(is_neutral=False, **sample)  # deflected at start-up
    assert interlock.update(is_neutral=True, **sample)
    assert interlock.update(is_neutral=False, **sample)  # deflecting after neutral is fine
    assert not interlock.update(is_neutral=False, **{**sample, "is_rejected": True})
    assert not interlock.update(is_neutral=False, **sample)  # stays off until neutral again
    assert interlock.update(is_neutral=True, **sample)
    assert not interlock.update(is_neutral=False, **{**sample, "is_released": True})
    assert not interlock.update(is_neutral=False, **sample)  # pressed again while deflected
    assert interlock.update(is_neutral=True, **sample)
    assert not interlock.update(is_neutral=False, **{**sample, "is_usable": False})
    assert interlock.update(is_neutral=False, **sample)  # unusable (saturated) keeps it armed




_change_values = st.one_of(st.floats(-10.0, 10.0), st.just(math.nan), st.just(math.inf),
                           st.just(-math.inf))


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(_change_values, _change_values), max_size=4), st.floats(0.5, 4.0))
def test_float_steering_limits_match_numpy(pairs, limit):
    """The driver's float largest-change and the steering clip are numpy's max(abs(change))
    (NaN when a change is NaN, whatever the order) and np.clip, bit for bit."""
    target = [wanted for wanted, _ in pairs]
    current = [now for _, now in pairs]
    with np.errstate(invalid="ignore"):
        change = np.array(target) - np.array(current)
        expected = float(np.max(np.abs(change))) if change.size else 0.0
    found = driver_logic._largest_change(target, current)
    assert found == expected or (math.isnan(found) and math.isnan(expected))
    np.testing.assert_array_equal(np.array(clipped_angles(target, limit), dtype=float),
                                  np.clip(np.array(target, dtype=float), -limit, limit))
