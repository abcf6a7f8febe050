"""The wheelchair's lag compensation: the analytic turn acceleration, its saturation, tau = 0."""

import dataclasses
import math

import numpy as np
import pytest

from epc_ros.core.control.controller import (
    ControllerParameters,
    ElasticPathController,
    IntentSample,
    PoseSample,
)
from epc_ros.core.control.path_following import LimitFlag, frenet_state
from epc_ros.core.control.wheelchair_control import (
    DriveParameters,
    WheelchairControlParameters,
    compensate_drive_lag,
    wheelchair_law,
)
from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
from epc_ros.core.geometry.path_geometry import SineWave, StraightLine

GAINS = WheelchairControlParameters(k_p=4.0, k_v=4.0)
GEOMETRY = WheelchairGeometry()
DRIVE = DriveParameters()
SINE = SineWave(amplitude_m=0.5, wavelength_m=8.0, length_x_m=16.0)


def _curvature_acceleration(path, s_m: float, step: float = 1e-3) -> float:
    ahead = path.sample(s_m + step).curvature_rate_per_m2
    behind = path.sample(s_m - step).curvature_rate_per_m2
    return (float(ahead) - float(behind)) / (2.0 * step)


def _law(path, pose, v):
    state = frenet_state(path, float(pose[0]), float(pose[1]), float(pose[2]))
    return state, wheelchair_law(state, v, 0.0, 0.0, GAINS)


@pytest.mark.parametrize("path, pose", [
    (StraightLine(length_m=20.0), (0.0, 0.3, 0.6)),
    (SINE, (0.5, 0.1, 0.9)),
    (SINE, (2.0, 0.45, 0.3)),
    (SINE, (3.0, 0.2, -0.5)),
])
@pytest.mark.parametrize("accel", [0.0, 0.4])
def test_turn_acceleration_is_the_time_derivative_of_the_law_along_the_motion(path, pose, accel):
    # d/dt w_d(pose(t), v(t)) along the unicycle moving under w = w_d, by a central
    # difference over +-1e-5 s (the test's check; the controller never differences).
    v = 0.5
    pose = np.array(pose, dtype=float)
    state, command = _law(path, pose, v)
    assert command.limits == 0
    lead = compensate_drive_lag(
        state, command, speed_mps=v, acceleration_mps2=accel, alpha=0.0,
        curvature_acceleration_per_m3=_curvature_acceleration(path, float(state.s_m)),
        params=GAINS, drive=DRIVE, geometry=GEOMETRY)
    rate = np.array([v * math.cos(pose[2]), v * math.sin(pose[2]),
                     float(command.turn_rate_rad_s)])
    step = 1e-5
    ahead = float(_law(path, pose + step * rate, v + step * accel)[1].turn_rate_rad_s)
    behind = float(_law(path, pose - step * rate, v - step * accel)[1].turn_rate_rad_s)
    numerical = (ahead - behind) / (2.0 * step)
    assert lead.turn_acceleration_rad_s2 == pytest.approx(numerical, rel=1e-6, abs=1e-7)
    assert lead.limits == 0
    assert lead.turn_rate_rad_s == pytest.approx(
        float(command.turn_rate_rad_s) + DRIVE.time_constant_s * numerical, rel=1e-6)


def test_lead_saturates_at_the_wheel_acceleration_limit_and_says_so():
    path = StraightLine(length_m=20.0)
    state, command = _law(path, (0.0, 0.0, 0.7), 0.8)
    free = compensate_drive_lag(state, command, speed_mps=0.8, acceleration_mps2=0.0, alpha=0.0,
                                curvature_acceleration_per_m3=0.0, params=GAINS, drive=DRIVE,
                                geometry=GEOMETRY)
    tight = dataclasses.replace(DRIVE, max_wheel_acceleration_rad_per_s2=0.5)
    limited = compensate_drive_lag(state, command, speed_mps=0.8, acceleration_mps2=0.02,
                                   alpha=0.0, curvature_acceleration_per_m3=0.0, params=GAINS,
                                   drive=tight, geometry=GEOMETRY)
    assert free.limits == 0
    assert limited.limits == LimitFlag.DRIVE_ACCELERATION
    reachable = 2.0 * (0.5 * GEOMETRY.wheel_radius_m - 0.02) / GEOMETRY.track_width_m
    lead = (limited.turn_rate_rad_s - float(command.turn_rate_rad_s)) / tight.time_constant_s
    assert abs(lead) == pytest.approx(reachable)
    assert abs(free.turn_acceleration_rad_s2) > reachable


def test_no_turn_lead_where_the_linearizing_law_does_not_command_the_turn():
    path = StraightLine(length_m=20.0)
    state, command = _law(path, (0.0, 0.0, 1.5), 0.8)  # cos(theta) < min_authority_cos
    assert command.limits & LimitFlag.NO_AUTHORITY
    lead = compensate_drive_lag(state, command, speed_mps=0.8, acceleration_mps2=0.3, alpha=0.0,
                                curvature_acceleration_per_m3=0.0, params=GAINS, drive=DRIVE,
                                geometry=GEOMETRY)
    assert lead.turn_rate_rad_s == command.turn_rate_rad_s
    assert lead.limits == 0


def _ticks(controller, count=400):
    outputs = []
    pose = (0.0, 0.0, math.pi / 4)
    for index in range(count):
        now = index * 10_000_000
        demand = 0.0 if index < 20 else 1.0
        out = controller.step(now, PoseSample(now, *pose, 0.0),
                              IntentSample(now, demand, demand, 0.0, 0.0, True))
        outputs.append(out)
        # A crude unicycle under the command, enough to move the state around.
        x, y, yaw = pose
        pose = (x + 0.01 * out.speed_mps * math.cos(yaw), y + 0.01 * out.speed_mps * math.sin(yaw),
                yaw + 0.01 * out.turn_rate_rad_s)
    return outputs


def test_with_tau_zero_the_controller_commands_the_law_bit_for_bit():
    params = ControllerParameters(max_speed_mps=0.8)
    controller = ElasticPathController(params, wheelchair=GAINS, path=SINE,
                                       drive=DriveParameters(time_constant_s=0.0))
    pose = (0.0, 0.0, math.pi / 4)
    hint = None
    moving = 0
    for index in range(300):
        now = index * 10_000_000
        demand = 0.0 if index < 20 else 1.0
        out = controller.step(now, PoseSample(now, *pose, 0.0),
                              IntentSample(now, demand, demand, 0.0, 0.0, True))
        state = frenet_state(SINE, *pose, s_hint_m=hint)
        hint = float(state.s_m)
        if out.speed_mps > 0.0:
            moving += 1
            expected = wheelchair_law(state, out.speed_mps, out.normal_input,
                                      out.alpha_translation, GAINS)
            assert out.turn_rate_rad_s == float(expected.turn_rate_rad_s)
            assert out.u_y == float(expected.u)
        x, y, yaw = pose
        pose = (x + 0.01 * out.speed_mps * math.cos(yaw), y + 0.01 * out.speed_mps * math.sin(yaw),
                yaw + 0.01 * out.turn_rate_rad_s)
    assert moving > 200


def test_compensation_keeps_the_speed_command_and_leads_the_turn():
    params = ControllerParameters(max_speed_mps=0.8)
    path = StraightLine(length_m=20.0)
    plain = _ticks(ElasticPathController(params, wheelchair=GAINS, path=path,
                                         drive=DriveParameters(time_constant_s=0.0)))
    lead = _ticks(ElasticPathController(params, wheelchair=GAINS, path=path))
    assert [o.speed_mps for o in plain[:25]] == [o.speed_mps for o in lead[:25]]
    assert any(a.turn_rate_rad_s != b.turn_rate_rad_s for a, b in zip(plain, lead))
    assert all(math.isfinite(o.turn_rate_rad_s) for o in lead)


def test_drive_parameters_are_validated():
    with pytest.raises(ValueError, match="time_constant_s"):
        DriveParameters(time_constant_s=-0.1)
    with pytest.raises(ValueError, match="max_wheel_acceleration_rad_per_s2"):
        DriveParameters(max_wheel_acceleration_rad_per_s2=0.0)


def test_the_controllers_curvature_table_gives_dg_ds():
    controller = ElasticPathController(ControllerParameters(), path=SINE)
    for s in (0.3, 2.0, 5.5, 9.1):
        assert controller._curvature_acceleration(s) == pytest.approx(
            _curvature_acceleration(SINE, s), rel=1e-3, abs=1e-4)


def test_the_command_hold_adds_half_a_period_to_the_lead():
    path = StraightLine(length_m=20.0)
    state, command = _law(path, (0.0, 0.05, 0.5), 0.6)
    arguments = dict(speed_mps=0.6, acceleration_mps2=0.1, alpha=0.0,
                     curvature_acceleration_per_m3=0.0, params=GAINS, drive=DRIVE,
                     geometry=GEOMETRY)
    tau_only = compensate_drive_lag(state, command, **arguments)
    held = compensate_drive_lag(state, command, hold_delay_s=0.005, **arguments)
    assert held.turn_acceleration_rad_s2 == tau_only.turn_acceleration_rad_s2 != 0.0
    assert held.turn_rate_rad_s == pytest.approx(
        float(command.turn_rate_rad_s) + (DRIVE.time_constant_s + 0.005)
        * tau_only.turn_acceleration_rad_s2, rel=1e-12)

