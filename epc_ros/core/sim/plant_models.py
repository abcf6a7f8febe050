"""Simulated vehicles: a differential-drive wheelchair and the pushed, steered Scooter.

Both plants are deterministic (the only randomness is a seeded numpy Generator for the
force sensor), advance with ``step(dt_s)``, keep their own clock in integer nanoseconds and
expose the ground-truth pose and twist next to what their sensors would report: cumulative
wheel angles for the odometry, and for the Scooter the handle force/torque sensor reading.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from epc_ros.core.estimation.odometry_fusion import (
    WheelchairGeometry,
    displacement_floats,
    pose_after_displacement,
    twist_from_wheel_speeds,
)
from epc_ros.core.kinematics.scooter_geometry import (
    ScooterGeometry,
    glide_wheel_rows,
    limit_steering_angles,
    limit_steering_rates,
)
from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.units import NS_PER_S

__all__ = [
    "WheelchairPlantParameters",
    "WheelchairPlant",
    "lagged_wheel",
    "ScooterPlantParameters",
    "ScooterPlant",
]

FloatArray = npt.NDArray[np.float64]

_GRAVITY_MPS2 = 9.81


def _rotation(yaw_rad: float) -> FloatArray:
    cos_y, sin_y = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[cos_y, -sin_y], [sin_y, cos_y]])


def _solve_symmetric_3x3(
    upper: tuple[float, float, float, float, float, float],
    rhs: tuple[float, float, float],
) -> tuple[float, float, float]:
    """x with A x = rhs for a symmetric positive definite 3x3 A given by its upper triangle
    ``(a00, a01, a02, a11, a12, a22)``: LDL^T elimination (no pivoting needed for a positive
    definite matrix; what ``np.linalg.solve`` gives, to rounding, without its per-call cost)."""
    a00, a01, a02, a11, a12, a22 = upper
    l10, l20 = a01 / a00, a02 / a00
    d1 = a11 - l10 * a01
    e12 = a12 - l20 * a01
    l21 = e12 / d1
    d2 = a22 - l20 * a02 - l21 * e12
    y0 = rhs[0]
    y1 = rhs[1] - l10 * y0
    y2 = rhs[2] - l20 * y0 - l21 * y1
    x2 = y2 / d2
    x1 = y1 / d1 - l21 * x2
    x0 = y0 / a00 - l10 * x1 - l20 * x2
    return x0, x1, x2


@parameter_schema
class WheelchairPlantParameters:
    """Drive motor response of the simulated wheelchair."""

    motor_time_constant_s: float = parameter(
        0.15,
        unit="s",
        minimum=0.0,
        exclusive_minimum=True,
        description="First-order lag of each wheel's speed behind its command.",
    )
    max_wheel_speed_rad_per_s: float = parameter(
        10.0,
        unit="rad/s",
        minimum=0.0,
        exclusive_minimum=True,
        description="Commands are clipped to this wheel speed.",
    )
    max_wheel_acceleration_rad_per_s2: float = parameter(
        6.0,
        unit="rad/s^2",
        minimum=0.0,
        exclusive_minimum=True,
        description="Largest wheel angular acceleration the drive delivers.",
    )
    command_timeout_s: float = parameter(
        0.25,
        unit="s",
        minimum=0.0,
        exclusive_minimum=True,
        description="Without a new command for this long the base brakes to a stop by "
        "itself, at the acceleration limit.",
    )
    encoder_counts_per_revolution: int = parameter(
        4096,
        minimum=0,
        description="Resolution of each wheel encoder: the angle read is a whole number of "
        "counts (floor); 0 reads the exact angle.",
    )


def lagged_wheel(
    speed: float, target: float, dt_s: float, time_constant_s: float, accel_limit: float
) -> tuple[float, float]:
    """Exact end speed and angle travelled of an acceleration-limited first-order lag.

    One wheel of the simulated drive over ``dt_s`` toward ``target`` (rad/s, rad, s); also
    what ``epc-ros identify`` replays recorded commands through.
    """
    error = target - speed
    direction = 1.0 if error >= 0.0 else -1.0
    knee = accel_limit * time_constant_s
    travelled = 0.0
    remaining = dt_s
    if abs(error) > knee:
        ramp_s = (abs(error) - knee) / accel_limit
        if remaining <= ramp_s:
            end = speed + direction * accel_limit * remaining
            return end, speed * remaining + 0.5 * direction * accel_limit * remaining**2
        travelled = speed * ramp_s + 0.5 * direction * accel_limit * ramp_s**2
        speed = target - direction * knee
        error = direction * knee
        remaining -= ramp_s
    decay = math.exp(-remaining / time_constant_s)
    end = target - error * decay
    travelled += target * remaining - error * time_constant_s * (1.0 - decay)
    return end, travelled


def _braking_wheel(speed: float, dt_s: float, accel_limit: float) -> tuple[float, float]:
    """End speed and angle travelled while braking to zero at ``accel_limit``."""
    stop_s = abs(speed) / accel_limit
    if dt_s >= stop_s:
        return 0.0, 0.5 * speed * stop_s
    direction = 1.0 if speed > 0.0 else -1.0
    return speed - direction * accel_limit * dt_s, (
        speed * dt_s - 0.5 * direction * accel_limit * dt_s**2
    )


class WheelchairPlant:
    """A differential-drive base taking wheel angular-speed commands.

    Each wheel follows its (speed-limited) command through a first-order lag whose
    acceleration is capped, solved exactly over any step. If no command arrives for
    ``command_timeout_s`` the base stops by itself: both wheels brake at the acceleration
    limit. The pose advances by the SE(2) exponential of the step's mean twist, which is
    exactly what the true wheel angles imply, so odometry on them is exact; the encoders
    (:attr:`encoder_positions`) read those angles in whole counts.
    """

    def __init__(
        self,
        geometry: WheelchairGeometry,
        params: WheelchairPlantParameters | None = None,
        *,
        initial_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    ):
        self._geometry = geometry
        self._params = params or WheelchairPlantParameters()
        self._pose = np.asarray(initial_pose, dtype=float).reshape(3).copy()
        if not np.all(np.isfinite(self._pose)):
            raise ValueError(f"initial_pose must be finite, got {initial_pose!r}")
        self._time_ns = 0
        self._speeds = np.zeros(2)
        self._positions = np.zeros(2)
        self._command = np.zeros(2)
        self._deadline_ns: int | None = None

    @property
    def time_ns(self) -> int:
        """The plant clock (ns), advanced by :meth:`step`."""
        return self._time_ns

    @property
    def pose(self) -> FloatArray:
        """Ground-truth ``(x_m, y_m, yaw_rad)`` of M in the world frame."""
        return self._pose.copy()

    @property
    def twist(self) -> FloatArray:
        """Ground-truth ``(v_x, v_y, omega)`` at M (m/s, m/s, rad/s, base frame)."""
        speed, yaw_rate = twist_from_wheel_speeds(self._geometry, *self._speeds)
        return np.array([speed, 0.0, yaw_rate])

    @property
    def wheel_speeds(self) -> FloatArray:
        """``(left, right)`` wheel angular speeds (rad/s)."""
        return self._speeds.copy()

    @property
    def wheel_positions(self) -> FloatArray:
        """True cumulative ``(left, right)`` wheel angles (rad)."""
        return self._positions.copy()

    @property
    def encoder_positions(self) -> FloatArray:
        """What the encoders read: :attr:`wheel_positions` floored to whole counts (rad)."""
        counts = self._params.encoder_counts_per_revolution
        if counts == 0:
            return self._positions.copy()
        resolution = 2.0 * math.pi / counts
        return np.floor(self._positions / resolution) * resolution

    @property
    def is_timed_out(self) -> bool:
        """True when the last command is older than ``command_timeout_s`` (or none came)."""
        return self._deadline_ns is None or self._time_ns >= self._deadline_ns

    def reset_pose(self, pose: npt.ArrayLike) -> None:
        """Simulation only: put the base at rest at ``pose`` ``(x_m, y_m, yaw_rad)`` (world).

        The wheels stop and the last command is dropped (the base stays still until a new
        one); the clock and the wheel angles carry on, so the encoders never jump and
        odometry keeps its baseline.

        Raises:
            ValueError: for a pose that is not three finite numbers.
        """
        new_pose = np.asarray(pose, dtype=float).reshape(-1)
        if new_pose.size != 3 or not np.all(np.isfinite(new_pose)):
            raise ValueError(f"pose must be three finite numbers, got {pose!r}")
        self._pose = new_pose.copy()
        self._speeds = np.zeros(2)
        self._command = np.zeros(2)
        self._deadline_ns = None

    def set_command(self, stamp_ns: int, left_rad_per_s: float, right_rad_per_s: float) -> bool:
        """Command both wheel speeds; the timeout runs from ``stamp_ns``.

        Args:
            stamp_ns: when the command was issued (integer ns, plant clock).
            left_rad_per_s, right_rad_per_s: wanted wheel speeds (rad/s), clipped to
                ``max_wheel_speed_rad_per_s``.

        Returns:
            False (and the command is ignored, the timeout not refreshed) when a value is
            not finite, as a motor controller would discard a corrupt frame.
        """
        left, right = float(left_rad_per_s), float(right_rad_per_s)
        if not (math.isfinite(left) and math.isfinite(right)):
            return False
        limit = self._params.max_wheel_speed_rad_per_s
        self._command = np.array([min(max(left, -limit), limit), min(max(right, -limit), limit)])
        self._deadline_ns = int(stamp_ns) + round(self._params.command_timeout_s * NS_PER_S)
        return True

    def step(self, dt_s: float) -> None:
        """Advance the plant by ``dt_s`` seconds.

        Raises:
            ValueError: for a negative or non-finite step.
        """
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s must be finite and >= 0, got {dt_s!r}")
        end_ns = self._time_ns + round(dt_s * NS_PER_S)
        travelled = np.zeros(2)
        now_ns = self._time_ns
        while now_ns < end_ns:
            deadline_ns = self._deadline_ns
            timed_out = deadline_ns is None or now_ns >= deadline_ns
            # Split the step where the timeout expires, so the stop starts on time.
            until_ns = end_ns if deadline_ns is None or timed_out else min(end_ns, deadline_ns)
            span_s = (until_ns - now_ns) / NS_PER_S
            for wheel in range(2):
                if timed_out:
                    speed, angle = _braking_wheel(
                        self._speeds[wheel], span_s, self._params.max_wheel_acceleration_rad_per_s2
                    )
                else:
                    speed, angle = lagged_wheel(
                        self._speeds[wheel],
                        self._command[wheel],
                        span_s,
                        self._params.motor_time_constant_s,
                        self._params.max_wheel_acceleration_rad_per_s2,
                    )
                self._speeds[wheel] = speed
                travelled[wheel] += angle
            now_ns = until_ns
        radius, track = self._geometry.wheel_radius_m, self._geometry.track_width_m
        displacement = np.array(
            [
                0.5 * radius * (travelled[0] + travelled[1]),
                0.0,
                radius * (travelled[1] - travelled[0]) / track,
            ]
        )
        self._pose = pose_after_displacement(self._pose, displacement)
        self._positions += travelled
        self._time_ns = end_ns


@parameter_schema
class ScooterPlantParameters:
    """Mass, tyre and handle-sensor model of the simulated Scooter."""

    mass_kg: float = parameter(
        60.0, unit="kg", minimum=0.0, exclusive_minimum=True, description="Vehicle mass."
    )
    yaw_inertia_kg_m2: float = parameter(
        8.0,
        unit="kg*m^2",
        minimum=0.0,
        exclusive_minimum=True,
        description="Moment of inertia about the vertical axis through the centre of mass.",
    )
    center_of_mass_m: tuple = parameter(
        (-0.6, 0.0), unit="m", description="Centre of mass (x, y, base frame)."
    )
    rolling_resistance_coefficient: float = parameter(
        0.015,
        minimum=0.0,
        description="Rolling resistance force per unit normal load on each steering wheel.",
    )
    rolling_regularization_speed_mps: float = parameter(
        0.02,
        unit="m/s",
        minimum=0.0,
        exclusive_minimum=True,
        description="Below this rolling speed the resistance fades linearly to zero, so a "
        "wheel comes to rest without chattering.",
    )
    lateral_slip_damping_n_s_per_m: float = parameter(
        3000.0,
        unit="N*s/m",
        minimum=0.0,
        exclusive_minimum=True,
        description="Tyre lateral force per unit lateral slip velocity of a steering wheel.",
    )
    handle_position_m: tuple = parameter(
        (-1.1, 0.0),
        unit="m",
        description="Point where the operator's force acts (x, y, base frame).",
    )
    sensor_position_m: tuple = parameter(
        (-1.1, 0.0), unit="m", description="Force/torque sensor origin (x, y, base frame)."
    )
    sensor_yaw_rad: float = parameter(
        0.0, unit="rad", description="Yaw of the sensor frame relative to the base frame."
    )
    sensor_force_bias_n: tuple = parameter(
        (1.5, -1.0), unit="N", description="Constant offset of the sensor's force reading."
    )
    sensor_torque_bias_nm: float = parameter(
        0.2, unit="N*m", description="Constant offset of the sensor's torque reading."
    )
    sensor_force_noise_std_n: float = parameter(
        0.3, unit="N", minimum=0.0, description="Force reading noise per sample and axis."
    )
    sensor_torque_noise_std_nm: float = parameter(
        0.03, unit="N*m", minimum=0.0, description="Torque reading noise per sample."
    )
    sensor_force_range_n: float = parameter(
        150.0,
        unit="N",
        minimum=0.0,
        exclusive_minimum=True,
        description="Force readings saturate at +- this value per axis.",
    )
    sensor_torque_range_nm: float = parameter(
        15.0,
        unit="N*m",
        minimum=0.0,
        exclusive_minimum=True,
        description="Torque readings saturate at +- this value.",
    )
    sensor_seed: int = parameter(
        0, minimum=0, description="Seed of the sensor noise generator (runs are repeatable)."
    )
    glide_encoder_counts_per_rev: int = parameter(
        2048, minimum=0,
        description="Glide-wheel encoder resolution: readings are whole counts of "
        "2 pi / this (0: ideal, the exact angle).",
    )
    glide_encoder_noise_std_rad: float = parameter(
        0.0, unit="rad", minimum=0.0,
        description="Gaussian noise on each glide-wheel reading before quantization (its own "
        "generator, seeded from sensor_seed + 1).",
    )

    def __post_init__(self) -> None:
        for name in ("center_of_mass_m", "handle_position_m", "sensor_position_m",
                     "sensor_force_bias_n"):
            value = getattr(self, name)
            if len(value) != 2:
                raise ValueError(f"ScooterPlantParameters.{name} must be (x, y), got {value!r}")


class ScooterPlant:
    """The passive Scooter: moves only when pushed, along where its wheels let it.

    State: the centre of mass velocity (world frame) and yaw rate. Forces: the operator's
    handle wrench, each steering wheel's lateral tyre force ``-C * lateral slip velocity``
    and its rolling resistance. Wheels whose rate-limited angles disagree about the ICR
    therefore make the vehicle skid a little instead of being assumed consistent. Each step
    solves ``(M/dt + D) v+ = M/dt v + F`` (semi-implicit Euler: the tyre damping is taken
    implicitly, so stiff tyres never make it unstable, and no wheel's rolling direction is
    reversed by the resistance). Frozen during a step: the orientation and steering angles.
    """

    def __init__(
        self,
        geometry: ScooterGeometry,
        params: ScooterPlantParameters | None = None,
        *,
        initial_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        initial_steering_rad: npt.ArrayLike | None = None,
    ):
        self._geometry = geometry
        self._params = params or ScooterPlantParameters()
        self._wheels = geometry.steering_wheel_positions()
        self._glide_rows = glide_wheel_rows(
            geometry.glide_wheel_positions(), geometry.glide_wheel_angles()
        )
        self._center = np.asarray(self._params.center_of_mass_m, dtype=float)
        self._center_xy = (float(self._center[0]), float(self._center[1]))
        # Per wheel: its contact point relative to the centre of mass (m, base frame).
        self._wheel_offsets = tuple(
            (float(x) - self._center_xy[0], float(y) - self._center_xy[1])
            for x, y in geometry.steering_wheel_positions())
        self._glide_row_floats = tuple(tuple(float(value) for value in row)
                                       for row in self._glide_rows)
        pose = np.asarray(initial_pose, dtype=float).reshape(3)
        if not np.all(np.isfinite(pose)):
            raise ValueError(f"initial_pose must be finite, got {initial_pose!r}")
        self._yaw = float(pose[2])
        self._com = pose[:2] + _rotation(self._yaw) @ self._center
        self._velocity = np.zeros(3)
        count = len(self._wheels)
        steering = (
            np.zeros(count)
            if initial_steering_rad is None
            else np.asarray(initial_steering_rad, dtype=float).reshape(-1)
        )
        if steering.size != count or not np.all(np.isfinite(steering)):
            raise ValueError(
                f"initial_steering_rad must hold {count} finite angles, "
                f"got {initial_steering_rad!r}"
            )
        self._steering = limit_steering_angles(
            steering, geometry.max_steering_angle_rad
        ).angles_rad
        self._steering_command = self._steering.copy()
        self._wrench = np.zeros(3)
        self._glide_positions = np.zeros(len(self._glide_rows))
        self._lateral_slip = np.zeros(count)
        self._time_ns = 0
        self._rng = np.random.default_rng(self._params.sensor_seed)
        self._encoder_rng = np.random.default_rng(self._params.sensor_seed + 1)

    @property
    def time_ns(self) -> int:
        """The plant clock (ns), advanced by :meth:`step`."""
        return self._time_ns

    @property
    def pose(self) -> FloatArray:
        """Ground-truth ``(x_m, y_m, yaw_rad)`` of M (the front wheel) in the world frame."""
        return np.array(self._pose_floats())

    def _pose_floats(self) -> tuple[float, float, float]:
        # Plain floats: this runs several times per step (numpy on 2-vectors costs more).
        cos_y, sin_y = math.cos(self._yaw), math.sin(self._yaw)
        center_x, center_y = self._center_xy
        com_x, com_y = float(self._com[0]), float(self._com[1])
        return (com_x - (cos_y * center_x - sin_y * center_y),
                com_y - (sin_y * center_x + cos_y * center_y), self._yaw)

    @property
    def twist(self) -> FloatArray:
        """Ground-truth ``(v_x, v_y, omega)`` at M (m/s, m/s, rad/s, base frame)."""
        cos_y, sin_y = math.cos(self._yaw), math.sin(self._yaw)
        center_x, center_y = self._center_xy
        velocity_x, velocity_y, omega = (float(value) for value in self._velocity)
        # M's velocity: the centre of mass's plus omega z x (M - com), world frame.
        offset_x = -(cos_y * center_x - sin_y * center_y)
        offset_y = -(sin_y * center_x + cos_y * center_y)
        world_x, world_y = velocity_x - omega * offset_y, velocity_y + omega * offset_x
        return np.array([cos_y * world_x + sin_y * world_y, -sin_y * world_x + cos_y * world_y,
                         omega])

    @property
    def steering_angles(self) -> FloatArray:
        """Present steering angles (rad, relative to body x)."""
        return self._steering.copy()

    @property
    def glide_wheel_positions(self) -> FloatArray:
        """Cumulative glide-wheel angles (rad), what their encoders read."""
        return self._glide_positions.copy()

    def measure_glide_wheel_positions(self) -> FloatArray:
        """One glide-encoder reading (rad): the true angles plus Gaussian noise, in whole
        counts (floor, as an incremental counter reports). Draws from its own generator."""
        params = self._params
        angles = self._glide_positions.copy()
        if params.glide_encoder_noise_std_rad > 0.0:
            angles += self._encoder_rng.normal(size=angles.size) * (
                params.glide_encoder_noise_std_rad)
        if params.glide_encoder_counts_per_rev == 0:
            return angles
        count_rad = 2.0 * math.pi / params.glide_encoder_counts_per_rev
        return np.floor(angles / count_rad) * count_rad

    @property
    def lateral_slip_mps(self) -> FloatArray:
        """Each steering wheel's lateral slip velocity after the last step (m/s)."""
        return self._lateral_slip.copy()

    @property
    def handle_wrench(self) -> FloatArray:
        """The applied ``(f_x_n, f_y_n, torque_z_nm)`` at the handle point (base frame)."""
        return self._wrench.copy()

    def set_handle_wrench(self, force_x_n: float, force_y_n: float, torque_z_nm: float) -> None:
        """Set the operator's push: force at the handle point and torque (base frame).

        Raises:
            ValueError: for a non-finite value (a simulation input, not sensor data).
        """
        wrench = np.array([force_x_n, force_y_n, torque_z_nm], dtype=float)
        if not all(math.isfinite(value) for value in wrench.tolist()):
            raise ValueError(f"handle wrench must be finite, got {wrench.tolist()!r}")
        self._wrench = wrench

    def reset_pose(self, pose: npt.ArrayLike) -> None:
        """Simulation only: put M at rest at ``pose`` ``(x_m, y_m, yaw_rad)`` (world).

        The vehicle stops and the hand lets go; the clock, the steering angles and the glide
        wheels' angles carry on, so no encoder jumps.

        Raises:
            ValueError: for a pose that is not three finite numbers.
        """
        new_pose = np.asarray(pose, dtype=float).reshape(-1)
        if new_pose.size != 3 or not np.all(np.isfinite(new_pose)):
            raise ValueError(f"pose must be three finite numbers, got {pose!r}")
        self._yaw = float(new_pose[2])
        self._com = new_pose[:2] + _rotation(self._yaw) @ self._center
        self._velocity = np.zeros(3)
        self._wrench = np.zeros(3)
        self._lateral_slip = np.zeros(len(self._wheels))

    def set_steering_command(self, angles_rad: npt.ArrayLike) -> bool:
        """Command the steering motors; angles beyond the limit are clipped.

        Returns:
            False (command ignored) for the wrong length or a non-finite angle.
        """
        angles = np.asarray(angles_rad, dtype=float).reshape(-1).tolist()
        if len(angles) != len(self._wheels) or not all(math.isfinite(a) for a in angles):
            return False
        self._steering_command = limit_steering_angles(
            angles, self._geometry.max_steering_angle_rad).angles_rad
        return True

    def measure_handle_wrench(self) -> FloatArray:
        """One force/torque sensor sample ``(f_x_n, f_y_n, torque_z_nm)`` in the sensor frame.

        True wrench moved to the sensor origin and rotated into its frame, plus bias and
        Gaussian noise, clipped to the sensor range. Draws from the seeded generator.
        """
        params = self._params
        force_x, force_y, torque_z = self._wrench.tolist()
        arm_x = float(params.handle_position_m[0]) - float(params.sensor_position_m[0])
        arm_y = float(params.handle_position_m[1]) - float(params.sensor_position_m[1])
        torque = torque_z + (arm_x * force_y - arm_y * force_x)
        cos_s, sin_s = math.cos(params.sensor_yaw_rad), math.sin(params.sensor_yaw_rad)
        noise = self._rng.normal(size=3).tolist()  # the generator's stream as before
        # The reading in plain floats, clipped to the sensor range (3 values a step).
        values = (
            (cos_s * force_x + sin_s * force_y, params.sensor_force_bias_n[0],
             noise[0] * params.sensor_force_noise_std_n, params.sensor_force_range_n),
            (-sin_s * force_x + cos_s * force_y, params.sensor_force_bias_n[1],
             noise[1] * params.sensor_force_noise_std_n, params.sensor_force_range_n),
            (torque, params.sensor_torque_bias_nm,
             noise[2] * params.sensor_torque_noise_std_nm, params.sensor_torque_range_nm),
        )
        return np.array([min(max(true + float(bias) + error, -limit), limit)
                         for true, bias, error, limit in values])

    def step(self, dt_s: float) -> None:
        """Advance the plant by ``dt_s`` seconds.

        Raises:
            ValueError: for a negative or non-finite step.
        """
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s must be finite and >= 0, got {dt_s!r}")
        step_ns = round(dt_s * NS_PER_S)
        if step_ns == 0:
            return
        dt_s = step_ns / NS_PER_S
        params = self._params
        # Scalar arithmetic throughout: N wheels, a 3x3 system (numpy's per-call cost on
        # these sizes dominates); test_plant_models compares it with the matrix form.
        self._steering = limit_steering_rates(
            self._steering_command, self._steering,
            max_rate_rad_per_s=self._geometry.steering_rate_limit_rad_per_s, dt_s=dt_s,
        ).angles_rad
        steering = self._steering.tolist()
        cos_y, sin_y = math.cos(self._yaw), math.sin(self._yaw)
        pose_before = self._pose_floats()
        velocity = self._velocity.tolist()
        inertia = (params.mass_kg / dt_s, params.mass_kg / dt_s, params.yaw_inertia_kg_m2 / dt_s)
        # (M/dt + D), upper triangle: d00 d01 d02 d11 d12 d22 (D is symmetric)
        d00 = d01 = d02 = d11 = d12 = d22 = 0.0
        load_n = params.mass_kg * _GRAVITY_MPS2 / len(self._wheels)
        slip_damping = params.lateral_slip_damping_n_s_per_m
        lateral_rows = []
        for (wheel_x, wheel_y), angle in zip(self._wheel_offsets, steering):
            # the wheel's offset from the centre of mass and its rolling direction, world
            offset_x = cos_y * wheel_x - sin_y * wheel_y
            offset_y = sin_y * wheel_x + cos_y * wheel_y
            cos_a, sin_a = math.cos(angle), math.sin(angle)
            roll_x = cos_y * cos_a - sin_y * sin_a
            roll_y = sin_y * cos_a + cos_y * sin_a
            # rows of u . (v + omega z x offset): the rolling (u) and lateral speeds
            rolling_row = (roll_x, roll_y, -roll_x * offset_y + roll_y * offset_x)
            lateral_row = (-roll_y, roll_x, roll_y * offset_y + roll_x * offset_x)
            rolling_speed = abs(rolling_row[0] * velocity[0] + rolling_row[1] * velocity[1]
                                + rolling_row[2] * velocity[2])
            resistance = (params.rolling_resistance_coefficient * load_n
                          / max(rolling_speed, params.rolling_regularization_speed_mps))
            lat0, lat1, lat2 = lateral_row
            rol0, rol1, rol2 = rolling_row
            d00 += slip_damping * lat0 * lat0 + resistance * rol0 * rol0
            d01 += slip_damping * lat0 * lat1 + resistance * rol0 * rol1
            d02 += slip_damping * lat0 * lat2 + resistance * rol0 * rol2
            d11 += slip_damping * lat1 * lat1 + resistance * rol1 * rol1
            d12 += slip_damping * lat1 * lat2 + resistance * rol1 * rol2
            d22 += slip_damping * lat2 * lat2 + resistance * rol2 * rol2
            lateral_rows.append(lateral_row)
        force_x, force_y, torque = self._wrench.tolist()
        arm_x = float(params.handle_position_m[0]) - self._center_xy[0]
        arm_y = float(params.handle_position_m[1]) - self._center_xy[1]
        rhs = (inertia[0] * velocity[0] + cos_y * force_x - sin_y * force_y,
               inertia[1] * velocity[1] + sin_y * force_x + cos_y * force_y,
               inertia[2] * velocity[2] + torque + arm_x * force_y - arm_y * force_x)
        new_velocity = _solve_symmetric_3x3(
            (inertia[0] + d00, d01, d02, inertia[1] + d11, d12, inertia[2] + d22), rhs)
        self._velocity = np.array(new_velocity)
        vx, vy, omega = new_velocity
        self._com = np.array([float(self._com[0]) + vx * dt_s, float(self._com[1]) + vy * dt_s])
        self._yaw += omega * dt_s
        self._lateral_slip = np.array([row[0] * vx + row[1] * vy + row[2] * omega
                                       for row in lateral_rows])
        moved = displacement_floats(pose_before, self._pose_floats())
        radius = self._geometry.glide_wheel_radius_m
        self._glide_positions += np.array([
            (row[0] * moved[0] + row[1] * moved[1] + row[2] * moved[2]) / radius
            for row in self._glide_row_floats])
        self._time_ns += step_ns
