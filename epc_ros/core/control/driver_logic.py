"""Pure logic of the device-facing nodes: the driver's limits, and the input/odometry schemas.

Wheelchair driver: a twist ``(v, omega)`` at M becomes left/right wheel angular velocities
(thesis eq. 2.3.4), limited in speed and acceleration by scaling *both* wheels together, so
the commanded curvature ``omega / v`` is kept whenever one step can reach it (see
:func:`limit_wheel_velocities`). A :class:`WheelDriver` adds the command timeout: once
commands stop for ``command_timeout_s`` it brakes along the present arc at the controller's
a_max (``max_deceleration_mps2`` / wheel radius per wheel), so a base driven by a
forward-command controller stops by timeout + v / a_max and no harder however strong it is.

Scooter driver: a ``SteeringCommand`` (front wheel angle phi, curvature sigma) becomes three
wheel angles whose axles meet at the ICR (``steering_angles_from_motion``, the representative
modulo pi nearest the measured angles), within the angle limit and the steering rate limit.
While rate-limited, the wheels move through rigid-motion configurations (blending the unit
twists of the present and the wanted motion), so their axles keep meeting at one ICR on the
way; from a configuration that admits no rigid motion (the splay pose) all wheels move by the
same fraction of their remaining change. ``immobilize`` asks for the splay pose.

Also here, because they are the same nodes' schemas and pure: the input and odometry nodes'
own parameter schemas and the input's start-up interlock.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry, wheel_speeds_from_twist
from epc_ros.core.kinematics.scooter_geometry import (
    ScooterGeometry,
    clipped_angles,
    length_scale_m,
    motion_from_steering,
    splay_angles,
    steering_angles_from_motion_floats,
    steering_angles_from_twist,
    twist_from_motion,
)
from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind

__all__ = [
    "DriverParameters",
    "asked_splay_fraction",
    "InputParameters",
    "JoystickMappingParameters",
    "check_enable_button",
    "OdometryNodeParameters",
    "StartupInterlock",
    "WheelCommand",
    "wheel_velocity_bounds",
    "limit_wheel_velocities",
    "WheelDriver",
    "SteeringOutput",
    "rate_limited_steering",
    "SteeringDriver",
]

FloatArray = npt.NDArray[np.float64]



_VEHICLES = tuple(vehicle.value for vehicle in VehicleKind)


# --- parameter schemas ---------------------------------------------------------------------


@parameter_schema
class DriverParameters:
    """The driver node's own parameters (wheel limits and command timeout)."""

    vehicle: VehicleKind = parameter(
        VehicleKind.WHEELCHAIR, read_only=True,
        description="Vehicle driven: wheel velocities (wheelchair) or steering angles (scooter).",
    )
    use_stamped_twist: bool = parameter(
        True, read_only=True,
        description="Wheelchair: cmd_vel is geometry_msgs/TwistStamped (false: Twist).",
    )
    lockstep: bool = parameter(
        False, read_only=True,
        description="Simulated lockstep: strictly one command out per command in, no timer.",
    )
    max_wheel_speed_rad_per_s: float = parameter(
        10.0, unit="rad/s", minimum=0.0, exclusive_minimum=True,
        description="Largest commanded drive wheel angular speed; faster twists are scaled "
        "down on both wheels together.",
    )
    max_wheel_acceleration_rad_per_s2: float = parameter(
        8.0, unit="rad/s^2", minimum=0.0, exclusive_minimum=True,
        description="Largest rate at which a wheel's commanded speed magnitude may grow.",
    )
    max_wheel_deceleration_rad_per_s2: float = parameter(
        12.0, unit="rad/s^2", minimum=0.0, exclusive_minimum=True,
        description="Largest rate at which a wheel's commanded speed magnitude may shrink "
        "while commands arrive (the controller shapes its own braking below this).",
    )
    max_deceleration_mps2: float = parameter(
        1.2, unit="m/s^2", minimum=0.0, maximum=5.0, exclusive_minimum=True,
        description="Wheelchair: the controller's braking deceleration a_max; the driver's own "
        "stops (command timeout, bad command) brake each wheel at a_max / wheel radius "
        "(never above max_wheel_deceleration_rad_per_s2), so a stronger base brakes no "
        "harder.",
    )
    command_timeout_s: float = parameter(
        0.25, unit="s", minimum=0.0, exclusive_minimum=True,
        description="Wheelchair: without a new cmd_vel for this long the driver brakes to "
        "zero (realtime mode); also caps the step used by the acceleration limit.",
    )
    timeout_publish_rate_hz: float = parameter(
        50.0, unit="Hz", minimum=1.0, maximum=1000.0,
        description="Rate of the braking / zero commands published while timed out.",
    )


@parameter_schema
class InputParameters:
    """The input node's own parameters (the shapers' are JoystickShaper/WrenchShaper ones)."""

    vehicle: VehicleKind = parameter(
        VehicleKind.WHEELCHAIR, read_only=True,
        description="Input device: joystick (wheelchair) or handle force/torque sensor "
        "(scooter).",
    )
    expected_frame_id: str = parameter(
        "ft_sensor",
        description="Scooter: frame_id every WrenchStamped must carry; others are rejected.",
    )
    base_frame_id: str = parameter(
        "base_link", description="frame_id of the published UserIntent (the base frame)."
    )
    lockstep: bool = parameter(
        False, read_only=True,
        description="Simulated lockstep: the device subscription and the intent use the lockstep "
        "chain's QoS (reliable, transient local), so a connection completed after a step went "
        "out still delivers it; never on a robot (a volatile device publisher would not match).",
    )


@parameter_schema
class JoystickMappingParameters:
    """Which sensor_msgs/Joy axes and button the input node reads."""

    forward_axis: int = parameter(
        1, minimum=0, description="Index in Joy.axes of the forward axis (+ = forward)."
    )
    lateral_axis: int = parameter(
        0, minimum=0, description="Index in Joy.axes of the lateral axis (+ = left)."
    )
    enable_button: int = parameter(
        -1, minimum=-1,
        description="Index in Joy.buttons of the enable (deadman) button; -1 = none.",
    )

    def __post_init__(self) -> None:
        if self.forward_axis == self.lateral_axis:
            raise ValueError(
                "JoystickMappingParameters.lateral_axis must differ from forward_axis "
                f"({self.forward_axis!r}), got {self.lateral_axis!r}"
            )


def check_enable_button(require_enable_button: bool, enable_button: int) -> None:
    """Raise ValueError when an enable button is required but none is mapped."""
    if require_enable_button and enable_button < 0:
        raise ValueError(
            "joystick.enable_button must be >= 0 when joystick.require_enable_button is true, "
            f"got {enable_button!r}"
        )


@parameter_schema
class OdometryNodeParameters:
    """The odometry node's own parameters (fusion: OdometryParameters; geometries)."""

    vehicle: VehicleKind = parameter(
        VehicleKind.WHEELCHAIR, read_only=True,
        description="Vehicle whose wheel encoders are fused.",
    )
    initial_x_m: float = parameter(
        0.0, unit="m",
        description="Start pose x of base_link in odom; setting any initial_* at run time "
        "(even to its value) restarts the pose there: a reset (the studio's, in one atomic "
        "set of all three).",
    )
    initial_y_m: float = parameter(
        0.0, unit="m", description="Start pose y of base_link in odom (setting it resets)."
    )
    initial_yaw_rad: float = parameter(
        0.0, unit="rad", description="Start yaw of base_link in odom (setting it resets)."
    )
    odom_frame_id: str = parameter("odom", description="frame_id of the published odometry.")
    base_frame_id: str = parameter(
        "base_link", description="child_frame_id of the published odometry."
    )
    publish_tf: bool = parameter(True, description="Also publish odom->base_link on /tf.")
    lockstep: bool = parameter(
        False, read_only=True,
        description="Simulated lockstep: joint_states and odom use the lockstep chain's QoS "
        "(reliable, transient local), so a connection completed after a step went out still "
        "delivers it; never on a robot (a volatile joint_states publisher would not match).",
    )
    use_steering_constraints: bool = parameter(
        True,
        description="Scooter: fuse the measured steering angles' no-slip rows too (six rows, "
        "fault test); false fuses the glide wheels alone.",
    )


# --- input start-up interlock ----------------------------------------------------------------


class StartupInterlock:
    """Motion only after the input has been neutral since start-up, a loss or a release.

    Armed by a neutral sample (joystick inside its deadzone for its hold time; F/T hands off
    for its hold time and tared). Disarmed by a rejected sample (NaN, stale, future, wrong
    frame: the stream can no longer be trusted to be where it was) and by a release of the
    enable button while deflected. An input that becomes usable while deflected therefore
    does nothing until it has returned to neutral.
    """

    def __init__(self) -> None:
        self._is_armed = False

    @property
    def is_armed(self) -> bool:
        """True once neutral has been seen since the last disarm."""
        return self._is_armed

    def reset(self) -> None:
        """Disarm (e.g. after a parameter change rebuilt the shaper)."""
        self._is_armed = False

    def update(
        self, *, is_rejected: bool, is_neutral: bool, is_released: bool, is_usable: bool
    ) -> bool:
        """Record one sample; return whether it may drive the vehicle (UserIntent.enabled).

        Args:
            is_rejected: the sample was refused (disarms).
            is_neutral: the shaper reports the input neutral (arms).
            is_released: the enable button is required and not held.
            is_usable: the shaped sample is valid for motion (e.g. not saturated, tared).
        """
        if is_rejected or (is_released and not is_neutral):
            self._is_armed = False
        elif is_neutral:
            self._is_armed = True
        return self._is_armed and is_usable and not is_released and not is_rejected


# --- wheelchair: twist -> wheel velocities -------------------------------------------------


@dataclasses.dataclass(frozen=True, slots=True)
class WheelCommand:
    """Left/right wheel angular velocities after the limits.

    Attributes:
        left_rad_per_s, right_rad_per_s: the command (rad/s, + rolls forward).
        is_speed_limited: the target was scaled down to the speed limit.
        is_acceleration_limited: one step could not reach the target.
        is_curvature_kept: the output lies on the target's curvature (or, braking to zero,
            on the previous output's curvature).
    """

    left_rad_per_s: float
    right_rad_per_s: float
    is_speed_limited: bool = False
    is_acceleration_limited: bool = False
    is_curvature_kept: bool = True

    def as_tuple(self) -> tuple[float, float]:
        """``(left, right)`` (rad/s)."""
        return (self.left_rad_per_s, self.right_rad_per_s)


def wheel_velocity_bounds(
    previous_rad_per_s: float,
    dt_s: float,
    *,
    max_speed: float,
    max_acceleration: float,
    max_deceleration: float,
) -> tuple[float, float]:
    """The wheel velocities reachable from ``previous`` in ``dt_s``.

    Shrinking the magnitude is limited by ``max_deceleration`` and growing it by
    ``max_acceleration``; a reversal decelerates to zero first, then accelerates. The
    interval is also clipped to ``[-max_speed, max_speed]`` (and always contains the
    previous value clipped so).

    Returns:
        ``(lowest, highest)`` (rad/s).
    """
    sign = 1.0 if previous_rad_per_s >= 0.0 else -1.0
    speed = abs(previous_rad_per_s)
    grow = speed + max_acceleration * dt_s
    to_zero_s = speed / max_deceleration
    if dt_s <= to_zero_s:
        shrink = speed - max_deceleration * dt_s
    else:
        shrink = -max_acceleration * (dt_s - to_zero_s)
    low, high = sorted((sign * shrink, sign * grow))
    low = min(max(low, -max_speed), max_speed)
    high = max(min(high, max_speed), -max_speed)
    return low, high


def limit_wheel_velocities(
    target_rad_per_s: tuple[float, float],
    previous_rad_per_s: tuple[float, float],
    dt_s: float,
    *,
    max_speed: float,
    max_acceleration: float,
    max_deceleration: float,
) -> WheelCommand:
    """Apply the speed and acceleration limits to a wheel velocity pair, keeping curvature.

    Speed: both wheels are scaled by ``max_speed / max(|left|, |right|)`` when that is < 1,
    which keeps the ratio of the wheels, i.e. the curvature.

    Acceleration: the output is ``lambda * d`` with ``d`` the (speed-limited) target, or the
    previous output when the target is zero (braking along the present arc). ``lambda >= 0``
    is the value nearest the wanted one (1, or 0 when braking) for which both wheels stay
    within their reachable intervals (:func:`wheel_velocity_bounds`), so intermediate
    commands share the target's curvature and differ only in speed. When no such lambda
    exists (e.g. reversing the turn direction) each wheel goes to the reachable value
    nearest its target and ``is_curvature_kept`` is False.

    Args:
        target_rad_per_s: wanted ``(left, right)`` (rad/s).
        previous_rad_per_s: the last output ``(left, right)`` (rad/s).
        dt_s: time since the last output (s, >= 0).
        max_speed, max_acceleration, max_deceleration: limits (rad/s, rad/s^2, > 0).

    Raises:
        ValueError: for non-finite inputs, a negative ``dt_s`` or a non-positive limit.
    """
    # Plain floats, not numpy: two wheels, every control step (numpy's per-call cost on
    # 2-vectors was most of this function's time).
    target = _wheel_pair(target_rad_per_s)
    previous = _wheel_pair(previous_rad_per_s)
    if not all(math.isfinite(value) for value in (*target, *previous)):
        raise ValueError(f"wheel velocities must be finite, got {target!r}, {previous!r}")
    if not (math.isfinite(dt_s) and dt_s >= 0.0):
        raise ValueError(f"dt_s must be >= 0, got {dt_s!r}")
    for name, value in (
        ("max_speed", max_speed),
        ("max_acceleration", max_acceleration),
        ("max_deceleration", max_deceleration),
    ):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be > 0, got {value!r}")
    fastest = max(abs(target[0]), abs(target[1]))
    is_speed_limited = fastest > max_speed
    if is_speed_limited:
        scale_down = max_speed / fastest
        target = (target[0] * scale_down, target[1] * scale_down)
    bounds = [
        wheel_velocity_bounds(
            value, dt_s, max_speed=max_speed,
            max_acceleration=max_acceleration, max_deceleration=max_deceleration,
        )
        for value in previous
    ]
    if all(low <= wanted <= high for wanted, (low, high) in zip(target, bounds)):
        return WheelCommand(target[0], target[1], is_speed_limited, False, True)
    is_braking = target[0] == 0.0 and target[1] == 0.0
    direction = previous if is_braking else target
    wanted_scale = 0.0 if is_braking else 1.0
    low_scale, high_scale = 0.0, math.inf
    for component, (low, high) in zip(direction, bounds):
        if abs(component) < 1e-12:
            if not low <= 0.0 <= high:
                low_scale, high_scale = 1.0, 0.0  # empty
            continue
        first, second = sorted((low / component, high / component))
        low_scale, high_scale = max(low_scale, first), min(high_scale, second)
    if low_scale <= high_scale:
        scale = min(max(wanted_scale, low_scale), high_scale)
        # Clamped: a component skipped above as ~0 is scaled too, and a large scale (a tiny
        # target) can carry it past its interval (4.5e-13 * 4096 = 1.9e-9 over a bound of 0).
        left, right = (min(max(component * scale, low), high)
                       for component, (low, high) in zip(direction, bounds))
        return WheelCommand(left, right, is_speed_limited, True, True)
    left, right = (min(max(wanted, low), high) for wanted, (low, high) in zip(target, bounds))
    return WheelCommand(left, right, is_speed_limited, True, False)


def _wheel_pair(values: tuple[float, float] | npt.ArrayLike) -> tuple[float, float]:
    """``(left, right)`` as floats (a pair, or anything numpy reads as two numbers)."""
    if isinstance(values, tuple) and len(values) == 2:
        return float(values[0]), float(values[1])
    left, right = np.asarray(values, dtype=float).reshape(2)
    return float(left), float(right)


class WheelDriver:
    """Twist commands to limited wheel velocities, with the command timeout's braking ramp.

    Times are integer ns. ``command`` takes the command's time (its stamp) for the
    acceleration step and the receive time (the node's clock) for the timeout; ``tick``
    (realtime mode) brakes once ``command_timeout_s`` has passed since the last command
    (or since start-up when none came): the ramp starts at the timeout instant, so the
    wheels are stopped by timeout + |w| / max_wheel_deceleration.
    """

    def __init__(self, geometry: WheelchairGeometry, params: DriverParameters, *, start_ns: int):
        self.geometry = geometry
        self.params = params
        self._output = WheelCommand(0.0, 0.0)
        self._output_ns: int | None = None
        self._received_ns = int(start_ns)
        self._is_timed_out = False
        self.timeout_count = 0

    @property
    def output(self) -> WheelCommand:
        """The last command produced."""
        return self._output

    @property
    def is_timed_out(self) -> bool:
        """True while braking (or holding zero) because commands stopped."""
        return self._is_timed_out

    def _step_s(self, time_ns: int) -> float:
        if self._output_ns is None:
            return 0.0
        dt_s = (int(time_ns) - self._output_ns) / NS_PER_S
        return min(max(dt_s, 0.0), self.params.command_timeout_s)

    @property
    def stop_deceleration_rad_per_s2(self) -> float:
        """Each wheel's braking rate in the driver's own stops: a_max / wheel radius, so the
        tracked point (the mean of the wheels) decelerates at most at a_max."""
        return min(self.params.max_wheel_deceleration_rad_per_s2,
                   self.params.max_deceleration_mps2 / self.geometry.wheel_radius_m)

    def _limit(self, target: tuple[float, float], time_ns: int, *,
               is_stop: bool = False) -> WheelCommand:
        params = self.params
        dt_s = self._step_s(time_ns)
        deceleration = (self.stop_deceleration_rad_per_s2 if is_stop
                        else params.max_wheel_deceleration_rad_per_s2)
        self._output = limit_wheel_velocities(
            target, self._output.as_tuple(), dt_s,
            max_speed=params.max_wheel_speed_rad_per_s,
            max_acceleration=params.max_wheel_acceleration_rad_per_s2,
            max_deceleration=deceleration,
        )
        if self._output_ns is None or time_ns > self._output_ns:
            self._output_ns = int(time_ns)
        return self._output

    def command(
        self, speed_mps: float, yaw_rate_rad_per_s: float, *, time_ns: int, received_ns: int
    ) -> WheelCommand:
        """Limit one twist command (finite values; see :meth:`brake` for bad ones).

        Args:
            speed_mps: forward speed of M (m/s).
            yaw_rate_rad_per_s: yaw rate (rad/s, CCW +).
            time_ns: the command's time (stamp), for the acceleration step.
            received_ns: when it arrived (node clock), for the timeout.

        Raises:
            ValueError: for a non-finite speed or yaw rate.
        """
        if not (math.isfinite(speed_mps) and math.isfinite(yaw_rate_rad_per_s)):
            raise ValueError(f"twist must be finite, got {(speed_mps, yaw_rate_rad_per_s)!r}")
        self._received_ns = int(received_ns)
        self._is_timed_out = False
        target = wheel_speeds_from_twist(self.geometry, speed_mps, yaw_rate_rad_per_s)
        return self._limit(target, time_ns)

    def brake(self, *, time_ns: int) -> WheelCommand:
        """The safe answer to a bad command: brake toward zero at a_max."""
        return self._limit((0.0, 0.0), time_ns, is_stop=True)

    def tick(self, now_ns: int) -> WheelCommand | None:
        """Timeout check (realtime timer): the braking command when timed out, else None."""
        timeout_ns = round(self.params.command_timeout_s * NS_PER_S)
        deadline_ns = self._received_ns + timeout_ns
        if int(now_ns) <= deadline_ns:
            return None
        if not self._is_timed_out:
            self._is_timed_out = True
            self.timeout_count += 1
            # Braking starts at the timeout instant, not at the last command.
            self._output_ns = max(self._output_ns or deadline_ns, deadline_ns)
        return self._limit((0.0, 0.0), int(now_ns), is_stop=True)


# --- scooter: SteeringCommand -> three wheel angles ----------------------------------------


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class SteeringOutput:
    """Steering angles after the limits.

    Attributes:
        angles_rad: the command, one angle per steering wheel (rad, relative to body x).
        target_rad: the unlimited angles wanted for this command (rad).
        is_rate_limited: the rate limit kept some wheel from reaching its target.
        is_splay: the target is the splay (immobilising) pose.
        is_held: the previous command was repeated (a bad command message).
    """

    angles_rad: FloatArray
    target_rad: FloatArray
    is_rate_limited: bool = False
    is_splay: bool = False
    is_held: bool = False


def _unit(twist: FloatArray, scale: float) -> FloatArray:
    norm = math.sqrt(twist[0] ** 2 + twist[1] ** 2 + (twist[2] * scale) ** 2)
    return twist / norm


def _largest_change(target: list[float], current: list[float]) -> float:
    """``max |target - current|`` over the wheels (rad; 0 for none), NaN when a change is
    NaN as numpy's max gives it (Python's max would depend on the order)."""
    largest = 0.0
    for wanted, now in zip(target, current):
        change = abs(wanted - now)
        if change != change:
            return math.nan
        if change > largest:
            largest = change
    return largest


def rate_limited_steering(
    target_rad: npt.ArrayLike,
    current_rad: npt.ArrayLike,
    positions_m: npt.ArrayLike,
    *,
    max_step_rad: float,
    target_motion: tuple[float, float] | None = None,
    angle_limit_rad: float | None = None,
    consistency_tolerance: float = 1e-3,
    iterations: int = 30,
) -> tuple[FloatArray, bool]:
    """Move steering angles toward a target by at most ``max_step_rad`` each.

    When both the present angles and the target are rigid-motion configurations
    (``target_motion = (phi, sigma)`` given and the present angles consistent within
    ``consistency_tolerance``), the step follows the blend of the two unit twists, so every
    intermediate command has all axles through one ICR; the largest blend fraction whose
    angle changes stay within the step is found by bisection. Otherwise every wheel moves by
    the same fraction of its change (they arrive together).

    Args:
        target_rad: wanted angles ``(N,)`` (rad).
        current_rad: present command ``(N,)`` (rad).
        positions_m: steering wheel contact points ``(N, 2)`` (m, base frame).
        max_step_rad: largest change of any wheel (rad, >= 0): rate limit times step.
        target_motion: ``(phi_rad, sigma_per_m)`` the target realises, if it is a motion.
        angle_limit_rad: steering angle limit for intermediate configurations (rad).

    Returns:
        ``(angles_rad, is_rate_limited)``.
    """
    target = np.asarray(target_rad, dtype=float).reshape(-1)
    current = np.asarray(current_rad, dtype=float).reshape(-1)
    positions = np.asarray(positions_m, dtype=float).reshape(-1, 2)
    change = target - current
    largest = (_largest_change(target.tolist(), current.tolist())
               if target.shape == current.shape else float(np.max(np.abs(change))))
    if largest <= max_step_rad:
        return target.copy(), False
    fallback = current + change * (max_step_rad / largest)
    if target_motion is None:
        return fallback, True
    present = motion_from_steering(current, positions)
    if not present.inconsistency <= consistency_tolerance:
        return fallback, True
    scale = length_scale_m(positions.tolist())
    start = _unit(np.asarray(present.unit_twist, dtype=float), scale)
    end = _unit(twist_from_motion(target_motion[0], target_motion[1], 1.0), scale)
    if float(np.dot(start * [1, 1, scale], end * [1, 1, scale])) < 0.0:
        start = -start  # the same axle configuration, travelled the other way
    best: FloatArray | None = None
    low, high = 0.0, 1.0
    for _ in range(iterations):
        fraction = 0.5 * (low + high)
        blend = (1.0 - fraction) * start + fraction * end
        if float(np.linalg.norm(blend * [1, 1, scale])) < 1e-6:
            high = fraction
            continue
        angles = steering_angles_from_twist(
            blend, positions, current, angle_limit_rad=angle_limit_rad
        )
        if float(np.max(np.abs(angles - current))) <= max_step_rad:
            low, best = fraction, angles
        else:
            high = fraction
    if best is None:
        return fallback, True
    return best, True


def asked_splay_fraction(immobilize: bool, splay_fraction: float) -> float:
    """The share of the way to the splay pose a SteeringCommand asks for: ``immobilize`` is
    the full splay, whatever ``splay_fraction`` says."""
    return 1.0 if immobilize else float(splay_fraction)


class SteeringDriver:
    """SteeringCommand to limited steering angles for the Scooter's steering wheels.

    The mod-pi representative of each target is chosen nearest the *measured* angles (the
    last joint_states), the rate limit acts from the previous *command* (or the measured
    angles before the first), and the step is the time between command stamps (the first
    command only reaches as far as the rate allows in zero time: the measured pose).
    """

    def __init__(self, geometry: ScooterGeometry, params: DriverParameters):
        self.geometry = geometry
        self.params = params
        self._positions = geometry.steering_wheel_positions()
        self._layout = geometry.steering_wheel_layout()
        self._count = len(self._positions)
        self._measured: FloatArray | None = None
        self._command: FloatArray | None = None
        self._command_ns: int | None = None

    @property
    def wheel_count(self) -> int:
        """Number of steering wheels."""
        return self._count

    def set_geometry(self, geometry: ScooterGeometry) -> None:
        """Use a new geometry; the state is kept unless the number of wheels changed."""
        self.geometry = geometry
        self._positions = geometry.steering_wheel_positions()
        self._layout = geometry.steering_wheel_layout()
        if len(self._positions) != self._count:
            self._count = len(self._positions)
            self._measured = self._command = None
            self._command_ns = None

    @property
    def measured_rad(self) -> FloatArray | None:
        """The last measured angles, or None."""
        return None if self._measured is None else self._measured.copy()

    def set_measured(self, angles_rad: npt.ArrayLike) -> None:
        """Record measured steering angles (rad); non-finite or mis-sized values raise.

        Raises:
            ValueError: for the wrong count or a non-finite angle.
        """
        angles = np.asarray(angles_rad, dtype=float).reshape(-1)
        if angles.size != self._count or not all(map(math.isfinite, angles.tolist())):
            raise ValueError(
                f"expected {self._count} finite steering angles, got {angles.tolist()!r}"
            )
        self._measured = angles

    def _base(self) -> FloatArray:
        if self._command is not None:
            return self._command
        if self._measured is not None:
            return self._measured
        return np.zeros(self._count)

    def _step_rad(self, time_ns: int) -> float:
        if self._command_ns is None:
            return 0.0 if self._measured is not None else math.inf
        dt_s = max(0.0, (int(time_ns) - self._command_ns) / NS_PER_S)
        return self.geometry.steering_rate_limit_rad_per_s * dt_s

    def command(
        self,
        front_wheel_angle_rad: float,
        curvature_per_m: float,
        *,
        immobilize: bool,
        time_ns: int,
        splay_fraction: float = 0.0,
    ) -> SteeringOutput:
        """Limit one steering command.

        Args:
            front_wheel_angle_rad: phi (rad, relative to body x).
            curvature_per_m: sigma (1/m).
            immobilize: true asks for the splay pose (as ``splay_fraction = 1``).
            time_ns: the command's stamp (ns) for the rate step.
            splay_fraction: in [0, 1]: each wheel's target is this fraction of the way from
                the rolling pose of (phi, sigma) to the splay pose nearest it (a graded brake:
                the misaligned wheels scrub; 0 rolls, 1 admits no rigid motion).

        Raises:
            ValueError: for a non-finite phi or sigma (when not immobilising) or a splay
                fraction outside [0, 1].
        """
        limit = self.geometry.max_steering_angle_rad
        base = self._base()
        reference = self._measured if self._measured is not None else base
        fraction = asked_splay_fraction(immobilize, splay_fraction)
        motion: tuple[float, float] | None = None
        if not 0.0 <= fraction <= 1.0:  # NaN fails too
            raise ValueError(f"splay fraction must be in [0, 1], got {splay_fraction!r}")
        # Plain floats for three wheels (every command); numpy only on the rarer paths.
        target: list[float]
        if fraction >= 1.0:
            target = splay_angles(self._positions, reference, angle_limit_rad=limit).tolist()
        else:
            if not (math.isfinite(front_wheel_angle_rad) and math.isfinite(curvature_per_m)):
                raise ValueError(
                    "steering command must be finite, got "
                    f"{(front_wheel_angle_rad, curvature_per_m)!r}"
                )
            target = steering_angles_from_motion_floats(
                front_wheel_angle_rad, curvature_per_m, self._layout, reference.tolist(),
                angle_limit_rad=limit,
            )
            motion = (front_wheel_angle_rad, curvature_per_m)
            if fraction > 0.0:
                # No rigid motion between rolling and splay: every wheel moves by the same
                # fraction of its change (rate_limited_steering without a target motion).
                splay = splay_angles(self._positions, np.array(target),
                                     angle_limit_rad=limit).tolist()
                target = [wanted + fraction * (splayed - wanted)
                          for wanted, splayed in zip(target, splay)]
                motion = None
        target = clipped_angles(target, limit)
        step = self._step_rad(time_ns)
        angles: list[float] = target
        is_limited = False
        # rate_limited_steering's first test, in floats: most commands are within the step.
        if not math.isinf(step) and not _largest_change(target, base.tolist()) <= step:
            limited, is_limited = rate_limited_steering(
                target, base, self._positions,
                max_step_rad=step, target_motion=motion, angle_limit_rad=limit,
            )
            angles = clipped_angles(limited.tolist(), limit)
        self._command = np.array(angles)
        if self._command_ns is None or int(time_ns) > self._command_ns:
            self._command_ns = int(time_ns)
        return SteeringOutput(
            angles_rad=np.array(angles), target_rad=np.array(target),
            is_rate_limited=is_limited, is_splay=fraction >= 1.0,
        )

    def hold(self, *, time_ns: int) -> SteeringOutput:
        """The safe answer to a bad command: repeat the previous command (or the measured)."""
        angles = self._base().copy()
        self._command = angles
        if self._command_ns is None or int(time_ns) > self._command_ns:
            self._command_ns = int(time_ns)
        return SteeringOutput(angles_rad=angles.copy(), target_rad=angles.copy(), is_held=True)
