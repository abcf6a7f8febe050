"""Fault schedules (file:line errors) and what each simulated fault does to a sample."""

import math

import pytest

from epc_ros.core.input.input_shaping import (
    JOY_AXIS_PLAUSIBLE_LIMIT,
    JoystickShaper,
    JoystickShaperParameters,
)
from epc_ros.core.rejection import RejectionKind
from epc_ros.core.sim.fault_injection import (
    WRONG_FRAME_ID,
    Fault,
    FaultInjectorParameters,
    FaultKind,
    FaultScheduleError,
    active_fault,
    faulted_axes,
    faulted_frame_id,
    faulted_positions,
    faulted_stamp_ns,
    faulted_values,
    load_fault_schedule,
    load_fault_schedule_yaml,
)

NS = 1_000_000_000

SCHEDULE = """\
faults:
  - {at_s: 11.0, kind: drop, topic: odom, duration_s: 0.6}
  - {at_s: 7.0, kind: nan, topic: joy, duration_s: 0.5}
  - {at_s: 20.0, kind: encoder_stuck, topic: joint_states, joint: glide_wheel_0,
     duration_s: 2.0}
  - {at_s: 30.0, kind: kill, node: controller, signal: SIGTERM}
  - {at_s: 31.0, kind: restart, node: controller, label: controller back}
"""


def test_a_schedule_loads_sorted_by_onset(tmp_path):
    path = tmp_path / "faults.yaml"
    path.write_text(SCHEDULE)
    faults = load_fault_schedule(path)
    assert [f.at_s for f in faults] == [7.0, 11.0, 20.0, 30.0, 31.0]
    assert faults[0] == Fault(at_s=7.0, kind=FaultKind.NAN, topic="joy", duration_s=0.5)
    assert faults[2].joint == "glide_wheel_0"
    assert (faults[3].node, faults[3].signal, faults[3].duration_s) == ("controller", "SIGTERM",
                                                                         0.0)
    assert faults[4].name == "controller back" and faults[1].name == "drop odom"


@pytest.mark.parametrize(("entry", "line", "message"), [
    ("{at_s: 1.0, kind: melt, topic: joy, duration_s: 1.0}", 3, "kind must be one of"),
    ("{at_s: 1.0, kind: encoder_stuck, topic: joy, duration_s: 1.0}", 3, "does not apply"),
    ("{at_s: 1.0, kind: nan, topic: joy}", 3, "needs 'duration_s'"),
    ("{at_s: 1.0, kind: nan, topic: cmd_vel, duration_s: 1.0}", 3, "topic must be one of"),
    ("{at_s: -1.0, kind: nan, topic: joy, duration_s: 1.0}", 3, "at_s must be >= 0"),
    ("{at_s: 1.0, kind: kill, topic: joy}", 3, "names a node"),
    ("{at_s: 1.0, kind: kill, node: driver, signal: SIGHUP}", 3, "signal must be one of"),
    ("{at_s: 1.0, kind: encoder_slip, topic: joint_states, duration_s: 1.0}", 3,
     "needs 'joint'"),
    ("{at_s: 1.0, kind: nan, topic: joy, duration_s: 1.0, colour: red}", 3, "unknown key"),
])
def test_a_bad_fault_is_reported_at_its_line(entry, line, message):
    text = f"faults:\n  - {{at_s: 0.5, kind: drop, topic: odom, duration_s: 1.0}}\n  - {entry}\n"
    with pytest.raises(FaultScheduleError, match=message) as caught:
        load_fault_schedule_yaml(text, filename="bad.yaml")
    assert str(caught.value).startswith(f"bad.yaml:{line}:")


def test_a_fault_is_active_over_its_window_only():
    fault = Fault(at_s=2.0, kind=FaultKind.DROP, topic="joy", duration_s=0.5)
    assert not fault.is_active(2 * NS - 1)
    assert fault.is_active(2 * NS) and fault.is_active(int(2.499 * NS))
    assert not fault.is_active(int(2.5 * NS))
    assert active_fault((fault,), "joy", int(2.2 * NS)) is fault
    assert active_fault((fault,), "odom", int(2.2 * NS)) is None


def test_values_stamps_and_frames_as_each_fault_makes_them():
    def fault(kind, **fields):
        return Fault(at_s=0.0, kind=kind, topic="joy", duration_s=1.0, **fields)

    assert all(math.isnan(v) for v in faulted_values(fault(FaultKind.NAN), (1.0, -2.0)))
    assert faulted_values(fault(FaultKind.INF), (1.0,)) == [math.inf]
    assert faulted_values(fault(FaultKind.ABSURD), (0.3, -0.2)) == [1.0e6, -1.0e6]
    assert faulted_values(fault(FaultKind.SATURATE), (3.0, -1.0), limit=150.0) == [150.0,
                                                                                  -150.0]
    assert faulted_values(None, (0.3,)) == [0.3]
    assert faulted_axes(fault(FaultKind.DEFLECT), 0.0, 0.0) == (0.0, 1.0)
    assert faulted_axes(fault(FaultKind.NEUTRAL), 0.4, 1.0) == (0.0, 0.0)
    assert faulted_stamp_ns(fault(FaultKind.FUTURE_STAMP), 5 * NS) == 6 * NS
    assert faulted_stamp_ns(fault(FaultKind.PAST_STAMP, value=0.5), 5 * NS) == int(4.5 * NS)
    assert faulted_stamp_ns(fault(FaultKind.NAN), 5 * NS) == 5 * NS
    assert faulted_frame_id(fault(FaultKind.WRONG_FRAME), "odom") == WRONG_FRAME_ID
    assert faulted_frame_id(None, "odom") == "odom"


def test_an_encoder_sticks_at_its_onset_value_or_slips_by_a_factor():
    names = ("glide_wheel_0", "glide_wheel_1")
    stuck = Fault(at_s=0.0, kind=FaultKind.ENCODER_STUCK, topic="joint_states",
                  joint="glide_wheel_1", duration_s=1.0)
    slip = Fault(at_s=0.0, kind=FaultKind.ENCODER_SLIP, topic="joint_states",
                 joint="glide_wheel_0", duration_s=1.0, value=3.0)
    onset = {"glide_wheel_0": 1.0, "glide_wheel_1": 2.0}
    assert faulted_positions(stuck, names, (5.0, 7.0), onset) == [5.0, 2.0]
    assert faulted_positions(slip, names, (5.0, 7.0), onset) == [13.0, 7.0]


def test_an_absurd_joystick_sample_is_rejected_as_implausible_not_clipped_to_full():
    shaper = JoystickShaper(JoystickShaperParameters())
    absurd = Fault(at_s=0.0, kind=FaultKind.ABSURD, topic="joy", duration_s=1.0)
    lateral, forward = faulted_axes(absurd, 0.0, 0.5)
    command = shaper.update(forward, lateral, stamp_ns=NS, now_ns=NS)
    assert not command.ok and command.forward == 0.0
    assert command.rejection is RejectionKind.IMPLAUSIBLE
    # A stick a little past full scale (miscalibrated) is still clipped, not rejected.
    slightly = shaper.update(min(1.2, JOY_AXIS_PLAUSIBLE_LIMIT), 0.0, stamp_ns=2 * NS,
                             now_ns=2 * NS)
    assert slightly.ok


def test_the_injector_relays_the_topics_the_schedule_names_unless_told():
    faults = load_fault_schedule_yaml(SCHEDULE)
    assert FaultInjectorParameters().topic_list(faults) == ("joint_states", "joy", "odom")
    assert FaultInjectorParameters(topics="joy").topic_list(faults) == ("joy",)
    with pytest.raises(ValueError, match="cmd_vel"):
        FaultInjectorParameters(topics="cmd_vel").topic_list(faults)


# --- the safe stop keeps its deceleration when ticks come late -------------------------------
@pytest.mark.parametrize("tick_ms", [10, 40, 70])
def test_a_safe_stop_brakes_at_a_max_in_time_even_when_ticks_come_late(tick_ms):
    """A starved realtime graph ticks late; the braking ramp must still end by v / a_max."""
    from epc_ros.core.control.controller import (
        ControllerParameters,
        ElasticPathController,
        IntentSample,
        Mode,
        PoseSample,
    )
    from epc_ros.core.geometry.path_geometry import StraightLine

    params = ControllerParameters()
    controller = ElasticPathController(params, path=StraightLine(length_m=50.0))
    ms = 1_000_000

    def inputs(t_ns, forward):
        return (PoseSample(t_ns, 1.0, 0.0, 0.0, 0.0),
                IntentSample(t_ns, forward, forward, 0.0, 0.0, True))

    controller.step(0, *inputs(0, 0.0))
    t = 0
    for _ in range(400):                                   # to full speed at 100 Hz
        t += 10 * ms
        output = controller.step(t, *inputs(t, 1.0))
    speed = output.speed_mps
    assert speed == pytest.approx(params.max_speed_mps)
    fault_at = t
    stopped_at = None
    while stopped_at is None and t < fault_at + 5_000 * ms:
        t += tick_ms * ms
        pose, _ = inputs(t, 1.0)
        output = controller.step(t, pose, None)            # the intent is gone: FAULT
        assert output.mode is Mode.FAULT
        if output.speed_mps == 0.0:
            stopped_at = t
    assert (stopped_at - fault_at) / 1e9 <= speed / params.max_deceleration_mps2 + tick_ms / 1e3
