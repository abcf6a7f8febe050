"""The studio's browser input rules (epc_ros.core.input.browser_input): what is refused, the
rate limit, and the lost-page watchdog's one neutral sample; the plants' reset to a pose."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
from epc_ros.core.input import browser_input as bi
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry
from epc_ros.core.sim.plant_models import ScooterPlant, WheelchairPlant
from epc_ros.core.sim.scenario import PlantNodeParameters
from epc_ros.core.units import NS_PER_S

LIMITS = {"max_force_n": 80.0, "max_torque_nm": 20.0}


def parse(document) -> object:
    return bi.parse_message(json.dumps(document), **LIMITS)


def test_valid_messages_become_their_value_objects():
    assert parse({"type": "joy", "lateral": 0.5, "forward": -1, "enabled": True}) == bi.JoyInput(
        0.5, -1.0, True)
    assert parse({"type": "wrench", "force_x_n": 30, "force_y_n": -5.5,
                  "torque_z_nm": 2}) == bi.WrenchInput(30.0, -5.5, 2.0)
    assert parse({"type": "reset", "x_m": 3, "y_m": 0.4, "yaw_rad": 0.2}) == bi.ResetRequest(
        3.0, 0.4, 0.2)
    assert parse({"type": "set_parameter", "node": "controller",
                  "name": "elastic_translation.threshold", "value": 0.2}) == bi.ParameterRequest(
        "controller", "elastic_translation.threshold", 0.2)
    for kind in ("start", "abort", "release"):
        assert parse({"type": kind, "seq": 4}) == bi.ControlRequest(bi.MessageKind(kind))


@pytest.mark.parametrize("document, words", [
    ({"type": "joy", "lateral": 1.5, "forward": 0, "enabled": True}, "lateral"),
    ({"type": "joy", "lateral": 0, "forward": 0, "enabled": 1}, "enabled"),
    ({"type": "joy", "lateral": True, "forward": 0, "enabled": True}, "number"),
    ({"type": "joy", "lateral": 0, "forward": 0}, "enabled"),
    ({"type": "joy", "lateral": 0, "forward": 0, "enabled": True, "extra": 1}, "unknown"),
    ({"type": "wrench", "force_x_n": 81, "force_y_n": 0, "torque_z_nm": 0}, "force_x_n"),
    ({"type": "wrench", "force_x_n": 0, "force_y_n": 0, "torque_z_nm": -21}, "torque_z_nm"),
    ({"type": "reset", "x_m": 1e5, "y_m": 0, "yaw_rad": 0}, "x_m"),
    ({"type": "set_parameter", "node": "../x", "name": "a", "value": 1}, "node"),
    ({"type": "set_parameter", "node": "controller", "name": "a", "value": [1]}, "value"),
    ({"type": "fly"}, "unknown type"),
    ([1, 2], "object"),
])
def test_malformed_messages_are_refused_naming_the_problem(document, words):
    refusal = parse(document)
    assert isinstance(refusal, bi.Refusal) and refusal.kind is bi.RefusalKind.MALFORMED
    assert words in refusal.reason


def test_non_json_and_non_finite_numbers_are_malformed():
    assert bi.parse_message("{not json", **LIMITS).kind is bi.RefusalKind.MALFORMED
    text = '{"type": "joy", "lateral": NaN, "forward": 0, "enabled": true}'
    assert bi.parse_message(text, **LIMITS).kind is bi.RefusalKind.MALFORMED
    assert bi.parse_message(b"\xff\xfe", **LIMITS).kind is bi.RefusalKind.MALFORMED


def test_a_message_over_4_kb_is_oversized_whatever_it_holds():
    padded = json.dumps({"type": "release", "seq": 1}) + " " * (bi.MAX_MESSAGE_BYTES - 20)
    assert not isinstance(bi.parse_message(padded[:bi.MAX_MESSAGE_BYTES], **LIMITS), bi.Refusal)
    refusal = bi.parse_message(padded[:bi.MAX_MESSAGE_BYTES] + " ", **LIMITS)
    assert refusal.kind is bi.RefusalKind.OVERSIZED and "4097 bytes" in refusal.reason


def test_rate_limit_passes_a_burst_then_200_hz_sustained():
    limiter = bi.RateLimiter(rate_hz=200.0, burst=20)
    now = 0
    assert all(limiter.allow(now) for _ in range(20))  # a burst, back to back
    assert not limiter.allow(now)
    # Sustained: one every 5 ms passes, one every 4 ms does not all pass.
    allowed = sum(limiter.allow(now := now + 5_000_000) for _ in range(1000))
    assert allowed == 1000
    allowed = sum(limiter.allow(now := now + 4_000_000) for _ in range(1000))
    assert 790 <= allowed <= 821  # 200 Hz over 4 s, plus at most the burst


def test_a_30_hz_page_is_never_limited():
    limiter = bi.RateLimiter()
    assert all(limiter.allow(k * NS_PER_S // 30) for k in range(3000))


@pytest.mark.parametrize("neutral, sample", [
    (bi.NEUTRAL_JOY, bi.JoyInput(0.2, 0.9, True)),
    (bi.NEUTRAL_WRENCH, bi.WrenchInput(30.0, 5.0, 0.0))])
def test_watchdog_one_sample_per_message_then_one_neutral_then_nothing(neutral, sample):
    watchdog = bi.InputWatchdog(neutral, silence_timeout_s=0.1)
    assert watchdog.on_tick(0) is None  # never held: nothing to release
    assert watchdog.on_sample(sample, 0) == sample and watchdog.is_held
    assert watchdog.on_tick(99_999_999) is None  # 0.1 s not yet
    assert watchdog.on_tick(100_000_000) == neutral  # silent for 0.1 s: released once
    assert not watchdog.is_held
    assert all(watchdog.on_tick(t) is None for t in range(100_000_000, 10 * NS_PER_S, 10**7))
    assert watchdog.on_release() is None  # a close after the silence adds nothing
    watchdog.on_sample(sample, 20 * NS_PER_S)
    watchdog.on_message(20 * NS_PER_S + 90_000_000)  # any message keeps the page alive
    assert watchdog.on_tick(20 * NS_PER_S + 150_000_000) is None
    assert watchdog.on_release() == neutral and watchdog.on_release() is None
    assert watchdog.neutral_count == 2


def test_wheelchair_plant_reset_stops_it_at_the_pose_and_keeps_encoders_and_clock():
    plant = WheelchairPlant(WheelchairGeometry())
    for _ in range(50):
        plant.set_command(plant.time_ns, 5.0, 5.0)
        plant.step(0.02)
    encoders, time_ns = plant.encoder_positions, plant.time_ns
    assert plant.twist[0] > 0.1
    plant.reset_pose((3.0, 0.4, 0.2))
    np.testing.assert_array_equal(plant.pose, (3.0, 0.4, 0.2))
    np.testing.assert_array_equal(plant.encoder_positions, encoders)
    assert plant.time_ns == time_ns and plant.is_timed_out
    plant.step(0.02)  # the old command is gone: it stays
    np.testing.assert_array_equal(plant.pose, (3.0, 0.4, 0.2))
    with pytest.raises(ValueError, match="finite"):
        plant.reset_pose((math.nan, 0.0, 0.0))


def test_scooter_plant_reset_stops_it_at_the_pose_and_lets_go():
    plant = ScooterPlant(ScooterGeometry())
    plant.set_handle_wrench(30.0, 0.0, 0.0)
    for _ in range(50):
        plant.step(0.02)
    glide, time_ns = plant.glide_wheel_positions, plant.time_ns
    plant.reset_pose((-1.0, 2.0, 0.5))
    np.testing.assert_allclose(plant.pose, (-1.0, 2.0, 0.5), atol=1e-12)
    np.testing.assert_array_equal(plant.twist, np.zeros(3))
    np.testing.assert_array_equal(plant.handle_wrench, np.zeros(3))
    np.testing.assert_array_equal(plant.glide_wheel_positions, glide)
    plant.step(0.02)
    np.testing.assert_allclose(plant.pose, (-1.0, 2.0, 0.5), atol=1e-12)
    assert plant.time_ns == time_ns + 20_000_000


def test_an_open_ended_plant_must_run_in_real_time():
    assert PlantNodeParameters(open_ended=True, lockstep=False).open_ended
    with pytest.raises(ValueError, match="open_ended needs lockstep false"):
        PlantNodeParameters(open_ended=True, lockstep=True)
