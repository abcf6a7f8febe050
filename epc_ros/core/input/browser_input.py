"""The studio's browser input: message checks, rate limit and the lost-page watchdog (pure).

The studio (``epc_ros.nodes.studio``) treats the browser page as an input device. Each
WebSocket text message is checked here before anything reaches the graph:

* :func:`parse_message` refuses a message over :data:`MAX_MESSAGE_BYTES`, one that is not a
  JSON object of a known ``type``, or one whose values are missing, of the wrong type, not
  finite or out of range (joystick axes in [-1, 1], handle forces and torque within the
  limits of :class:`BrowserInputParameters`).
* :class:`RateLimiter` refuses messages beyond :data:`MAX_MESSAGE_RATE_HZ` (a token bucket:
  a short burst after a network stall passes, a sustained flood does not).
* :class:`InputWatchdog` decides what the studio publishes: one device sample per accepted
  control message (never a repeat), and on release, on close or after ``silence_timeout_s``
  without any message one centred, disabled sample, then nothing, so the graph's input
  timeout and start-up interlock act as for an unplugged joystick.

Times are integer nanoseconds of a monotonic clock; forces in N and torques in N*m in the
vehicle's base frame (x forward, y left); joystick axes are dimensionless, + = forward / left.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from typing import Any

from epc_ros.core.input.setup_messages import (
    CompareRunsRequest,
    PlayRunRequest,
    SaveSetupRequest,
    SetupRequest,
    message_number,
    parse_add_obstacle,
    parse_compare_runs,
    parse_play_run,
    parse_remove_obstacle,
    parse_save_setup,
    parse_setup,
)
from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.sim.obstacles import AddObstacle, RemoveObstacle
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind

__all__ = [
    "StudioParameters",
    "MAX_MESSAGE_BYTES",
    "MAX_MESSAGE_RATE_HZ",
    "SILENCE_TIMEOUT_S",
    "MessageKind",
    "Refusal",
    "RefusalKind",
    "JoyInput",
    "WrenchInput",
    "ControlRequest",
    "ParameterRequest",
    "ResetRequest",
    "BrowserMessage",
    "parse_message",
    "RateLimiter",
    "InputWatchdog",
    "NEUTRAL_JOY",
    "NEUTRAL_WRENCH",
]

MAX_MESSAGE_BYTES = 4096
"""The largest browser message accepted (bytes of UTF-8): every valid one is far smaller."""
MAX_MESSAGE_RATE_HZ = 200.0
"""Sustained message rate above which messages are refused (the page sends at ~30 Hz)."""
RATE_BURST = 20
"""Messages that may arrive back to back (a stall of the browser or the socket releases a
few queued ones at once) before the rate limit applies."""
SILENCE_TIMEOUT_S = 0.1
"""Without any message for this long while a control is held, the input counts as lost."""


@parameter_schema
class StudioParameters:
    """The studio node: where it serves the page and how it bounds the browser's input."""

    vehicle: VehicleKind = parameter(
        VehicleKind.WHEELCHAIR, read_only=True,
        description="which vehicle the page drives: joy (wheelchair) or the handle's push "
        "on operator/handle_wrench (scooter)",
    )
    host: str = parameter(
        "127.0.0.1", read_only=True,
        description="address the web server listens on (loopback unless told otherwise)",
    )
    port: int = parameter(
        8765, minimum=0, maximum=65535, read_only=True,
        description="TCP port of the web server; 0: any free port",
    )
    url_file: str = parameter(
        "", read_only=True,
        description="file the page's URL (with the session token) is written to once "
        "serving, for the tool that started the studio; empty: none",
    )
    silence_timeout_s: float = parameter(
        SILENCE_TIMEOUT_S, unit="s", minimum=0.02, maximum=0.5, read_only=True,
        description="a held control without any message for this long counts as released",
    )
    max_force_n: float = parameter(
        80.0, unit="N", minimum=0.0, maximum=1000.0, exclusive_minimum=True,
        read_only=True, description="largest handle force the page may push with",
    )
    max_torque_nm: float = parameter(
        20.0, unit="N*m", minimum=0.0, maximum=200.0, exclusive_minimum=True,
        read_only=True, description="largest handle torque the page may push with",
    )
    state_rate_hz: float = parameter(
        20.0, unit="Hz", minimum=1.0, maximum=50.0, read_only=True,
        description="rate of the live state sent to the page",
    )
    require_sim_plant: bool = parameter(
        True, read_only=True,
        description="refuse to run unless the graph's plant is the studio's simulated one "
        "(open_ended): never drive a graph the studio did not start",
    )
    setup_dir: str = parameter(
        "", read_only=True,
        description="directory a saved set-up's scenario file is written to (<name>.yaml); "
        "empty: the page gets the scenario's text only",
    )
    runs_dir: str = parameter(
        "", read_only=True,
        description="directory of the runs' bags (<n>/bag, each Start to its end); empty: "
        "runs are not recorded (no Record, Play, Compare)",
    )


class MessageKind(enum.Enum):
    """The ``type`` of a browser message."""

    JOY = "joy"
    WRENCH = "wrench"
    RELEASE = "release"
    START = "start"
    ABORT = "abort"
    RESET = "reset"
    SET_PARAMETER = "set_parameter"
    ADD_OBSTACLE = "add_obstacle"
    REMOVE_OBSTACLE = "remove_obstacle"
    APPLY_SETUP = "apply_setup"
    SAVE_SETUP = "save_setup"
    PLAY_RUN = "play_run"
    COMPARE_RUNS = "compare_runs"


class RefusalKind(enum.Enum):
    """Why a browser message was refused (each is counted)."""

    OVERSIZED = "oversized"
    MALFORMED = "malformed"
    TOO_FREQUENT = "too_frequent"


@dataclasses.dataclass(frozen=True, slots=True)
class Refusal:
    """A refused message: the kind, and one line saying what was wrong."""

    kind: RefusalKind
    reason: str


@dataclasses.dataclass(frozen=True, slots=True)
class JoyInput:
    """One joystick sample: lateral and forward axes in [-1, 1] (+ = left / forward) and
    whether the deadman (the on-screen stick, or a pad's button) is held."""

    lateral: float
    forward: float
    enabled: bool


@dataclasses.dataclass(frozen=True, slots=True)
class WrenchInput:
    """One push on the Scooter's handle: force (N) and torque (N*m), base frame."""

    force_x_n: float
    force_y_n: float
    torque_z_nm: float


NEUTRAL_JOY = JoyInput(0.0, 0.0, False)
"""What a released joystick reads: centred, deadman not held."""
NEUTRAL_WRENCH = WrenchInput(0.0, 0.0, 0.0)
"""What a released handle carries: nothing."""


@dataclasses.dataclass(frozen=True, slots=True)
class ControlRequest:
    """Start, Abort or Release (no values)."""

    kind: MessageKind


@dataclasses.dataclass(frozen=True, slots=True)
class ResetRequest:
    """Reset the simulated vehicle to ``(x_m, y_m, yaw_rad)`` in the path (odom) frame."""

    x_m: float
    y_m: float
    yaw_rad: float


@dataclasses.dataclass(frozen=True, slots=True)
class ParameterRequest:
    """Set one parameter of one node of the graph (the node checks the value)."""

    node: str
    name: str
    value: bool | int | float | str


BrowserMessage = (JoyInput | WrenchInput | ControlRequest | ResetRequest | ParameterRequest
                  | AddObstacle | RemoveObstacle | SetupRequest | SaveSetupRequest
                  | PlayRunRequest | CompareRunsRequest)

_NAME_CHARACTERS = frozenset("abcdefghijklmnopqrstuvwxyz0123456789_.")
MAX_POSE_M = 1e4
"""Largest |x|, |y| (m) a reset may ask for."""


def _number(document: dict[str, Any], key: str, *, limit: float) -> float:
    return message_number(document.get(key), key, limit=limit)


def _check_keys(document: dict[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(document) - allowed - {"type", "seq"})
    if unknown:
        raise ValueError(f"unknown keys {unknown}")


def parse_message(text: str | bytes, *, max_force_n: float,
                  max_torque_nm: float) -> BrowserMessage | Refusal:
    """One browser message, checked, or why it was refused.

    Args:
        text: the WebSocket message (text, or bytes of UTF-8).
        max_force_n: largest |f_x|, |f_y| (N) of a handle push.
        max_torque_nm: largest |t_z| (N*m) of a handle push.

    Returns:
        The message's value object, or a :class:`Refusal` (oversized or malformed).
    """
    raw = text.encode("utf-8", "replace") if isinstance(text, str) else text
    if len(raw) > MAX_MESSAGE_BYTES:
        return Refusal(RefusalKind.OVERSIZED,
                       f"{len(raw)} bytes, more than {MAX_MESSAGE_BYTES}")
    try:
        document = json.loads(raw)
        if not isinstance(document, dict):
            raise ValueError("not a JSON object")
        try:
            kind = MessageKind(document.get("type"))
        except ValueError:
            raise ValueError(f"unknown type {document.get('type')!r}") from None
        return _parse_kind(kind, document, max_force_n, max_torque_nm)
    except (ValueError, UnicodeDecodeError, RecursionError) as err:
        return Refusal(RefusalKind.MALFORMED, str(err)[:200])


def _parse_kind(kind: MessageKind, document: dict[str, Any], max_force_n: float,
                max_torque_nm: float) -> BrowserMessage:
    if kind is MessageKind.JOY:
        _check_keys(document, {"lateral", "forward", "enabled"})
        enabled = document.get("enabled")
        if not isinstance(enabled, bool):
            raise ValueError(f"'enabled' must be true or false, got {enabled!r}")
        return JoyInput(_number(document, "lateral", limit=1.0),
                        _number(document, "forward", limit=1.0), enabled)
    if kind is MessageKind.WRENCH:
        _check_keys(document, {"force_x_n", "force_y_n", "torque_z_nm"})
        return WrenchInput(_number(document, "force_x_n", limit=max_force_n),
                           _number(document, "force_y_n", limit=max_force_n),
                           _number(document, "torque_z_nm", limit=max_torque_nm))
    if kind is MessageKind.RESET:
        _check_keys(document, {"x_m", "y_m", "yaw_rad"})
        return ResetRequest(_number(document, "x_m", limit=MAX_POSE_M),
                            _number(document, "y_m", limit=MAX_POSE_M),
                            _number(document, "yaw_rad", limit=4.0 * math.pi))
    if kind is MessageKind.SET_PARAMETER:
        _check_keys(document, {"node", "name", "value"})
        node, name, value = document.get("node"), document.get("name"), document.get("value")
        for label, text in (("node", node), ("name", name)):
            if not (isinstance(text, str) and 0 < len(text) <= 100
                    and set(text) <= _NAME_CHARACTERS):
                raise ValueError(f"{label!r} must be a parameter-style name, got {text!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"'value' must be finite, got {value!r}")
        if not isinstance(value, (bool, int, float, str)) or (
                isinstance(value, str) and len(value) > 200):
            raise ValueError(f"'value' must be a bool, number or short string, got {value!r}")
        assert isinstance(node, str) and isinstance(name, str)
        return ParameterRequest(node, name, value)
    # The set-up's messages (epc_ros.core.input.setup_messages).
    if kind is MessageKind.ADD_OBSTACLE:
        return parse_add_obstacle(document)
    if kind is MessageKind.REMOVE_OBSTACLE:
        return parse_remove_obstacle(document)
    if kind is MessageKind.APPLY_SETUP:
        return parse_setup(document)
    if kind is MessageKind.SAVE_SETUP:
        return parse_save_setup(document)
    if kind is MessageKind.PLAY_RUN:
        return parse_play_run(document)
    if kind is MessageKind.COMPARE_RUNS:
        return parse_compare_runs(document)
    _check_keys(document, set())
    return ControlRequest(kind)


class RateLimiter:
    """A token bucket: ``rate_hz`` messages a second sustained, ``burst`` back to back."""

    def __init__(self, rate_hz: float = MAX_MESSAGE_RATE_HZ, burst: int = RATE_BURST) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0) or burst < 1:
            raise ValueError(f"rate_hz must be > 0 and burst >= 1, got {rate_hz!r}, {burst!r}")
        self._rate_per_ns = rate_hz / NS_PER_S
        self._burst = float(burst)
        self._tokens = float(burst)
        self._last_ns: int | None = None

    def allow(self, now_ns: int) -> bool:
        """Whether a message arriving at ``now_ns`` (monotonic ns) is within the rate."""
        if self._last_ns is not None:
            elapsed = max(0, now_ns - self._last_ns)
            self._tokens = min(self._burst, self._tokens + elapsed * self._rate_per_ns)
        self._last_ns = now_ns
        if self._tokens < 1.0:
            return False
        self._tokens -= 1.0
        return True


class InputWatchdog:
    """What the studio publishes as the device: one sample per control message, then, once the
    control is released, the page closes or it falls silent, one neutral sample, then nothing.

    ``neutral`` is the device's released sample (:data:`NEUTRAL_JOY` or :data:`NEUTRAL_WRENCH`).
    """

    def __init__(self, neutral: JoyInput | WrenchInput, *,
                 silence_timeout_s: float = SILENCE_TIMEOUT_S) -> None:
        if not (math.isfinite(silence_timeout_s) and silence_timeout_s > 0.0):
            raise ValueError(f"silence_timeout_s must be > 0, got {silence_timeout_s!r}")
        self._neutral = neutral
        self._timeout_ns = round(silence_timeout_s * NS_PER_S)
        self._is_held = False
        self._last_ns = 0
        self.neutral_count = 0

    @property
    def is_held(self) -> bool:
        """A control sample went out and no neutral one after it yet."""
        return self._is_held

    def on_sample(self, sample: JoyInput | WrenchInput, now_ns: int) -> JoyInput | WrenchInput:
        """An accepted control message at ``now_ns``: the sample to publish (itself)."""
        self._is_held = True
        self._last_ns = now_ns
        return sample

    def on_message(self, now_ns: int) -> None:
        """Any other accepted message: the page is alive."""
        self._last_ns = now_ns

    def on_release(self) -> JoyInput | WrenchInput | None:
        """Release or close: the neutral sample to publish once (None: already released)."""
        if not self._is_held:
            return None
        self._is_held = False
        self.neutral_count += 1
        return self._neutral

    def on_tick(self, now_ns: int) -> JoyInput | WrenchInput | None:
        """Periodic check: the neutral sample once the held control fell silent, else None."""
        if self._is_held and now_ns - self._last_ns >= self._timeout_ns:
            return self.on_release()
        return None
