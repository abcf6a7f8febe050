"""The simulated person: follows the scenario's script on each ground-truth sample.

Wheelchair: a joystick (sensor_msgs/Joy on ``joy``: axes[0] lateral, + = left; axes[1]
forward; buttons[0] the enable button, held). Scooter: the true force and torque on the
handle (``operator/handle_wrench``, base frame), with the forward push regulated to a
walking pace. Every output carries the ground truth's stamp, so lockstep matches it.
"""

from __future__ import annotations

import collections
import math
import sys

from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Joy

from epc_ros.core.control.controller import MAX_POSE_COORDINATE_M
from epc_ros.core.sim.operator_behaviour import (
    ArcLengthTracker,
    StopWatcher,
    forward_push_force_n,
    joystick_axes,
)
from epc_ros.core.sim.operator_model import operator_input
from epc_ros.core.sim.scenario import OperatorNodeParameters, load_scenario, resolve_scenario_file
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io import plant_io
from epc_ros.ros_io.conversions import ns_from_stamp
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Health, Level
from epc_ros.ros_io.endpoints import create_endpoints
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import run_node
from epc_ros.ros_io.parameters import declare_node_parameters

__all__ = ["OperatorNode", "main"]



class OperatorNode(Node):
    """Publishes the scripted person's input for each ground-truth sample."""

    def __init__(self, **node_options) -> None:
        """Args: node_options: passed to rclpy's Node (context, parameter_overrides)."""
        super().__init__("operator", **node_options)
        self._log = NodeLog(self.get_logger())
        values = declare_node_parameters(self, NODES["operator"])
        self._params: OperatorNodeParameters = values[""]
        scenario_file = resolve_scenario_file(self._params.scenario_file,
                                              plant_io.scenario_search_dirs())
        self._scenario = load_scenario(scenario_file)
        self._tracker = ArcLengthTracker(self._scenario.path)
        # The path's first projection builds its lookup (3 s for the guided line on this
        # machine, then ~10 ms): done here, from the start pose, so that it holds up neither
        # step 0 in lockstep nor, in realtime, the first answers (a 3 s backlog made the input
        # reject them as stale and stay disabled). The tracker's own state is untouched.
        start_x, start_y, _ = self._scenario.start_pose
        self._scenario.path.project(start_x, start_y)
        self._counts = collections.Counter()
        self._last = (0.0, 0.0, 0.0)
        self._last_stamp_ns = 0
        self._recording = None
        if self._params.recorded_input_bag:
            from epc_ros.bag.reader import BagReadError
            from epc_ros.bag.recorded_input import read_recorded_input
            try:
                self._recording = read_recorded_input(self._params.recorded_input_bag,
                                                      self._scenario.vehicle)
            except (BagReadError, ValueError) as err:
                raise ValueError(f"recorded_input_bag: {err}") from err
        reaction = self._scenario.operator.stop_reaction
        self._stop_watcher = StopWatcher(reaction) if reaction is not None else None

        publishers = create_endpoints(
            self, NODES["operator"].endpoints_for(self._scenario.vehicle, values),
            {names.GROUND_TRUTH: self.on_ground_truth}).publishers
        if self._scenario.vehicle is VehicleKind.SCOOTER:
            self._wrench_publisher = publishers[names.HANDLE_WRENCH]
        else:
            self._joy_publisher = publishers[names.JOY]
        self.diagnostics = DiagnosticsPublisher(
            self, sample=self._health, stamp_ns=lambda: self._last_stamp_ns)
        self._log.info(f"following scenario {self._scenario.name!r} ({scenario_file})")

    def on_ground_truth(self, message: Odometry) -> None:
        """Answer one ground-truth sample with the script's input, stamped the same."""
        position = message.pose.pose.position
        # The pace is the speed M really moves at (ground-truth twist in the base frame),
        # not its forward component: a Scooter rolling sideways is not walking slowly.
        linear = message.twist.twist.linear
        speed_mps = math.hypot(linear.x, linear.y)
        if not (math.isfinite(speed_mps) and abs(position.x) <= MAX_POSE_COORDINATE_M
                and abs(position.y) <= MAX_POSE_COORDINATE_M):  # False for NaN too
            self._counts["rejected_ground_truth"] += 1
            self._log.throttled_warning(
                "rejected non-finite or implausible ground truth: hands off")
            s_m = None
        else:
            s_m = self._tracker.update(position.x, position.y)
        stamp_ns = ns_from_stamp(message.header.stamp)
        self._last_stamp_ns = stamp_ns
        if self._recording is not None:
            self._play_recording(message)
            return
        if s_m is None:
            forward = lateral = torque = 0.0
        else:
            scripted = operator_input(self._scenario.operator, stamp_ns / NS_PER_S, s_m)
            forward, lateral, torque = scripted.forward, scripted.lateral, scripted.torque
        if self._scenario.vehicle is VehicleKind.SCOOTER and s_m is not None \
                and self._scenario.pace is not None:
            forward = forward_push_force_n(self._scenario.pace, forward, speed_mps)
        if self._stop_watcher is not None and self._stop_watcher.update(
                stamp_ns / NS_PER_S, speed_mps, pushing=bool(forward or lateral or torque)):
            forward = lateral = torque = 0.0  # the vehicle stopped under them: hands off
        if self._scenario.vehicle is VehicleKind.SCOOTER:
            self._publish_hand(message, (forward, lateral, torque))
        else:
            lateral_axis, forward_axis = joystick_axes(forward, lateral)
            self._publish_hand(message, (lateral_axis, forward_axis, 1.0))

    def _play_recording(self, message: Odometry) -> None:
        """Answer with the recorded input at this stamp, as recorded (hands off outside)."""
        sample = self._recording.at(ns_from_stamp(message.header.stamp))
        self._counts["replayed"] += sample is not None
        hands_off = (0.0, 0.0, 0.0) if self._scenario.vehicle is VehicleKind.SCOOTER else (
            0.0, 0.0, 1.0)
        self._publish_hand(message, sample or hands_off)

    def _publish_hand(self, message: Odometry, values: tuple[float, ...]) -> None:
        """Publish the person's hand for this ground-truth sample, stamped with it: the
        handle wrench (force x, force y, torque z) or the joystick (lateral axis, forward
        axis, enable button)."""
        if self._scenario.vehicle is VehicleKind.SCOOTER:
            self._last = tuple(values)
            self._wrench_publisher.publish(plant_io.wrench_message(
                self._last_stamp_ns, self._last, frame_id=self._params.base_frame_id))
        else:
            lateral_axis, forward_axis, enable = values
            self._last = (forward_axis, lateral_axis, 0.0)
            joy = Joy(axes=[lateral_axis, forward_axis], buttons=[int(enable)])
            joy.header.stamp = message.header.stamp
            self._joy_publisher.publish(joy)
        self._counts["answered"] += 1

    def _health(self) -> Health:
        """This node's health for /diagnostics (sampled once a wall second)."""
        level = Level.WARN if self._counts["rejected_ground_truth"] else Level.OK
        forward, lateral, torque = self._last
        return Health(level, f"following {self._scenario.name}", {
            "answered": self._counts["answered"],
            "replayed": self._counts["replayed"],
            "releases_after_a_stop": (self._stop_watcher.releases
                                      if self._stop_watcher is not None else 0),
            "rejected_ground_truth": self._counts["rejected_ground_truth"],
            "s_m": "" if self._tracker.s_m is None else f"{self._tracker.s_m:.3f}",
            "forward": f"{forward:.3f}", "lateral": f"{lateral:.3f}",
            "torque": f"{torque:.3f}"})


def main(args=None) -> int:
    """Run the operator; exit 2 for a bad configuration."""
    try:
        return run_node(OperatorNode, args)
    except OSError as err:  # an unreadable scenario (bad values: run_node reports them)
        print(f"error: {err}", file=sys.stderr, flush=True)
        return 2
