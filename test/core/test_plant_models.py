"""Tests for the simulated wheelchair and Scooter plants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from epc_ros.core.estimation.odometry_fusion import (
    ScooterOdometry,
    WheelchairGeometry,
    WheelchairOdometry,
    pose_after_displacement,
)
from epc_ros.core.input.input_shaping import WrenchShaper, WrenchShaperParameters
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry, steering_angles_from_motion
from epc_ros.core.sim.plant_models import (
    ScooterPlant,
    ScooterPlantParameters,
    WheelchairPlant,
    WheelchairPlantParameters,
)

CHAIR = WheelchairGeometry()
CHAIR_PARAMS = WheelchairPlantParameters()
SCOOTER = ScooterGeometry()
SCOOTER_PARAMS = ScooterPlantParameters()
GRAVITY = 9.81


def _run(plant, seconds: float, dt_s: float, each=None) -> None:
    for _ in range(round(seconds / dt_s)):
        if each is not None:
            each(plant)
        plant.step(dt_s)


# Wheelchair -------------------------------------------------------------------------------


@pytest.mark.parametrize("dt_s", [0.001, 0.013, 0.1])
def test_wheelchair_follows_the_analytic_first_order_response(dt_s):
    tau = CHAIR_PARAMS.motor_time_constant_s
    target = 0.5  # below accel_limit * tau, so the lag never saturates
    plant = WheelchairPlant(CHAIR)
    plant.set_command(0, target, -target)
    times, speeds = [], []
    for tick in range(1, round(0.6 / dt_s) + 1):
        plant.set_command(plant.time_ns, target, -target)
        plant.step(dt_s)
        times.append(tick * dt_s)
        speeds.append(plant.wheel_speeds)
    expected = target * (1.0 - np.exp(-np.array(times) / tau))
    assert_allclose(np.array(speeds)[:, 0], expected, atol=1e-9)
    assert_allclose(np.array(speeds)[:, 1], -expected, atol=1e-9)


def test_wheelchair_encoders_are_the_integral_of_the_wheel_speed():
    tau = CHAIR_PARAMS.motor_time_constant_s
    plant = WheelchairPlant(CHAIR)
    plant.set_command(0, 0.5, 0.5)
    _run(plant, 0.2, 0.01, lambda p: p.set_command(p.time_ns, 0.5, 0.5))
    expected = 0.5 * (0.2 - tau * (1.0 - math.exp(-0.2 / tau)))
    assert_allclose(plant.wheel_positions, [expected, expected], atol=1e-12)


def test_wheelchair_acceleration_and_speed_limits_hold():
    plant = WheelchairPlant(CHAIR)
    previous = plant.wheel_speeds
    limit = CHAIR_PARAMS.max_wheel_acceleration_rad_per_s2
    for _ in range(300):
        plant.set_command(plant.time_ns, 100.0, -100.0)
        plant.step(0.01)
        speeds = plant.wheel_speeds
        assert np.all(np.abs(speeds - previous) <= limit * 0.01 + 1e-12)
        assert np.all(np.abs(speeds) <= CHAIR_PARAMS.max_wheel_speed_rad_per_s + 1e-12)
        previous = speeds
    assert_allclose(plant.wheel_speeds, [10.0, -10.0], atol=1e-3)
    # While saturated it ramps at exactly the limit.
    ramp = WheelchairPlant(CHAIR)
    ramp.set_command(0, 8.0, 8.0)
    ramp.step(0.2)
    assert ramp.wheel_speeds[0] == pytest.approx(limit * 0.2)


def test_wheelchair_stops_by_itself_after_the_command_timeout():
    plant = WheelchairPlant(CHAIR)
    speed = 8.0
    _run(plant, 3.0, 0.01, lambda p: p.set_command(p.time_ns, speed, speed))
    last_command_s = plant.time_ns / 1e9 - 0.01
    assert_allclose(plant.wheel_speeds, speed, rtol=1e-6)
    timeout = CHAIR_PARAMS.command_timeout_s
    accel = CHAIR_PARAMS.max_wheel_acceleration_rad_per_s2
    _run(plant, timeout - 0.02, 0.01)  # still inside the timeout: keeps going
    assert_allclose(plant.wheel_speeds, speed, rtol=1e-6)
    assert not plant.is_timed_out
    stop_by_s = last_command_s + timeout + speed / accel
    while plant.time_ns / 1e9 < stop_by_s - 1e-9:
        assert plant.wheel_speeds[0] > 0.0
        plant.step(0.01)
    assert plant.is_timed_out
    assert_allclose(plant.wheel_speeds, 0.0, atol=1e-9)


def test_wheelchair_without_any_command_stays_put():
    plant = WheelchairPlant(CHAIR)
    plant.step(1.0)
    assert_allclose(plant.pose, 0.0)
    assert plant.is_timed_out


def test_wheelchair_ignores_non_finite_commands():
    plant = WheelchairPlant(CHAIR)
    assert not plant.set_command(0, float("nan"), 1.0)
    plant.step(0.1)
    assert_allclose(plant.wheel_speeds, 0.0)


def test_wheelchair_drives_an_exact_circle_at_steady_speed():
    plant = WheelchairPlant(CHAIR, WheelchairPlantParameters(max_wheel_acceleration_rad_per_s2=1e6,
                                                             motor_time_constant_s=1e-4))
    left, right = 4.0, 6.0
    _run(plant, 1.0, 0.01, lambda p: p.set_command(p.time_ns, left, right))
    start = plant.pose
    _run(plant, 2.0, 0.01, lambda p: p.set_command(p.time_ns, left, right))
    speed = CHAIR.wheel_radius_m * (left + right) / 2
    yaw_rate = CHAIR.wheel_radius_m * (right - left) / CHAIR.track_width_m
    assert_allclose(plant.twist, [speed, 0.0, yaw_rate], atol=1e-9)
    assert_allclose(plant.pose, pose_after_displacement(start, (2 * speed, 0, 2 * yaw_rate)),
                    atol=1e-9)


def test_wheelchair_odometry_on_the_plant_is_exact():
    plant = WheelchairPlant(CHAIR)
    odometry = WheelchairOdometry(CHAIR)
    odometry.update(0, plant.wheel_positions)

    def command(p):
        t = p.time_ns / 1e9
        p.set_command(p.time_ns, 5.0 + 3.0 * math.sin(t), 5.0 - 2.0 * math.cos(2 * t))
    for _ in range(400):
        command(plant)
        plant.step(0.01)
        update = odometry.update(plant.time_ns, plant.wheel_positions)
    assert update.ok
    assert_allclose(update.pose, plant.pose, atol=1e-9)


# Scooter ----------------------------------------------------------------------------------


def _straight(phi: float) -> ScooterPlant:
    return ScooterPlant(SCOOTER, initial_steering_rad=[phi, phi, phi])


def _push_through_center(plant: ScooterPlant, force_n: float, direction_rad: float) -> None:
    """A push along direction_rad whose line of action passes through the centre of mass."""
    force = force_n * np.array([math.cos(direction_rad), math.sin(direction_rad)])
    arm = np.subtract(SCOOTER_PARAMS.handle_position_m, SCOOTER_PARAMS.center_of_mass_m)
    torque = -(arm[0] * force[1] - arm[1] * force[0])
    plant.set_handle_wrench(force[0], force[1], torque)


def test_scooter_does_not_move_without_a_push():
    plant = ScooterPlant(SCOOTER)
    wheels = SCOOTER.steering_wheel_positions()
    plant.set_steering_command(steering_angles_from_motion(0.5, 1.0, wheels, np.zeros(3)))
    _run(plant, 2.0, 0.01)
    assert_allclose(plant.pose, 0.0, atol=0.0)
    assert_allclose(plant.twist, 0.0, atol=0.0)
    assert_allclose(plant.glide_wheel_positions, 0.0, atol=0.0)
    assert np.any(plant.steering_angles != 0.0)  # the motors did turn


@settings(max_examples=25, deadline=None)
@given(st.floats(-1.3, 1.3))
def test_scooter_moves_along_its_wheels_without_skidding(phi):
    plant = _straight(phi)
    force = 60.0
    _push_through_center(plant, force, phi)
    _run(plant, 1.0, 0.01)
    twist = plant.twist
    assert math.atan2(twist[1], twist[0]) == pytest.approx(phi, abs=1e-9)
    assert np.max(np.abs(plant.lateral_slip_mps)) < 1e-9
    resistance = SCOOTER_PARAMS.rolling_resistance_coefficient * SCOOTER_PARAMS.mass_kg * GRAVITY
    expected = (force - resistance) / SCOOTER_PARAMS.mass_kg * 1.0
    assert math.hypot(twist[0], twist[1]) == pytest.approx(expected, rel=0.02)


def test_a_misaligned_push_still_moves_along_the_wheels():
    plant = _straight(0.0)
    _push_through_center(plant, 60.0, math.radians(45.0))
    _run(plant, 1.0, 0.01)
    twist = plant.twist
    assert twist[0] > 0.4
    assert abs(twist[1]) / twist[0] < 0.02  # the tyres take the lateral half of the push


def test_scooter_skids_only_when_its_wheels_disagree():
    agreeing = _straight(0.2)
    _push_through_center(agreeing, 60.0, 0.2)
    disagreeing = ScooterPlant(SCOOTER, initial_steering_rad=[0.2, 0.2, 0.5])
    _push_through_center(disagreeing, 60.0, 0.2)
    for plant in (agreeing, disagreeing):
        _run(plant, 1.0, 0.01)
    assert np.max(np.abs(agreeing.lateral_slip_mps)) < 1e-9
    assert np.max(np.abs(disagreeing.lateral_slip_mps)) > 1e-3
    assert math.hypot(*disagreeing.twist[:2]) < math.hypot(*agreeing.twist[:2])


def test_consistent_turn_only_slips_as_much_as_the_centripetal_force_needs():
    angles = steering_angles_from_motion(0.0, 0.5, SCOOTER.steering_wheel_positions(), np.zeros(3))
    plant = ScooterPlant(SCOOTER, initial_steering_rad=angles)
    plant.set_handle_wrench(40.0, 0.0, 0.0)
    _run(plant, 1.5, 0.01)
    speed = math.hypot(*plant.twist[:2])
    centripetal = SCOOTER_PARAMS.mass_kg * speed**2 * 0.5
    bound = (centripetal + 40.0) / SCOOTER_PARAMS.lateral_slip_damping_n_s_per_m
    assert 0.0 < np.max(np.abs(plant.lateral_slip_mps)) < bound
    assert plant.twist[2] == pytest.approx(0.5 * plant.twist[0], rel=0.05)  # omega = v sigma


def test_rolling_resistance_decelerates_and_never_reverses():
    plant = _straight(0.0)
    _push_through_center(plant, 80.0, 0.0)
    _run(plant, 1.0, 0.01)
    plant.set_handle_wrench(0.0, 0.0, 0.0)
    before = plant.twist[0]
    _run(plant, 0.5, 0.01)
    deceleration = (before - plant.twist[0]) / 0.5
    assert deceleration == pytest.approx(SCOOTER_PARAMS.rolling_resistance_coefficient * GRAVITY,
                                         rel=0.01)
    speeds = []
    for _ in range(1500):
        plant.step(0.01)
        speeds.append(plant.twist[0])
    assert min(speeds) >= 0.0
    assert speeds[-1] < 1e-3


def test_steering_motors_are_rate_limited():
    plant = ScooterPlant(SCOOTER)
    assert plant.set_steering_command([1.0, -1.0, 0.1])
    plant.step(0.1)
    assert_allclose(plant.steering_angles, [0.3, -0.3, 0.1])
    assert not plant.set_steering_command([float("nan"), 0.0, 0.0])
    assert not plant.set_steering_command([0.0, 0.0])


def test_scooter_odometry_on_the_plant_tracks_the_true_pose():
    plant = ScooterPlant(SCOOTER)
    odometry = ScooterOdometry(SCOOTER)
    positions = SCOOTER.steering_wheel_positions()
    odometry.update(0, plant.glide_wheel_positions, plant.steering_angles)
    for tick in range(300):
        t = tick * 0.01
        plant.set_steering_command(steering_angles_from_motion(
            0.3 * math.sin(t), 0.6 * math.cos(0.7 * t), positions, plant.steering_angles))
        plant.set_handle_wrench(40.0, 5.0, 1.0)
        plant.step(0.01)
        update = odometry.update(plant.time_ns, plant.glide_wheel_positions,
                                 plant.steering_angles)
        assert update.ok
        assert not update.is_fault_detected
    assert_allclose(update.pose[:2], plant.pose[:2], atol=0.02)
    assert update.pose[2] == pytest.approx(plant.pose[2], abs=0.01)


def test_straight_scooter_odometry_is_exact():
    plant = _straight(0.4)
    odometry = ScooterOdometry(SCOOTER)
    odometry.update(0, plant.glide_wheel_positions, plant.steering_angles)
    _push_through_center(plant, 50.0, 0.4)
    for _ in range(100):
        plant.step(0.01)
        update = odometry.update(plant.time_ns, plant.glide_wheel_positions,
                                 plant.steering_angles)
    assert_allclose(update.pose, plant.pose, atol=1e-9)


def test_force_sensor_model_is_seeded_biased_noisy_and_saturating():
    first, second = ScooterPlant(SCOOTER), ScooterPlant(SCOOTER)
    first.set_handle_wrench(20.0, -10.0, 2.0)
    second.set_handle_wrench(20.0, -10.0, 2.0)
    readings = np.array([first.measure_handle_wrench() for _ in range(4000)])
    assert_allclose(readings[:5], [second.measure_handle_wrench() for _ in range(5)])
    bias = [*SCOOTER_PARAMS.sensor_force_bias_n, SCOOTER_PARAMS.sensor_torque_bias_nm]
    assert_allclose(readings.mean(axis=0), np.array([20.0, -10.0, 2.0]) + bias, atol=0.03)
    assert_allclose(readings.std(axis=0), [0.3, 0.3, 0.03], rtol=0.05)
    first.set_handle_wrench(500.0, 0.0, -100.0)
    assert_allclose(first.measure_handle_wrench()[[0, 2]], [150.0, -15.0])


def test_sensor_reading_shaped_into_the_base_frame_is_the_true_wrench_about_the_handle():
    # UserIntent.torque_z is the torque about the handle: the person's twist, not the moment
    # r x F of a lateral push about M (which would turn every sideways push into a rotation).
    params = ScooterPlantParameters(sensor_yaw_rad=math.pi / 2, sensor_position_m=(-1.0, 0.1),
                                    sensor_force_noise_std_n=0.0, sensor_torque_noise_std_nm=0.0)
    plant = ScooterPlant(SCOOTER, params)
    shaper = WrenchShaper(WrenchShaperParameters(sensor_yaw_rad=math.pi / 2,
                                                 sensor_position_m=(-1.0, 0.1),
                                                 force_deadband_n=0.0, torque_deadband_nm=0.0))
    stamp = 0
    for _ in range(100):  # hands off: tare
        shaped = shaper.update(plant.measure_handle_wrench(), stamp_ns=stamp, now_ns=stamp)
        stamp += 10_000_000
    assert shaped.is_tared
    plant.set_handle_wrench(30.0, 12.0, 1.5)
    for _ in range(200):
        shaped = shaper.update(plant.measure_handle_wrench(), stamp_ns=stamp, now_ns=stamp)
        stamp += 10_000_000
    assert tuple(params.handle_position_m) == WrenchShaperParameters().handle_position_m
    assert shaped.ok
    assert_allclose(shaped.wrench_in_base, [30.0, 12.0, 1.5], atol=1e-6)


@pytest.mark.parametrize(
    ("factory", "kwargs", "field"),
    [
        (WheelchairPlantParameters, {"motor_time_constant_s": 0.0}, "motor_time_constant_s"),
        (WheelchairPlantParameters, {"command_timeout_s": -1.0}, "command_timeout_s"),
        (ScooterPlantParameters, {"mass_kg": 0.0}, "mass_kg"),
        (ScooterPlantParameters, {"center_of_mass_m": (0.0,)}, "center_of_mass_m"),
        (ScooterPlantParameters, {"sensor_seed": -1}, "sensor_seed"),
    ],
)
def test_bad_plant_parameters_are_rejected(factory, kwargs, field):
    with pytest.raises(ValueError, match=field):
        factory(**kwargs)


def test_wheelchair_encoders_read_whole_counts():
    params = WheelchairPlantParameters(encoder_counts_per_revolution=4096)
    plant = WheelchairPlant(CHAIR, params)
    plant.set_command(0, 0.5, -0.3)
    _run(plant, 0.37, 0.01, lambda p: p.set_command(p.time_ns, 0.5, -0.3))
    resolution = 2.0 * math.pi / 4096
    counts = plant.encoder_positions / resolution
    assert_allclose(counts, np.round(counts), atol=1e-9)
    true = plant.wheel_positions
    assert np.all(plant.encoder_positions <= true)
    assert np.all(true - plant.encoder_positions < resolution)
    exact = WheelchairPlant(CHAIR, WheelchairPlantParameters(encoder_counts_per_revolution=0))
    assert_allclose(exact.encoder_positions, exact.wheel_positions, atol=0.0)
