"""The simulated vehicle and the clock: steps the scenario's plant in lockstep or in real time.

Lockstep (default): publish step k (clock, ground truth, joint states; Scooter: ground truth,
then after the operator's handle wrench for k, the F/T reading and joint states), then wait
for the driver's command for step k (matched in FIFO order, one per step) and advance. A
wall-clock watchdog ends a run whose chain stops answering: diagnostic ERROR, exit 1.
Realtime: a wall timer steps at 1/step_s with the latest command; the wheelchair's own
command timeout stops the base when commands stop.

Obstacles: the scenario's, changed at run time by requests on ``sim/obstacle_request``
(``epc_ros.core.sim.obstacles``); every change republishes the whole set on the latched
``sim/obstacles``, and each step's footprint clearance against the current set is tracked
(diagnostics). A refused request is logged and counted; the world stays as it was.
"""

from __future__ import annotations

import collections
import enum
import math
import sys
import time
from pathlib import Path

from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String

from epc_ros.core.kinematics.joints import WHEELCHAIR_JOINTS
from epc_ros.core.sim.obstacles import (
    FootprintClearance,
    ObstacleRequestError,
    ObstacleSet,
    parse_obstacle_request,
)
from epc_ros.core.sim.plant_models import (
    ScooterPlant,
    WheelchairPlant,
)
from epc_ros.core.sim.scenario import (
    PlantNodeParameters,
    PlantOutcome,
    RunOutcome,
    load_scenario,
    resolve_scenario_file,
)
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.namespaces import is_namespace_topic
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io import plant_io
from epc_ros.ros_io.conversions import ns_from_stamp
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Health, Level
from epc_ros.ros_io.endpoints import create_endpoints
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import StopRequest, run_node
from epc_ros.ros_io.parameters import declare_node_parameters, startup_value

__all__ = ["PlantNode", "main"]

SUPERVISOR_PERIOD_S = 0.05  # wall s between graph / watchdog checks
LINGER_S = 0.5  # wall s between the final diagnostic and exit, so it is delivered
CLOCK_PERIOD_NS = 10_000_000  # /clock at most every 10 ms of sim time (100 Hz)
IGNORED_TOPICS = frozenset({names.ROSOUT, names.PARAMETER_EVENTS})
"""Every node publishes these; a required subscriber need not record them."""

class Phase(enum.Enum):
    """Where the run is."""

    WAITING_FOR_GRAPH = "waiting for the graph"
    SETTLING = "graph complete, settling"
    AWAITING_WRENCH = "waiting for the operator's handle wrench"
    AWAITING_COMMAND = "waiting for the driver's command"
    RUNNING = "running in real time"
    FINISHED = "finished"
    FAULT = "fault"


class PlantNode(Node):
    """Simulates the scenario's vehicle and publishes its sensors, ground truth and clock."""

    def __init__(self, *, stop: StopRequest | None = None, **node_options) -> None:
        """Args: stop: requested when the run ends (None: keep spinning, as in tests);
        node_options: passed to rclpy's Node (context, parameter_overrides)."""
        super().__init__("plant", **node_options)
        self._log = NodeLog(self.get_logger())
        self._stop = stop
        self.exit_code = 0
        # The scenario says which vehicle (so which models) before anything is declared.
        scenario_file = resolve_scenario_file(
            startup_value(self, "scenario_file", PlantNodeParameters().scenario_file),
            plant_io.scenario_search_dirs())
        self._scenario = load_scenario(scenario_file)
        self._vehicle = self._scenario.vehicle
        models = declare_node_parameters(self, NODES["plant"], vehicle=self._vehicle)
        self._params: PlantNodeParameters = models[""]
        self.add_on_set_parameters_callback(self._reject_model_changes)
        self._plant = self._build_plant(models)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._phase = Phase.WAITING_FOR_GRAPH
        self._phase_since = time.monotonic()
        self._started = time.monotonic()
        self._step_index = 0
        self._stepping_since = time.monotonic()  # reset when step 0 is published
        self._step_1_at: float | None = None  # when step 0's command arrived
        self._last_clock_ns: int | None = None
        self._commands: collections.deque = collections.deque()
        self._counts = collections.Counter()
        self._fault_reason = ""
        self._stop_at: float | None = None
        self._missing: list[str] = []
        self._obstacles = ObstacleSet.from_obstacles(self._scenario.obstacles)
        self._clearance = FootprintClearance(self._geometry.footprint_vertices())
        self._clearance.set_obstacles(self._obstacles)
        self._last_obstacle_refusal = ""

        frames = {"frame_id": self._params.odom_frame_id,
                  "child_frame_id": self._params.base_frame_id}
        self._frames = frames
        if self._vehicle is VehicleKind.SCOOTER:
            callbacks = {names.STEERING_COMMANDS: self.on_command,
                         names.HANDLE_WRENCH: self.on_handle_wrench}
        else:
            callbacks = {names.WHEEL_COMMANDS: self.on_command}
        if self._params.open_ended:
            callbacks[names.RESET_POSE] = self.on_reset_pose
        callbacks[names.OBSTACLE_REQUEST] = self.on_obstacle_request
        endpoints = create_endpoints(
            self, NODES["plant"].endpoints_for(self._vehicle, models), callbacks)
        publishers = endpoints.publishers
        self._clock_publisher = publishers[names.CLOCK]
        self._ground_truth_publisher = publishers[names.GROUND_TRUTH]
        self._joint_state_publisher = publishers[names.JOINT_STATES]
        self._obstacle_publisher = publishers[names.OBSTACLES]
        self._outputs = [self._ground_truth_publisher, self._joint_state_publisher]
        if self._vehicle is VehicleKind.SCOOTER:
            self._wrench_publisher = publishers[names.FT_WRENCH]
            self._outputs.append(self._wrench_publisher)
        # A reset or an obstacle request has no publisher until someone sends one: neither
        # is an input to wait for.
        self._inputs = [subscription for topic, subscription in endpoints.subscriptions.items()
                        if topic not in (names.RESET_POSE, names.OBSTACLE_REQUEST)]

        self._publish_obstacles()
        self.create_timer(SUPERVISOR_PERIOD_S, self.on_supervisor_tick, clock=self._wall)
        self.diagnostics = DiagnosticsPublisher(
            self, sample=self._health, stamp_ns=lambda: self._plant.time_ns)
        self._step_timer = None
        self._log.info(
            f"scenario {self._scenario.name!r} ({scenario_file}): {self._vehicle.value}, "
            f"{'open-ended' if self._params.open_ended else self._scenario.step_count} steps "
            f"of {self._scenario.step_s:g} s, "
            f"{'lockstep' if self._params.lockstep else 'realtime'}")
        if not self._params.wait_for_graph:
            self._begin_run()

    # --- set-up ------------------------------------------------------------------------------
    def _build_plant(self, models: dict) -> WheelchairPlant | ScooterPlant:
        pose = self._scenario.start_pose
        if self._vehicle is VehicleKind.SCOOTER:
            self._geometry = models["scooter_geometry"]
            self._joint_names = plant_io.scooter_joint_names(
                len(self._geometry.glide_wheel_positions()),
                len(self._geometry.steering_wheel_positions()))
            self._command_count = len(self._geometry.steering_wheel_positions())
            return ScooterPlant(self._geometry, models["scooter_plant"], initial_pose=pose)
        self._geometry = models["wheelchair_geometry"]
        self._joint_names = WHEELCHAIR_JOINTS
        self._command_count = len(WHEELCHAIR_JOINTS)
        return WheelchairPlant(self._geometry, models["wheelchair_plant"], initial_pose=pose)

    def _reject_model_changes(self, parameters) -> SetParametersResult:
        prefixes = tuple(slot.prefix + "." for slot in NODES["plant"].slots(self._vehicle)
                         if slot.prefix)
        for parameter in parameters:
            if parameter.name.startswith(prefixes):
                return SetParametersResult(
                    successful=False,
                    reason=f"{parameter.name} is read at start-up only (the plant is built once "
                    "per run)")
        return SetParametersResult(successful=True)

    # --- callbacks ---------------------------------------------------------------------------
    def on_command(self, message: Float64MultiArray) -> None:
        """A driver command: queued for its step (lockstep) or applied now (realtime)."""
        values = plant_io.command_values(message.data, self._command_count)
        if values is None:
            self._counts["rejected_commands"] += 1
            self._log.throttled_warning(
                f"rejected command {list(message.data)!r}: need {self._command_count} finite "
                "values")
        if self._params.lockstep:
            if self._phase not in (Phase.AWAITING_WRENCH, Phase.AWAITING_COMMAND):
                self._counts["unexpected_commands"] += 1  # before step 0 or after the end
                return
            self._commands.append(values)  # a bad command still answers its step
            self._advance()
        elif values is not None:
            self._apply_command(values)

    def on_handle_wrench(self, message: WrenchStamped) -> None:
        """The operator's true push on the handle (base frame)."""
        values = plant_io.wrench_values(message)
        if values is None or message.header.frame_id not in ("", self._params.base_frame_id):
            self._counts["rejected_wrenches"] += 1
            self._log.throttled_warning(
                f"rejected handle wrench (frame {message.header.frame_id!r}, not finite, beyond "
                f"{plant_io.MAX_HANDLE_WRENCH:g} or not {self._params.base_frame_id!r}): the "
                "operator lets go")
            values = (0.0, 0.0, 0.0)
        if not self._params.lockstep:
            self._plant.set_handle_wrench(*values)
            return
        if self._phase is not Phase.AWAITING_WRENCH:
            self._counts["unexpected_wrenches"] += 1
            return
        if ns_from_stamp(message.header.stamp) != self._plant.time_ns:
            self._counts["stale_wrenches"] += 1
            return
        self._plant.set_handle_wrench(*values)
        self._publish_sensors()
        self._set_phase(Phase.AWAITING_COMMAND)
        self._advance()

    def on_reset_pose(self, message: PoseStamped) -> None:
        """Simulation only (open-ended runs): put the vehicle at rest at the given pose."""
        pose = plant_io.planar_pose(message)
        if pose is None or message.header.frame_id not in ("", self._params.odom_frame_id):
            self._counts["rejected_resets"] += 1
            self._log.throttled_warning(
                f"rejected reset pose (frame {message.header.frame_id!r}, not finite or "
                f"beyond {plant_io.MAX_RESET_COORDINATE_M:g} m): the vehicle stays")
            return
        self._plant.reset_pose(pose)
        self._counts["resets"] += 1
        self._log.info(f"reset to x {pose[0]:.3f} m, y {pose[1]:.3f} m, yaw "
                       f"{pose[2]:.3f} rad at {self._plant.time_ns / NS_PER_S:.3f} s")

    def on_obstacle_request(self, message: String) -> None:
        """Simulation only: add or remove an obstacle (a refused request changes nothing)."""
        try:
            updated = self._obstacles.apply(parse_obstacle_request(message.data))
        except ObstacleRequestError as err:
            self._counts["rejected_obstacle_requests"] += 1
            self._last_obstacle_refusal = f"{err.kind.value}: {err}"
            self._log.throttled_warning(f"refused obstacle request ({err.kind.value}): {err}")
            return
        self._obstacles = updated
        self._counts["obstacle_requests"] += 1
        self._clearance.set_obstacles(updated)
        self._publish_obstacles()
        self._log.info(
            f"obstacles now {list(updated.ids)} at {self._plant.time_ns / NS_PER_S:.3f} s")

    def on_supervisor_tick(self) -> None:
        """Wall-clock checks: graph readiness before the run, the lockstep watchdog, exit."""
        now = time.monotonic()
        if self._stop_at is not None and now >= self._stop_at:
            self._stop_at = None
            if self._stop is not None:
                self._stop.request()
            return
        if self._phase is Phase.WAITING_FOR_GRAPH:
            self._missing = self._missing_connections()
            if not self._missing:
                self._set_phase(Phase.SETTLING)
            elif now - self._started > self._params.startup_timeout_s:
                self._fail(RunOutcome.GRAPH_INCOMPLETE,
                           f"the graph is incomplete after {self._params.startup_timeout_s:g} s:"
                           f" missing {', '.join(self._missing)}")
        elif self._phase is Phase.SETTLING:
            if now - self._phase_since >= self._params.graph_settle_s:
                self._begin_run()
        elif self._phase in (Phase.AWAITING_WRENCH, Phase.AWAITING_COMMAND):
            if now - self._phase_since > self._params.lockstep_watchdog_s:
                awaited = (names.HANDLE_WRENCH if self._phase is Phase.AWAITING_WRENCH
                           else "driver command")
                self._fail(RunOutcome.LOCKSTEP_STALL,
                           f"lockstep watchdog: no {awaited} for step {self._step_index} "
                           f"within {self._params.lockstep_watchdog_s:g} s", awaited=awaited)

    def on_step_tick(self) -> None:
        """Realtime: advance one step with the latest command."""
        if self._phase is not Phase.RUNNING:
            return
        self._step_and_publish()

    # --- the run -----------------------------------------------------------------------------
    def _begin_run(self) -> None:
        self._stepping_since = time.monotonic()
        self._log.info("the graph is complete: publishing step 0")
        if self._params.lockstep:
            self._publish_step()
        else:
            self._set_phase(Phase.RUNNING)
            self._publish_step()
            self._step_timer = self.create_timer(self._scenario.step_s, self.on_step_tick,
                                                 clock=self._wall)

    def _advance(self) -> None:
        """Lockstep: consume queued commands, one per step, while the step awaits one."""
        while self._phase is Phase.AWAITING_COMMAND and self._commands:
            values = self._commands.popleft()
            if values is not None:
                self._apply_command(values)
            if self._step_index >= self._scenario.step_count:
                self._finish()
                return
            self._step_and_publish()

    def _step_and_publish(self) -> None:
        self._plant.step(self._scenario.step_s)
        self._step_index += 1
        if self._step_index == 1:
            self._step_1_at = time.monotonic()
        self._publish_step()
        if (not self._params.lockstep and not self._params.open_ended
                and self._step_index >= self._scenario.step_count):
            self._finish()

    def _publish_step(self) -> None:
        # The messages that start the step's chain go first, /clock after them: the operator
        # and odometry (which read stamps, not their clock) start at once instead of first
        # waking for /clock, and the nodes that do read their clock (input, controller,
        # driver) are one or more hops later, by when /clock for this step has long arrived.
        time_ns = self._plant.time_ns
        self._ground_truth_publisher.publish(plant_io.ground_truth_message(
            time_ns, self._plant.pose, self._plant.twist, **self._frames))
        self._observe_clearance()
        if self._vehicle is VehicleKind.SCOOTER and self._params.lockstep:
            self._publish_clock(time_ns)
            self._set_phase(Phase.AWAITING_WRENCH)
            return
        self._publish_sensors()
        self._publish_clock(time_ns)
        if self._params.lockstep:
            self._set_phase(Phase.AWAITING_COMMAND)

    def _publish_obstacles(self) -> None:
        self._obstacle_publisher.publish(plant_io.obstacle_markers(
            self._obstacles.obstacles, ids=self._obstacles.ids,
            frame_id=self._params.odom_frame_id))

    def _observe_clearance(self) -> None:
        """The footprint's clearance at the published step; a contact's start is logged."""
        was_in_contact = self._clearance.is_in_contact
        self._clearance.observe(self._plant.pose)
        if self._clearance.is_in_contact and not was_in_contact:
            self._log.throttled_warning(
                f"the footprint touches obstacle {self._clearance.nearest_id} (clearance "
                f"{self._clearance.clearance_m:.3f} m) at {self._plant.time_ns / NS_PER_S:.3f} s")

    def _publish_clock(self, time_ns: int) -> None:
        """/clock at the plant time, at most every CLOCK_PERIOD_NS of it (each step below).

        /clock goes to every node on sim time (five, with the recorder), so at 1 kHz it
        was a fifth of all the graph's deliveries. No node computes on its clock: the chain
        reads stamps; the clock stamps diagnostics and markers and judges the input's
        staleness, whose tolerances (>= 20 ms ahead) exceed the period.
        """
        if self._last_clock_ns is None or time_ns - self._last_clock_ns >= CLOCK_PERIOD_NS:
            self._last_clock_ns = time_ns
            self._clock_publisher.publish(plant_io.clock_message(time_ns))

    def _publish_sensors(self) -> None:
        time_ns = self._plant.time_ns
        if self._vehicle is VehicleKind.SCOOTER:
            self._wrench_publisher.publish(plant_io.wrench_message(
                time_ns, self._plant.measure_handle_wrench(),
                frame_id=self._params.ft_frame_id))
            positions = [*self._plant.measure_glide_wheel_positions(),
                         *self._plant.steering_angles]
            self._joint_state_publisher.publish(plant_io.joint_state_message(
                time_ns, self._joint_names, positions))
        else:
            self._joint_state_publisher.publish(plant_io.joint_state_message(
                time_ns, self._joint_names, self._plant.encoder_positions,
                self._plant.wheel_speeds))

    def _apply_command(self, values) -> None:
        if self._vehicle is VehicleKind.SCOOTER:
            self._plant.set_steering_command(values)
        else:
            self._plant.set_command(self._plant.time_ns, float(values[0]), float(values[1]))

    def _finish(self) -> None:
        self._set_phase(Phase.FINISHED)
        now = time.monotonic()
        stepping_s = now - self._stepping_since
        first_step_s = (self._step_1_at or now) - self._stepping_since
        self._log.info(
            f"finished: {self._step_index} steps, {self._plant.time_ns / NS_PER_S:g} s simulated "
            f"in {stepping_s:.3f} s wall ({1e3 * stepping_s / max(1, self._step_index):.3f} "
            f"ms per step; step 0 took {first_step_s:.3f} s)")
        self.diagnostics.publish()
        self._write_outcome(PlantOutcome(
            RunOutcome.FINISHED, self._step_index, wall_time_stepping_s=stepping_s,
            wall_time_first_step_s=first_step_s))
        if self._params.exit_when_done:
            self._stop_at = time.monotonic() + LINGER_S

    def _fail(self, outcome: RunOutcome, reason: str, *, awaited: str = "") -> None:
        self._fault_reason = reason
        stepping = self._phase not in (Phase.WAITING_FOR_GRAPH, Phase.SETTLING)  # step 0 out
        now = time.monotonic()
        self._write_outcome(PlantOutcome(
            outcome, self._step_index, reason=reason,
            stalled_step=self._step_index if outcome is RunOutcome.LOCKSTEP_STALL else None,
            awaited=awaited,
            wall_time_stepping_s=now - self._stepping_since if stepping else math.nan,
            wall_time_first_step_s=((self._step_1_at - self._stepping_since)
                                    if stepping and self._step_1_at else math.nan)))
        self._set_phase(Phase.FAULT)
        self.exit_code = 1
        self._log.error(reason)
        self.diagnostics.publish()
        self._stop_at = time.monotonic() + LINGER_S

    def _write_outcome(self, outcome: PlantOutcome) -> None:
        """Write ``outcome_file`` whole or not at all (a reader never sees half of it)."""
        if not self._params.outcome_file:
            return
        target = Path(self._params.outcome_file)
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_name(target.name + ".partial")
            partial.write_text(outcome.to_json())
            partial.replace(target)
        except OSError as err:
            self._log.error(f"cannot write the outcome file {target}: {err}")

    def _set_phase(self, phase: Phase) -> None:
        self._phase = phase
        self._phase_since = time.monotonic()

    def _missing_connections(self) -> list[str]:
        """What the graph still lacks before step 0 (empty: complete).

        A subscriber counts only if it is not one of ``required_subscriber_nodes``: the
        recorder subscribes to every topic, and must not stand in for the node that answers
        it (seen: step 0 published while the driver had not yet subscribed to cmd_vel, a
        watchdog fault at step 0).
        """
        required = [name.strip() for name in self._params.required_subscriber_nodes.split(",")
                    if name.strip()]
        missing = []
        for publisher in self._outputs:
            consumers = self._consumer_count(publisher.topic_name, required)
            # Matched on the plant's side too: at least one subscription per consumer.
            if consumers == 0 or publisher.get_subscription_count() < consumers:
                missing.append(f"a subscriber of {publisher.topic_name}")
        if required:
            missing += self._missing_required_subscriptions(required)
        missing += [f"a publisher of {s.topic_name}" for s in self._inputs
                    if s.get_publisher_count() == 0]
        for topic in self._params.chain_topics(self._vehicle):
            if self.count_publishers(topic) == 0 or self._consumer_count(topic, required) == 0:
                missing.append(f"a publisher and a subscriber of {topic}")
        return missing

    def _consumer_count(self, topic: str, required: list[str]) -> int:
        """Subscriptions to ``topic`` of nodes other than the required (recording) ones."""
        name = self.resolve_topic_name(topic)
        return sum(1 for info in self.get_subscriptions_info_by_topic(name)
                   if info.node_name not in required)

    def _missing_required_subscriptions(self, required: list[str]) -> list[str]:
        """Each required node (the recorder) on every published topic, so it misses nothing.

        Not only the plant's outputs: every topic of the graph that has a publisher, but for
        rclpy's own (/rosout, /parameter_events) and hidden ones, so that a recorder started
        with the graph has subscribed to the controller's and odometry's outputs too before
        step 0 (it discovers topics periodically). The graph is the plant's namespace's: its
        topics and the global ones, recorded by the required node of that namespace (another
        fleet member's topics and recorder are that member's plant's concern).
        """
        namespace = self.get_namespace()
        topics = {publisher.topic_name for publisher in self._outputs}
        for topic, _types in self.get_topic_names_and_types():
            if (topic in IGNORED_TOPICS or any(part.startswith("_") for part in topic.split("/"))
                    or not is_namespace_topic(topic, namespace)
                    or self.count_publishers(topic) == 0):
                continue
            topics.add(topic)
        missing = []
        for topic in sorted(topics):
            present = {info.node_name for info in self.get_subscriptions_info_by_topic(topic)
                       if info.node_namespace == namespace}
            missing += [f"{name} subscribed to {topic}" for name in required
                        if name not in present]
        return missing

    def _health(self) -> Health:
        """This node's health for /diagnostics (sampled once a wall second, and at the end)."""
        if self._phase is Phase.FAULT:
            level, message = Level.ERROR, self._fault_reason
        elif self._phase is Phase.WAITING_FOR_GRAPH and self._missing:
            level, message = Level.OK, f"{self._phase.value}: missing {', '.join(self._missing)}"
        else:
            level, message = Level.OK, self._phase.value
        values = {
            "scenario": self._scenario.name,
            "vehicle": self._vehicle.value,
            "mode": "lockstep" if self._params.lockstep else "realtime",
            "step": self._step_index,
            "steps": self._scenario.step_count,
            "sim_time_s": f"{self._plant.time_ns / NS_PER_S:.3f}",
            "queued_commands": len(self._commands),
            "rejected_commands": self._counts["rejected_commands"],
            "rejected_wrenches": self._counts["rejected_wrenches"],
            "stale_wrenches": self._counts["stale_wrenches"],
            "unexpected_commands": self._counts["unexpected_commands"],
            "unexpected_wrenches": self._counts["unexpected_wrenches"],
            "resets": self._counts["resets"],
            "rejected_resets": self._counts["rejected_resets"],
            "obstacles": len(self._obstacles.entries),
            "obstacle_ids": ",".join(str(i) for i in self._obstacles.ids),
            "obstacle_requests": self._counts["obstacle_requests"],
            "rejected_obstacle_requests": self._counts["rejected_obstacle_requests"],
            "last_rejected_obstacle_request": self._last_obstacle_refusal,
            "footprint_clearance_m": f"{self._clearance.clearance_m:.4f}",
            "min_footprint_clearance_m": f"{self._clearance.min_clearance_m:.4f}",
            "obstacle_contact_steps": self._clearance.contact_steps,
            "finished": self._phase is Phase.FINISHED,
        }
        if self._vehicle is VehicleKind.WHEELCHAIR:
            values["command_timed_out"] = self._plant.is_timed_out
        return Health(level, message, values)


def main(args=None) -> int:
    """Run the plant; exit 1 after a lockstep watchdog fault, 2 for a bad configuration."""
    stop = StopRequest()
    holder: list[PlantNode] = []

    def build() -> PlantNode:
        holder.append(PlantNode(stop=stop))
        return holder[0]

    try:
        status = run_node(build, args, stop=stop)
    except OSError as err:  # an unreadable scenario (bad values: run_node reports them)
        print(f"error: {err}", file=sys.stderr, flush=True)
        return 2
    return holder[0].exit_code if holder and holder[0].exit_code else status
