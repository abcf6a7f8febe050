"""The Scooter's free mode as a virtual caster (``free_mode.law: caster``).

The law (``epc_ros.core.control.free_mode``): the wheels allow the motion a free body damped
at the handle takes under the handle wrench, the direction of D^-1 W. First its equations
against their closed forms, then the closed loop: the bundled ``scooter_free/*`` scenarios
run in process (the lockstep graph's objects: the simulated person pushing and twisting the
handle, the F/T sensor, shaper, odometry, controller, driver, the plant with its viscous
tyres), each from rest with the wheels parallel, straight ahead. The figures are read off
the run by ``helpers.free_mode`` from the closed forms, not from the law's code.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epc_ros.core.control.controller import (
    ControllerParameters,
    ElasticPathController,
    IntentSample,
    Mode,
    PoseSample,
    ReasonCode,
    SteeringSample,
)
from epc_ros.core.control.free_mode import (
    FreeModeLaw,
    FreeModeParameters,
    caster_steering_target,
    free_body_twist,
)
from epc_ros.core.control.path_following import LimitFlag
from epc_ros.core.control.scooter_control import ScooterControlParameters, steer_toward
from epc_ros.core.geometry.path_geometry import StraightLine
from epc_ros.core.input.input_shaping import WrenchShaperParameters
from epc_ros.core.kinematics.scooter_geometry import (
    ScooterGeometry,
    icr_from_steering,
    icr_from_twist,
    motion_from_twist,
    steering_angles_from_motion,
    twist_from_motion,
)
from epc_ros.core.sim.plant_models import ScooterPlantParameters
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.tools.in_process import run_in_process
from epc_ros.tools.sim import resolve_scenario

from helpers import free_mode as measure

pytestmark = [pytest.mark.timeout(300), pytest.mark.long_closed_loop]

FREE = FreeModeParameters()
"""The scenarios run the defaults (config/scooter.yaml names only the law)."""
SCOOTER = ScooterControlParameters()
GEOMETRY = ScooterGeometry()
POSITIONS = GEOMETRY.steering_wheel_positions()
HANDLE = np.asarray(FREE.handle_position_m)
REACH_BOUND_S = math.pi / GEOMETRY.steering_rate_limit_rad_per_s
"""The issue's bound on the time from rest to the wrench's direction: pi / rate limit."""
AXLE_TOLERANCE_RAD = math.radians(0.5)
"""Reached: every wheel's axle within this of the intent's (and it stays so)."""
PERIOD_S = 0.01


# -- the law's equations ---------------------------------------------------------------------
WRENCHES = [(0.0, 0.0, 8.0), (0.0, 0.0, -3.0), (20.0, 0.0, 0.0), (-12.0, 9.0, 0.0),
            (30.0, 0.0, 6.0), (15.0, -10.0, -4.0), (-8.0, 20.0, 2.0), (3.0, 2.0, 9.0)]


@pytest.mark.parametrize("wrench", WRENCHES)
def test_the_free_body_twist_has_its_icr_where_the_closed_form_puts_it(wrench):
    twist = free_body_twist(*wrench, FREE)
    icr = icr_from_twist(twist)
    expected = measure.expected_icr(wrench, FREE)
    if expected is None:  # no torque: a translation along F
        assert icr is None
        force = np.asarray(wrench[:2])
        assert_allclose(twist[:2] / np.linalg.norm(twist[:2]), force / np.linalg.norm(force))
    else:
        assert_allclose(icr, expected, atol=1e-12)
    assert_allclose(twist, measure.expected_twist(wrench, FREE), atol=1e-15)


def test_a_pure_torque_turns_about_the_handle_and_a_small_force_does_not_move_it():
    for lean in ((0.0, 0.0), (3.0, -2.0), (0.0, 4.99)):
        icr = icr_from_twist(free_body_twist(*lean, 8.0, FREE))
        assert_allclose(icr, HANDLE, atol=1e-15)


def test_the_thresholds_are_continuous_and_hold_the_direction():
    below = free_body_twist(4.999, 0.0, 0.499, FREE)
    assert not np.any(below)
    just_above = free_body_twist(5.001, 0.0, 0.0, FREE)
    assert 0.0 < just_above[0] < 1e-4 and just_above[1] == just_above[2] == 0.0
    twist = free_body_twist(30.0, 40.0, 0.0, FREE)  # |F| 50 N -> 45 N, same direction
    assert_allclose(twist[:2], np.array([27.0, 36.0]) / FREE.translational_damping_n_s_per_m)


@pytest.mark.parametrize("wrench", [w for w in WRENCHES if w[2] != 0.0])
def test_the_steering_puts_every_axle_through_the_free_body_icr(wrench):
    """The chain the controller and driver run: D^-1 W -> (phi, sigma) -> wheel angles."""
    target = caster_steering_target(
        free_body_twist(*wrench, FREE), reference_angle_rad=0.3,
        max_front_wheel_angle_rad=SCOOTER.max_front_wheel_angle_rad,
        max_curvature_per_m=SCOOTER.max_curvature_per_m)
    assert target is not None
    phi, sigma, clipped = target
    expected = measure.expected_icr(wrench, FREE)
    assert not clipped
    assert abs(phi) <= SCOOTER.max_front_wheel_angle_rad
    angles = steering_angles_from_motion(phi, sigma, POSITIONS, np.zeros(3),
                                         angle_limit_rad=GEOMETRY.max_steering_angle_rad)
    icr = icr_from_steering(angles, POSITIONS)
    assert icr.inconsistency < 1e-9 and icr.residual_m < 1e-9
    assert_allclose(icr.point_m, expected, atol=1e-9)


def test_the_target_keeps_the_axle_nearest_the_wheel_and_within_its_limits():
    twist = free_body_twist(-20.0, 0.0, 0.0, FREE)  # pulled back: the same axle as forward
    phi, sigma, _ = caster_steering_target(twist, reference_angle_rad=0.1,
                                           max_front_wheel_angle_rad=2.0,
                                           max_curvature_per_m=2.0)
    assert (phi, sigma) == (0.0, 0.0)
    # Nearest the reference 1.9 would be 2.5 rad, beyond the 2 rad limit: the other one.
    twist = twist_from_motion(2.5, 0.4, 1.0)
    phi, sigma, _ = caster_steering_target(twist, reference_angle_rad=1.9,
                                           max_front_wheel_angle_rad=2.0,
                                           max_curvature_per_m=2.0)
    assert phi == pytest.approx(2.5 - math.pi) and sigma == pytest.approx(-0.4)
    # A rotation about M itself (sigma infinite) is held with its ICR 1 / max_curvature off.
    phi, sigma, clipped = caster_steering_target(np.array([0.0, 0.0, 1.0]),
                                                 reference_angle_rad=0.2,
                                                 max_front_wheel_angle_rad=2.0,
                                                 max_curvature_per_m=2.0)
    assert phi == 0.2
    assert clipped and abs(sigma) == 2.0
    assert caster_steering_target(np.zeros(3), reference_angle_rad=0.0,
                                  max_front_wheel_angle_rad=2.0,
                                  max_curvature_per_m=2.0) is None


@pytest.mark.parametrize("phi,sigma", [(0.0, 0.0), (0.7, -0.3), (-2.9, 1.2), (1.5, 0.0)])
def test_motion_from_twist_inverts_twist_from_motion(phi, sigma):
    found, curvature, _ = motion_from_twist(twist_from_motion(phi, sigma, 0.8),
                                            reference_angle_rad=phi + 0.4)
    assert found == pytest.approx(phi, abs=1e-12) and curvature == pytest.approx(sigma)
    flipped, curvature, _ = motion_from_twist(twist_from_motion(phi, sigma, 0.8),
                                              reference_angle_rad=phi + math.pi - 0.2)
    assert flipped == pytest.approx(phi + math.pi) and curvature == pytest.approx(-sigma)


def test_steer_toward_moves_phi_and_sigma_by_the_same_fraction_within_the_rate_limits():
    # phi needs 1.5 rad at 3 rad/s: 2 % of the way per 10 ms tick, so sigma moves 2 % too
    # (alone at 5 /(m s) it would take 10 %, and arrive first).
    angle, curvature, limits = steer_toward(0.0, 0.0, 1.5, 0.9, PERIOD_S, SCOOTER)
    fraction = SCOOTER.max_front_wheel_rate_rad_s * PERIOD_S / 1.5
    assert (angle, curvature) == pytest.approx((1.5 * fraction, 0.9 * fraction))
    assert limits & int(LimitFlag.STEERING_RATE)
    angle, curvature, limits = steer_toward(0.5, 0.2, 0.1, 1.2, PERIOD_S, SCOOTER)
    fraction = SCOOTER.max_curvature_rate_per_m_s * PERIOD_S / 1.0  # sigma binds here
    assert (angle, curvature) == pytest.approx((0.5 - 0.4 * fraction, 0.2 + fraction))
    angle, curvature, limits = steer_toward(0.5, 0.2, 0.51, 0.22, PERIOD_S, SCOOTER)
    assert (angle, curvature) == pytest.approx((0.51, 0.22)) and limits == 0


# -- parameters and the switching rule -------------------------------------------------------
def test_an_unknown_law_is_refused_with_the_allowed_values():
    with pytest.raises(ValueError, match=r"law.*'caster', 'translation'.*'glide'"):
        FreeModeParameters(law="glide")
    with pytest.raises(ValueError, match="translational_damping_n_s_per_m"):
        FreeModeParameters(translational_damping_n_s_per_m=0.0)
    with pytest.raises(ValueError, match="handle_position_m"):
        FreeModeParameters(handle_position_m=(1.0,))
    assert FreeModeParameters().law is FreeModeLaw.CASTER


def test_the_handle_is_where_the_input_and_the_plant_put_it():
    assert FREE.handle_position_m == WrenchShaperParameters().handle_position_m
    assert FREE.handle_position_m == ScooterPlantParameters().handle_position_m


def _free_controller(**free) -> ElasticPathController:
    return ElasticPathController(ControllerParameters(vehicle="scooter", start_in_manual=True),
                                 free_mode=FreeModeParameters(**free),
                                 path=StraightLine(length_m=50.0))


def _tick(controller, k, intent, steering=(0.0, 0.0)):
    now = k * 10_000_000
    return controller.step(now, PoseSample(now, 0.01 * k, 0.0, 0.0, 0.5),
                           dataclasses.replace(intent, stamp_ns=now),
                           SteeringSample(now, *steering))


def test_a_law_switch_while_moving_waits_for_neutral_and_a_twist_is_not_neutral():
    controller = _free_controller()
    neutral = IntentSample(0, 0.0, 0.0, 0.0, 0.0, True)
    twisting = IntentSample(0, 0.0, 0.0, 0.0, 6.0, True)
    pushing = IntentSample(0, 20.0, 20.0, 0.0, 0.0, True)
    assert _tick(controller, 0, twisting).reason_code is ReasonCode.WAITING_FOR_NEUTRAL
    assert _tick(controller, 1, neutral).mode is Mode.MANUAL
    assert _tick(controller, 2, pushing).mode is Mode.MANUAL
    controller.update_parameters(free_mode=FreeModeParameters(law="translation"))
    stopped = _tick(controller, 3, pushing)
    assert (stopped.mode, stopped.reason_code) == (Mode.STOPPED, ReasonCode.WAITING_FOR_NEUTRAL)
    _tick(controller, 4, neutral)
    assert _tick(controller, 5, pushing).mode is Mode.MANUAL
    # A new damping is no new law: the wheels just turn toward the new direction.
    controller.update_parameters(free_mode=FreeModeParameters(
        law="translation", rotational_damping_n_m_s_per_rad=20.0))
    assert _tick(controller, 6, pushing).mode is Mode.MANUAL


def test_hands_off_the_wheels_hold_and_out_of_a_splay_they_rest_straight_ahead():
    controller = _free_controller()
    neutral = IntentSample(0, 0.0, 0.0, 0.0, 0.0, True)
    held = _tick(controller, 0, neutral, steering=(0.4, 0.3))
    assert (held.front_wheel_angle_rad, held.curvature_command_per_m) == (0.4, 0.3)
    splayed = controller.step(10_000_000, PoseSample(10_000_000, 0.0, 0.0, 0.0, 0.0),
                              dataclasses.replace(neutral, stamp_ns=10_000_000),
                              SteeringSample(10_000_000, -1.2, 0.1, inconsistency=0.9))
    assert (splayed.front_wheel_angle_rad, splayed.curvature_command_per_m) == (0.0, 0.0)


def test_the_translation_law_is_the_free_mode_as_it_was():
    controller = _free_controller(law="translation")
    _tick(controller, 0, IntentSample(0, 0.0, 0.0, 0.0, 0.0, True))
    output = _tick(controller, 1, IntentSample(0, 10.0, 10.0, 10.0, 8.0, True),
                   steering=(0.0, 0.0))
    assert output.front_wheel_angle_rad == pytest.approx(math.pi / 4)
    assert output.curvature_command_per_m == 0.0


# -- the closed loop on the plant ------------------------------------------------------------
def _run(name: str, **controller) -> measure.FreeModeRun:
    scenario_file = resolve_scenario(f"scooter_free/{name}")
    scenario = load_scenario(scenario_file)
    if controller:
        scenario = dataclasses.replace(scenario, parameters={
            **scenario.parameters,
            "controller": {**scenario.parameters_for("controller"), **controller}})
    return measure.from_in_process(run_in_process(scenario_file, scenario=scenario))


@pytest.fixture(scope="module")
def torque():
    return _run("torque")


@pytest.fixture(scope="module")
def force():
    return _run("force")


@pytest.fixture(scope="module")
def combined():
    return _run("combined")


def _reach_s(run) -> tuple[int, int, float]:
    onset = measure.onset_index(run, FREE)
    reach = measure.reach_index(run, FREE, AXLE_TOLERANCE_RAD)
    return onset, reach, float(run.time_s[reach] - run.time_s[onset])


def _assert_one_icr_and_rate_limits_from(run, start: int) -> None:
    """From ``start`` on, at every step: the plant's wheels admit one rigid motion to 1e-9,
    no wheel's command moved by more than the motor's rate in a step, and the motors
    reached every command (the plant limits each wheel on its own: a command beyond the
    rate would leave that wheel behind, off the others' ICR)."""
    assert float(np.max(measure.inconsistency(run)[start:])) < 1e-9
    command_step, behind = measure.motor_steps_rad(run, start)
    assert command_step <= GEOMETRY.steering_rate_limit_rad_per_s * PERIOD_S + 1e-12
    assert behind < 1e-12, behind


def test_from_rest_the_wheels_are_parallel_straight_ahead_and_consistent(torque, force,
                                                                        combined):
    for run in (torque, force, combined):
        onset = measure.onset_index(run, FREE)
        assert run.time_s[onset] >= 1.0  # the person starts after the start delay
        assert_allclose(run.steering_rad[onset], 0.0, atol=1e-12)
        assert np.all(np.abs(run.truth_twist[onset - 1]) < 1e-6)  # at rest


def test_a_pure_torque_turns_the_scooter_about_the_handle(torque):
    run = torque
    onset, reach, reach_s = _reach_s(run)
    assert reach_s < REACH_BOUND_S, reach_s
    # The lean on the handle is there, below the force threshold.
    lean = np.hypot(run.intent[onset:, 0], run.intent[onset:, 1])
    assert 2.0 < float(np.median(lean)) and float(np.max(lean)) < FREE.force_threshold_n
    after = range(reach + 1, len(run.time_s))
    # Arrived (the last second): the wheels' axles meet at the handle.
    arrived = np.array([measure.wheel_icr(angles) for angles in run.steering_rad[-100:]])
    assert float(np.max(np.linalg.norm(arrived - HANDLE, axis=1))) < 1e-9
    turning = [k for k in after if abs(run.truth_twist[k, 2]) > 0.02]
    assert len(turning) > 100
    distance = [float(np.linalg.norm(measure.true_icr(run, k) - HANDLE)) for k in turning]
    assert max(distance) < 0.05, max(distance)
    assert run.yaw_rad[-1] - run.yaw_rad[onset] > math.radians(5.0)
    _assert_one_icr_and_rate_limits_from(run, onset)


def test_the_translation_law_would_fail_the_torque_test():
    """The same person under ``free_mode.law: translation``: the wheels stay parallel, the
    twist turns the Scooter only by the tyres' slip, about no point near the handle."""
    run = _run("torque", **{"free_mode.law": "translation"})
    onset = measure.onset_index(run, FREE)
    assert measure.wheel_icr(run.steering_rad[-1]) is None
    assert run.yaw_rad[-1] - run.yaw_rad[onset] < math.radians(2.0)


def test_a_pure_force_translates_the_scooter(force):
    run = force
    onset, reach, reach_s = _reach_s(run)
    assert reach_s < REACH_BOUND_S, reach_s
    assert float(np.max(np.abs(run.intent[onset:, 2]))) < FREE.torque_threshold_nm
    later = range(onset, len(run.time_s))
    assert max(abs(float(run.command[k, 1])) for k in later) < 0.01
    assert max(abs(measure.wheel_curvature_per_m(run, k)) for k in later) < 0.01
    # The true motion, sigma = omega / |v_M|, at a walking pace: the tyres' slip under the
    # lateral push's moment about the centre of mass turns the Scooter at about 0.004 rad/s
    # whatever its speed (sigma 0.01 /m at 0.42 m/s, README "Free mode").
    speed = np.hypot(run.truth_twist[:, 0], run.truth_twist[:, 1])
    moving = [k for k in range(reach, len(run.time_s)) if speed[k] > 0.5]
    assert len(moving) > 50
    sigma = [abs(float(run.truth_twist[k, 2] / speed[k])) for k in moving]
    assert max(sigma) < 0.01, max(sigma)
    heading = [math.atan2(run.truth_twist[k, 1], run.truth_twist[k, 0]) for k in moving]
    wheels = [float(run.steering_rad[k, 0]) for k in moving]
    assert max(abs(a - b) for a, b in zip(heading, wheels)) < math.radians(1.0)
    assert math.hypot(run.x_m[-1] - run.x_m[onset], run.y_m[-1] - run.y_m[onset]) > 0.5
    assert abs(run.yaw_rad[-1] - run.yaw_rad[onset]) < math.radians(1.0)
    _assert_one_icr_and_rate_limits_from(run, onset)


def test_a_push_and_a_twist_turn_it_about_a_point_between(combined):
    run = combined
    onset, reach, reach_s = _reach_s(run)
    assert reach_s < REACH_BOUND_S, reach_s
    wheel_errors, true_errors, distances = [], [], []
    # The true motion follows the wheels' ICR within a tenth of a second (inertia).
    settled = reach + round(0.1 / PERIOD_S)
    for k in range(reach + 1, len(run.time_s)):
        expected = measure.expected_icr(run.intent[k - 1], FREE)
        force = np.asarray(measure.effective_wrench(run.intent[k - 1], FREE)[:2])
        along = force / np.linalg.norm(force)
        normal = np.array([-along[1], along[0]])  # z x F, the side a CCW twist turns to
        wheel = measure.wheel_icr(run.steering_rad[k])
        # On the line through the handle normal to the push.
        assert abs(float(np.dot(wheel - HANDLE, along))) < 0.02
        wheel_errors.append(float(np.linalg.norm(wheel - expected)))
        distances.append(float(np.dot(wheel - HANDLE, normal)))
        if k >= settled:
            true_errors.append(float(np.linalg.norm(measure.true_icr(run, k) - expected)))
    assert max(wheel_errors) < 0.02, max(wheel_errors)
    assert len(true_errors) > 100 and max(true_errors) < 0.05, max(true_errors)
    # Between the pure torque's ICR (the handle) and the pure push's (at infinity).
    assert 0.1 < min(distances) and max(distances) < 2.0, (min(distances), max(distances))
    _assert_one_icr_and_rate_limits_from(run, onset)
