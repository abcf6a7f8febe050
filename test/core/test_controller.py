"""The controller's tick logic: arming, faults, safe stops, limits, modes."""

import math

import pytest

from epc_ros.core.control.controller import (
    ControllerParameters,
    ElasticPathController,
    IntentSample,
    Mode,
    PoseSample,
    ReasonCode,
    SteeringSample,
)
from epc_ros.core.control.elastic import ElasticParameters
from epc_ros.core.control.path_following import LimitFlag
from epc_ros.core.geometry.path_geometry import Circle, StraightLine

MS = 1_000_000
JOYSTICK = ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0, max_distance_m=10.0)


def wheelchair(path=None, **changes):
    return ElasticPathController(ControllerParameters(**changes), elastic_translation=JOYSTICK,
                                 path=path or StraightLine(length_m=20.0))


def pose(t_ns, x=1.0, y=0.0, yaw=0.0, v=0.0):
    return PoseSample(stamp_ns=t_ns, x_m=x, y_m=y, yaw_rad=yaw, speed_mps=v)


def intent(t_ns, forward=0.0, lateral=0.0, enabled=True):
    return IntentSample(stamp_ns=t_ns, speed_demand=forward, force_x=forward, force_y=lateral,
                        torque_z=0.0, enabled=enabled)


def drive(controller, ticks, *, forward=1.0, lateral=0.0, start_ns=0):
    output = None
    for k in range(ticks):
        t = start_ns + k * 10 * MS
        output = controller.step(t, pose(t), intent(t, forward, lateral))
    return output


def test_a_deflected_joystick_at_start_up_does_nothing():
    controller = wheelchair()
    output = drive(controller, 100, forward=1.0)
    assert output.mode is Mode.STOPPED and output.speed_mps == 0.0
    assert "neutral" in output.fault_reason
    # Neutral once, then the same deflection drives.
    controller.step(1_000 * MS, pose(1_000 * MS), intent(1_000 * MS))
    output = drive(controller, 50, forward=1.0, start_ns=1_010 * MS)
    assert output.mode is Mode.GUIDED and output.speed_mps > 0.2


def test_inputs_not_yet_received_are_waits_and_lost_ones_faults():
    """Before its first pose or intent the controller waits (STOPPED, braking, as at any
    stop): a realtime graph ticks between the two at start-up and nothing has failed. Once
    an input has come, a tick without it (or with it stale) is a FAULT."""
    controller = wheelchair()
    waiting = [controller.step(0, None, None), controller.step(10 * MS, pose(10 * MS), None)]
    assert [(o.mode, o.reason_code, o.fault_reason) for o in waiting] == [
        (Mode.STOPPED, ReasonCode.NO_POSE, "waiting for the first pose"),
        (Mode.STOPPED, ReasonCode.NO_INTENT, "waiting for the first user intent")]
    assert all(o.speed_mps == 0.0 for o in waiting)
    assert controller.step(20 * MS, pose(20 * MS), intent(20 * MS)).mode is Mode.GUIDED
    lost = controller.step(30 * MS, pose(30 * MS), None)
    assert (lost.mode, lost.fault_reason) == (Mode.FAULT, "user intent missing")
    stale = controller.step(1_000 * MS, pose(1_000 * MS), intent(20 * MS))
    assert stale.mode is Mode.FAULT and stale.reason_code is ReasonCode.INTENT_STALE
    controller.set_path(None)
    no_path = controller.step(1_010 * MS, pose(1_010 * MS), intent(1_010 * MS))
    assert (no_path.mode, no_path.fault_reason) == (Mode.FAULT, "no guiding path")


@pytest.mark.parametrize("stale", ["pose", "intent"])
def test_stale_input_brakes_to_a_stop_by_timeout_plus_v_over_a_max(stale):
    params = ControllerParameters()
    controller = wheelchair()
    controller.step(0, pose(0), intent(0))
    output = drive(controller, 300, forward=1.0, start_ns=10 * MS)   # up to full speed
    speed = output.speed_mps
    assert speed == pytest.approx(params.max_speed_mps)
    last_fresh = 3_000 * MS
    t = last_fresh
    stopped_at = None
    while t < last_fresh + 5_000 * MS:
        t += 10 * MS
        fresh_pose = pose(last_fresh if stale == "pose" else t)
        fresh_intent = intent(last_fresh if stale == "intent" else t, 1.0)
        output = controller.step(t, fresh_pose, fresh_intent)
        if output.speed_mps == 0.0 and stopped_at is None:
            stopped_at = t
    assert output.mode is Mode.FAULT and "stale" in output.fault_reason
    bound_ns = (params.intent_timeout_s + speed / params.max_deceleration_mps2) * 1e9
    assert stopped_at - last_fresh <= bound_ns + 20 * MS


def test_recovery_after_a_fault_needs_a_neutral_input_again():
    controller = wheelchair()
    controller.step(0, pose(0), intent(0))
    drive(controller, 50, start_ns=10 * MS)
    controller.step(2_000 * MS, pose(2_000 * MS), None)            # fault
    output = drive(controller, 50, forward=1.0, start_ns=2_010 * MS)
    assert output.mode is Mode.STOPPED and "neutral" in output.fault_reason


def test_non_finite_intent_is_a_fault():
    controller = wheelchair()
    output = controller.step(0, pose(0), intent(0, forward=math.nan))
    assert output.mode is Mode.FAULT and "finite" in output.fault_reason


def test_lock_stops_until_released():
    controller = wheelchair()
    controller.step(0, pose(0), intent(0))
    drive(controller, 100, start_ns=10 * MS)
    controller.locked = True
    output = drive(controller, 200, start_ns=1_010 * MS)
    assert output.mode is Mode.STOPPED and output.fault_reason == "locked"
    assert output.speed_mps == 0.0
    controller.locked = False
    output = drive(controller, 50, start_ns=3_010 * MS)
    assert output.mode is Mode.GUIDED and output.speed_mps > 0.0


def test_speed_slows_for_curvature_and_before_the_end_of_an_open_path():
    controller = wheelchair(Circle(center_xy=(0.0, 1.0), radius_m=1.0,
                                   start_angle_rad=-math.pi / 2))
    controller.step(0, pose(0, x=0.0), intent(0))
    output = None
    for k in range(1, 400):
        t = k * 10 * MS
        output = controller.step(t, pose(t, x=0.0), intent(t, 1.0))
    limit = math.sqrt(ControllerParameters().max_path_lateral_acceleration_mps2 / 1.0)
    assert output.speed_mps == pytest.approx(limit, rel=1e-6)
    assert output.limits & LimitFlag.SPEED

    controller = wheelchair(StraightLine(length_m=20.0))
    controller.step(0, pose(0, x=19.9), intent(0))
    output = drive_at(controller, 19.9, 100)
    assert output.speed_mps <= math.sqrt(2 * 1.2 * 0.05) + 1e-9
    output = controller.step(2_000 * MS, pose(2_000 * MS, x=20.5), intent(2_000 * MS, 1.0))
    assert output.end_of_path


def drive_at(controller, x, ticks):
    output = None
    for k in range(1, ticks):
        t = k * 10 * MS
        output = controller.step(t, pose(t, x=x), intent(t, 1.0))
    return output


def test_pushing_the_joystick_sideways_is_elastic_mode():
    controller = wheelchair()
    controller.step(0, pose(0), intent(0))
    output = drive(controller, 50, forward=1.0, lateral=0.6, start_ns=10 * MS)
    assert output.mode is Mode.ELASTIC and output.alpha_translation > 0.0
    assert output.turn_rate_rad_s > 0.0


def test_manual_mode_gives_direct_control():
    controller = wheelchair()
    controller.step(0, pose(0), intent(0))
    controller.manual = True
    output = drive(controller, 100, forward=0.5, lateral=-1.0, start_ns=10 * MS)
    assert output.mode is Mode.MANUAL
    full_turn = ControllerParameters().manual_max_turn_rate_rad_s
    assert output.turn_rate_rad_s == pytest.approx(-full_turn)
    assert output.speed_mps == pytest.approx(0.5)


def test_scooter_holds_steering_on_fault_and_splays_when_stopped():
    controller = ElasticPathController(ControllerParameters(vehicle="scooter"),
                                       path=StraightLine(length_m=10.0))
    steering = SteeringSample(stamp_ns=0, front_wheel_angle_rad=0.3, curvature_per_m=0.1)
    no_pose = controller.step(0, None, intent(0), steering)
    assert no_pose.mode is Mode.STOPPED and not no_pose.immobilize  # nothing seen to brake
    assert no_pose.reason_code is ReasonCode.NO_POSE and no_pose.splay_fraction == 0.0
    assert no_pose.front_wheel_angle_rad == 0.3
    assert no_pose.curvature_command_per_m == 0.1
    waiting = controller.step(10 * MS, pose(10 * MS), intent(10 * MS, forward=20.0), steering)
    assert waiting.mode is Mode.STOPPED and waiting.immobilize  # at rest: the full splay
    fault = controller.step(1_000 * MS, pose(0), intent(1_000 * MS), steering)
    # A stop under way keeps the splay it has on a FAULT: no more, no less.
    assert fault.mode is Mode.FAULT and fault.immobilize and fault.splay_fraction == 1.0
    assert fault.front_wheel_angle_rad == 0.3 and fault.curvature_command_per_m == 0.1
    missing = controller.step(1_000 * MS, pose(1_000 * MS), intent(1_000 * MS), None)
    assert missing.mode is Mode.FAULT and "steering" in missing.fault_reason


def test_a_respawned_scooter_controller_stops_a_rolling_scooter_graded_before_any_intent():
    """A controller restarted under a rolling Scooter sees poses before the input node's
    next intent: it waits (STOPPED), and its stop is graded on those poses, the splay rising
    from none rather than all at once (which stops M within centimetres at ~0.4 g)."""
    controller = ElasticPathController(ControllerParameters(vehicle="scooter"),
                                       path=StraightLine(length_m=10.0))
    fractions = []
    for tick in range(30):
        t = tick * 10 * MS
        output = controller.step(t, pose(t, x=1.0 + 0.6 * t / 1e9, v=0.6), None,
                                 SteeringSample(t, 0.0, 0.0))
        assert (output.mode, output.reason_code) == (Mode.STOPPED, ReasonCode.NO_INTENT)
        fractions.append(output.splay_fraction)
    assert fractions[0] < 0.5 and max(fractions) > 0.0  # graded, and it does brake


def test_scooter_guided_tick_integrates_from_the_measured_steering():
    controller = ElasticPathController(ControllerParameters(vehicle="scooter"),
                                       path=StraightLine(length_m=10.0))
    steering = SteeringSample(stamp_ns=0, front_wheel_angle_rad=0.0, curvature_per_m=0.0)
    controller.step(0, pose(0, y=0.3, v=0.5), intent(0), steering)
    output = controller.step(10 * MS, pose(10 * MS, y=0.3, v=0.5), intent(10 * MS, 10.0),
                             SteeringSample(10 * MS, 0.0, 0.0))
    assert output.mode is Mode.GUIDED
    assert output.front_wheel_angle_rad < 0.0        # steer back toward the path (right)


def test_vehicle_is_read_only_at_run_time():
    controller = wheelchair()
    with pytest.raises(ValueError, match="read-only"):
        controller.update_parameters(params=ControllerParameters(vehicle="scooter"))
