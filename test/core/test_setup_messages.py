"""The studio page's set-up messages through parse_message: obstacles to add and remove, a
set-up to apply or save; what is refused, and why (epc_ros.core.input.setup_messages)."""

from __future__ import annotations

import json
import math

import pytest

from epc_ros.core.input.browser_input import (
    MAX_MESSAGE_BYTES,
    Refusal,
    RefusalKind,
    parse_message,
)
from epc_ros.core.input.setup_messages import (
    BundledPath,
    SaveSetupRequest,
    SetupRequest,
)
from epc_ros.core.sim.obstacles import AddObstacle, RemoveObstacle
from epc_ros.core.sim.scenario import Obstacle
from epc_ros.core.sim.studio_setup import InitialPose, PathFromWaypoints

LIMITS = {"max_force_n": 80.0, "max_torque_nm": 20.0}


def parse(document) -> object:
    return parse_message(json.dumps(document), **LIMITS)


def test_valid_set_up_messages_become_their_value_objects():
    assert parse({"type": "add_obstacle", "x_m": 4, "y_m": -0.5, "radius_m": 0.3,
                  "seq": 9}) == AddObstacle(Obstacle(4.0, -0.5, 0.3))
    assert parse({"type": "remove_obstacle", "id": 3}) == RemoveObstacle(3)
    assert parse({"type": "apply_setup", "path": {"bundled": "sine_slalom"},
                  "lateral_m": 0.4, "heading_error_rad": -0.3}) == SetupRequest(
        BundledPath("sine_slalom"), InitialPose(0.4, -0.3))
    clicks = [[0, 0], [2.5, 0.25], [5, 1]]
    assert parse({"type": "apply_setup", "path": {"waypoints": clicks}}) == SetupRequest(
        PathFromWaypoints(((0.0, 0.0), (2.5, 0.25), (5.0, 1.0))), InitialPose())
    assert parse({"type": "save_setup", "name": "kerb-test_2"}) == SaveSetupRequest(
        "kerb-test_2", 30.0)
    assert parse({"type": "save_setup", "name": "s", "duration_s": 12}) == SaveSetupRequest(
        "s", 12.0)


def test_about_250_clicks_to_the_centimetre_fit_the_message_limit():
    clicks = [[round(0.37 * i, 2), round(math.sin(0.1 * i) * 10.0, 2)] for i in range(250)]
    text = json.dumps({"type": "apply_setup", "path": {"waypoints": clicks}},
                      separators=(",", ":"))
    assert len(text) <= MAX_MESSAGE_BYTES
    parsed = parse_message(text, **LIMITS)
    assert isinstance(parsed, SetupRequest) and len(parsed.path.points_m) == 250


@pytest.mark.parametrize("document, words", [
    ({"type": "add_obstacle", "x_m": 1, "y_m": 1}, "missing keys ['radius_m']"),
    ({"type": "add_obstacle", "x_m": 1, "y_m": 1, "radius_m": 0}, "radius_m must be in"),
    ({"type": "add_obstacle", "x_m": 1, "y_m": 1, "radius_m": 11}, "radius_m must be in"),
    ({"type": "add_obstacle", "x_m": 2e4, "y_m": 1, "radius_m": 1}, "x_m must be within"),
    ({"type": "add_obstacle", "x_m": "1", "y_m": 1, "radius_m": 1}, "x_m must be a number"),
    ({"type": "add_obstacle", "x_m": 1, "y_m": 1, "radius_m": 1, "id": 4}, "unknown keys"),
    ({"type": "remove_obstacle"}, "missing keys ['id']"),
    ({"type": "remove_obstacle", "id": -1}, "non-negative integer"),
    ({"type": "remove_obstacle", "id": 1.0}, "non-negative integer"),
    ({"type": "remove_obstacle", "id": True}, "non-negative integer"),
    ({"type": "apply_setup"}, "missing keys ['path']"),
    ({"type": "apply_setup", "path": "sine_slalom"}, "'path' must be"),
    ({"type": "apply_setup", "path": {"bundled": "a", "waypoints": []}}, "'path' must be"),
    ({"type": "apply_setup", "path": {"bundled": "../secret"}}, "[a-z0-9_]"),
    ({"type": "apply_setup", "path": {"bundled": "Sine"}}, "[a-z0-9_]"),
    ({"type": "apply_setup", "path": {"waypoints": [[0, 0], [1, 0]]}}, "3 to 500"),
    ({"type": "apply_setup", "path": {"waypoints": [[0, 0], [1], [2, 0]]}}, "pairs"),
    ({"type": "apply_setup", "path": {"waypoints": [[0, 0], [1, "a"], [2, 0]]}},
     "waypoint 1 y_m"),
    ({"type": "apply_setup", "path": {"bundled": "x"}, "lateral_m": 60}, "lateral_m"),
    ({"type": "apply_setup", "path": {"bundled": "x"}, "heading_error_rad": 4},
     "heading_error_rad"),
    ({"type": "apply_setup", "path": {"bundled": "x"}, "speed": 1}, "unknown keys"),
    ({"type": "save_setup"}, "missing keys ['name']"),
    ({"type": "save_setup", "name": "../../etc/x"}, "names the file"),
    ({"type": "save_setup", "name": ""}, "names the file"),
    ({"type": "save_setup", "name": "a" * 65}, "names the file"),
    ({"type": "save_setup", "name": "s", "duration_s": 0}, "duration_s"),
    ({"type": "save_setup", "name": "s", "duration_s": 1e5}, "duration_s"),
])
def test_malformed_set_up_messages_are_refused_naming_the_problem(document, words):
    refusal = parse(document)
    assert isinstance(refusal, Refusal) and refusal.kind is RefusalKind.MALFORMED, refusal
    assert words in refusal.reason, refusal.reason


@pytest.mark.parametrize("text", [
    '{"type": "add_obstacle", "x_m": NaN, "y_m": 0, "radius_m": 1}',
    '{"type": "apply_setup", "path": {"waypoints": [[0, 0], [1, Infinity], [2, 0]]}}',
    '{"type": "apply_setup", "path": {"bundled": "x"}, "lateral_m": NaN}',
    '{"type": "save_setup", "name": "s", "duration_s": NaN}',
])
def test_non_finite_numbers_are_refused(text):
    refusal = parse_message(text, **LIMITS)
    assert isinstance(refusal, Refusal) and refusal.kind is RefusalKind.MALFORMED
    assert "finite" in refusal.reason
