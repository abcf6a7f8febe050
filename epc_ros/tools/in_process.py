"""The simulated graph in one process: the nodes' core objects stepped in lockstep, no DDS.

Each step does what the lockstep graph does in the same order (see the nodes in
``epc_ros.nodes``): the plant's ground truth goes to the operator, whose input (a joystick,
or the handle wrench the plant then measures with its F/T sensor) goes through the input
node's shaper and start-up interlock; the encoders go through the odometry fusion; the
controller ticks on odometry, intent (and, for the Scooter, the measured steering) of one
stamp; the driver turns its command into what the plant's motors take; the plant steps.
The objects are built from the same parameters the graph's nodes get
(``sim.node_parameters``: the vehicle config, the scenario's overrides, the sim wiring).

What the nodes' messages do to values is kept: joystick axes are float32 in sensor_msgs/Joy;
a command stamped 0 is timed by the driver's clock; clocks advance with /clock, which the
plant publishes at most every ``CLOCK_PERIOD_NS``. Rejections the graph counts and logs
(non-finite samples, wrong frames) are answered as the nodes answer them, without the logs.

A run gives the arrays ``run_report.load_run_series`` reads from a graph run's bag, so its
summary is computed by the same code (``run_report.summarize_series``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from epc_ros.core.control.controller import (
    ControllerOutput,
    ElasticPathController,
    IntentSample,
    PoseSample,
    steering_sample_from_joints,
)
from epc_ros.core.control.driver_logic import StartupInterlock, SteeringDriver, WheelDriver
from epc_ros.core.estimation.odometry_fusion import (
    OdometryUpdate,
    ScooterOdometry,
    WheelchairOdometry,
)
from epc_ros.core.files.path_files import load_path_yaml, path_to_yaml
from epc_ros.core.input.input_shaping import JoystickShaper, WrenchShaper
from epc_ros.core.kinematics.joints import STEERING_JOINTS
from epc_ros.core.parameters import parameter_specs
from epc_ros.core.sim.operator_behaviour import (
    ArcLengthTracker,
    StopWatcher,
    forward_push_force_n,
    joystick_axes,
)
from epc_ros.core.sim.operator_model import operator_input
from epc_ros.core.sim.plant_models import ScooterPlant, WheelchairPlant
from epc_ros.core.sim.scenario import Scenario, load_scenario
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES, flat_parameters

__all__ = ["CHAIN_NODES", "CLOCK_PERIOD_NS", "InProcessRun", "ScooterChain", "ScooterStep",
           "chain_values", "node_values", "run_in_process"]

CLOCK_PERIOD_NS = 10_000_000
"""The plant's /clock period on sim time (nodes/plant.py): the clocks the input node and the
driver read lag a step shorter than this."""
MAX_HANDLE_WRENCH = 1e4
"""The plant's bound on a plausible handle wrench (ros_io.plant_io.MAX_HANDLE_WRENCH, which
imports ROS messages): beyond it the operator counts as letting go."""
MAX_POSE_COORDINATE_M = 1e6

WrenchFault = Callable[[int, tuple[float, float, float]], tuple[float, float, float]]
"""(stamp ns, F/T reading (N, N, N m)) -> the reading the input node gets."""
EncoderFault = Callable[[int, np.ndarray], np.ndarray]
"""(stamp ns, glide-wheel positions (rad, cumulative)) -> the positions the odometry and the
controller get (the campaign's stuck or slipping encoder, no DDS)."""


@dataclasses.dataclass
class InProcessRun:
    """One in-process run.

    series: the arrays of ``run_report.load_run_series`` (times in s from 0).
    state_time_ns, truth_time_ns: the stamps of the controller ticks and ground truth.
    wrench_time_ns, wrench_force_n: the F/T sensor's samples (Scooter; empty otherwise):
        stamps and raw (f_x, f_y) in the sensor frame (N).
    document: the params file the graph would have run with ({node: {ros__parameters}}).
    truth_twist: the ground-truth twist at M at each of its stamps, ``(N, 3)`` (m/s, m/s,
        rad/s, base frame: the ground-truth Odometry's twist).
    steering_rad: the Scooter's steering angles at each ground-truth stamp, ``(N, wheels)``
        (rad, the joint_states the step published; empty for the wheelchair).
    intent: the user intent of each tick, ``(ticks, 3)``: (force_x, force_y, torque_z) as
        the controller read it (N, N, N*m, base frame; joystick units for the wheelchair).
    steering_command: the Scooter's (front_wheel_angle_rad, curvature_command_per_m) of
        each tick, ``(ticks, 2)`` (empty for the wheelchair).
    wheel_command_rad: the angles the Scooter's driver sent the steering motors after each
        tick, ``(ticks, wheels)`` (rad; the last tick's is never sent; empty for the
        wheelchair).
    """

    scenario: Scenario
    series: dict[str, np.ndarray]
    state_time_ns: np.ndarray
    truth_time_ns: np.ndarray
    wrench_time_ns: np.ndarray
    wrench_force_n: np.ndarray
    document: dict[str, Any]
    truth_twist: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    steering_rad: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    intent: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    steering_command: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros((0, 2)))
    wheel_command_rad: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros((0, 3)))


def node_values(node_name: str, vehicle: VehicleKind, section: dict[str, Any]) -> dict[str, Any]:
    """{slot key: validated schema} of one node from its flat ``ros__parameters``, as
    ``ros_io.parameters.declare_node_parameters`` builds them (arrays become tuples).

    Raises:
        ValueError: a value breaks its schema or the node's cross-field check.
    """
    spec = NODES[node_name]
    values: dict[str, Any] = {}
    for slot in spec.slots(vehicle):
        changes = {}
        for field in parameter_specs(slot.schema):
            name = slot.ros_name(field.name)
            if name in section:
                value = section[name]
                changes[field.name] = tuple(value) if isinstance(value, list) else value
        values[slot.name] = slot.schema(**changes)
    if spec.check is not None:
        spec.check(values)
    return values


CHAIN_NODES = ("plant", "input", "odometry", "controller", "driver")
"""The nodes whose core objects the in-process chain steps."""


def chain_values(scenario: Scenario, scenario_file: Path, run_dir: Path | None = None
                 ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """The params file the graph would run ``scenario`` with ({node: {ros__parameters}}),
    and {node: {slot: validated schema}} of the chain's nodes from it (``node_values``)."""
    from epc_ros.tools.sim import node_parameters

    document = node_parameters(scenario, Path(scenario_file), Path(run_dir or "."), False)
    sections = _flat_sections(document)
    vehicle = VehicleKind(getattr(scenario.vehicle, "value", scenario.vehicle))
    values = {name: node_values(name, vehicle, sections.get(name, {})) for name in CHAIN_NODES}
    return document, values


def _flat_sections(document: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """{node: {dotted ROS name: value}}: the config's nested blocks and the scenario's dotted
    overrides in one spelling (later entries win, as in the params file ``sim`` writes)."""
    return {name: flat_parameters(dict(section.get("ros__parameters", {})))
            for name, section in document.items()}


class _Clock:
    """A node's sim-time clock: the last /clock the plant published (0 before the first)."""

    def __init__(self) -> None:
        self.now_ns = 0
        self._last_ns: int | None = None

    def publish(self, time_ns: int) -> None:
        if self._last_ns is None or time_ns - self._last_ns >= CLOCK_PERIOD_NS:
            self._last_ns = self.now_ns = time_ns


class _Recorder:
    """What the recorder keeps of a run, as rows."""

    def __init__(self) -> None:
        self.state: list[tuple] = []
        self.truth: list[tuple] = []
        self.truth_twist: list[tuple[float, float, float]] = []
        self.wrench: list[tuple] = []
        self.steering: list[tuple[float, ...]] = []
        self.intent: list[tuple[float, float, float]] = []
        self.command: list[tuple[float, float]] = []
        self.wheel_command: list[tuple[float, ...]] = []

    def tick(self, output, intent: IntentSample) -> None:
        self.intent.append((intent.force_x, intent.force_y, intent.torque_z))
        self.command.append((output.front_wheel_angle_rad, output.curvature_command_per_m))
        self.state.append((output.stamp_ns, output.s_m, output.lateral_m,
                           output.heading_error_rad, output.alpha_translation,
                           output.alpha_rotation, output.normal_input, output.speed_mps,
                           int(output.mode), int(output.limits), output.orientation_error_rad,
                           output.torque_input))

    def ground_truth(self, time_ns: int, pose, twist) -> None:
        self.truth.append((time_ns, float(pose[0]), float(pose[1]), float(pose[2])))
        self.truth_twist.append((float(twist[0]), float(twist[1]), float(twist[2])))


def _interlocked_intent(interlock: StartupInterlock, stamp_ns: int, *, is_rejected: bool,
                        is_neutral: bool, is_released: bool, is_usable: bool,
                        force: tuple[float, float, float]) -> IntentSample:
    """The input node's UserIntent as the controller reads it: the shaped force when the
    interlock allows motion, else zeros and disabled (nodes/input.py)."""
    enabled = interlock.update(is_rejected=is_rejected, is_neutral=is_neutral,
                               is_released=is_released, is_usable=is_usable)
    if not enabled:
        return IntentSample(stamp_ns, 0.0, 0.0, 0.0, 0.0, False)
    force_x, force_y, torque_z = force
    return IntentSample(stamp_ns, force_x, force_x, force_y, torque_z, True)


def _joystick_intent(shaper: JoystickShaper, interlock: StartupInterlock, axes: list[float],
                     mapping, stamp_ns: int, now_ns: int) -> IntentSample:
    """The input node's answer to one Joy sample (nodes/input.py ``on_joy``)."""
    pressed = None if mapping.enable_button < 0 else True
    command = shaper.update(axes[mapping.forward_axis], axes[mapping.lateral_axis],
                            stamp_ns=stamp_ns, now_ns=now_ns, enable_pressed=pressed)
    return _interlocked_intent(
        interlock, stamp_ns, is_rejected=not command.ok, is_neutral=command.is_neutral,
        is_released=command.ok and not command.is_enabled, is_usable=command.ok,
        force=(command.forward, command.lateral, 0.0))


def _operator_position(truth_pose, tracker: ArcLengthTracker) -> float | None:
    """The operator's arc length, None for implausible ground truth (hands off)."""
    x, y = float(truth_pose[0]), float(truth_pose[1])
    if not (abs(x) <= MAX_POSE_COORDINATE_M and abs(y) <= MAX_POSE_COORDINATE_M):
        return None
    return tracker.update(x, y)


def run_in_process(scenario_file: Path, *, scenario: Scenario | None = None,
                   run_dir: Path | None = None,
                   wrench_fault: WrenchFault | None = None,
                   encoder_fault: EncoderFault | None = None) -> InProcessRun:
    """Run a scenario in lockstep in this process (see the module docstring).

    Args:
        scenario_file: the scenario YAML (also what the graph's plant and operator read).
        scenario: the loaded scenario (default: loaded from ``scenario_file``).
        run_dir: where the graph's params would point (only names in the document).
        wrench_fault: for the Scooter, what the fault injector would do to the F/T sensor's
            readings: called with each reading's stamp (ns) and (f_x, f_y, torque_z), it
            returns the reading the input node gets (the campaign's faults, no DDS).
        encoder_fault: for the Scooter, what the fault injector would do to the glide-wheel
            encoders' joint_states: called with each sample's stamp (ns) and positions.
    """
    scenario_file = Path(scenario_file)
    scenario = scenario or load_scenario(scenario_file)
    document, values = chain_values(scenario, scenario_file, run_dir)
    vehicle = VehicleKind(getattr(scenario.vehicle, "value", scenario.vehicle))
    if vehicle is VehicleKind.SCOOTER:
        recorder = _run_scooter(scenario, values, wrench_fault, encoder_fault)
    else:
        recorder = _run_wheelchair(scenario, values)
    state = np.array(recorder.state, dtype=float).reshape(-1, 12)
    truth = np.array(recorder.truth, dtype=float).reshape(-1, 4)
    wrench = np.array(recorder.wrench, dtype=float).reshape(-1, 3)
    state_ns = np.array([row[0] for row in recorder.state], dtype=np.int64)
    truth_ns = np.array([row[0] for row in recorder.truth], dtype=np.int64)
    series = {
        "state_time_s": state_ns / NS_PER_S,
        "s_m": state[:, 1], "lateral_m": state[:, 2], "heading_error_rad": state[:, 3],
        "alpha_translation": state[:, 4], "alpha_rotation": state[:, 5],
        "normal_input": state[:, 6], "speed_mps": state[:, 7], "mode": state[:, 8],
        "limits": state[:, 9], "orientation_error_rad": state[:, 10],
        "torque_input": state[:, 11],
        "truth_time_s": truth_ns / NS_PER_S,
        "x_m": truth[:, 1], "y_m": truth[:, 2], "yaw_rad": truth[:, 3],
    }
    scooter = vehicle is VehicleKind.SCOOTER
    return InProcessRun(scenario, series, state_ns, truth_ns,
                        np.array([row[0] for row in recorder.wrench], dtype=np.int64),
                        wrench[:, 1:3], document,
                        truth_twist=np.array(recorder.truth_twist, dtype=float).reshape(-1, 3),
                        steering_rad=(np.array(recorder.steering, dtype=float)
                                      if scooter else np.zeros((0, 3))),
                        intent=np.array(recorder.intent, dtype=float).reshape(-1, 3),
                        steering_command=(np.array(recorder.command, dtype=float).reshape(
                            -1, 2) if scooter else np.zeros((0, 2))),
                        wheel_command_rad=(np.array(recorder.wheel_command, dtype=float)
                                           if scooter else np.zeros((0, 3))))


def _path_as_loaded(scenario: Scenario):
    """The scenario's path through the path file's text, as `epc-ros sim` hands the path
    to the controller."""
    return load_path_yaml(path_to_yaml(scenario.path), filename="path.yaml")


def _controller(values: dict[str, Any], path) -> ElasticPathController:
    """The controller node's core on ``path`` (world frame)."""
    settings = values["controller"]
    core = ElasticPathController(
        settings[""], wheelchair=settings["wheelchair"], scooter=settings["scooter"],
        elastic_translation=settings["elastic_translation"],
        elastic_rotation=settings["elastic_rotation"], orientation=settings["orientation"],
        drive=settings["drive"], wheelchair_geometry=settings["wheelchair_geometry"],
        free_mode=settings["free_mode"])
    core.set_path(path)
    return core


def _stop_watcher(scenario: Scenario) -> StopWatcher | None:
    """The operator node's watcher of unexpected stops (nodes/operator.py)."""
    reaction = scenario.operator.stop_reaction
    return StopWatcher(reaction) if reaction is not None else None


def _run_wheelchair(scenario: Scenario, values: dict[str, Any]) -> _Recorder:
    plant_values, input_values = values["plant"], values["input"]
    odometry_values, driver_values = values["odometry"], values["driver"]
    plant = WheelchairPlant(plant_values["wheelchair_geometry"],
                            plant_values["wheelchair_plant"], initial_pose=scenario.start_pose)
    tracker = ArcLengthTracker(scenario.path)
    shaper = JoystickShaper(input_values["joystick"])
    mapping = input_values["joystick_mapping"]
    interlock = StartupInterlock()
    odometry_settings = odometry_values[""]
    odometry = WheelchairOdometry(odometry_values["wheelchair_geometry"],
                                  odometry_values["odometry"])
    odometry.reset((odometry_settings.initial_x_m, odometry_settings.initial_y_m,
                    odometry_settings.initial_yaw_rad))
    core = _controller(values, _path_as_loaded(scenario))
    clock = _Clock()
    wheels = WheelDriver(driver_values["wheelchair_geometry"], driver_values[""], start_ns=0)
    watcher = _stop_watcher(scenario)
    recorder = _Recorder()
    step_s = scenario.step_s
    for index in range(scenario.step_count + 1):
        stamp_ns = plant.time_ns
        pose, twist = plant.pose, plant.twist
        recorder.ground_truth(stamp_ns, pose, twist)
        # operator: joystick axes for this ground truth (Joy axes are float32)
        s_m = _operator_position(pose, tracker) if math.isfinite(
            math.hypot(float(twist[0]), float(twist[1]))) else None
        forward = lateral = 0.0
        if s_m is not None:
            scripted = operator_input(scenario.operator, stamp_ns / NS_PER_S, s_m)
            forward, lateral = scripted.forward, scripted.lateral
        if watcher is not None and watcher.update(
                stamp_ns / NS_PER_S, math.hypot(float(twist[0]), float(twist[1])),
                pushing=bool(forward or lateral)):
            forward = lateral = 0.0
        lateral_axis, forward_axis = joystick_axes(forward, lateral)
        axes = [float(np.float32(lateral_axis)), float(np.float32(forward_axis))]
        positions = plant.encoder_positions
        clock.publish(stamp_ns)
        # input node: the operator's Joy holds one button, pressed
        if mapping.enable_button > 0:  # a button the Joy lacks: the sample is malformed
            intent = IntentSample(stamp_ns, 0.0, 0.0, 0.0, 0.0, False)
        else:
            intent = _joystick_intent(shaper, interlock, axes, mapping, stamp_ns,
                                      clock.now_ns)
        # odometry node
        update = odometry.update(stamp_ns, positions)
        x, y, yaw = (float(value) for value in update.pose)
        sample = PoseSample(stamp_ns, x, y, yaw, float(update.twist[0]))
        # controller node
        output = core.step(stamp_ns, sample, intent)
        recorder.tick(output, intent)
        # driver node: a command stamped 0 (step 0) is timed by its clock
        time_ns = output.stamp_ns or clock.now_ns
        try:
            wheel_command = wheels.command(output.speed_mps, output.turn_rate_rad_s,
                                           time_ns=time_ns, received_ns=clock.now_ns)
        except ValueError:
            wheel_command = wheels.brake(time_ns=time_ns)
        # plant
        if index == scenario.step_count:
            break
        plant.set_command(plant.time_ns, *wheel_command.as_tuple())
        plant.step(step_s)
    return recorder


@dataclasses.dataclass(frozen=True, slots=True)
class ScooterStep:
    """What one step of the Scooter chain saw and did (before the plant moves).

    stamp_ns: the step's stamp (the plant's sim time, ns).
    measured_wrench: the F/T reading the input node got, (f_x N, f_y N, torque_z N m),
        sensor frame (after ``wrench_fault``).
    glide_rad: the glide-wheel encoder positions the odometry got (rad, cumulative; after
        ``encoder_fault``).
    steering_rad: the measured steering angles (rad, the plant's joint_states).
    intent: the UserIntent the controller read.
    odometry: the odometry node's fused update (pose of M in the world frame).
    output: the controller's tick.
    wheel_command_rad: the steering angles the driver sent (rad).
    """

    stamp_ns: int
    measured_wrench: tuple[float, float, float]
    glide_rad: np.ndarray
    steering_rad: np.ndarray
    intent: IntentSample
    odometry: OdometryUpdate
    output: ControllerOutput
    wheel_command_rad: np.ndarray


class ScooterChain:
    """The Scooter graph's chain, one lockstep step at a time: handle wrench -> plant's F/T
    sensor -> input node (shaper, interlock) ; glide encoders + steering joints -> odometry
    node ; steering joints -> (phi, sigma) -> controller -> driver -> steering motors.

    The one home of that order: ``run_in_process`` drives it with the scenario's operator,
    the core's closed-loop tests with their own scripted person. ``values`` are the nodes'
    validated schemas ({node: {slot: schema}}, ``node_values``); ``path`` is the
    controller's guiding path (world frame); ``start_pose`` (x m, y m, yaw rad) the plant's
    and the odometry's initial pose of M.
    """

    def __init__(self, values: dict[str, Any], path, start_pose: tuple[float, float, float],
                 *, wrench_fault: WrenchFault | None = None,
                 encoder_fault: EncoderFault | None = None) -> None:
        plant_values, input_values = values["plant"], values["input"]
        odometry_values, driver_values = values["odometry"], values["driver"]
        self.plant = ScooterPlant(plant_values["scooter_geometry"],
                                  plant_values["scooter_plant"], initial_pose=start_pose)
        self._input_settings = input_values[""]
        self._shaper = WrenchShaper(input_values["wrench"])
        self._interlock = StartupInterlock()
        self._odometry_settings = odometry_values[""]
        self.odometry = ScooterOdometry(odometry_values["scooter_geometry"],
                                        odometry_values["odometry"])
        self.odometry.reset(start_pose)
        self.controller = _controller(values, path)
        self._controller_geometry = values["controller"]["scooter_geometry"]
        self._driver = SteeringDriver(driver_values["scooter_geometry"], driver_values[""])
        self._glide_count = len(plant_values["scooter_geometry"].glide_wheel_positions())
        self._glide_joint_names = [f"glide_wheel_{i}" for i in range(self._glide_count)]
        self._clock = _Clock()
        self._latest_steering = None
        self._wrench_fault = wrench_fault
        self._encoder_fault = encoder_fault

    def step(self, handle_wrench: tuple[float, float, float]) -> ScooterStep:
        """One step at the plant's present time, the person pushing ``handle_wrench``
        (f_x N, f_y N, torque_z N m, base frame at the handle; implausible values count as
        hands off); ``advance`` then moves the plant."""
        plant = self.plant
        stamp_ns = plant.time_ns
        self._clock.publish(stamp_ns)
        if not all(abs(value) <= MAX_HANDLE_WRENCH for value in handle_wrench):
            handle_wrench = (0.0, 0.0, 0.0)
        plant.set_handle_wrench(*handle_wrench)
        force_x, force_y, torque = plant.measure_handle_wrench().tolist()
        measured = (force_x, force_y, torque)
        if self._wrench_fault is not None:
            measured = self._wrench_fault(stamp_ns, measured)
        glide = np.asarray(plant.measure_glide_wheel_positions(), dtype=float)
        if self._encoder_fault is not None:
            glide = np.asarray(self._encoder_fault(stamp_ns, glide.copy()), dtype=float)
        steering_angles = np.asarray(plant.steering_angles, dtype=float)
        intent = self._input_node(stamp_ns, measured)
        # odometry node
        if self._odometry_settings.use_steering_constraints:
            update = self.odometry.update(stamp_ns, glide[:self._glide_count], steering_angles)
        else:
            update = self.odometry.update(stamp_ns, glide[:self._glide_count])
        # controller node: the measured steering, then the tick
        joints = dict(zip(self._glide_joint_names, glide.tolist()))
        joints.update(zip(STEERING_JOINTS, steering_angles.tolist()))
        core = self.controller
        sample = steering_sample_from_joints(
            stamp_ns, joints, self._controller_geometry, self._latest_steering,
            max_curvature_per_m=core.scooter.max_curvature_per_m)
        if sample is not None:
            self._latest_steering = sample
        # driver node: the measured angles first (one hop), then the command (three)
        self._driver.set_measured(steering_angles)
        x, y, yaw = update.pose.tolist()
        vx, vy, _ = update.twist.tolist()
        latest = self._latest_steering
        angle = latest.front_wheel_angle_rad if latest is not None else 0.0
        pose_sample = PoseSample(stamp_ns, x, y, yaw,
                                 float(vx * math.cos(angle) + vy * math.sin(angle)))
        output = core.step(stamp_ns, pose_sample, intent, latest)
        time_ns = output.stamp_ns or self._clock.now_ns
        try:
            steering = self._driver.command(
                float(output.front_wheel_angle_rad), float(output.curvature_command_per_m),
                immobilize=bool(output.immobilize), time_ns=time_ns,
                splay_fraction=float(output.splay_fraction))
        except ValueError:
            steering = self._driver.hold(time_ns=time_ns)
        return ScooterStep(stamp_ns, measured, glide, steering_angles, intent, update, output,
                           np.asarray(steering.angles_rad, dtype=float))

    def advance(self, step: ScooterStep, step_s: float) -> None:
        """Send ``step``'s steering command to the motors and move the plant by step_s (s)."""
        self.plant.set_steering_command(step.wheel_command_rad)
        self.plant.step(step_s)

    def _input_node(self, stamp_ns: int, measured: tuple[float, float, float]) -> IntentSample:
        """The input node's UserIntent for one F/T sample (nodes/input.py ``on_wrench``)."""
        # The plant's F/T frame is the one the input expects by default.
        if self._input_settings.expected_frame_id != names.FT_FRAME:
            self._interlock.update(is_rejected=True, is_neutral=False, is_released=False,
                                   is_usable=False)
            return IntentSample(stamp_ns, 0.0, 0.0, 0.0, 0.0, False)
        shaped = self._shaper.update(measured, stamp_ns=stamp_ns, now_ns=self._clock.now_ns)
        return _interlocked_intent(
            self._interlock, stamp_ns, is_rejected=shaped.rejection is not None,
            is_neutral=shaped.is_neutral, is_released=False, is_usable=shaped.ok,
            force=tuple(float(value) for value in shaped.wrench_in_base))


def _run_scooter(scenario: Scenario, values: dict[str, Any],
                 wrench_fault: WrenchFault | None = None,
                 encoder_fault: EncoderFault | None = None) -> _Recorder:
    chain = ScooterChain(values, _path_as_loaded(scenario), scenario.start_pose,
                         wrench_fault=wrench_fault, encoder_fault=encoder_fault)
    plant = chain.plant
    tracker = ArcLengthTracker(scenario.path)
    watcher = _stop_watcher(scenario)
    recorder = _Recorder()
    for index in range(scenario.step_count + 1):
        stamp_ns = plant.time_ns
        pose, twist = plant.pose, plant.twist
        recorder.ground_truth(stamp_ns, pose, twist)
        # operator: the true handle wrench, the forward push regulated to a walking pace
        speed_mps = math.hypot(float(twist[0]), float(twist[1]))
        s_m = _operator_position(pose, tracker) if math.isfinite(speed_mps) else None
        wrench = (0.0, 0.0, 0.0)
        if s_m is not None:
            scripted = operator_input(scenario.operator, stamp_ns / NS_PER_S, s_m)
            forward = scripted.forward
            if scenario.pace is not None:
                forward = forward_push_force_n(scenario.pace, forward, speed_mps)
            wrench = (float(forward), float(scripted.lateral), float(scripted.torque))
        if watcher is not None and watcher.update(stamp_ns / NS_PER_S, speed_mps,
                                                  pushing=any(wrench)):
            wrench = (0.0, 0.0, 0.0)
        step = chain.step(wrench)
        recorder.steering.append(tuple(float(angle) for angle in step.steering_rad))
        recorder.wrench.append((stamp_ns, step.measured_wrench[0], step.measured_wrench[1]))
        recorder.tick(step.output, step.intent)
        recorder.wheel_command.append(tuple(float(angle) for angle in step.wheel_command_rad))
        if index == scenario.step_count:
            break
        chain.advance(step, scenario.step_s)
    return recorder
