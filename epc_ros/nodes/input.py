"""The input node: joystick or handle force/torque samples to UserIntent, one out per one in.

Wheelchair: sensor_msgs/Joy on ``joy`` -> JoystickShaper (tremor filter, deadzone, Table 5.1,
optional enable button). Scooter: geometry_msgs/WrenchStamped on ``ft_sensor/wrench`` ->
frame check -> WrenchShaper (tare while hands-off, low-pass, deadband, into the base frame).
Every input message is answered with exactly one ``user_intent`` stamped with the input's
stamp, so the lockstep graph never stalls; a rejected sample (NaN/inf, stale or future
stamp against the node's clock, out of order, wrong frame_id, missing axis) is answered with
``enabled=false`` and zeros, counted per kind in the diagnostics and logged (throttled).
``enabled`` stays false until the input has been neutral since start-up (joystick inside its
deadzone for ``joystick.neutral_hold_s``; F/T hands off for ``wrench.hands_off_hold_s`` and
tared), again after any rejected sample, and while the enable button is released.
"""

from __future__ import annotations

import sys
import time

from epc_ros_msgs.msg import UserIntent
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import Joy

from epc_ros.core.control.driver_logic import (
    InputParameters,
    JoystickMappingParameters,
    StartupInterlock,
)
from epc_ros.core.input.input_shaping import (
    JoystickShaper,
    WrenchShaper,
)
from epc_ros.core.rejection import RejectionKind
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io.conversions import ns_from_stamp
from epc_ros.ros_io.device_io import (
    joy_sample,
    user_intent_message,
    wrench_sample,
)
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Health, Level
from epc_ros.ros_io.endpoints import create_endpoints
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import run_node
from epc_ros.ros_io.parameters import declare_node_parameters

__all__ = ["InputNode", "main"]

INPUT_LOST_AFTER_S = 1.0  # wall time without a sample before the diagnostics say STALE


class InputNode(Node):
    """Shapes the operator's device into UserIntent (see the module docstring)."""

    def __init__(self, **node_options) -> None:
        super().__init__("input", **node_options)
        self._log = NodeLog(self.get_logger())
        values = declare_node_parameters(self, NODES["input"],
                                         on_change=self.on_parameters_changed)
        self._settings: InputParameters = values[""]
        self._vehicle = self._settings.vehicle
        self._interlock = StartupInterlock()
        self._rejections = {kind: 0 for kind in RejectionKind}
        self._samples = 0
        self._saturated = 0
        self._errors = 0
        self._last_note = "no input yet"
        self._is_enabled = False
        self._last_sample_monotonic: float | None = None
        self._joystick: JoystickShaper | None = None
        self._wrench: WrenchShaper | None = None
        if self._vehicle is VehicleKind.WHEELCHAIR:
            self._shaper_params = values["joystick"]
            self._mapping: JoystickMappingParameters = values["joystick_mapping"]
            self._joystick = JoystickShaper(self._shaper_params)
            self._source = UserIntent.JOYSTICK
            self._device = "joystick"
        else:
            self._shaper_params = values["wrench"]
            self._wrench = WrenchShaper(self._shaper_params)
            self._source = UserIntent.FORCE_TORQUE
            self._device = "force_torque"

        is_wheelchair = self._vehicle is VehicleKind.WHEELCHAIR
        device_topic, on_device = ((names.JOY, self.on_joy) if is_wheelchair
                                   else (names.FT_WRENCH, self.on_wrench))
        endpoints = create_endpoints(self, NODES["input"].endpoints_for(
            self._vehicle, values), {device_topic: on_device})
        self._intent_publisher = endpoints.publishers[names.USER_INTENT]
        self._subscription = endpoints.subscriptions[device_topic]

        self.diagnostics = DiagnosticsPublisher(
            self, sample=self._health, hardware_id=self._subscription.topic_name)

    # -- parameters -----------------------------------------------------------------------

    def on_parameters_changed(self, values: dict) -> None:
        """Frame ids may change at run time; shaper and mapping changes start over."""
        if "" in values:
            self._settings = values[""]
        shaper = values.get("joystick", values.get("wrench"))
        if shaper is not None:
            self.on_shaper_changed(shaper)
        if "joystick_mapping" in values:
            self.on_mapping_changed(values["joystick_mapping"])

    def on_shaper_changed(self, shaper) -> None:
        """A new shaper (filter, tare and neutral state start over: neutral needed again)."""
        self._shaper_params = shaper
        if self._vehicle is VehicleKind.WHEELCHAIR:
            self._joystick = JoystickShaper(self._shaper_params)
        else:
            self._wrench = WrenchShaper(self._shaper_params)
        self._interlock.reset()

    def on_mapping_changed(self, mapping: JoystickMappingParameters) -> None:
        """Axis and button indices may change at run time (neutral needed again)."""
        self._mapping = mapping
        self._interlock.reset()

    # -- callbacks ------------------------------------------------------------------------

    def on_joy(self, message: Joy) -> None:
        """One Joy sample -> one UserIntent."""
        stamp_ns = ns_from_stamp(message.header.stamp)
        try:
            self._note_sample()
            mapping = self._mapping
            try:
                stamp_ns, forward, lateral, pressed = joy_sample(
                    message, forward_axis=mapping.forward_axis,
                    lateral_axis=mapping.lateral_axis, enable_button=mapping.enable_button)
            except ValueError as err:
                self._reject(RejectionKind.MALFORMED, str(err))
                self._publish_safe(stamp_ns)
                return
            command = self._joystick.update(
                forward, lateral, stamp_ns=stamp_ns, now_ns=self._now_ns(),
                enable_pressed=pressed)
            if command.rejection is not None:
                self._reject(command.rejection, command.reason)
            enabled = self._interlock.update(
                is_rejected=not command.ok, is_neutral=command.is_neutral,
                is_released=command.ok and not command.is_enabled, is_usable=command.ok)
            self._set_state(enabled, command.reason, command.ok)
            if not enabled:
                self._publish_safe(stamp_ns)
                return
            self._intent_publisher.publish(user_intent_message(
                stamp_ns=stamp_ns, frame_id=self._settings.base_frame_id, source=self._source,
                speed_demand=command.forward, force_x=command.forward,
                force_y=command.lateral, enabled=True,
                elastic_requested=command.motion.is_elastic))
        except Exception as err:  # noqa: BLE001 - no exception may escape a callback
            self._internal_error(err, stamp_ns)

    def on_wrench(self, message: WrenchStamped) -> None:
        """One handle wrench sample -> one UserIntent."""
        stamp_ns = ns_from_stamp(message.header.stamp)
        try:
            self._note_sample()
            stamp_ns, frame_id, wrench = wrench_sample(message)
            expected = self._settings.expected_frame_id
            if frame_id != expected:
                self._reject(RejectionKind.WRONG_FRAME,
                             f"wrench frame_id {frame_id!r}, expected {expected!r}")
                self._interlock.update(is_rejected=True, is_neutral=False, is_released=False,
                                       is_usable=False)
                self._set_state(False, f"wrong frame_id {frame_id!r}", False)
                self._publish_safe(stamp_ns)
                return
            shaped = self._wrench.update(wrench, stamp_ns=stamp_ns, now_ns=self._now_ns())
            is_rejected = shaped.rejection is not None
            if shaped.rejection is not None:
                self._reject(shaped.rejection, shaped.reason)
            if shaped.is_saturated:
                self._saturated += 1
                self._log.throttled_warning(shaped.reason)
            enabled = self._interlock.update(
                is_rejected=is_rejected, is_neutral=shaped.is_neutral, is_released=False,
                is_usable=shaped.ok)
            self._set_state(enabled, shaped.reason, not is_rejected)
            if not enabled:
                self._publish_safe(stamp_ns)
                return
            force_x, force_y, torque_z = (float(value) for value in shaped.wrench_in_base)
            self._intent_publisher.publish(user_intent_message(
                stamp_ns=stamp_ns, frame_id=self._settings.base_frame_id, source=self._source,
                speed_demand=force_x, force_x=force_x, force_y=force_y, torque_z=torque_z,
                enabled=True))
        except Exception as err:  # noqa: BLE001 - no exception may escape a callback
            self._internal_error(err, stamp_ns)

    # -- helpers --------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _note_sample(self) -> None:
        self._samples += 1
        self._last_sample_monotonic = time.monotonic()

    def _publish_safe(self, stamp_ns: int) -> None:
        self._intent_publisher.publish(user_intent_message(
            stamp_ns=stamp_ns, frame_id=self._settings.base_frame_id, source=self._source))

    def _reject(self, kind: RejectionKind, reason: str) -> None:
        self._rejections[kind] += 1
        self._log.throttled_warning(f"rejected {self._device} sample ({kind.value}): {reason}")

    def _set_state(self, enabled: bool, reason: str, ok: bool) -> None:
        self._is_enabled = enabled
        if enabled:
            self._last_note = ""
        elif not ok or reason:
            self._last_note = reason
        else:
            self._last_note = "waiting for the input to be neutral"

    def _internal_error(self, err: Exception, stamp_ns: int) -> None:
        self._errors += 1
        self._is_enabled = False
        self._last_note = f"internal error: {err}"
        self._log.throttled_error(f"input callback failed: {err!r}")
        try:
            self._publish_safe(stamp_ns)
        except Exception:  # noqa: BLE001
            pass

    def _health(self) -> Health:
        """This node's health for /diagnostics (sampled once a wall second)."""
        total = sum(self._rejections.values())
        values: dict[str, object] = {
            "vehicle": self._vehicle.value,
            "device": self._device,
            "samples": self._samples,
            "enabled": self._is_enabled,
            "neutral_seen": self._interlock.is_armed,
            "rejected": total,
            **{f"rejected_{kind.value}": count for kind, count in self._rejections.items()},
            "internal_errors": self._errors,
        }
        if self._wrench is not None:
            values["saturated"] = self._saturated
            values["tared"] = self._wrench.is_tared
            values["bias"] = " ".join(f"{value:.4g}" for value in self._wrench.bias_in_sensor)
        if self._last_sample_monotonic is None:
            level, text = Level.WARN, "no input yet"
        elif time.monotonic() - self._last_sample_monotonic > INPUT_LOST_AFTER_S:
            age = time.monotonic() - self._last_sample_monotonic
            level, text = Level.STALE, f"no input for {age:.1f} s"
        elif self._errors:
            level, text = Level.ERROR, self._last_note or "internal errors"
        elif not self._is_enabled:
            level, text = Level.WARN, f"disabled: {self._last_note}"
        else:
            level, text = Level.OK, "enabled"
        return Health(level, text, values)


def main(args: list[str] | None = None) -> int:
    """``ros2 run epc_ros input``."""
    return run_node(InputNode, args)


if __name__ == "__main__":
    sys.exit(main())
