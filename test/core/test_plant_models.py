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


# --- the Scooter plant's float step against its matrix form --------------------------------


def _rotation(yaw: float) -> np.ndarray:
    return np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])


def _matrix_scooter_step(plant: ScooterPlant, dt_s: float) -> dict:
    """One ScooterPlant.step in its matrix form (the numpy code the float step replaced):
    the state after it, from the plant's state before (which it leaves alone)."""
    from epc_ros.core.estimation.odometry_fusion import displacement_between
    from epc_ros.core.kinematics.scooter_geometry import limit_steering_rates

    params, geometry = plant._params, plant._geometry
    steering = limit_steering_rates(
        plant._steering_command, plant._steering,
        max_rate_rad_per_s=geometry.steering_rate_limit_rad_per_s, dt_s=dt_s).angles_rad
    center = np.asarray(params.center_of_mass_m, dtype=float)
    yaw, com, velocity = plant._yaw, plant._com.copy(), plant._velocity.copy()
    rotation = _rotation(yaw)
    pose_before = np.array([*(com - rotation @ center), yaw])
    mass = np.diag([params.mass_kg, params.mass_kg, params.yaw_inertia_kg_m2])
    damping = np.zeros((3, 3))
    wheels = geometry.steering_wheel_positions()
    load_n = params.mass_kg * GRAVITY / len(wheels)
    lateral_rows = []
    for wheel, angle in zip(wheels, steering):
        offset = rotation @ (wheel - center)
        to_point = np.array([[1.0, 0.0, -offset[1]], [0.0, 1.0, offset[0]]])
        rolling = rotation @ np.array([math.cos(angle), math.sin(angle)])
        lateral = np.array([-rolling[1], rolling[0]])
        rolling_row, lateral_row = rolling @ to_point, lateral @ to_point
        resistance = (params.rolling_resistance_coefficient * load_n
                      / max(abs(float(rolling_row @ velocity)),
                            params.rolling_regularization_speed_mps))
        damping += params.lateral_slip_damping_n_s_per_m * np.outer(lateral_row, lateral_row)
        damping += resistance * np.outer(rolling_row, rolling_row)
        lateral_rows.append(lateral_row)
    force = plant._wrench[:2]
    arm = np.asarray(params.handle_position_m) - center
    applied = np.array([*(rotation @ force),
                        plant._wrench[2] + arm[0] * force[1] - arm[1] * force[0]])
    velocity = np.linalg.solve(mass / dt_s + damping, mass @ velocity / dt_s + applied)
    com = com + velocity[:2] * dt_s
    yaw = yaw + velocity[2] * dt_s
    pose_after = np.array([*(com - _rotation(yaw) @ center), yaw])
    rows = plant._glide_rows
    glide = plant._glide_positions + (rows @ displacement_between(pose_before, pose_after)) / (
        geometry.glide_wheel_radius_m)
    return {"steering": steering, "velocity": velocity, "com": com, "yaw": yaw,
            "lateral_slip": np.array([row @ velocity for row in lateral_rows]),
            "glide": glide, "pose": pose_after}


def test_scooter_float_step_agrees_with_its_matrix_form():
    """The step runs in plain floats (a 3x3 LDL^T solve); on random states, pushes and
    steering (consistent, skidding, rate-limited, resting) it gives the matrix form's
    numbers to rounding."""
    rng = np.random.default_rng(20261218)
    for trial in range(400):
        plant = ScooterPlant(SCOOTER, SCOOTER_PARAMS, initial_pose=rng.uniform(-5, 5, 3),
                             initial_steering_rad=rng.uniform(-4, 4, 3))
        if trial % 4:  # at rest otherwise: the rolling resistance's regularized branch
            plant._velocity = rng.normal(0.0, [1.0, 1.0, 1.5])
        plant._glide_positions = rng.uniform(-50, 50, 3)
        if trial % 3 == 0:
            plant.set_steering_command(steering_angles_from_motion(
                rng.uniform(-3, 3), rng.uniform(-2, 2), SCOOTER.steering_wheel_positions(),
                plant.steering_angles))
        else:
            plant.set_steering_command(plant.steering_angles + rng.normal(0.0, 0.5, 3))
        plant.set_handle_wrench(*rng.normal(0.0, [30.0, 30.0, 5.0]))
        dt_s = float(rng.choice([0.001, 0.01, 0.05]))
        expected = _matrix_scooter_step(plant, dt_s)
        plant.step(dt_s)
        assert_allclose(plant.steering_angles, expected["steering"], rtol=0, atol=1e-15)
        assert_allclose(plant._velocity, expected["velocity"], rtol=1e-12, atol=1e-13)
        assert_allclose(plant._com, expected["com"], rtol=1e-12, atol=1e-13)
        assert plant._yaw == pytest.approx(expected["yaw"], rel=1e-12, abs=1e-13)
        assert_allclose(plant.lateral_slip_mps, expected["lateral_slip"], rtol=1e-12,
                        atol=1e-13)
        assert_allclose(plant.glide_wheel_positions, expected["glide"], rtol=1e-12, atol=1e-11)
        assert_allclose(plant.pose, expected["pose"], rtol=1e-12, atol=1e-13)


def test_scooter_float_sensor_and_twist_agree_with_their_matrix_form():
    """measure_handle_wrench (same generator stream) and the ground-truth twist in plain
    floats: the matrix form's numbers, saturation included."""
    params = ScooterPlantParameters(sensor_yaw_rad=0.3, sensor_position_m=(-1.0, 0.1))
    rng = np.random.default_rng(7)
    plant = ScooterPlant(SCOOTER, params, initial_pose=(1.0, -2.0, 0.4))
    reference = np.random.default_rng(params.sensor_seed)
    center = np.asarray(params.center_of_mass_m)
    for _ in range(300):
        wrench = rng.normal(0.0, [80.0, 80.0, 8.0])
        plant.set_handle_wrench(*wrench)
        arm = np.asarray(params.handle_position_m) - np.asarray(params.sensor_position_m)
        force = _rotation(params.sensor_yaw_rad).T @ wrench[:2]
        torque = wrench[2] + arm[0] * wrench[1] - arm[1] * wrench[0]
        noise = reference.normal(size=3) * np.array(
            [params.sensor_force_noise_std_n] * 2 + [params.sensor_torque_noise_std_nm])
        bias = np.array([*params.sensor_force_bias_n, params.sensor_torque_bias_nm])
        limits = np.array([params.sensor_force_range_n] * 2 + [params.sensor_torque_range_nm])
        expected = np.clip(np.array([*force, torque]) + bias + noise, -limits, limits)
        assert_allclose(plant.measure_handle_wrench(), expected, rtol=1e-14, atol=1e-14)
        plant._velocity = rng.normal(0.0, 1.0, 3)
        plant._yaw = float(rng.uniform(-4, 4))
        rotation = _rotation(plant._yaw)
        offset = -(rotation @ center)
        velocity_m = plant._velocity[:2] + plant._velocity[2] * np.array([-offset[1], offset[0]])
        assert_allclose(plant.twist, [*(rotation.T @ velocity_m), plant._velocity[2]],
                        rtol=1e-13, atol=1e-14)
