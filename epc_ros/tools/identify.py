"""`epc-ros identify`: how a run's closed loop responded, and the drive model that fits it.

The drive fit (:func:`identify_drive`): for each wheel, the recorded commands (one per
lockstep step, ``wheel_controller/commands``) are replayed through the plant's drive model,
a gain g on the command, a first-order lag tau and an acceleration limit A, and (g, tau, A)
are chosen by least squares so the simulated wheel angle matches the recorded encoder angle
(``joint_states``) at every step. A limit the run never reached cannot be identified: the
fit then says so and reports the largest acceleration the run needed instead.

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
)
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

__all__ = [
    "DriveFit",
    "identify_drive",
    "fit_drive",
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


def _wheel_response(commands: np.ndarray, spans_s: np.ndarray, gain: float, tau_s: float,
                    limit: float) -> tuple[np.ndarray, float]:
    """Angles travelled (cumulative, from 0 at rest) and the largest |acceleration|."""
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
    return angles, needed


def identify_drive(bag: Path, *, namespace: str = "") -> dict[str, DriveFit]:
    """Fit (gain, tau, A) per drive wheel to a lockstep run's commands and encoder angles.

    Raises:
        ValueError: too few commands or joint states, or the wheel joints are missing.
    """
    from epc_ros.bag.reader import BagReader

    command_topic = resolved(WHEEL_COMMANDS, namespace)
    joint_topic = resolved(JOINT_STATES, namespace)
    commands: list[list[float]] = []
    stamps: list[int] = []
    angles: list[list[float]] = []
    with BagReader(bag) as reader:
        for record in reader.messages([command_topic, joint_topic]):
            message = record.message
            if record.topic == command_topic:
                commands.append([float(value) for value in message.data])
                continue
            names = list(message.name)
            if not all(name in names for name in WHEELCHAIR_JOINTS):
                raise ValueError(f"{bag}: {joint_topic} lacks {WHEELCHAIR_JOINTS}")
            stamps.append(message.header.stamp.sec * NS_PER_S + message.header.stamp.nanosec)
            angles.append([float(message.position[names.index(name)])
                           for name in WHEELCHAIR_JOINTS])
    return fit_drive(np.asarray(commands, dtype=float).reshape(-1, 2),
                     np.asarray(stamps, dtype=np.int64), np.asarray(angles, dtype=float))


def fit_drive(commands: np.ndarray, stamps_ns: np.ndarray,
              angles_rad: np.ndarray) -> dict[str, DriveFit]:
    """Fit (gain, tau, A) per wheel: lockstep, command k is held from stamp k to stamp k + 1.

    Args:
        commands: (K, 2) commanded (left, right) wheel speeds (rad/s), one per step.
        stamps_ns: (M,) the encoder samples' stamps (ns), M >= K ... K + 1.
        angles_rad: (M, 2) recorded cumulative (left, right) wheel angles (rad).

    Raises:
        ValueError: fewer than 10 steps with both a command and the next encoder sample.
    """
    from scipy.optimize import least_squares

    steps = min(len(commands), len(stamps_ns) - 1)
    if steps < 10:
        raise ValueError(f"{steps} commanded steps with encoder angles, need >= 10")
    spans_s = np.diff(np.asarray(stamps_ns[:steps + 1], dtype=np.int64)) / NS_PER_S
    recorded = np.asarray(angles_rad[:steps + 1])
    held = np.asarray(commands[:steps])
    fits = {}
    for wheel, joint in enumerate(WHEELCHAIR_JOINTS):
        target = recorded[:, wheel] - recorded[0, wheel]
        command = held[:, wheel]

        def misfit(x, command=command, target=target):
            simulated, _ = _wheel_response(command, spans_s, x[0], x[1], x[2])
            return simulated - target

        # A few starts: a low acceleration limit can mimic a long lag (a local minimum).
        result = min((least_squares(misfit, x0=[1.0, tau_start, limit_start],
                                    bounds=([0.2, 1e-3, 0.1], [5.0, 2.0, 1e3]),
                                    x_scale=[0.1, 0.05, 1.0], diff_step=1e-4)
                      for tau_start in (0.05, 0.3) for limit_start in (3.0, 30.0)),
                     key=lambda candidate: candidate.cost)
        gain, tau, limit = (float(value) for value in result.x)
        _, needed = _wheel_response(command, spans_s, gain, tau, limit)
        _, free = _wheel_response(command, spans_s, gain, tau, 1e6)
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


def main(argv: list[str], prog: str = "epc-ros identify") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="a run's bag directory")
    parser.add_argument("--k-p", type=float, default=None,
                        help="designed k_p (default: the run's params.yaml, else 1.0)")
    parser.add_argument("--k-v", type=float, default=None,
                        help="designed k_v (default: the run's params.yaml, else 2.0)")
    parser.add_argument("--drive", action="store_true",
                        help="also fit each wheel's drive gain, time constant and acceleration "
                        "limit to the recorded commands and encoder angles (lockstep runs)")
    args = parser.parse_args(argv)
    from epc_ros.tools.rerun import controller_parameters, run_parameters_file

    gains = controller_parameters(run_parameters_file(args.bag), [])["wheelchair"]
    k_p = gains.k_p if args.k_p is None else args.k_p
    k_v = gains.k_v if args.k_v is None else args.k_v
    series = state_series_from_bag(args.bag)
    fit = fit_lateral_response(series["s"], series["y"], series["heading_error"],
                               series["curvature"], stiffness=k_p, damping=k_v,
                               alpha=series["alpha_translation"],
                               limits=series["limits_engaged"])
    print(f"closed loop in path length (designed k_p = {k_p:g}, k_v = {k_v:g}):")
    print(f"  a = {fit.stiffness:.3f} 1/m^2, b = {fit.damping:.3f} 1/m, "
          f"residual {100 * fit.residual:.1f} %, {fit.samples} ticks")
    print(f"  largest distance from the designed response: {1000 * fit.max_error_m:.1f} mm")
    print(f"  limits in the fitted window: {_limit_names(fit.limits)}")
    if args.drive:
        print("drive model per wheel (simulated on the recorded commands, matched to the "
              "recorded encoder angles):")
        for joint, drive in identify_drive(args.bag).items():
            limit = acceleration_limit_text(drive)
            print(f"  {joint}: gain {drive.gain:.4f}, time constant "
                  f"{1000 * drive.time_constant_s:.1f} ms, acceleration limit {limit}; "
                  f"RMS angle error {1000 * drive.rms_error_rad:.2f} mrad over "
                  f"{drive.steps} steps")
    return 0
