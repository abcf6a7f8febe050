"""Fuzz of the pure core: controller ticks, odometry fusion, input shaping.

Arbitrary poses, intents, steering samples, encoder readings, axes and wrenches (NaN, inf,
1e300, wrong lengths, stale, future and repeated stamps) never raise; every output stays
finite and within its limits; a bad sample is reported as rejected (``ok`` False or FAULT).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from epc_ros.core.control.controller import (
    ControllerParameters,
    ElasticPathController,
    IntentSample,
    Mode,
    PoseSample,
    SteeringSample,
)
from epc_ros.core.control.elastic import ElasticParameters
from epc_ros.core.control.scooter_control import ScooterControlParameters
from epc_ros.core.control.wheelchair_control import WheelchairControlParameters
from epc_ros.core.estimation.odometry_fusion import (
    OdometryParameters,
    ScooterOdometry,
    WheelchairGeometry,
    WheelchairOdometry,
)
from epc_ros.core.geometry.path_geometry import Circle, StraightLine, WaypointPath
from epc_ros.core.input.input_shaping import (
    JoystickShaper,
    JoystickShaperParameters,
    WrenchShaper,
    WrenchShaperParameters,
)
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry

FUZZ = settings.get_profile("epc_ros_fuzz")
MS = 1_000_000
S = 1_000_000_000
TOLERANCE = 1e-9

PATHS = (StraightLine(length_m=20.0), Circle(radius_m=3.0),
         WaypointPath([[0.0, 0.0], [4.0, 0.0], [8.0, 1.0], [9.0, 5.0]]))

# A value a sensor or a publisher may produce: mostly plausible, sometimes absurd.
absurd = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e154, 5e-324, 0.0])
plausible = st.floats(min_value=-3.0, max_value=3.0)
values = st.one_of(plausible, plausible, plausible, absurd, st.floats())
# Offsets of a sample's stamp from the tick (ns): fresh, slightly old or ahead, stale,
# future, absurd (int32 seconds either way, as builtin_interfaces/Time holds).
stamp_offsets = st.one_of(
    st.just(0), st.integers(-50 * MS, 0), st.integers(-50 * MS, 50 * MS),
    st.integers(-10 * S, 10 * S), st.sampled_from([-(2**31) * S, 2**31 * S, -S, S]))
# Shapers keep state between samples (filters, tare): mostly fresh, in-order stamps, so that
# what a bad sample leaves behind meets the good samples after it.
shaper_offsets = st.one_of(st.just(0), st.just(0), st.just(0), stamp_offsets)


@st.composite
def ticks(draw):
    """(period, pose or None, intent or None, steering or None) for one tick."""
    period_ns = draw(st.sampled_from([10 * MS, 10 * MS, 1 * MS, 0, -10 * MS, 5 * S]))
    pose = None if draw(st.integers(0, 9)) == 0 else (
        draw(stamp_offsets), draw(values), draw(values), draw(values), draw(values))
    intent = None if draw(st.integers(0, 9)) == 0 else (
        draw(stamp_offsets), draw(values), draw(values), draw(values), draw(values),
        draw(st.booleans()))
    steering = None if draw(st.integers(0, 9)) == 0 else (
        draw(stamp_offsets), draw(values), draw(values), draw(st.floats(0.0, 2.0)))
    return period_ns, pose, intent, steering


def is_finite(*numbers) -> bool:
    return all(math.isfinite(float(number)) for number in numbers)


@FUZZ
@given(st.sampled_from(["wheelchair", "scooter"]), st.sampled_from(PATHS),
       st.booleans(), st.booleans(), st.lists(ticks(), min_size=1, max_size=40))
def test_controller_ticks_stay_finite_and_within_limits(vehicle, path, manual, locked, steps):
    params = ControllerParameters(vehicle=vehicle)
    wheelchair = WheelchairControlParameters()
    scooter = ScooterControlParameters()
    controller = ElasticPathController(
        params, wheelchair=wheelchair, scooter=scooter, path=path,
        elastic_translation=ElasticParameters(threshold=0.15, max_input=1.0))
    controller.manual, controller.locked = manual, locked
    now_ns = 0
    speed_mps = 0.0
    for period_ns, pose_fields, intent_fields, steering_fields in steps:
        now_ns += period_ns
        pose = intent = steering = None
        if pose_fields is not None:
            offset, x, y, yaw, speed = pose_fields
            pose = PoseSample(now_ns + offset, x, y, yaw, speed)
        if intent_fields is not None:
            offset, demand, force_x, force_y, torque, enabled = intent_fields
            intent = IntentSample(now_ns + offset, demand, force_x, force_y, torque, enabled)
        if steering_fields is not None:
            offset, angle, curvature, inconsistency = steering_fields
            steering = SteeringSample(now_ns + offset, angle, curvature, inconsistency)

        output = controller.step(now_ns, pose, intent, steering)

        if (pose is not None and not is_finite(pose.x_m, pose.y_m, pose.yaw_rad,
                                               pose.speed_mps)) or (
                intent is not None and not is_finite(intent.speed_demand, intent.force_x,
                                                     intent.force_y, intent.torque_z)):
            assert output.mode is Mode.FAULT, output
        if output.mode in (Mode.FAULT, Mode.STOPPED):
            assert output.mode is Mode.FAULT or not output.fault_reason == ""
        if vehicle == "wheelchair":
            assert is_finite(output.speed_mps, output.turn_rate_rad_s), output
            assert -params.max_reverse_speed_mps - TOLERANCE <= output.speed_mps
            assert output.speed_mps <= params.max_speed_mps + TOLERANCE
            turn_limit = max(wheelchair.max_turn_rate_rad_s, params.manual_max_turn_rate_rad_s)
            assert abs(output.turn_rate_rad_s) <= turn_limit + TOLERANCE, output
            if output.mode in (Mode.FAULT, Mode.STOPPED):  # the braking ramp, never faster
                assert abs(output.speed_mps) <= abs(speed_mps) + TOLERANCE, output
                assert output.turn_rate_rad_s == 0.0
            speed_mps = output.speed_mps
        else:
            assert is_finite(output.front_wheel_angle_rad, output.curvature_command_per_m,
                             output.speed_mps), output
            if output.mode in (Mode.GUIDED, Mode.ELASTIC):
                assert abs(output.front_wheel_angle_rad) <= (
                    scooter.max_front_wheel_angle_rad + TOLERANCE), output
                assert abs(output.curvature_command_per_m) <= (
                    scooter.max_curvature_per_m + TOLERANCE), output
        for number in (output.s_m, output.lateral_m, output.heading_error_rad,
                       output.curvature_per_m, output.alpha_translation, output.normal_input):
            assert math.isfinite(number), output


# -- odometry fusion -----------------------------------------------------------------------

wheel_readings = st.one_of(
    st.lists(values, min_size=0, max_size=5),
    st.lists(st.floats(-1e4, 1e4), min_size=2, max_size=3),
    st.just("not numbers"), st.none(), st.just([[1.0, 2.0], [3.0]]))
stamps = st.one_of(st.integers(-(2**63), 2**63), st.integers(0, 10 * S), st.just(0),
                   st.floats(), st.none(), st.booleans())


@FUZZ
@given(st.sampled_from(["wheelchair", "scooter"]),
       st.lists(st.tuples(stamps, wheel_readings, st.one_of(st.none(), wheel_readings)),
                min_size=1, max_size=30))
def test_odometry_updates_never_raise_and_keep_the_estimate_finite(vehicle, samples):
    params = OdometryParameters()
    if vehicle == "wheelchair":
        fusion = WheelchairOdometry(WheelchairGeometry(), params)
    else:
        fusion = ScooterOdometry(ScooterGeometry(), params)
    for stamp, wheels, steering in samples:
        if vehicle == "wheelchair":
            update = fusion.update(stamp, wheels)
        else:
            update = fusion.update(stamp, wheels, steering)
        if update.ok:
            assert isinstance(stamp, int) and not isinstance(stamp, bool)
            assert np.all(np.isfinite(np.asarray(wheels, dtype=float)))
        else:
            assert update.reason
        for array in (update.pose, update.twist, update.pose_covariance,
                      update.twist_covariance):
            assert np.all(np.isfinite(array)), update
        assert np.all(np.isfinite(fusion.pose))


# -- input shaping -------------------------------------------------------------------------

axes = st.one_of(values, st.just("x"), st.none(), st.just([1.0]))


@FUZZ
@given(st.booleans(),
       st.lists(st.tuples(shaper_offsets, axes, axes, st.sampled_from([None, True, False]),
                          st.integers(0, 100 * MS)), min_size=1, max_size=40))
def test_joystick_shaping_never_raises_and_outputs_unit_range(require_button, samples):
    shaper = JoystickShaper(JoystickShaperParameters(require_enable_button=require_button))
    now_ns = 10 * S
    for offset, forward, lateral, pressed, advance_ns in samples:
        now_ns += advance_ns
        command = shaper.update(forward, lateral, stamp_ns=now_ns + offset, now_ns=now_ns,
                                enable_pressed=pressed)
        assert math.isfinite(command.forward) and abs(command.forward) <= 1.0
        assert math.isfinite(command.lateral) and abs(command.lateral) <= 1.0
        if not command.ok:
            assert command.reason and (command.forward, command.lateral) == (0.0, 0.0)
            assert not command.is_enabled and not command.is_neutral
        if not (isinstance(forward, float) and isinstance(lateral, float)
                and math.isfinite(forward) and math.isfinite(lateral)):
            assert not command.ok


wrenches = st.one_of(st.lists(values, min_size=3, max_size=3),
                     st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
                     st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3),
                     st.lists(values, min_size=0, max_size=5), st.just("x"), st.none())


@FUZZ
@given(st.lists(st.tuples(shaper_offsets, wrenches, st.integers(1, 100 * MS)),
                min_size=1, max_size=60))
def test_wrench_shaping_never_raises_and_outputs_finite_bounded_wrench(samples):
    params = WrenchShaperParameters()
    shaper = WrenchShaper(params)
    now_ns = 10 * S
    while not shaper.is_tared:  # hands off first, so that bad samples meet a live shaper
        now_ns += 10 * MS
        shaper.update((0.0, 0.0, 0.0), stamp_ns=now_ns, now_ns=now_ns)
    # No output beyond what the sensor can measure, moved to the handle (r x F), plus the
    # tremor filter's step overshoot (4.3 % for a 2nd-order Butterworth; 10 % allowed).
    offset_m = math.dist(params.sensor_position_m, params.handle_position_m)
    force_bound = 1.1 * math.sqrt(2.0) * params.sensor_force_range_n
    torque_bound = 1.1 * params.sensor_torque_range_nm + offset_m * force_bound
    for offset, wrench, advance_ns in samples:
        now_ns += advance_ns
        shaped = shaper.update(wrench, stamp_ns=now_ns + offset, now_ns=now_ns)
        output = np.asarray(shaped.wrench_in_base, dtype=float)
        assert output.shape == (3,) and np.all(np.isfinite(output)), shaped
        assert math.hypot(output[0], output[1]) <= force_bound + TOLERANCE
        assert abs(output[2]) <= torque_bound + TOLERANCE
        assert np.all(np.isfinite(shaped.bias_in_sensor))
        if not shaped.ok:
            assert shaped.reason and not np.any(output)
