"""`epc-ros identify`: how a run's closed loop responded, and the drive model that fits it.

The drive fit (:func:`identify_drive`): for each wheel, the recorded commands (the
wheel-velocity Float64MultiArray ``wheel_controller/commands``, or a cmd_vel Twist or
TwistStamped turned into wheel speeds with the configured geometry) are replayed through the
plant's drive model, a gain g on the command, a first-order lag tau and an acceleration limit
A, each command held from when it was logged (a lockstep run: from its encoder sample's
stamp) to the next, and (g, tau, A) are chosen by least squares so the simulated wheel angle
matches the recorded encoder angle (``joint_states``) at every sample. A limit the run never
reached cannot be identified: the fit then says so and reports the largest acceleration the
run needed instead.

The geometry fit (:func:`identify_wheel_geometry`, with ``--pose-topic``): the wheel radius
ratio and the track width from the encoders' angle increments against an independent pose's
displacement and yaw change (:mod:`epc_ros.core.estimation.wheel_calibration`); commands
against encoders cannot see them, so without a pose they are not fitted.

The response fit: take the ticks of ``/epc/state`` with alpha_translation = 0, y against s,
resample uniformly in s (as many points as ticks), form y' and y'' by central differences,
drop ``trim`` points at each end and fit y'' = -a y - b y' by least squares. A wheelchair
loop that does what it was designed to gives a = k_p and b = k_v with a small residual
RMS(y'' + a y + b y') / RMS(y''); the designed response solves y'' + k_v y' + k_p y = 0
from the first tick's y and y' = tan(theta) (1 - c y), and ``max_error_m`` is how far the
run strays from it.

:func:`simulate_guided_run` runs the simulated graph's chain in one process, tick for tick
as lockstep does (plant -> encoders -> odometry -> controller -> driver -> plant), with the
same core objects the nodes wrap: what the tests and bench/lag_compensation.py use to try
drive models the graph would take minutes for.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from epc_ros.core.control.controller import ElasticPathController, IntentSample, PoseSample
from epc_ros.core.control.driver_logic import DriverParameters, WheelDriver
from epc_ros.core.control.path_following import LimitFlag
from epc_ros.core.estimation.odometry_fusion import (
    OdometryParameters,
    WheelchairGeometry,
    WheelchairOdometry,
    displacement_between,
    wheel_speeds_from_twist,
)
from epc_ros.core.estimation.wheel_calibration import WheelGeometryFit, fit_wheel_geometry
from epc_ros.core.input.input_shaping import JoystickShaper
from epc_ros.core.kinematics.joints import WHEELCHAIR_JOINTS
from epc_ros.core.sim.operator_model import operator_input
from epc_ros.core.sim.plant_models import (
    WheelchairPlant,
    WheelchairPlantParameters,
    lagged_wheel,
)
from epc_ros.core.sim.simulation import second_order_response
from epc_ros.core.units import NS_PER_S
from epc_ros.graph.names import ELASTIC_STATE, JOINT_STATES, WHEEL_COMMANDS, resolved
from epc_ros.graph.nodes import node_block, params_file_key

__all__ = [
    "DriveFit",
    "identify_drive",
    "fit_drive",
    "fit_drive_recording",
    "DriveRecording",
    "drive_recording",
    "read_drive_recording",
    "MissingInputError",
    "identify_wheel_geometry",
    "drive_parameters_yaml",
    "acceleration_limit_text",
    "ResponseFit",
    "fit_lateral_response",
    "state_series_from_bag",
    "GuidedRun",
    "simulate_guided_run",
    "main",
]

TRIM_SAMPLES = 5


@dataclasses.dataclass(frozen=True, slots=True)
class ResponseFit:
    """The fitted closed loop y'' = -a y - b y' (in path length) and its distance from design.

    stiffness: a (1/m^2). damping: b (1/m). residual: RMS(y'' + a y + b y') / RMS(y'').
    max_error_m: largest |y - y_designed| over the resampled window (m).
    samples: ticks used. limits: OR of the LimitFlag bits of those ticks.
    """

    stiffness: float
    damping: float
    residual: float
    max_error_m: float
    samples: int
    limits: int


def fit_lateral_response(s_m, lateral_m, heading_error_rad, curvature_per_m, *,
                         stiffness: float, damping: float, alpha=None, limits=None,
                         trim: int = TRIM_SAMPLES) -> ResponseFit:
    """Fit y'' = -a y - b y' to one run's ticks (module docstring).

    Args:
        s_m, lateral_m, heading_error_rad, curvature_per_m: per tick (arrays, same length).
        stiffness, damping: the designed k_p (1/m^2) and k_v (1/m).
        alpha: alpha_translation per tick; only ticks with alpha = 0 count (None: all).
        limits: limits_engaged per tick (None: 0).
        trim: points dropped at each end of the differentiated series.

    Raises:
        ValueError: fewer than 2 * trim + 3 usable ticks, or s not advancing.
    """
    s = np.asarray(s_m, dtype=float)
    y = np.asarray(lateral_m, dtype=float)
    theta = np.asarray(heading_error_rad, dtype=float)
    c = np.asarray(curvature_per_m, dtype=float)
    keep = np.ones(s.shape, dtype=bool) if alpha is None else np.asarray(alpha) == 0.0
    bits = np.zeros(s.shape, dtype=np.int64) if limits is None else np.asarray(limits)
    s, y, theta, c, bits = s[keep], y[keep], theta[keep], c[keep], bits[keep]
    count = s.size
    if count < 2 * trim + 3 or not s[-1] > s[0]:
        raise ValueError(f"need >= {2 * trim + 3} ticks along the path, got {count}")
    # y as a function of s: ticks standing still (or backing) add no new point.
    advancing = np.concatenate([[True], s[1:] > np.maximum.accumulate(s)[:-1]])
    grid = np.linspace(s[0], s[-1], count)
    y_grid = np.interp(grid, s[advancing], y[advancing])
    spacing = grid[1] - grid[0]
    slope = np.gradient(y_grid, spacing)
    curvature_y = np.gradient(slope, spacing)
    window = slice(trim, count - trim)
    rows = np.column_stack([-y_grid[window], -slope[window]])
    (a, b), *_ = np.linalg.lstsq(rows, curvature_y[window], rcond=None)
    misfit = curvature_y[window] + a * y_grid[window] + b * slope[window]
    residual = float(np.sqrt(np.mean(misfit**2)) / np.sqrt(np.mean(curvature_y[window]**2)))
    designed = second_order_response(grid - s[0], float(y[0]),
                                     math.tan(theta[0]) * (1.0 - c[0] * y[0]),
                                     stiffness, damping)
    in_window = (s >= grid[trim]) & (s <= grid[count - trim - 1])
    return ResponseFit(stiffness=float(a), damping=float(b), residual=residual,
                       max_error_m=float(np.max(np.abs(y_grid - designed))),
                       samples=int(count), limits=int(np.bitwise_or.reduce(bits[in_window])))


def state_series_from_bag(bag: Path, *, topic: str = resolved(ELASTIC_STATE)
                          ) -> dict[str, np.ndarray]:
    """The ElasticState fields the fit needs, per recorded tick, from a bag."""
    from epc_ros.bag.reader import BagReader

    names = ("s", "y", "heading_error", "curvature", "alpha_translation", "limits_engaged",
             "speed", "turn_rate")
    columns: dict[str, list[float]] = {name: [] for name in names}
    with BagReader(bag) as reader:
        for record in reader.messages([topic]):
            for name in names:
                columns[name].append(getattr(record.message, name))
    return {name: np.asarray(values) for name, values in columns.items()}


@dataclasses.dataclass(frozen=True, slots=True)
class GuidedRun:
    """One in-process run, per tick: the controller's state and commands, the driver's.

    time_s, s_m, lateral_m, heading_error_rad, curvature_per_m, alpha, limits, speed_mps
    and turn_rate_rad_s (the controller's commands), wheel_commands (N, 2: the driver's,
    rad/s), is_driver_limited (the driver's acceleration limit shaped the command),
    true_s_m, true_lateral_m (the plant's ground truth projected, not odometry).
    """

    time_s: np.ndarray
    s_m: np.ndarray
    lateral_m: np.ndarray
    heading_error_rad: np.ndarray
    curvature_per_m: np.ndarray
    alpha: np.ndarray
    limits: np.ndarray
    speed_mps: np.ndarray
    turn_rate_rad_s: np.ndarray
    wheel_commands: np.ndarray
    is_driver_limited: np.ndarray
    true_s_m: np.ndarray
    true_lateral_m: np.ndarray

    def response(self, *, stiffness: float, damping: float) -> ResponseFit:
        """The response fit of this run's ticks."""
        return fit_lateral_response(self.s_m, self.lateral_m, self.heading_error_rad,
                                    self.curvature_per_m, stiffness=stiffness,
                                    damping=damping, alpha=self.alpha, limits=self.limits)


def simulate_guided_run(scenario, controller_values: dict[str, Any], *,
                        plant: WheelchairPlantParameters | None = None,
                        geometry: WheelchairGeometry | None = None,
                        driver: DriverParameters | None = None,
                        odometry: OdometryParameters | None = None) -> GuidedRun:
    """Run a wheelchair scenario's graph chain in-process, lockstep, tick by tick.

    Args:
        scenario: a loaded wheelchair Scenario (path, start, operator, step, duration).
        controller_values: {prefix: schema} as ``rerun.controller_parameters`` returns.
        plant, geometry, driver: the simulated drive, the wheelchair and the driver node's
            limits (defaults: the nodes' defaults, as the graph runs them).
        odometry: the odometry's fusion parameters (default: the defaults with the plant's
            encoder resolution, as config/wheelchair.yaml gives the odometry node).
    """
    geometry = geometry or WheelchairGeometry()
    driver_params = driver or DriverParameters()
    plant = plant or WheelchairPlantParameters()
    base = WheelchairPlant(geometry, plant, initial_pose=scenario.start_pose)
    odometry = WheelchairOdometry(geometry, odometry or OdometryParameters(
        encoder_counts_per_revolution=plant.encoder_counts_per_revolution))
    odometry.reset(scenario.start_pose)
    joystick = JoystickShaper()
    core = ElasticPathController(
        controller_values[""], wheelchair=controller_values["wheelchair"],
        elastic_translation=controller_values["elastic_translation"],
        drive=controller_values["drive"],
        wheelchair_geometry=controller_values["wheelchair_geometry"], path=scenario.path)
    wheels = WheelDriver(geometry, driver_params, start_ns=0)
    step_ns = scenario.step_ns
    step_s = step_ns / NS_PER_S
    rows: list[tuple] = []
    commands: list[tuple[float, float]] = []
    limited: list[bool] = []
    s_now = 0.0
    for index in range(scenario.step_count + 1):
        now_ns = index * step_ns
        update = odometry.update(now_ns, base.encoder_positions)
        x, y, yaw = (float(value) for value in update.pose)
        pose = PoseSample(now_ns, x, y, yaw, float(update.twist[0]))
        person = operator_input(scenario.operator, now_ns / NS_PER_S, s_now)
        shaped = joystick.update(float(person.forward), float(person.lateral),
                                 stamp_ns=now_ns, now_ns=now_ns)
        intent = IntentSample(now_ns, shaped.forward, shaped.forward, shaped.lateral, 0.0,
                              shaped.ok)
        out = core.step(now_ns, pose, intent)
        s_now = out.s_m
        command = wheels.command(out.speed_mps, out.turn_rate_rad_s, time_ns=now_ns,
                                 received_ns=now_ns)
        truth = scenario.path.project(*base.pose[:2], s_hint_m=s_now)
        rows.append((now_ns / NS_PER_S, out.s_m, out.lateral_m, out.heading_error_rad,
                     out.curvature_per_m, out.alpha_translation, out.limits, out.speed_mps,
                     out.turn_rate_rad_s, float(truth.s_m), float(truth.lateral_m)))
        commands.append(command.as_tuple())
        limited.append(bool(command.is_acceleration_limited))
        base.set_command(now_ns, *command.as_tuple())
        base.step(step_s)
    columns = np.array(rows, dtype=float).T
    return GuidedRun(time_s=columns[0], s_m=columns[1], lateral_m=columns[2],
                     heading_error_rad=columns[3], curvature_per_m=columns[4],
                     alpha=columns[5], limits=columns[6].astype(np.int64),
                     speed_mps=columns[7], turn_rate_rad_s=columns[8],
                     wheel_commands=np.array(commands), is_driver_limited=np.array(limited),
                     true_s_m=columns[9], true_lateral_m=columns[10])


@dataclasses.dataclass(frozen=True, slots=True)
class DriveFit:
    """One wheel's fitted drive model.

    gain: wheel speed reached per commanded rad/s. time_constant_s: tau (s).
    max_acceleration_rad_per_s2: A, or None when the run never reached it.
    needed_acceleration_rad_per_s2: the largest |acceleration| of the fitted response.
    rms_error_rad: RMS of simulated - recorded wheel angle. steps: steps used.
    """

    gain: float
    time_constant_s: float
    max_acceleration_rad_per_s2: float | None
    needed_acceleration_rad_per_s2: float
    rms_error_rad: float
    steps: int


def _wheel_response(commands: np.ndarray, spans_s: np.ndarray, sample_segments: np.ndarray,
                    gain: float, tau_s: float, limit: float) -> tuple[np.ndarray, float]:
    """The angle travelled (rad, from 0 at rest) at each encoder sample, and the largest
    |acceleration| (rad/s^2) the response needed."""
    angles = np.empty(commands.size + 1)
    angles[0] = 0.0
    speed = angle = needed = 0.0
    for index, (command, span) in enumerate(zip(commands.tolist(), spans_s.tolist())):
        end, travelled = lagged_wheel(speed, gain * command, span, tau_s, limit)
        if span > 0.0:
            needed = max(needed, abs(end - speed) / span)
        speed = end
        angle += travelled
        angles[index + 1] = angle
    return angles[sample_segments], needed


class MissingInputError(ValueError):
    """The bag lacks a topic the drive fit needs; the message is one line naming each."""


@dataclasses.dataclass(frozen=True, slots=True)
class DriveRecording:
    """A run's wheel commands and encoder angles on one timeline (the recorder's log time).

    The timeline is cut wherever a command arrives or an encoder sample is taken; segment k
    lasts ``spans_s[k]`` (s) with ``commands[k]`` (left, right wheel speeds, rad/s) held.
    ``sample_segments[j]`` is how many segments have passed at encoder sample j, whose
    (left, right) angles are ``angles_rad[j]`` (rad, cumulative) and header stamp
    ``stamps_ns[j]``. The first sample starts the timeline with the wheels taken at rest.
    """

    spans_s: np.ndarray
    commands: np.ndarray
    sample_segments: np.ndarray
    angles_rad: np.ndarray
    stamps_ns: np.ndarray


def drive_recording(command_events: list[tuple[int, tuple[float, float]]],
                    encoder_events: list[tuple[int, int, tuple[float, float]]]
                    ) -> DriveRecording:
    """Cut the timeline at each command and encoder sample (see :class:`DriveRecording`).

    Args:
        command_events: (log time ns, (left, right) rad/s) per command.
        encoder_events: (log time ns, header stamp ns, (left, right) rad) per encoder sample.

    A command logged at the same time as a sample acts after it: in lockstep the sample is
    what the command was computed from, so it cannot yet show the command's effect.
    """
    events = sorted([(time_ns, 0, index) for index, (time_ns, *_) in enumerate(encoder_events)]
                    + [(time_ns, 1, index) for index, (time_ns, _) in enumerate(command_events)])
    current = (0.0, 0.0)  # before any command the drive is taken at rest, commanded to stay
    timeline_ns: int | None = None
    spans: list[float] = []
    held: list[tuple[float, float]] = []
    sample_segments: list[int] = []
    angles: list[tuple[float, float]] = []
    stamps: list[int] = []
    for time_ns, kind, index in events:
        if timeline_ns is not None and time_ns > timeline_ns:  # ties cut nothing
            spans.append((time_ns - timeline_ns) / NS_PER_S)
            held.append(current)
        if kind == 1:
            current = command_events[index][1]
            if timeline_ns is not None:
                timeline_ns = time_ns
            continue
        timeline_ns = time_ns
        _, stamp_ns, sample = encoder_events[index]
        sample_segments.append(len(spans))
        angles.append(sample)
        stamps.append(stamp_ns)
    return DriveRecording(spans_s=np.asarray(spans, dtype=float),
                          commands=np.asarray(held, dtype=float).reshape(-1, 2),
                          sample_segments=np.asarray(sample_segments, dtype=np.int64),
                          angles_rad=np.asarray(angles, dtype=float).reshape(-1, 2),
                          stamps_ns=np.asarray(stamps, dtype=np.int64))


TWIST_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")


def read_drive_recording(bag: Path, *, command_topic: str, joint_topic: str,
                         cmd_vel_topic: str | None = None,
                         geometry: WheelchairGeometry | None = None,
                         lockstep: bool = False) -> DriveRecording:
    """The wheel commands and wheel encoder angles (JointState) of a bag, on one timeline.

    Args:
        command_topic: wheel-velocity commands, Float64MultiArray (left, right rad/s).
        joint_topic: the encoders (JointState, the wheel joints' positions in rad).
        cmd_vel_topic: take the commands from this Twist or TwistStamped topic instead
            (linear.x m/s, angular.z rad/s), converted to wheel speeds with `geometry`
            (default: the default wheelchair's), as the driver converts them.
        lockstep: the run was stepped (``driver.lockstep``): command k answers encoder
            sample k and is held until sample k + 1, on the samples' header stamps. A
            lockstep recorder logs on the sim clock as it takes messages, which can lag a
            step or two behind, so log times would misplace the commands. Otherwise every
            message counts from its log time (one clock, the recorder's).

    Raises:
        MissingInputError: a topic is absent or empty, or the joint states lack the wheels.
    """
    from epc_ros.bag.reader import BagReader

    geometry = geometry or WheelchairGeometry()
    source = cmd_vel_topic or command_topic
    commands: list[tuple[int, tuple[float, float]]] = []
    encoders: list[tuple[int, int, tuple[float, float]]] = []
    with BagReader(bag) as reader:
        source_type = reader.topics[source].msgtype if source in reader.topics else None
        if cmd_vel_topic is not None and source_type not in (None, *TWIST_TYPES):
            raise MissingInputError(f"{bag}: {cmd_vel_topic} is {source_type}, not a "
                                    f"Twist or TwistStamped")
        for record in reader.messages([source, joint_topic]):
            message = record.message
            if record.topic == source and cmd_vel_topic is not None:
                twist = message.twist if source_type == TWIST_TYPES[1] else message
                commands.append((record.log_time_ns, wheel_speeds_from_twist(
                    geometry, float(twist.linear.x), float(twist.angular.z))))
                continue
            if record.topic == source:
                left, right = (float(value) for value in message.data[:2])
                commands.append((record.log_time_ns, (left, right)))
                continue
            names = list(message.name)
            if not all(name in names for name in WHEELCHAIR_JOINTS):
                raise MissingInputError(f"{bag}: {joint_topic} lacks the wheel joints "
                                        f"{', '.join(WHEELCHAIR_JOINTS)}")
            stamp = message.header.stamp
            encoders.append((record.log_time_ns, stamp.sec * NS_PER_S + stamp.nanosec,
                             tuple(float(message.position[names.index(name)])
                                   for name in WHEELCHAIR_JOINTS)))
    what = ("velocity commands, Twist or TwistStamped" if cmd_vel_topic is not None
            else "wheel-velocity commands, Float64MultiArray; or give --cmd-vel-topic")
    missing = [f"{topic} ({kind})" for topic, kind, found in (
        (source, what, commands),
        (joint_topic, "wheel encoder angles, JointState", encoders)) if not found]
    if missing:
        raise MissingInputError(f"{bag} lacks {'; '.join(missing)}")
    if lockstep:
        encoders = [(stamp_ns, stamp_ns, sample) for _, stamp_ns, sample in encoders]
        commands = [(stamp_ns, command)
                    for (stamp_ns, _, _), (_, command) in zip(encoders, commands)]
    return drive_recording(commands, encoders)


def _geometry_text(fit: WheelGeometryFit) -> list[str]:
    ratio = (f"{fit.radius_ratio:.4f} (radii {1000 * fit.left_radius_m:.1f} mm left, "
             f"{1000 * fit.right_radius_m:.1f} mm right)" if fit.radius_ratio is not None
             else f"not identifiable from this bag (it drove {fit.distance_m:.2f} m)")
    track = (f"{1000 * fit.track_width_m:.1f} mm" if fit.track_width_m is not None
             else f"not identifiable from this bag (it turned {fit.turned_rad:.2f} rad)")
    return [f"  wheel radius ratio (right/left): {ratio}", f"  track width: {track}"]


def identify_drive(bag: Path, *, command_topic: str = resolved(WHEEL_COMMANDS),
                   joint_topic: str = resolved(JOINT_STATES), cmd_vel_topic: str | None = None,
                   geometry: WheelchairGeometry | None = None,
                   lockstep: bool = False) -> dict[str, DriveFit]:
    """Fit (gain, tau, A) per drive wheel to a bag's commands and encoder angles (the
    arguments as :func:`read_drive_recording` takes them).

    Raises:
        MissingInputError: the bag lacks commands or encoder angles (one line naming them).
        ValueError: too few encoder samples while commanded.
    """
    return fit_drive_recording(read_drive_recording(
        bag, command_topic=command_topic, joint_topic=joint_topic,
        cmd_vel_topic=cmd_vel_topic, geometry=geometry, lockstep=lockstep))


def fit_drive(commands: np.ndarray, stamps_ns: np.ndarray,
              angles_rad: np.ndarray) -> dict[str, DriveFit]:
    """Fit (gain, tau, A) per wheel to a lockstep run: command k is held from stamp k to k + 1.

    Args:
        commands: (K, 2) commanded (left, right) wheel speeds (rad/s), one per step.
        stamps_ns: (M,) the encoder samples' stamps (ns), M >= K ... K + 1.
        angles_rad: (M, 2) recorded cumulative (left, right) wheel angles (rad).
    """
    encoders = [(int(stamp), int(stamp), (float(left), float(right)))
                for stamp, (left, right) in zip(stamps_ns, angles_rad)]
    timed = [(int(stamp), (float(left), float(right)))
             for stamp, (left, right) in zip(stamps_ns, commands)]
    return fit_drive_recording(drive_recording(timed, encoders))


def fit_drive_recording(recording: DriveRecording) -> dict[str, DriveFit]:
    """Fit (gain, tau, A) per wheel: the model replayed on the timeline matches the angles.

    Raises:
        ValueError: fewer than 10 encoder samples after the first.
    """
    from scipy.optimize import least_squares

    steps = recording.sample_segments.size - 1
    if steps < 10:
        raise ValueError(f"{steps} commanded steps with encoder angles, need >= 10")
    spans_s = recording.spans_s
    samples = recording.sample_segments
    fits = {}
    for wheel, joint in enumerate(WHEELCHAIR_JOINTS):
        target = recording.angles_rad[:, wheel] - recording.angles_rad[0, wheel]
        command = recording.commands[:, wheel]

        def misfit(x, command=command, target=target):
            simulated, _ = _wheel_response(command, spans_s, samples, x[0], x[1], x[2])
            return simulated - target

        def solve(start, max_nfev=None, misfit=misfit):
            return least_squares(misfit, x0=start, bounds=([0.2, 1e-3, 0.1], [5.0, 2.0, 1e3]),
                                 x_scale=[0.1, 0.05, 1.0], diff_step=1e-4, max_nfev=max_nfev)

        # A few starts: a low acceleration limit can mimic a long lag (a local minimum). Each
        # is taken a few steps (the right basin gets close in a few, a wrong one crawls
        # for hundreds), then the best is solved to convergence.
        best = min((solve([1.0, tau_start, limit_start], max_nfev=8)
                    for tau_start in (0.05, 0.3) for limit_start in (3.0, 30.0)),
                   key=lambda candidate: candidate.cost)
        result = solve(best.x)
        gain, tau, limit = (float(value) for value in result.x)
        _, needed = _wheel_response(command, spans_s, samples, gain, tau, limit)
        _, free = _wheel_response(command, spans_s, samples, gain, tau, 1e6)
        reached = free > 1.02 * limit  # the unlimited lag would have needed more than A
        fits[joint] = DriveFit(
            gain=gain, time_constant_s=tau,
            max_acceleration_rad_per_s2=limit if reached else None,
            needed_acceleration_rad_per_s2=needed,
            rms_error_rad=float(np.sqrt(np.mean(result.fun**2))), steps=steps)
    return fits


def acceleration_limit_text(fit: DriveFit) -> str:
    """The fitted acceleration limit as ``identify`` prints it, or why there is none."""
    if fit.max_acceleration_rad_per_s2 is None:
        return (f"not identifiable from this bag (the run never reached it: it needed at "
                f"most {fit.needed_acceleration_rad_per_s2:.2f} rad/s^2)")
    return f"{fit.max_acceleration_rad_per_s2:.2f} rad/s^2"


def _limit_names(bits: int) -> str:
    names = [flag.name for flag in LimitFlag if flag and bits & flag]
    return ", ".join(str(name) for name in names) or "none"


def identify_wheel_geometry(bag: Path, recording: DriveRecording, *,
                            pose_topic: str) -> WheelGeometryFit:
    """Fit the wheels' radii and the track width to a bag's encoder angles against its
    independent pose (:mod:`epc_ros.core.estimation.wheel_calibration`).

    Args:
        recording: the bag's encoder angles (header stamps, as :func:`read_drive_recording`
            returns them).
        pose_topic: nav_msgs/Odometry or geometry_msgs/PoseStamped of the base frame (the
            axle midpoint), measured without the wheels (ground truth, a localization),
            on the encoders' clock.

    Raises:
        MissingInputError: the topic is absent, not a pose, or carries no orientation.
        ValueError: fewer than 4 pose intervals within the encoders' samples.
    """
    from epc_ros.bag.reader import BagReadError
    from epc_ros.tools.learn_path import read_trajectory

    try:
        trajectory = read_trajectory(bag, topic=pose_topic)
    except BagReadError as error:
        raise MissingInputError(str(error)) from error
    if trajectory.heading_rad is None:
        raise MissingInputError(f"{bag}: {pose_topic} carries no orientation (every "
                                f"quaternion zero): the yaw change cannot be measured")
    stamps = recording.stamps_ns
    within = (trajectory.stamp_ns >= stamps[0]) & (trajectory.stamp_ns <= stamps[-1])
    times = trajectory.stamp_ns[within]
    poses = np.column_stack([trajectory.x_m[within], trajectory.y_m[within],
                             np.unwrap(trajectory.heading_rad[within])])
    # Encoder angles at the pose's stamps: angles are smooth (integrals of speed), so
    # interpolating them moves no information between intervals.
    angles = np.column_stack([np.interp(times, stamps, recording.angles_rad[:, wheel])
                              for wheel in range(2)])
    moved = np.array([displacement_between(start, end)
                      for start, end in zip(poses[:-1], poses[1:])]).reshape(-1, 3)
    turned = np.diff(angles, axis=0)
    return fit_wheel_geometry(turned[:, 0], turned[:, 1], moved[:, 0], moved[:, 2])


def drive_parameters_yaml(fits: dict[str, DriveFit], bag: Path,
                          geometry: WheelGeometryFit | None = None) -> str:
    """A params file setting the controller's drive model to the fit (README config format).

    The controller models both wheels with one lag and one limit: the time constant is the
    wheels' mean, the acceleration limit the smaller wheel's (the lead must not ask more than
    the weaker drive gives); a limit no wheel showed is left out, so the configured one
    stands. The gains are not the controller's to compensate (a comment records them).
    """
    import yaml

    taus = [fit.time_constant_s for fit in fits.values()]
    limits = [fit.max_acceleration_rad_per_s2 for fit in fits.values()
              if fit.max_acceleration_rad_per_s2 is not None]
    drive: dict[str, float] = {"time_constant_s": round(float(np.mean(taus)), 4)}
    if limits:
        drive["max_wheel_acceleration_rad_per_s2"] = round(min(limits), 3)
    notes = [f"# The drive model `epc-ros identify` fitted to {bag}.",
             "# Gains (wheel speed reached per commanded rad/s, not a controller parameter): "
             + ", ".join(f"{joint} {fit.gain:.4f}" for joint, fit in fits.items()) + "."]
    if not limits:
        notes.append("# drive.max_wheel_acceleration_rad_per_s2: not identifiable from this "
                     "bag, left as configured.")
    parameters: dict[str, Any] = {"drive": drive}
    if geometry is not None:
        fitted: dict[str, float] = {}
        if geometry.radius_ratio is not None:
            # One radius for both wheels: their mean gives the forward speed right.
            fitted["wheel_radius_m"] = round(
                0.5 * (geometry.left_radius_m + geometry.right_radius_m), 5)
            notes.append(f"# Wheel radius ratio (right/left, no controller parameter): "
                         f"{geometry.radius_ratio:.4f}.")
        if geometry.track_width_m is not None:
            fitted["track_width_m"] = round(geometry.track_width_m, 4)
        if fitted:
            parameters["wheelchair_geometry"] = fitted
    document = {params_file_key("controller"): {"ros__parameters": parameters}}
    return "\n".join(notes) + "\n" + yaml.safe_dump(document, sort_keys=False)


def _print_response_fit(bag: Path, params_file: Path | None, k_p: float | None,
                        k_v: float | None) -> None:
    from epc_ros.tools.rerun import controller_parameters

    gains = controller_parameters(params_file, [])["wheelchair"]
    k_p = gains.k_p if k_p is None else k_p
    k_v = gains.k_v if k_v is None else k_v
    series = state_series_from_bag(bag)
    fit = fit_lateral_response(series["s"], series["y"], series["heading_error"],
                               series["curvature"], stiffness=k_p, damping=k_v,
                               alpha=series["alpha_translation"],
                               limits=series["limits_engaged"])
    print(f"closed loop in path length (designed k_p = {k_p:g}, k_v = {k_v:g}):")
    print(f"  a = {fit.stiffness:.3f} 1/m^2, b = {fit.damping:.3f} 1/m, "
          f"residual {100 * fit.residual:.1f} %, {fit.samples} ticks")
    print(f"  largest distance from the designed response: {1000 * fit.max_error_m:.1f} mm")
    print(f"  limits in the fitted window: {_limit_names(fit.limits)}")


def _print_drive_fit(fits: dict[str, DriveFit]) -> None:
    print("drive model per wheel (simulated on the recorded commands, matched to the "
          "recorded encoder angles):")
    for joint, drive in fits.items():
        limit = acceleration_limit_text(drive)
        print(f"  {joint}: gain {drive.gain:.4f}, time constant "
              f"{1000 * drive.time_constant_s:.1f} ms, acceleration limit {limit}; "
              f"RMS angle error {1000 * drive.rms_error_rad:.2f} mrad over "
              f"{drive.steps} steps")


def _is_lockstep(params_file: Path | None) -> bool:
    """Whether the params file's driver ran stepped (``lockstep``), as `epc-ros sim` runs."""
    import yaml

    if params_file is None:
        return False
    document = yaml.safe_load(Path(params_file).read_text())
    return bool(node_block(document, "driver").get("lockstep", False))


def main(argv: list[str], prog: str = "epc-ros identify") -> int:
    import sys

    from epc_ros.bag.reader import BagReader, BagReadError
    from epc_ros.tools.rerun import controller_parameters, run_parameters_file

    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="a run's bag directory")
    parser.add_argument("--params", type=Path, default=None,
                        help="params file giving the controller's gains and the wheelchair's "
                        "geometry (default: the run's params.yaml, else the defaults)")
    parser.add_argument("--k-p", type=float, default=None,
                        help="designed k_p (default: the params file's, else 1.0)")
    parser.add_argument("--k-v", type=float, default=None,
                        help="designed k_v (default: the params file's, else 2.0)")
    parser.add_argument("--command-topic", default=resolved(WHEEL_COMMANDS),
                        help="wheel-velocity commands, std_msgs/Float64MultiArray (left, right "
                        "rad/s) as ros2_control's forward command controller takes them "
                        "(default: %(default)s)")
    parser.add_argument("--cmd-vel-topic", default=None,
                        help="take the commands from this geometry_msgs/Twist or TwistStamped "
                        "topic instead (e.g. /cmd_vel), converted to wheel speeds with the "
                        "params file's wheelchair_geometry")
    parser.add_argument("--joint-topic", default=resolved(JOINT_STATES),
                        help="wheel encoder angles, sensor_msgs/JointState "
                        "(default: %(default)s)")
    parser.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=None,
                        help="the run was stepped: command k answers encoder sample k (default: "
                        "the params file's driver.lockstep, else not)")
    parser.add_argument("--pose-topic", default=None,
                        help="an independent pose of the base (nav_msgs/Odometry or "
                        "geometry_msgs/PoseStamped: ground truth or a localization, not the "
                        "wheel odometry) to fit the wheel radius ratio and the track width")
    parser.add_argument("--out", type=Path, default=None,
                        help="write the fitted drive model as a params file the controller "
                        "loads (after the vehicle's config: --params-file config/wheelchair.yaml "
                        "--params-file OUT)")
    args = parser.parse_args(argv)
    params_file = args.params or run_parameters_file(args.bag)
    try:
        with BagReader(args.bag) as reader:
            topics = set(reader.topics)
        has_state = resolved(ELASTIC_STATE) in topics
        if has_state:
            _print_response_fit(args.bag, params_file, args.k_p, args.k_v)
        geometry_config = controller_parameters(params_file, [])["wheelchair_geometry"]
        try:
            recording = read_drive_recording(
                args.bag, command_topic=resolved(args.command_topic),
                joint_topic=resolved(args.joint_topic),
                cmd_vel_topic=args.cmd_vel_topic and resolved(args.cmd_vel_topic),
                geometry=geometry_config,
                lockstep=_is_lockstep(params_file) if args.lockstep is None else args.lockstep)
        except MissingInputError as missing:
            if not has_state:
                raise
            # A run of the controller alone: its closed loop was what was asked for.
            print(f"drive model: not fitted ({missing})")
            return 0
        fits = fit_drive_recording(recording)
        _print_drive_fit(fits)
        geometry = None
        print("wheel geometry (encoder angles against an independent pose):")
        if args.pose_topic is None:
            print("  wheel radius ratio and track width: not fitted (give --pose-topic: "
                  "commands against encoders cannot see them)")
        else:
            geometry = identify_wheel_geometry(args.bag, recording,
                                               pose_topic=resolved(args.pose_topic))
            print("\n".join(_geometry_text(geometry)))
        if args.out is not None:
            args.out.write_text(drive_parameters_yaml(fits, args.bag, geometry))
            print(f"wrote {args.out}")
    except (MissingInputError, BagReadError, ValueError) as error:
        print(f"{prog}: {error}", file=sys.stderr)
        return 1
    return 0
