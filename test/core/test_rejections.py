"""Every refusal of a device sample carries its kind as data, set where it is decided.

The nodes count refusals by this kind (no prose is parsed); states that are not refusals (a
first odometry sample, an untared or saturated F/T sensor) carry none.
"""

import math

import pytest

from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry, WheelchairOdometry
from epc_ros.core.input.input_shaping import (
    JoystickShaper,
    JoystickShaperParameters,
    WrenchShaper,
    WrenchShaperParameters,
)
from epc_ros.core.rejection import RejectionKind

NS = 1_000_000_000


@pytest.mark.parametrize(
    "forward, stamp_ns, now_ns, kind",
    [
        (0.0, NS, 2 * NS, RejectionKind.STALE),
        (0.0, 2 * NS, NS, RejectionKind.FUTURE),
        (math.nan, NS, NS, RejectionKind.NON_FINITE),
        (7.0, NS, NS, RejectionKind.IMPLAUSIBLE),
        ("up", NS, NS, RejectionKind.MALFORMED),
        (0.0, 1.5, NS, RejectionKind.MALFORMED),
    ],
)
def test_a_refused_joystick_sample_names_its_kind(forward, stamp_ns, now_ns, kind):
    command = JoystickShaper(JoystickShaperParameters()).update(
        forward, 0.0, stamp_ns=stamp_ns, now_ns=now_ns)
    assert not command.ok and command.rejection is kind and command.reason


def test_joystick_out_of_order_and_accepted_samples():
    shaper = JoystickShaper(JoystickShaperParameters())
    accepted = shaper.update(0.0, 0.0, stamp_ns=2 * NS, now_ns=2 * NS)
    assert accepted.ok and accepted.rejection is None
    again = shaper.update(0.0, 0.0, stamp_ns=2 * NS, now_ns=2 * NS)
    assert again.rejection is RejectionKind.OUT_OF_ORDER


def test_wrench_refusals_have_kinds_and_sensor_states_have_none():
    shaper = WrenchShaper(WrenchShaperParameters())
    untared = shaper.update((0.0, 0.0, 0.0), stamp_ns=NS, now_ns=NS)
    assert not untared.ok and not untared.is_tared and untared.rejection is None
    saturated = shaper.update((1e6, 0.0, 0.0), stamp_ns=2 * NS, now_ns=2 * NS)
    assert saturated.is_saturated and saturated.rejection is None
    for wrench, stamp_ns, kind in [
        ((math.inf, 0.0, 0.0), 3 * NS, RejectionKind.NON_FINITE),
        ((0.0, 0.0), 3 * NS, RejectionKind.MALFORMED),
        ((0.0, 0.0, 0.0), 2 * NS, RejectionKind.OUT_OF_ORDER),
    ]:
        refused = shaper.update(wrench, stamp_ns=stamp_ns, now_ns=stamp_ns)
        assert not refused.ok and refused.rejection is kind, (wrench, refused.reason)


def test_odometry_refusals_have_kinds_and_the_baseline_has_none():
    odometry = WheelchairOdometry(WheelchairGeometry())
    first = odometry.update(NS, (0.0, 0.0))
    assert not first.ok and first.rejection is None
    for stamp_ns, positions, kind in [
        (NS, (0.1, 0.1), RejectionKind.OUT_OF_ORDER),
        (2 * NS, (1e4, 0.0), RejectionKind.IMPLAUSIBLE),
        (2 * NS, (math.nan, 0.0), RejectionKind.NON_FINITE),
        (2 * NS, (0.0,), RejectionKind.MALFORMED),
        (2.5, (0.0, 0.0), RejectionKind.MALFORMED),
    ]:
        refused = odometry.update(stamp_ns, positions)
        assert not refused.ok and refused.rejection is kind, refused.reason
    fused = odometry.update(3 * NS, (0.1, 0.1))
    assert fused.ok and fused.rejection is None


def test_what_the_values_say_comes_before_a_late_stamp():
    """A broken device's sample that also came late (a loaded machine) is counted as what
    is wrong with it, not as stale: the kind the fault campaign looks for."""
    joystick = JoystickShaper(JoystickShaperParameters()).update(
        1e6, 1e6, stamp_ns=NS, now_ns=5 * NS)
    assert joystick.rejection is RejectionKind.IMPLAUSIBLE
    wrench = WrenchShaper(WrenchShaperParameters()).update(
        (math.nan, 0.0, 0.0), stamp_ns=NS, now_ns=5 * NS)
    assert wrench.rejection is RejectionKind.NON_FINITE
    late = JoystickShaper(JoystickShaperParameters()).update(0.0, 0.0, stamp_ns=NS, now_ns=5 * NS)
    assert late.rejection is RejectionKind.STALE
