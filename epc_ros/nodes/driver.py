"""The driver node: the controller's motion command to what the vehicle's motors take.

Wheelchair: ``cmd_vel`` (geometry_msgs/TwistStamped; ``use_stamped_twist:=false`` for Twist)
-> ``wheel_controller/commands`` std_msgs/Float64MultiArray ``[left, right]`` wheel angular
velocities (rad/s), limited in speed and acceleration by scaling both wheels together, so the
commanded curvature is kept. Each cmd_vel gives exactly one command (the lockstep plant matches
them in FIFO order); a non-finite twist is counted and answered with a braking step. In
realtime mode (``lockstep:=false``) a timer also watches for commands stopping: after
``command_timeout_s`` without cmd_vel (or since start-up) it publishes braking commands at the
deceleration limit, then zeros, at ``timeout_publish_rate_hz`` until cmd_vel returns.

Scooter: ``steering_command`` (epc_ros_msgs/SteeringCommand) + ``joint_states``
(``steering_0..2``, the measured angles) -> ``steering_controller/commands``
Float64MultiArray of the three steering angles (rad): axles meeting at the ICR of the
commanded (phi, sigma), each angle the representative modulo pi nearest its measured angle,
within ``scooter_geometry.max_steering_angle_rad`` and its rate limit; ``immobilize=true``
gives the splay pose (no rigid motion fits, so the passive vehicle cannot roll), and
``splay_fraction`` in (0, 1) each wheel that fraction of the way there (a graded brake). A
non-finite command or a fraction outside [0, 1] is answered by repeating the previous angles.
No timeout: the steering motors hold their last setpoint, which is the Scooter's stated safe
state.

Real hardware with ros2_control: a ``diff_drive_controller`` takes ``cmd_vel``
(TwistStamped) directly and applies its own limits and ``cmd_vel_timeout``, so the controller
can feed it without this node (remap cmd_vel to ``diff_drive_controller/cmd_vel``). A
``forward_command_controller`` / ``JointGroupVelocityController`` holds whatever it was last
sent and never times out: it needs this driver in between (remap ``wheel_controller/commands``
to its ``commands`` topic) so that a dead controller still brakes the base.
"""

from __future__ import annotations

import sys
import time

from epc_ros_msgs.msg import SteeringCommand
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from epc_ros.core.control.driver_logic import (
    DriverParameters,
    SteeringDriver,
    SteeringOutput,
    WheelCommand,
    WheelDriver,
)
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io.conversions import ns_from_stamp
from epc_ros.ros_io.device_io import (
    float64_array,
    joint_positions,
    twist_command,
)
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Health, Level
from epc_ros.ros_io.endpoints import create_endpoints
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import run_node
from epc_ros.ros_io.parameters import declare_node_parameters

__all__ = ["DriverNode", "main"]

COMMANDS_LOST_AFTER_S = 1.0


class DriverNode(Node):
    """Turns cmd_vel or SteeringCommand into motor commands (see the module docstring)."""

    def __init__(self, **node_options) -> None:
        super().__init__("driver", **node_options)
        self._log = NodeLog(self.get_logger())
        values = declare_node_parameters(self, NODES["driver"],
                                         on_change=self.on_parameters_changed)
        self._params: DriverParameters = values[""]
        self._vehicle = self._params.vehicle
        self._geometry_prefix = f"{self._vehicle.value}_geometry"
        geometry = values[self._geometry_prefix]
        self._received = 0
        self._published = 0
        self._rejected = 0
        self._errors = 0
        self._limited = 0
        self._last_note = "no command yet"
        self._last_command_monotonic: float | None = None
        self._timeout_timer = None
        self._wheels: WheelDriver | None = None
        self._steering: SteeringDriver | None = None

        if self._vehicle is VehicleKind.WHEELCHAIR:
            self._wheels = WheelDriver(geometry, self._params, start_ns=self._now_ns())
            command_topic, callbacks = names.WHEEL_COMMANDS, {names.CMD_VEL: self.on_cmd_vel}
        else:
            self._steering = SteeringDriver(geometry, self._params)
            command_topic = names.STEERING_COMMANDS
            callbacks = {names.STEERING_COMMAND: self.on_steering_command,
                         names.JOINT_STATES: self.on_joint_states}
        endpoints = create_endpoints(self, NODES["driver"].endpoints_for(
            self._vehicle, values), callbacks)
        self._command_publisher = endpoints.publishers[command_topic]
        self._subscription = endpoints.subscriptions[next(iter(callbacks))]

        self._start_timeout_timer()
        self.diagnostics = DiagnosticsPublisher(
            self, sample=self._health, hardware_id=self._command_publisher.topic_name)

    # -- parameters -----------------------------------------------------------------------

    def _start_timeout_timer(self) -> None:
        if self._timeout_timer is not None:
            self.destroy_timer(self._timeout_timer)
            self._timeout_timer = None
        if self._wheels is not None and not self._params.lockstep:
            # On the node's clock (sim time in the sim), the clock the timeout is judged on.
            self._timeout_timer = self.create_timer(
                1.0 / self._params.timeout_publish_rate_hz, self.on_timeout_tick)

    def on_parameters_changed(self, values: dict) -> None:
        """New limits apply from the next command; a new rate restarts the timer; a new
        geometry applies from the next command."""
        if self._geometry_prefix in values:
            self.on_geometry_changed(values)
        if "" not in values:
            return
        rate_changed = (values[""].timeout_publish_rate_hz
                        != self._params.timeout_publish_rate_hz)
        self._params = values[""]
        if self._wheels is not None:
            self._wheels.params = self._params
            if rate_changed:
                self._start_timeout_timer()
        if self._steering is not None:
            self._steering.params = self._params

    def on_geometry_changed(self, values: dict) -> None:
        """A new geometry applies from the next command."""
        geometry = values[self._geometry_prefix]
        if self._wheels is not None:
            self._wheels.geometry = geometry
        if self._steering is not None:
            self._steering.set_geometry(geometry)

    # -- callbacks ------------------------------------------------------------------------

    def on_cmd_vel(self, message: Twist | TwistStamped) -> None:
        """One twist -> one wheel command."""
        received_ns = self._now_ns()
        try:
            self._note_command()
            stamp_ns, speed, yaw_rate = twist_command(message)
            time_ns = received_ns if stamp_ns is None else stamp_ns
            try:
                command = self._wheels.command(speed, yaw_rate, time_ns=time_ns,
                                               received_ns=received_ns)
            except ValueError as err:
                self._reject(str(err))
                command = self._wheels.brake(time_ns=time_ns)
            self._publish_wheels(command)
        except Exception as err:  # noqa: BLE001 - no exception may escape a callback
            self._internal_error(err)
            self._publish_wheels(WheelCommand(0.0, 0.0))

    def on_timeout_tick(self) -> None:
        """Realtime mode: brake, then hold zero, while cmd_vel has stopped."""
        try:
            command = self._wheels.tick(self._now_ns())
            if command is not None:
                if self._last_note != "command timeout: braking":
                    self._log.warning(
                        f"no cmd_vel for {self._params.command_timeout_s:g} s: braking to zero")
                self._last_note = "command timeout: braking"
                self._publish_wheels(command)
        except Exception as err:  # noqa: BLE001
            self._internal_error(err)

    def on_joint_states(self, message: JointState) -> None:
        """Record the measured steering angles (messages without them are ignored)."""
        try:
            names = [f"steering_{index}" for index in range(self._steering.wheel_count)]
            angles, missing = joint_positions(message, names)
            if angles is None:
                return
            try:
                self._steering.set_measured(angles)
            except ValueError as err:
                self._reject(f"measured steering: {err}")
        except Exception as err:  # noqa: BLE001
            self._internal_error(err)

    def on_steering_command(self, message: SteeringCommand) -> None:
        """One SteeringCommand -> one set of steering angles."""
        time_ns = ns_from_stamp(message.header.stamp) or self._now_ns()
        try:
            self._note_command()
            try:
                output = self._steering.command(
                    float(message.front_wheel_angle), float(message.curvature),
                    immobilize=bool(message.immobilize), time_ns=time_ns,
                    splay_fraction=float(message.splay_fraction))
            except ValueError as err:
                self._reject(str(err))
                output = self._steering.hold(time_ns=time_ns)
            self._publish_steering(output)
        except Exception as err:  # noqa: BLE001
            self._internal_error(err)
            try:
                self._publish_steering(self._steering.hold(time_ns=time_ns))
            except Exception:  # noqa: BLE001
                pass

    # -- helpers --------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _note_command(self) -> None:
        self._received += 1
        self._last_command_monotonic = time.monotonic()
        self._last_note = ""

    def _publish_wheels(self, command: WheelCommand) -> None:
        self._limited += command.is_speed_limited or command.is_acceleration_limited
        self._command_publisher.publish(float64_array(command.as_tuple()))
        self._published += 1

    def _publish_steering(self, output: SteeringOutput) -> None:
        self._limited += output.is_rate_limited
        self._command_publisher.publish(float64_array(output.angles_rad))
        self._published += 1

    def _reject(self, reason: str) -> None:
        self._rejected += 1
        self._last_note = f"rejected: {reason}"
        self._log.throttled_warning(f"rejected command: {reason}")

    def _internal_error(self, err: Exception) -> None:
        self._errors += 1
        self._last_note = f"internal error: {err}"
        self._log.throttled_error(f"driver callback failed: {err!r}")

    def _health(self) -> Health:
        """This node's health for /diagnostics (sampled once a wall second)."""
        values: dict[str, object] = {
            "vehicle": self._vehicle.value,
            "mode": "lockstep" if self._params.lockstep else "realtime",
            "commands_received": self._received,
            "commands_published": self._published,
            "rejected": self._rejected,
            "rejected_non_finite": self._rejected,
            "limited": self._limited,
            "internal_errors": self._errors,
        }
        is_timed_out = False
        if self._wheels is not None:
            is_timed_out = self._wheels.is_timed_out
            values["timed_out"] = is_timed_out
            values["timeouts"] = self._wheels.timeout_count
            values["output_rad_per_s"] = " ".join(
                f"{value:.4g}" for value in self._wheels.output.as_tuple())
        if self._steering is not None:
            measured = self._steering.measured_rad
            values["measured_steering"] = ("" if measured is None
                                           else " ".join(f"{value:.4g}" for value in measured))
        if is_timed_out:
            level = Level.WARN
            text = f"no cmd_vel for over {self._params.command_timeout_s:g} s: braking / stopped"
        elif self._last_command_monotonic is None:
            level, text = Level.WARN, "no command yet"
        elif time.monotonic() - self._last_command_monotonic > COMMANDS_LOST_AFTER_S:
            age = time.monotonic() - self._last_command_monotonic
            level, text = Level.STALE, f"no command for {age:.1f} s"
        elif self._errors:
            level, text = Level.ERROR, self._last_note or "internal errors"
        elif self._last_note:
            level, text = Level.WARN, self._last_note
        else:
            level, text = Level.OK, "driving"
        return Health(level, text, values)


def main(args: list[str] | None = None) -> int:
    """``ros2 run epc_ros driver``."""
    return run_node(DriverNode, args)


if __name__ == "__main__":
    sys.exit(main())
