"""The elastic path controller node: odometry + user intent -> cmd_vel or steering command."""

from __future__ import annotations

import dataclasses
import sys
import threading

import yaml
from epc_ros_msgs.msg import ElasticState, SteeringCommand, UserIntent
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from visualization_msgs.msg import Marker, MarkerArray

from epc_ros.core.control.controller import (
    WAITING_CODES,
    ControllerNodeParameters,
    ElasticPathController,
    Mode,
    SteeringSample,
    VehicleKind,
    steering_sample_from_joints,
)
from epc_ros.core.control.path_feedback import PathFeedback
from epc_ros.core.files.path_files import load_path_file, load_path_yaml, path_to_yaml
from epc_ros.core.geometry.path_from_poses import PosesRefusedError, guiding_path_from_poses
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry
from epc_ros.core.units import NS_PER_S
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io.controller_io import (
    elastic_state_message,
    intent_from_message,
    intent_problem,
    joy_feedback_message,
    odometry_problem,
    path_message,
    pose_from_odometry,
    steering_command_message,
    twist_messages,
)
from epc_ros.ros_io.conversions import ns_from_stamp
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Level
from epc_ros.ros_io.endpoints import create_endpoints
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import DeadlineSchedule, run_node
from epc_ros.ros_io.parameters import declare_node_parameters

MARKER_PERIOD_NS = 100_000_000
"""RViz markers at 10 Hz whatever the control rate: a person watching needs no more, and at
1 kHz building them every tick cost a quarter of the tick."""


class ControllerNode(Node):
    """Runs ElasticPathController each tick; publishes commands, state, path and markers.

    Path switching rule: a new path (YAML spec on ``epc/path_request``) replaces the
    current one at once if it parses; the projection restarts on it and motion pauses
    until the input is neutral again, so a new path never yanks the vehicle.

    Ticking: in lockstep, once per step (odometry and intent of one stamp); in realtime, on a
    timer at ``control_rate_hz``. On the wall clock a DeadlineSchedule keeps the rate as a loop
    sleeping to absolute deadlines would: a timer call that comes a period or more late runs
    the ticks it owes (each stamped with its own time) instead of dropping them. On simulated
    time (``use_sim_time``) each timer call is one tick (/clock may jump by several periods).
    Commands, state and diagnostics go out every tick, markers at 10 Hz.
    """

    def __init__(self, **node_options) -> None:
        """Args: node_options: passed to rclpy's Node (context, parameter_overrides)."""
        super().__init__("controller", **node_options)
        self._log = NodeLog(self.get_logger())
        values = declare_node_parameters(self, NODES["controller"],
                                         on_change=self.on_parameters_changed)
        self.settings: ControllerNodeParameters = values["node"]
        self.core = ElasticPathController(
            values[""], wheelchair=values["wheelchair"], scooter=values["scooter"],
            elastic_translation=values["elastic_translation"],
            elastic_rotation=values["elastic_rotation"], orientation=values["orientation"],
            drive=values["drive"], wheelchair_geometry=values["wheelchair_geometry"],
            free_mode=values["free_mode"])
        self.geometry: ScooterGeometry = values["scooter_geometry"]
        self.feedback = PathFeedback(values["feedback"])
        self.is_scooter = self.core.vehicle is VehicleKind.SCOOTER
        self.latest_odometry: Odometry | None = None
        self.odometry_fault = ""  # why latest_odometry is unusable ('' when it is usable)
        self.latest_intent: UserIntent | None = None
        self.latest_steering: SteeringSample | None = None
        self.last_tick_stamp_ns: int | None = None
        self.last_marker_stamp_ns: int | None = None
        self.rejected = 0
        self.control_timer = None
        self.schedule: DeadlineSchedule | None = None
        self._pending_path = None  # realtime: a requested path whose set-up is done
        self._pending_path_lock = threading.Lock()
        # Filled and published every tick (see controller_io: reuse is safe and cheaper).
        self.state_message = ElasticState()
        self.twist_pair = (TwistStamped(), Twist())
        self.steering_message = SteeringCommand()

        subscriptions = {names.ODOM: self.on_odometry, names.USER_INTENT: self.on_intent,
                         names.PATH_REQUEST: self.on_path_request,
                         names.PLANNED_PATH: self.on_planned_path, names.LOCK: self.on_lock,
                         names.MANUAL: self.on_manual}
        if self.is_scooter:
            subscriptions[names.JOINT_STATES] = self.on_joint_states
        endpoints = NODES["controller"].endpoints_for(self.core.vehicle, values)
        publishers = create_endpoints(self, endpoints, subscriptions).publishers
        if self.is_scooter:
            self.steering_publisher = publishers[names.STEERING_COMMAND]
        else:
            self.twist_publisher = publishers[names.CMD_VEL]
        self.state_publisher = publishers[names.ELASTIC_STATE]
        self.path_publisher = publishers[names.GUIDE_PATH]
        self.definition_publisher = publishers[names.PATH_DEFINITION]
        self.marker_publisher = publishers[names.MARKERS]
        self.feedback_publisher = publishers.get(names.JOY_FEEDBACK)
        self.diagnostics = DiagnosticsPublisher(self)

        if not self.settings.lockstep:
            period_s = 1.0 / self.core.params.control_rate_hz
            if not self.get_parameter("use_sim_time").value:
                self.schedule = DeadlineSchedule(int(round(period_s * NS_PER_S)))
            self.control_timer = self.create_timer(period_s, self.on_control_tick)

        # After the schema checks: an orientation mode the path cannot serve is refused too.
        self.add_on_set_parameters_callback(self.check_orientation_against_path)
        if self.settings.path_file:
            path = load_path_file(self.settings.path_file)
            problem = self.core.orientation_problem(path=path)
            if problem:
                raise ValueError(f"node.path_file {self.settings.path_file}: {problem}")
            self.use_path(path)

    # ------------------------------------------------------------------ callbacks
    def on_parameters_changed(self, changes) -> None:
        schemas = {}
        for prefix, value in changes.items():
            if prefix == "node":
                self.settings = value
            elif prefix == "scooter_geometry":
                self.geometry = value
            elif prefix == "feedback":
                self.feedback.params = value
            else:
                schemas["params" if prefix == "" else prefix] = value
        self.core.update_parameters(**schemas)
        if "" in changes:
            self.set_control_period(1.0 / self.core.params.control_rate_hz)

    def check_orientation_against_path(self, parameters) -> SetParametersResult:
        """Refuse orientation.mode waypoint_headings while the path gives no headings (the
        schema alone cannot know the path)."""
        for parameter in parameters:
            if parameter.name == "orientation.mode" and parameter.value != getattr(
                    self.core.orientation.mode, "value", None):
                try:
                    profile = dataclasses.replace(self.core.orientation,
                                                  mode=parameter.value)
                except (TypeError, ValueError):
                    break  # the schema's own callback gives the reason
                problem = self.core.orientation_problem(profile=profile)
                if problem:
                    return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def set_control_period(self, period_s: float) -> None:
        """A new control_rate_hz applies from the next tick."""
        period_ns = int(round(period_s * NS_PER_S))
        if self.control_timer is not None and self.control_timer.timer_period_ns != period_ns:
            self.control_timer.timer_period_ns = period_ns
            if self.schedule is not None:
                self.schedule.set_period(period_ns)

    def on_odometry(self, message: Odometry) -> None:
        # A bad sample is kept (not dropped): it is the newest, so the next ticks FAULT.
        self.odometry_fault = odometry_problem(message, frame_id=self.settings.path_frame_id)
        if self.odometry_fault:
            self.reject(self.odometry_fault)
        self.latest_odometry = message
        self.tick_if_step_complete()

    def on_intent(self, message: UserIntent) -> None:
        problem = intent_problem(message)
        if problem:
            self.reject(problem)  # kept too: the core FAULTs on it
        self.latest_intent = message
        self.tick_if_step_complete()

    def on_joint_states(self, message: JointState) -> None:
        sample = steering_sample_from_joints(
            ns_from_stamp(message.header.stamp), dict(zip(message.name, message.position)),
            self.geometry, self.latest_steering,
            max_curvature_per_m=self.core.scooter.max_curvature_per_m)
        if sample is None:
            self.reject("joint_states lack usable steering angles")
            return
        self.latest_steering = sample
        self.tick_if_step_complete()

    def on_path_request(self, message: String) -> None:
        try:
            path = load_path_yaml(message.data, filename=names.PATH_REQUEST)
        except (ValueError, yaml.YAMLError) as err:
            self.reject(f"new path: {err}")
            return
        self._switch_to(path)

    def on_planned_path(self, message: Path) -> None:
        """A nav_msgs/Path in the path frame: smoothed into a waypoint path within 2 cm of
        its poses (``path_from_poses``), then switched to as a path request is."""
        if message.header.frame_id != self.settings.path_frame_id:
            self.reject(f"planned path in frame '{message.header.frame_id}', expected "
                        f"'{self.settings.path_frame_id}' (node.path_frame_id)")
            return
        points = ([pose.pose.position.x for pose in message.poses],
                  [pose.pose.position.y for pose in message.poses])
        if self.settings.lockstep:
            path = self._smoothed(points)
            if path is not None:
                self._switch_to(path)
            return
        # Realtime: smoothing (seconds on a loaded machine) runs beside the control loop.
        threading.Thread(target=self._prepare_planned_path, args=(points,), daemon=True,
                         name="planned path").start()

    def _smoothed(self, points):
        """The guiding path through a planned path's (x, y) poses, or None (refused)."""
        try:
            given = guiding_path_from_poses(*points)
        except PosesRefusedError as err:
            with self._pending_path_lock:
                self.reject(f"planned path: {err}")
            return None
        self._log.info(
            f"planned path of {len(points[0])} poses: a {given.path.length_m:.3g} m "
            f"guiding path within {given.max_deviation_m * 100:.2g} cm of them")
        return given.path

    def _prepare_planned_path(self, points) -> None:
        try:
            path = self._smoothed(points)
        except Exception as err:  # noqa: BLE001 - a worker thread must not die silently
            self._log.error(f"planned path: smoothing failed: {err!r}")
            return
        if path is not None:
            self._prepare_path(path)

    def _switch_to(self, path) -> None:
        problem = self.core.orientation_problem(path=path)
        if problem:
            self.reject(f"new path: {problem}")
            return
        if self.settings.lockstep:
            # Lockstep: the switch happens at this message, whatever the set-up costs, so
            # that a run is the same at any machine load (a re-run switches at the same tick).
            self.use_path(path)
            self._log.info("switched to a new guiding path; waiting for a neutral input")
            return
        # Realtime: the new path's global-search set-up (its dense samples: a long path's
        # take a while on a loaded machine) runs beside the control loop, which ticks on
        # meanwhile (on the old path, or FAULT without one); the next tick
        # after it is ready switches.
        threading.Thread(target=self._prepare_path, args=(path,), daemon=True,
                         name="path set-up").start()

    def _prepare_path(self, path) -> None:
        try:
            path.prepare_search()
        except Exception as err:  # noqa: BLE001 - a worker thread must not die silently
            self._log.error(f"new path: set-up failed: {err!r}")
            return
        with self._pending_path_lock:
            self._pending_path = path

    def on_lock(self, message: Bool) -> None:
        self.core.locked = bool(message.data)

    def on_manual(self, message: Bool) -> None:
        self.core.manual = bool(message.data)

    def on_control_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        ticks = 1 if self.schedule is None else self.schedule.due(now_ns)
        for index in range(ticks):
            self.tick(now_ns if index == 0 else self.get_clock().now().nanoseconds)

    # ------------------------------------------------------------------- the work
    def reject(self, reason: str) -> None:
        """Count a refused message (diagnostics rejected_messages) and say why (throttled)."""
        self.rejected += 1
        self._log.throttled_warning(f"rejected {reason}")

    def use_path(self, path) -> None:
        self.core.set_path(path)
        stamp_ns = self.get_clock().now().nanoseconds
        self.path_publisher.publish(path_message(
            path, frame_id=self.settings.path_frame_id, stamp_ns=stamp_ns,
            spacing_m=self.settings.path_publish_spacing_m))
        self.definition_publisher.publish(String(data=path_to_yaml(path)))

    def tick_if_step_complete(self) -> None:
        """Lockstep: tick once when odometry, intent (and steering) of one stamp are in."""
        if not self.settings.lockstep:
            return
        if self.latest_odometry is None or self.latest_intent is None:
            return
        stamp_ns = ns_from_stamp(self.latest_odometry.header.stamp)
        if ns_from_stamp(self.latest_intent.header.stamp) != stamp_ns:
            return
        if self.is_scooter and (self.latest_steering is None
                                or self.latest_steering.stamp_ns != stamp_ns):
            return
        if stamp_ns == self.last_tick_stamp_ns:
            return
        self.tick(stamp_ns)

    def tick(self, now_ns: int) -> None:
        with self._pending_path_lock:
            pending, self._pending_path = self._pending_path, None
        if pending is not None:
            problem = self.core.orientation_problem(path=pending)
            if problem:  # the mode changed while the path was being set up
                self.reject(f"new path: {problem}")
            else:
                self.use_path(pending)
                self._log.info(
                    "switched to a new guiding path; waiting for a neutral input")
        self.last_tick_stamp_ns = now_ns
        fault = ""
        pose = None
        if self.latest_odometry is not None:
            fault = self.odometry_fault
            angle = (self.latest_steering.front_wheel_angle_rad
                     if self.is_scooter and self.latest_steering is not None else None)
            pose = pose_from_odometry(self.latest_odometry, front_wheel_angle_rad=angle)
        intent = (intent_from_message(self.latest_intent)
                  if self.latest_intent is not None else None)
        output = self.core.step(now_ns, pose, intent, self.latest_steering, fault=fault)
        self.publish_output(output)

    def publish_output(self, output) -> None:
        base = self.settings.base_frame_id
        if self.is_scooter:
            self.steering_publisher.publish(steering_command_message(
                output, frame_id=base, into=self.steering_message))
        else:
            stamped, twist = twist_messages(output, frame_id=base, into=self.twist_pair)
            self.twist_publisher.publish(stamped if self.settings.publish_stamped_twist
                                         else twist)
        self.state_publisher.publish(elastic_state_message(
            output, frame_id=self.settings.path_frame_id,
            method=self.core.params.normal_input_method, into=self.state_message))
        if self.feedback_publisher is not None:
            law = self.core.scooter if self.is_scooter else self.core.wheelchair
            self.feedback_publisher.publish(joy_feedback_message(self.feedback.update_from_tick(
                output.stamp_ns, is_moving=output.mode not in (Mode.FAULT, Mode.STOPPED),
                lateral_m=output.lateral_m, alpha=output.alpha_translation,
                saturation_m=law.max_restoring_deviation_m)))
        if (self.last_marker_stamp_ns is None or output.stamp_ns < self.last_marker_stamp_ns
                or output.stamp_ns - self.last_marker_stamp_ns >= MARKER_PERIOD_NS):
            self.last_marker_stamp_ns = output.stamp_ns
            self.marker_publisher.publish(self.markers(output))
        level = {Mode.FAULT: Level.ERROR, Mode.STOPPED: Level.WARN}.get(output.mode, Level.OK)
        self.diagnostics.report(level, output.fault_reason or output.mode.name.lower(),
                                mode=output.mode.name, rejected_messages=self.rejected,
                                limits_engaged=output.limits)

    def markers(self, output) -> MarkerArray:
        """The projection onto the path and the normal input, for RViz."""
        array = MarkerArray()
        if (self.core.path is None or output.mode is Mode.FAULT
                or output.reason_code in WAITING_CODES):  # no projection to show
            return array
        sample = self.core.path.sample(output.s_m)
        marker = Marker(type=Marker.SPHERE, action=Marker.ADD, ns="projection", id=0)
        marker.header.frame_id = self.settings.path_frame_id
        marker.header.stamp = self.get_clock().now().to_msg()
        marker.pose.position.x, marker.pose.position.y = float(sample.x_m), float(sample.y_m)
        marker.pose.orientation.w = 1.0
        marker.scale.x = marker.scale.y = marker.scale.z = 0.1
        marker.color.r, marker.color.g, marker.color.a = 0.1, 0.8, 1.0
        array.markers.append(marker)
        return array


def main(args=None) -> int:
    """``ros2 run epc_ros controller``."""
    # EventsExecutor: less CPU per tick and a punctual timer at 1 kHz (see node_main).
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
