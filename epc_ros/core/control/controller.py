"""The controller's per-tick logic: modes, safety, comfort limits, and the elastic law.

One :class:`ElasticPathController` per vehicle. Each tick it takes the newest pose, user
intent and (Scooter) measured steering, with their stamps, and returns everything the
ElasticState message reports plus the command. The ROS node and the offline re-run share
this class, so a bag re-run reproduces the node bit for bit.

Modes and their rules (README "Safety" states them for users):

* FAULT: no guiding path, or pose or intent older than its timeout, or a non-finite
  input. Wheelchair: speed ramps to 0 at ``max_deceleration_mps2`` from the
  speed last commanded, turn rate 0. Scooter: steering held where it is measured, the splay
  graded on the pose or the glide wheels' speed, blind when neither is fresh.
  Recovery: the fault clears when fresh data is back, and motion resumes only after the
  input has been neutral again (as at start-up).
* STOPPED: waiting for the first pose, intent or (Scooter) steering measurement (start-up,
  or a respawned controller: nothing has failed yet, ``WAITING_CODES``), not yet armed
  (no motion until pose, path and a neutral input have all been seen), locked, or past the
  end of an open path. Wheelchair: the same braking ramp.
  Scooter: the wheels are splayed (no rigid motion is possible: a brake for a passive
  vehicle), since here the person means to stop.
* MANUAL: wheelchair: the joystick drives speed and turn rate directly. Scooter, the free
  mode (``free_mode.law``): by default a virtual caster, the wheels steered within the rate
  limits so that the one motion they allow is the one a free body damped at the handle
  takes under the handle wrench (a twist turns it about the handle, a push translates it);
  or ``translation``, the front wheel toward the push with the body not rotating. Hands
  off, the wheels hold the motion they allow. ``epc/manual`` switches MANUAL on and off
  (``start_in_manual``: on from start-up).
* GUIDED / ELASTIC: the path controller, ELASTIC when alpha_1 or alpha_2 > 0.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math

import numpy as np

from epc_ros.core.control.elastic import (
    ElasticParameters,
    NormalInputMethod,
    elastic_factor,
    normal_input,
)
from epc_ros.core.control.free_mode import (
    FreeModeLaw,
    FreeModeParameters,
    caster_steering_target,
    free_body_twist,
)
from epc_ros.core.control.lyapunov_control import lyapunov_law, lyapunov_turn_acceleration
from epc_ros.core.control.path_feedback import PathFeedbackParameters
from epc_ros.core.control.path_following import (
    FrenetState,
    LimitFlag,
    PathLaw,
    frenet_state,
    safe_distance_factor,
    wrap_angle,
)
from epc_ros.core.control.scooter_control import (
    OrientationProfile,
    OrientationReference,
    ScooterControlParameters,
    UserControls,
    integrate_steering,
    orientation_reference,
    scooter_law,
    steer_toward,
    steering_nearest,
)
from epc_ros.core.control.wheelchair_control import (
    DriveParameters,
    WheelchairControlParameters,
    compensate_drive_lag,
    wheelchair_law,
)
from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
from epc_ros.core.kinematics.joints import GLIDE_WHEEL_JOINTS, STEERING_JOINTS
from epc_ros.core.kinematics.scooter_geometry import (
    ScooterGeometry,
    glide_wheel_speed_mps,
    motion_from_steering_floats,
)
from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind

__all__ = [
    "VehicleKind",
    "Mode",
    "ControllerParameters",
    "PoseSample",
    "IntentSample",
    "SteeringSample",
    "ControllerOutput",
    "ReasonCode",
    "STOP_TEXT",
    "WAITING_CODES",
    "ElasticPathController",
    "SpeedShaper",
    "ControllerNodeParameters",
    "CONTROLLER_SCHEMAS",
    "steering_sample_from_joints",
]

MAX_POSE_COORDINATE_M = 1e7
"""A pose farther from the path frame's origin (m) is corrupt, not a place: FAULT (its squared
distances would also overflow the projection)."""

MAX_BRAKE_PERIOD_S = 0.1
"""Longest time one braking step covers (s); see ElasticPathController.step."""

CURVATURE_TABLE_SPACING_M = 0.01
"""Spacing (m) of the table of h = dg/ds the wheelchair's lag compensation reads: g = dc/ds
sampled once per path and differenced centrally (a property of the path, not of the motion;
sampling the path twice per tick would cost several times the tick)."""


SPLAY_LEAD_S = 0.05
"""How far ahead (s) a Scooter stop predicts M's speed when it decides to splay. With 0.03 s
the splay overshot at the end of scooter_hidden_paths/left_45_trial3 (the hardest push):
1.35 m/s^2 on the 50 ms average, over 1.1 a_max; 0.05 s: 1.05 m/s^2 (`make scenarios`)."""
SPLAY_LOOP_DELAY_S = 0.2
"""The delay (s) of a Scooter stop's splay loop on fresh poses: the command's tick, the wheels
turning and the drag building before M's speed shows it (0.16-0.22 s in
test/core/test_scooter_stops.py). The splay gains are for this delay; a pose this much older
halves them (``ElasticPathController._splay_toward``)."""
BLIND_SPLAY_LAG_S = 0.3
"""How long after its profile's end a blind Scooter stop (``_blind_stop_splay``) reaches the
full splay: the time the wheels take to turn and the drag to build (0.16-0.22 s seen), which
the fault campaign's stop bound allows (tools/faults.py SPLAY_LAG_S)."""
SPLAY_RATE_WINDOW_S = 0.04
"""Its deceleration is the speed lost over this long (s): one tick's difference of an
odometry speed in encoder counts (9 mm/s per 10 ms with 2048 counts) is 0.9 m/s^2 of noise."""


_LEAD_BLOCKERS = int(LimitFlag.NO_AUTHORITY | LimitFlag.TURN_RATE
                     | LimitFlag.LATERAL_ACCELERATION | LimitFlag.CURVATURE_SINGULARITY)
"""Guards under which the turn-rate lead is left out (``compensate_drive_lag``'s rule)."""


class Mode(enum.IntEnum):
    """Controller modes (the ElasticState.mode constants)."""

    GUIDED = 0
    ELASTIC = 1
    STOPPED = 2
    FAULT = 3
    MANUAL = 4


@parameter_schema
class ControllerParameters:
    """The controller's own parameters (the laws' gains are in their own schemas)."""

    vehicle: VehicleKind = parameter(
        VehicleKind.WHEELCHAIR, read_only=True,
        description="which vehicle this controller drives",
    )
    control_rate_hz: float = parameter(
        100.0, unit="Hz", minimum=1.0, maximum=2000.0,
        description="tick rate in realtime mode (in lockstep a tick follows each step)",
    )
    normal_input_method: NormalInputMethod = parameter(
        NormalInputMethod.PROJECTED,
        description="F_perp: 1 = along the path normal, 2 = along the vehicle normal, "
        "3 = vehicle normal projected on the path normal",
    )
    pose_timeout_s: float = parameter(
        0.25, unit="s", minimum=0.0, maximum=5.0, exclusive_minimum=True,
        description="pose (odometry) older than this is stale: FAULT and a safe stop",
    )
    intent_timeout_s: float = parameter(
        0.25, unit="s", minimum=0.0, maximum=5.0, exclusive_minimum=True,
        description="user intent older than this is stale: FAULT and a safe stop",
    )
    max_speed_mps: float = parameter(
        1.0, unit="m/s", minimum=0.0, maximum=3.0, exclusive_minimum=True,
        description="wheelchair speed at full forward deflection",
    )
    max_reverse_speed_mps: float = parameter(
        0.4, unit="m/s", minimum=0.0, maximum=3.0,
        description="wheelchair speed at full backward deflection",
    )
    max_acceleration_mps2: float = parameter(
        0.6, unit="m/s^2", minimum=0.0, maximum=5.0, exclusive_minimum=True,
        description="comfort limit on speeding up",
    )
    max_deceleration_mps2: float = parameter(
        1.2, unit="m/s^2", minimum=0.0, maximum=5.0, exclusive_minimum=True,
        description="braking deceleration a_max, also of every safe stop",
    )
    max_jerk_mps3: float = parameter(
        3.0, unit="m/s^3", minimum=0.0, maximum=50.0, exclusive_minimum=True,
        description="comfort limit on the change of acceleration",
    )
    max_path_lateral_acceleration_mps2: float = parameter(
        0.8, unit="m/s^2", minimum=0.0, maximum=5.0, exclusive_minimum=True,
        description="speed is reduced on curves so that v^2 |c_c| stays below this",
    )
    neutral_speed_demand: float = parameter(
        0.05, minimum=0.0, maximum=0.5,
        description="|speed demand| (joystick units, or N for force) counted as neutral",
    )
    neutral_lateral_input: float = parameter(
        0.05, minimum=0.0, maximum=10.0,
        description="|lateral input| counted as neutral (joystick units or N)",
    )
    manual_max_turn_rate_rad_s: float = parameter(
        0.8, unit="rad/s", minimum=0.0, maximum=3.0, exclusive_minimum=True,
        description="MANUAL mode: turn rate at full lateral deflection",
    )
    end_of_path_margin_m: float = parameter(
        0.05, unit="m", minimum=0.0, maximum=5.0,
        description="an open path counts as ended this far before its last point",
    )
    law: PathLaw = parameter(
        PathLaw.LINEARIZING,
        description="wheelchair path law: linearizing (y'' = u exactly) or lyapunov "
        "(Samson's, V-dot <= 0 on any path; the same loop to first order); the Scooter has "
        "only linearizing. Changing it while moving stops until the input is neutral",
    )
    start_in_manual: bool = parameter(
        False, read_only=True,
        description="start in MANUAL (free) mode, as if epc/manual had said true (which "
        "switches it at any time): a free-mode run from its first tick",
    )

    def __post_init__(self) -> None:
        if self.vehicle is VehicleKind.SCOOTER and self.law is not PathLaw.LINEARIZING:
            raise ValueError(
                f"ControllerParameters.law {self.law.value!r} is a unicycle law: the Scooter "
                f"steers two outputs (y and the orientation) and has only "
                f"{PathLaw.LINEARIZING.value!r}")


@parameter_schema
class ControllerNodeParameters:
    """How the controller node is wired (topics' frames, path source, timing)."""

    path_file: str = parameter(
        "", description="guiding path file (YAML, see config/paths/); empty: wait for one "
        "on epc/path_request",
    )
    path_frame_id: str = parameter(
        "odom", description="frame of the guiding path; odometry must be in this frame",
    )
    base_frame_id: str = parameter("base_link", description="the vehicle's base frame")
    lockstep: bool = parameter(
        False, description="tick when the step's odometry and intent have arrived (simulation)"
        " instead of on a timer",
    )
    publish_stamped_twist: bool = parameter(
        True, description="wheelchair: publish geometry_msgs/TwistStamped (else Twist)",
    )
    path_publish_spacing_m: float = parameter(
        0.05, unit="m", minimum=0.001, maximum=10.0,
        description="spacing of the poses in the published nav_msgs/Path",
    )


@dataclasses.dataclass(frozen=True, slots=True)
class PoseSample:
    """The tracked point's pose in the path frame (from odometry or localization).

    stamp_ns: when it was measured. x_m, y_m, yaw_rad: position of the tracked point and
    heading of the body. speed_mps: signed speed of the tracked point along the body x axis
    (wheelchair) or along the front wheel's rolling direction (Scooter).
    """

    stamp_ns: int
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float


@dataclasses.dataclass(frozen=True, slots=True)
class IntentSample:
    """The user intent as the input node shaped it (base frame, input units)."""

    stamp_ns: int
    speed_demand: float
    force_x: float
    force_y: float
    torque_z: float
    enabled: bool


@dataclasses.dataclass(frozen=True, slots=True)
class SteeringSample:
    """The Scooter's measured steering, as (front_wheel_angle, curvature), and M's speed as
    the glide wheels in the same joint_states measured it.

    inconsistency: how far the angles are from admitting any rigid motion (dimensionless,
    ``scooter_geometry.rigid_motion_inconsistency``): about 0.9 in the splay pose, where
    (phi, sigma) is only a least-squares fit that no motion realises.
    glide_angles_rad: the glide-wheel encoder angles of this sample (rad), or None.
    glide_speed_mps: |v| of M (m/s) over the interval since the previous sample from the
        glide-wheel increments (``scooter_geometry.glide_wheel_twist``), NaN when unknown.
        What grades a stop whose pose cannot be trusted (``_graded_stop_measurement``):
        the encoders often outlive the odometry that fuses them.
    """

    stamp_ns: int
    front_wheel_angle_rad: float
    curvature_per_m: float
    inconsistency: float = 0.0
    glide_angles_rad: tuple[float, ...] | None = None
    glide_speed_mps: float = math.nan


class ReasonCode(enum.IntEnum):
    """Why a tick is FAULT or STOPPED, as data (ElasticState.reason_code, REASON_* constants;
    ``fault_reason`` says the same for a person). NONE on a moving tick."""

    NONE = 0
    # FAULT: what the controller needs is missing, stale, in the future, non-finite,
    # implausible, or was refused before it reached the law.
    NO_PATH = 1
    NO_POSE = 2
    POSE_STALE = 3
    POSE_IN_FUTURE = 4
    POSE_NOT_FINITE = 5
    POSE_IMPLAUSIBLE = 6
    ODOMETRY_REJECTED = 7  # refused by the node: wrong frame, not a unit quaternion, ...
    NO_INTENT = 8
    INTENT_STALE = 9
    INTENT_IN_FUTURE = 10
    INTENT_NOT_FINITE = 11
    NO_STEERING = 12
    STEERING_STALE = 13
    STEERING_NOT_FINITE = 14
    # STOPPED: the data is good, or has never come yet (NO_POSE, NO_INTENT, NO_STEERING:
    # WAITING_CODES); the controller holds the vehicle.
    WAITING_FOR_NEUTRAL = 20
    LOCKED = 21
    INPUT_DISABLED = 22
    END_OF_PATH = 23


WAITING_CODES = frozenset({ReasonCode.NO_POSE, ReasonCode.NO_INTENT, ReasonCode.NO_STEERING})
"""An input never received since start-up: STOPPED, not FAULT. Nothing has failed (a graph
coming up in realtime ticks between its first pose and its first intent; a respawned
controller starts here), and the vehicle is held as any STOPPED tick holds it (the Scooter's
stop graded on the pose when there is one). FAULT is for an input that came and was lost or
bad, which is what a run's verdict and a fault campaign count."""

POSE_TRUSTED_FAULTS = frozenset({
    ReasonCode.NO_INTENT, ReasonCode.INTENT_STALE, ReasonCode.INTENT_IN_FUTURE,
    ReasonCode.INTENT_NOT_FINITE, ReasonCode.NO_STEERING, ReasonCode.STEERING_STALE,
    ReasonCode.STEERING_NOT_FINITE})
"""FAULT codes that ``_fault_reason`` returns only after the pose passed every check."""

MISSING_TEXT = {
    ReasonCode.NO_POSE: "pose missing",
    ReasonCode.NO_INTENT: "user intent missing",
    ReasonCode.NO_STEERING: "steering measurement missing",
}
"""The FAULT text of a WAITING_CODES input given as None after it had come (the nodes pass
the newest sample, so only a caller of the core can do that)."""

STOP_TEXT = {
    ReasonCode.WAITING_FOR_NEUTRAL: "waiting for a neutral input",
    ReasonCode.LOCKED: "locked",
    ReasonCode.INPUT_DISABLED: "input not enabled",
    ReasonCode.END_OF_PATH: "end of path",
}
"""The fault_reason text of each STOPPED code (FAULT texts carry the offending value)."""


@dataclasses.dataclass(frozen=True, slots=True)
class ControllerOutput:
    """One tick: the ElasticState fields and the command (see msg_defs/ElasticState.msg)."""

    stamp_ns: int
    input_stamp_ns: int
    mode: Mode
    fault_reason: str
    reason_code: ReasonCode = ReasonCode.NONE
    s_m: float = 0.0
    lateral_m: float = 0.0
    heading_error_rad: float = 0.0
    orientation_error_rad: float = 0.0
    curvature_per_m: float = 0.0
    speed_mps: float = 0.0
    alpha_translation: float = 0.0
    alpha_rotation: float = 0.0
    normal_input: float = 0.0
    torque_input: float = 0.0
    u_y: float = 0.0
    u_theta: float = 0.0
    turn_rate_rad_s: float = 0.0
    front_wheel_angle_rad: float = 0.0
    curvature_command_per_m: float = 0.0
    immobilize: bool = False
    splay_fraction: float = 0.0
    limits: int = 0
    end_of_path: bool = False


class SpeedShaper:
    """Acceleration- and jerk-limited tracking of a speed target (m/s), explicit state."""

    def __init__(self, params: ControllerParameters) -> None:
        self._params = params
        self.speed_mps = 0.0
        self.acceleration_mps2 = 0.0

    def reset(self) -> None:
        self.speed_mps = 0.0
        self.acceleration_mps2 = 0.0

    def brake(self, period_s: float) -> float:
        """Ramp toward 0 at the braking deceleration (no jerk limit: safety first)."""
        step = self._params.max_deceleration_mps2 * period_s
        self.speed_mps = math.copysign(max(abs(self.speed_mps) - step, 0.0), self.speed_mps)
        self.acceleration_mps2 = 0.0
        return self.speed_mps

    def track(self, target_mps: float, period_s: float) -> tuple[float, bool]:
        """One step toward the target; returns (speed, whether a limit shaped it)."""
        params = self._params
        error = target_mps - self.speed_mps
        speeding_up = error * self.speed_mps > 0.0 or self.speed_mps == 0.0
        limit = params.max_acceleration_mps2 if speeding_up else params.max_deceleration_mps2
        wanted = min(max(error / period_s, -limit), limit)
        jerk_step = params.max_jerk_mps3 * period_s
        acceleration = min(max(wanted, self.acceleration_mps2 - jerk_step),
                           self.acceleration_mps2 + jerk_step)
        new_speed = self.speed_mps + acceleration * period_s
        # Never overshoot the target because of the jerk limit's lag.
        if (target_mps - self.speed_mps) * (target_mps - new_speed) < 0.0:
            new_speed, acceleration = target_mps, 0.0
        limited = abs(new_speed - target_mps) > 1e-9
        self.speed_mps, self.acceleration_mps2 = new_speed, acceleration
        return new_speed, limited


def _finite(*values: float) -> bool:
    for value in values:
        if not math.isfinite(value):
            return False
    return True


class ElasticPathController:
    """Stateful tick logic around the pure laws (see the module docstring for the modes)."""

    def __init__(
        self,
        params: ControllerParameters,
        *,
        wheelchair: WheelchairControlParameters | None = None,
        scooter: ScooterControlParameters | None = None,
        elastic_translation: ElasticParameters | None = None,
        elastic_rotation: ElasticParameters | None = None,
        orientation: OrientationProfile | None = None,
        drive: DriveParameters | None = None,
        wheelchair_geometry: WheelchairGeometry | None = None,
        free_mode: FreeModeParameters | None = None,
        path=None,
    ) -> None:
        self.params = params
        self.vehicle = VehicleKind(params.vehicle)
        self.wheelchair = wheelchair or WheelchairControlParameters()
        self.scooter = scooter or ScooterControlParameters()
        self.elastic_translation = elastic_translation or ElasticParameters()
        self.elastic_rotation = elastic_rotation or ElasticParameters()
        self.orientation = orientation or OrientationProfile()
        self.drive = drive or DriveParameters()
        self.wheelchair_geometry = wheelchair_geometry or WheelchairGeometry()
        self.free_mode = free_mode or FreeModeParameters()
        self._orientation = self._orientation_for(self.orientation, path)
        self.path = path
        if path is not None:
            path.prepare_search()
        self._curvature_table: tuple[object, np.ndarray, np.ndarray] | None = None
        if path is not None and self.vehicle is VehicleKind.WHEELCHAIR:
            self._curvature_acceleration(0.0)  # its table, now rather than on a tick
        self.locked = False
        self.manual = bool(params.start_in_manual)
        self._armed = False
        self._s_hint: float | None = None
        self._speed = SpeedShaper(params)
        self._last_steering: tuple[float, float] | None = None
        self._last_tick_ns: int | None = None
        self._brake_period_s = 0.0
        self._brake_onset: tuple[int, float] | None = None
        # (stamp ns, |v| m/s) of the last pose a tick used; (tick ns, fraction) at a
        # fault's first tick: what a Scooter's blind stop starts from.
        self._last_seen: tuple[int, float] | None = None
        self._blind_from: tuple[int, float] | None = None
        # The WAITING_CODES inputs given at least once: until then a tick without one waits.
        self._received: set[ReasonCode] = set()
        self._splay_fraction = 0.0
        self._splay_integral = 0.0
        self._splay_measured_ns: int | None = None  # the stamp of the pose it last acted on
        self._splay_is_approach = False  # the splay is the end-of-path approach's, not a stop's
        self._brake_speeds: collections.deque[tuple[int, float]] = collections.deque()
        self._drive_speed_mps = 0.0

    # ----------------------------------------------------------------- configuration
    def set_path(self, path) -> None:
        """Switch to a new guiding path: the projection restarts globally on it, and motion
        needs a neutral input again (a new path must not yank the vehicle). The path's
        global search is set up here, not on the first tick after it.

        Raises:
            ValueError: the orientation mode needs headings this path does not give
                (:meth:`orientation_problem` says so beforehand); nothing is switched.
        """
        orientation = self._orientation_for(self.orientation, path)
        if path is not None:
            path.prepare_search()
        self.path = path
        self._orientation = orientation
        if path is not None and self.vehicle is VehicleKind.WHEELCHAIR:
            self._curvature_acceleration(0.0)  # its table, now rather than on a tick
        self._s_hint = None
        self._armed = False

    @staticmethod
    def _orientation_for(profile: OrientationProfile, path) -> OrientationReference:
        return profile if path is None else orientation_reference(profile, path)

    def orientation_problem(self, *, path=None, profile: OrientationProfile | None = None
                            ) -> str:
        """Why ``path`` (default: the current one) cannot be guided along with orientation
        ``profile`` (default: the current one), or "" when it can: the waypoint_headings
        mode needs a path that gives headings. What callers refuse a path request or a
        mode change with, before anything changes."""
        try:
            self._orientation_for(profile or self.orientation,
                                  self.path if path is None else path)
        except ValueError as err:
            return str(err)
        return ""

    def update_parameters(self, **schemas) -> None:
        """Replace parameter schemas at run time (already validated by their constructors;
        an orientation mode the current path cannot serve raises ValueError, see
        :meth:`orientation_problem`)."""
        if "orientation" in schemas:  # refused before anything changes
            self._orientation_for(schemas["orientation"], self.path)
        for name, value in schemas.items():
            if name == "params":
                if value.vehicle != self.params.vehicle:
                    raise ValueError("ControllerParameters.vehicle is read-only")
                if value.law is not self.params.law:
                    self._armed = False  # a new law must not yank: neutral input first
                self.params = value
                self._speed._params = value
            elif name in ("wheelchair", "scooter", "elastic_translation", "elastic_rotation",
                          "orientation", "drive", "wheelchair_geometry", "free_mode"):
                if name == "scooter" and value.user_controls is not self.scooter.user_controls:
                    self._armed = False  # a new option must not yank: neutral input first
                if name == "orientation":
                    self._orientation = self._orientation_for(value, self.path)
                    if (value.mode is not self.orientation.mode
                            or value.world_heading_rad != self.orientation.world_heading_rad):
                        self._armed = False
                if name == "free_mode" and value.law is not self.free_mode.law:
                    self._armed = False  # a new free-mode law must not yank either
                setattr(self, name, value)
            else:
                raise ValueError(f"unknown parameter schema {name!r}")

    @property
    def is_armed(self) -> bool:
        return self._armed

    # ----------------------------------------------------------------------- the tick
    def step(
        self,
        now_ns: int,
        pose: PoseSample | None,
        intent: IntentSample | None,
        steering: SteeringSample | None = None,
        *,
        fault: str = "",
    ) -> ControllerOutput:
        """One control tick at time ``now_ns`` with the newest samples (or None).

        ``fault`` is a reason found by the caller (e.g. a frame_id mismatch): the tick is
        then a FAULT with that reason (ReasonCode.ODOMETRY_REJECTED).
        """
        period_s = 1.0 / self.params.control_rate_hz
        # A safe stop brakes at max_deceleration_mps2 in time, not per tick: a tick that
        # comes late (a starved machine, a skipped timer) must not lengthen the stop. Capped
        # at MAX_BRAKE_PERIOD_S so the first tick after a long pause cannot stop abruptly.
        elapsed_s = (0.0 if self._last_tick_ns is None
                     else (now_ns - self._last_tick_ns) / NS_PER_S)
        self._last_tick_ns = now_ns
        self._brake_period_s = min(elapsed_s if elapsed_s > 0.0 else period_s,
                                   MAX_BRAKE_PERIOD_S)
        self._advance_drive_model(elapsed_s)
        input_stamp = None
        for sample in (pose, intent, steering):
            if sample is not None and (input_stamp is None or sample.stamp_ns > input_stamp):
                input_stamp = sample.stamp_ns
        input_stamp = 0 if input_stamp is None else input_stamp
        code, reason = ((ReasonCode.ODOMETRY_REJECTED, fault) if fault
                        else self._fault_reason(now_ns, pose, intent, steering))
        for kind, sample in ((ReasonCode.NO_POSE, pose), (ReasonCode.NO_INTENT, intent),
                             (ReasonCode.NO_STEERING, steering)):
            if sample is not None:
                self._received.add(kind)
        if code in WAITING_CODES and code in self._received:
            reason = MISSING_TEXT[code]  # it came before: a caller that lost it (FAULT)
        elif code in WAITING_CODES:
            self._armed = False
            if code is not ReasonCode.NO_POSE:
                assert pose is not None  # and it passed its checks
                self._last_seen = (pose.stamp_ns, abs(pose.speed_mps))
            return self._safe_output(now_ns, input_stamp, Mode.STOPPED, code, reason,
                                     period_s, steering, immobilize=True, pose=pose)
        if code is not ReasonCode.NONE:
            self._armed = False
            # The Scooter stops blind (_blind_stop_splay).
            return self._safe_output(now_ns, input_stamp, Mode.FAULT, code, reason, period_s,
                                     steering, immobilize=False)
        assert pose is not None and intent is not None
        self._last_seen = (pose.stamp_ns, abs(pose.speed_mps))
        self._blind_from = None
        # The pose is fresh and finite here: project it even when stopped, so that the
        # state reports where the vehicle stands.
        state = frenet_state(self.path, pose.x_m, pose.y_m, pose.yaw_rad,
                             s_hint_m=self._s_hint)
        self._s_hint = float(state.s_m)
        stop = ReasonCode.NONE
        if not self._armed:
            if self._is_neutral(intent):
                self._armed = True
            else:
                stop = ReasonCode.WAITING_FOR_NEUTRAL
        if stop is ReasonCode.NONE and self.locked:
            stop = ReasonCode.LOCKED
        if stop is ReasonCode.NONE and not intent.enabled:
            stop = ReasonCode.INPUT_DISABLED
        if stop is not ReasonCode.NONE:
            stopped = self._safe_output(now_ns, input_stamp, Mode.STOPPED, stop,
                                        STOP_TEXT[stop], period_s, steering, immobilize=True,
                                        pose=pose)
            return dataclasses.replace(
                stopped, s_m=float(state.s_m), lateral_m=float(state.lateral_m),
                heading_error_rad=float(state.heading_error_rad),
                curvature_per_m=float(state.curvature_per_m))
        if self.manual:
            return self._manual_output(now_ns, input_stamp, pose, intent, steering, period_s)

        end_of_path = (not self.path.is_closed
                       and state.s_m >= self.path.length_m - self.params.end_of_path_margin_m)
        if self.vehicle is VehicleKind.WHEELCHAIR:
            return self._wheelchair_output(now_ns, input_stamp, state, pose, intent,
                                           period_s, end_of_path)
        return self._scooter_output(now_ns, input_stamp, state, pose, intent, steering,
                                    period_s, end_of_path)

    # -------------------------------------------------------------------- the pieces
    def _fault_reason(self, now_ns, pose, intent, steering) -> tuple[ReasonCode, str]:
        """Why this tick cannot run the law (code and text), or (NONE, "")."""
        if self.path is None:
            return ReasonCode.NO_PATH, "no guiding path"
        if pose is None:
            return ReasonCode.NO_POSE, "waiting for the first pose"
        if now_ns - pose.stamp_ns > self.params.pose_timeout_s * NS_PER_S:
            return ReasonCode.POSE_STALE, (
                f"pose stale ({(now_ns - pose.stamp_ns) / NS_PER_S:.3f} s old)")
        if pose.stamp_ns - now_ns > self.params.pose_timeout_s * NS_PER_S:
            return ReasonCode.POSE_IN_FUTURE, "pose stamped in the future"
        if not _finite(pose.x_m, pose.y_m, pose.yaw_rad, pose.speed_mps):
            return ReasonCode.POSE_NOT_FINITE, "pose not finite"
        if not (abs(pose.x_m) <= MAX_POSE_COORDINATE_M and abs(pose.y_m) <= MAX_POSE_COORDINATE_M):
            return ReasonCode.POSE_IMPLAUSIBLE, (
                f"pose implausible: ({pose.x_m:.6g}, {pose.y_m:.6g}) m from the origin")
        if intent is None:
            return ReasonCode.NO_INTENT, "waiting for the first user intent"
        if now_ns - intent.stamp_ns > self.params.intent_timeout_s * NS_PER_S:
            return ReasonCode.INTENT_STALE, (
                f"user intent stale ({(now_ns - intent.stamp_ns) / NS_PER_S:.3f} s old)")
        if intent.stamp_ns - now_ns > self.params.intent_timeout_s * NS_PER_S:
            return ReasonCode.INTENT_IN_FUTURE, "user intent stamped in the future"
        if not _finite(intent.speed_demand, intent.force_x, intent.force_y, intent.torque_z):
            return ReasonCode.INTENT_NOT_FINITE, "user intent not finite"
        if self.vehicle is VehicleKind.SCOOTER:
            if steering is None:
                return ReasonCode.NO_STEERING, "waiting for the first steering measurement"
            if now_ns - steering.stamp_ns > self.params.pose_timeout_s * NS_PER_S:
                return ReasonCode.STEERING_STALE, "steering measurement stale"
            if not _finite(steering.front_wheel_angle_rad, steering.curvature_per_m):
                return ReasonCode.STEERING_NOT_FINITE, "steering measurement not finite"
        return ReasonCode.NONE, ""

    def _is_neutral(self, intent: IntentSample) -> bool:
        neutral = (intent.enabled
                   and abs(intent.speed_demand) <= self.params.neutral_speed_demand
                   and abs(intent.force_y) <= self.params.neutral_lateral_input)
        if neutral and self._is_caster():
            # A twist moves the virtual caster too.
            return abs(intent.torque_z) <= self.free_mode.torque_threshold_nm
        return neutral

    def _is_caster(self) -> bool:
        """The Scooter in MANUAL mode under the caster law."""
        return (self.manual and self.vehicle is VehicleKind.SCOOTER
                and self.free_mode.law is FreeModeLaw.CASTER)

    def _safe_output(self, now_ns, input_stamp, mode, code, reason, period_s, steering, *,
                     immobilize, pose: PoseSample | None = None) -> ControllerOutput:
        if self.vehicle is VehicleKind.WHEELCHAIR:
            speed = self._speed.brake(self._brake_period_s)
            return ControllerOutput(stamp_ns=now_ns, input_stamp_ns=input_stamp, mode=mode,
                                    fault_reason=reason, reason_code=code, speed_mps=speed)
        fraction = self._splay_fraction
        seen = ((pose.stamp_ns, abs(pose.speed_mps)) if immobilize and pose is not None
                else self._graded_stop_measurement(now_ns, code, pose, steering))
        if seen is not None:
            self._blind_from = None  # a later blind spell rises from where this leaves it
            fraction = self._scooter_stop_splay(*seen)
        elif mode is Mode.FAULT:
            fraction = self._blind_stop_splay(now_ns)
        # else STOPPED with nothing seen yet (start-up): the splay is held
        held = self._last_steering
        if steering is not None and _finite(steering.front_wheel_angle_rad,
                                            steering.curvature_per_m):
            held = (steering.front_wheel_angle_rad, steering.curvature_per_m)
        angle, curvature = held if held is not None else (0.0, 0.0)
        return ControllerOutput(stamp_ns=now_ns, input_stamp_ns=input_stamp, mode=mode,
                                fault_reason=reason, reason_code=code,
                                front_wheel_angle_rad=angle,
                                curvature_command_per_m=curvature,
                                immobilize=fraction >= 1.0, splay_fraction=fraction)

    def _brake_deceleration_mps2(self) -> float:
        """The Scooter's stop profile deceleration: a fraction of a_max, as headroom."""
        return self.params.max_deceleration_mps2 * self.scooter.brake_deceleration_fraction

    def _graded_stop_measurement(self, now_ns: int, code: ReasonCode,
                                 pose: PoseSample | None, steering: SteeringSample | None
                                 ) -> tuple[int, float] | None:
        """What a FAULT tick on the Scooter can still see of M's speed, as (stamp_ns, |v|
        m/s), or None (the stop is then blind: ``_blind_stop_splay``).

        The pose, when the fault is the intent's or the steering's (it passed its checks);
        else M's speed from the glide-wheel increments in the newest joint_states, when that
        is fresh (``pose_timeout_s``) and finite: the odometry node can die, lag or be
        refused while the encoders still report. Graded on either, the stop is the STOPPED
        one; blind, nothing can grade it, and one from a rolling Scooter brakes at up to
        ~2 a_max (``test_scooter_stops``). (A stuck or slipping glide wheel biases the
        second measure; the odometry's own test names it, and it is used only while the
        pose is out.)
        """
        if pose is not None and code in POSE_TRUSTED_FAULTS:
            return pose.stamp_ns, abs(pose.speed_mps)
        if (steering is not None and math.isfinite(steering.glide_speed_mps)
                and abs(now_ns - steering.stamp_ns) <= self.params.pose_timeout_s * NS_PER_S):
            return steering.stamp_ns, steering.glide_speed_mps
        return None

    def _scooter_stop_splay(self, stamp_ns: int, speed: float) -> float:
        """The splay fraction of a Scooter stop this tick.

        The splay's tyre drag is the only brake a passive vehicle has, and all at once it
        stops M within centimetres (about 4 g/10 of deceleration from walking pace). So the
        stop follows a profile braking from the speed at its onset at
        ``_brake_deceleration_mps2``, with the splay graded to keep M on it
        (``_splay_toward``). Once the profile is at 0 the full splay holds the vehicle. The
        profile runs on the measurements' stamps, not on the ticks: see ``_splay_toward``.

        Args:
            stamp_ns: when M's speed was measured (ns).
            speed: |v| of M then (m/s).
        """
        if self._brake_onset is None:
            self._brake_onset = (stamp_ns, speed)
        self._splay_is_approach = False
        onset_ns, onset_speed = self._brake_onset
        profile = (onset_speed
                   - self._brake_deceleration_mps2() * (stamp_ns - onset_ns) / NS_PER_S)
        return self._splay_toward(stamp_ns, speed, profile)

    def _blind_stop_splay(self, now_ns: int) -> float:
        """The splay fraction of a FAULT tick on the Scooter: M's state cannot be seen (or
        cannot be trusted), so the PI law has nothing to act on, yet the stop must end.

        The stop keeps its clock: one under way keeps its profile, and without one a stop
        starts from the last speed seen, at that pose's stamp. From the fault's first tick
        the fraction f rises in time from where it was, f0, to the full splay at the
        profile's end (``onset speed / brake deceleration`` after its onset) plus
        ``BLIND_SPLAY_LAG_S``: f = f0 + (1 - f0)·share², share the time gone over the time
        to that end. Then M stands if the splay kept it on the profile and is slow where it
        did not (the person pushing on), and the full splay holds it, seen or not. The
        square starts gently where a little more drag than the push's already brakes (the
        fraction that brakes at 1.1 a_max is only 1.3-1.5 times the one that holds the
        profile). Held at f0 for the whole fault instead, a stop cut short by a stale pose
        rolled on at a 0.1-0.2 splay while the person pushed (7.6 s against a 1.8 s bound in
        a realtime campaign run). In process (test_scooter_stops), poses lost 0.3 s into a
        stop from walking pace: stopped in 1.32 s at 1.12 m/s^2 peak; a linear rise, or one
        ending at the profile's end: 1.39-2.19 m/s^2. Blind from the first tick of a stop
        (f0 = 0), nothing seen can grade it: 1.9-2.1 m/s^2 (still within its time). Nothing
        seen yet (start-up) holds the splay: there is no speed to stop from.
        """
        if self._brake_onset is None:
            if self._last_seen is None:
                return self._splay_fraction
            self._brake_onset = self._last_seen
            self._splay_is_approach = False
        onset_ns, onset_speed = self._brake_onset
        end_ns = onset_ns + int((onset_speed / self._brake_deceleration_mps2()
                                 + BLIND_SPLAY_LAG_S) * NS_PER_S)
        if self._blind_from is None:
            self._blind_from = (now_ns, self._splay_fraction)
        from_ns, from_fraction = self._blind_from
        if now_ns >= end_ns or end_ns <= from_ns:
            fraction = 1.0
        else:
            share = (now_ns - from_ns) / (end_ns - from_ns)
            fraction = from_fraction + (1.0 - from_fraction) * share * share
        # The integral carries on from here once M is seen again.
        self._splay_fraction = self._splay_integral = min(max(fraction, 0.0), 1.0)
        return self._splay_fraction

    def _splay_toward(self, measured_ns: int, speed: float, allowed_speed: float) -> float:
        """The splay fraction that brakes M (|v| = ``speed``, m/s, measured at
        ``measured_ns``) to ``allowed_speed`` (what M may run at that same instant).

        A PI law on the excess e = (predicted |v|) - allowed speed: the fraction is
        ``splay_proportional_gain_s_per_m * e`` plus an integral that grows by
        ``splay_integral_gain_per_m`` per metre M runs ahead (e times the time between
        measurements) and shrinks as it falls behind, both within [0, 1]. The drag a splay
        gives is not known in advance (it grows with the square of the wheels' misalignment
        and with speed, and the person may push on), so the integral settles wherever the
        drag matches the push. Switched fully on and off per tick instead, the drag rippled:
        with ticks dropped or poses two ticks old (a loaded machine), the 50 ms peak reached
        2.4 m/s^2 against a 1.2 limit. ``allowed_speed <= 0`` asks for the full splay.

        The law runs on the measurement's clock, not the tick's: a pose that is not new
        changes nothing (the fraction is held, as a FAULT holds it), and the excess of a late
        pose is taken against what M was allowed at its stamp. On the tick's clock, a late
        pose (the odometry node starved: 0.3-0.8 s behind in a realtime campaign run) showed
        the speed from before the splay bit against a profile that had fallen since, so the
        excess grew with the pose's age and the integral wound up on data it had already
        acted on: the splay reached 0.6 while M was stopping at 2.5 m/s^2 (in process, poses
        0.2 s late: 2.1 m/s^2).

        And a late pose lengthens the loop: M's speed shows a splay after
        ``SPLAY_LOOP_DELAY_S`` plus the pose's age, and for all that time the law acts blind
        (the drag grows with the square of the fraction, so the fraction has little room:
        the one that brakes at 1.1 a_max is only 1.3-1.5 times the one that holds the
        profile, for a push of 34-0 N). A loop keeps its phase margin when its crossover
        falls as its delay grows, so the proportional gain is scaled by ``d / (d + age)``
        (d = ``SPLAY_LOOP_DELAY_S``) and the integral gain, whose corner sits below the
        crossover, by its square. Fresh poses keep the gains as they are. In process, poses
        0.1-0.5 s late then peak at 0.80-1.24 m/s^2, 1.16 with 40 % of the ticks dropped too
        (the law on the tick's clock with its gains unscaled: 1.14-2.55).
        """
        if measured_ns == self._splay_measured_ns:
            return self._splay_fraction  # nothing new to act on
        elapsed_s = self._brake_period_s
        if self._splay_measured_ns is not None and measured_ns > self._splay_measured_ns:
            elapsed_s = min((measured_ns - self._splay_measured_ns) / NS_PER_S,
                            MAX_BRAKE_PERIOD_S)
        self._splay_measured_ns = measured_ns
        if allowed_speed <= 0.0:
            self._splay_integral = fraction = 1.0
        else:
            excess = self._predicted_speed(measured_ns, speed) - allowed_speed
            # The tick's own time is _last_tick_ns (step sets it first).
            tick_ns = measured_ns if self._last_tick_ns is None else self._last_tick_ns
            age_s = max(tick_ns - measured_ns, 0) / NS_PER_S
            scale = SPLAY_LOOP_DELAY_S / (SPLAY_LOOP_DELAY_S + age_s)
            integral = (self._splay_integral + scale * scale
                        * self.scooter.splay_integral_gain_per_m * excess * elapsed_s)
            self._splay_integral = min(max(integral, 0.0), 1.0)
            fraction = (self._splay_integral
                        + scale * self.scooter.splay_proportional_gain_s_per_m * excess)
        self._splay_fraction = min(max(fraction, 0.0), 1.0)
        return self._splay_fraction

    def _release_splay(self) -> None:
        """Rolling again: the next stop's splay starts from none."""
        self._splay_fraction = self._splay_integral = 0.0
        self._splay_measured_ns = None

    def _predicted_speed(self, measured_ns: int, speed: float) -> float:
        """|v| SPLAY_LEAD_S after ``measured_ns`` at the deceleration measured then: the splay
        acts a tick or two after it is commanded, so switching on the present speed alone
        overshoots."""
        history = self._brake_speeds
        if history and measured_ns <= history[-1][0]:
            history.clear()  # time went back (a new run): no rate to take
        history.append((measured_ns, speed))
        while (len(history) > 2
               and measured_ns - history[1][0] >= SPLAY_RATE_WINDOW_S * NS_PER_S):
            history.popleft()
        first_ns, first_speed = history[0]
        if measured_ns <= first_ns:
            return speed
        deceleration = (first_speed - speed) / ((measured_ns - first_ns) / NS_PER_S)
        return speed - max(deceleration, 0.0) * SPLAY_LEAD_S

    def _manual_output(self, now_ns, input_stamp, pose, intent, steering, period_s):
        self._brake_onset = None
        self._release_splay()
        if self.vehicle is VehicleKind.WHEELCHAIR:
            target = self._demanded_speed(intent)
            speed, _ = self._speed.track(target, period_s)
            lateral = float(np.clip(intent.force_y, -1.0, 1.0))
            turn = lateral * self.params.manual_max_turn_rate_rad_s
            return ControllerOutput(stamp_ns=now_ns, input_stamp_ns=input_stamp,
                                    mode=Mode.MANUAL, fault_reason="", speed_mps=speed,
                                    turn_rate_rad_s=turn)
        if self.free_mode.law is FreeModeLaw.CASTER:
            return self._caster_output(now_ns, input_stamp, pose, intent, steering, period_s)
        angle = steering.front_wheel_angle_rad
        if math.hypot(intent.force_x, intent.force_y) > self.params.neutral_lateral_input:
            angle = math.atan2(intent.force_y, intent.force_x)
        self._last_steering = (angle, 0.0)
        return ControllerOutput(stamp_ns=now_ns, input_stamp_ns=input_stamp, mode=Mode.MANUAL,
                                fault_reason="", front_wheel_angle_rad=angle,
                                curvature_command_per_m=0.0, speed_mps=pose.speed_mps)

    def _caster_output(self, now_ns, input_stamp, pose, intent, steering,
                       period_s) -> ControllerOutput:
        """The Scooter's free mode as a virtual caster (``free_mode`` module docstring):
        (phi, sigma) step straight toward the free body's motion (``steer_toward``)."""
        angle, curvature = steering.front_wheel_angle_rad, steering.curvature_per_m
        speed = pose.speed_mps
        is_rigid = steering.inconsistency <= self.scooter.max_steering_inconsistency
        if is_rigid and self._last_steering is not None:
            angle, curvature, speed = steering_nearest(angle, curvature, speed,
                                                       self._last_steering[0])
        target = caster_steering_target(
            free_body_twist(intent.force_x, intent.force_y, intent.torque_z, self.free_mode),
            reference_angle_rad=angle,
            max_front_wheel_angle_rad=self.scooter.max_front_wheel_angle_rad,
            max_curvature_per_m=self.scooter.max_curvature_per_m)
        limits = 0
        if target is None:
            # Hands off: the wheels hold the motion they allow; out of a splay (no motion
            # to hold) they come to rest parallel, straight ahead.
            if not is_rigid:
                angle = curvature = 0.0
        elif not is_rigid:
            # No rigid motion to step from (a splay): the motors take every wheel there
            # together (driver_logic.rate_limited_steering without a present motion).
            angle, curvature, clipped = target
            limits = int(LimitFlag.STEERING_ANGLE) if clipped else 0
        else:
            angle, curvature, limits = steer_toward(angle, curvature, target[0], target[1],
                                                    period_s, self.scooter)
            if target[2]:
                limits |= int(LimitFlag.STEERING_ANGLE)
        self._last_steering = (angle, curvature)
        return ControllerOutput(stamp_ns=now_ns, input_stamp_ns=input_stamp, mode=Mode.MANUAL,
                                fault_reason="", front_wheel_angle_rad=angle,
                                curvature_command_per_m=curvature, speed_mps=speed,
                                torque_input=intent.torque_z, limits=limits)

    def _demanded_speed(self, intent: IntentSample) -> float:
        demand = min(max(float(intent.speed_demand), -1.0), 1.0)
        if abs(demand) <= self.params.neutral_speed_demand:
            return 0.0
        if demand > 0.0:
            return demand * self.params.max_speed_mps
        return demand * self.params.max_reverse_speed_mps

    def _elastic_inputs(self, state: FrenetState, intent: IntentSample):
        method = NormalInputMethod(self.params.normal_input_method)
        f_perp = float(normal_input(intent.force_x, intent.force_y, state.heading_error_rad,
                                    method))
        distance = abs(float(state.lateral_m))
        alpha_1 = float(elastic_factor(f_perp, distance, self.elastic_translation))
        alpha_2 = 0.0
        if self.vehicle is VehicleKind.SCOOTER:
            alpha_2 = float(elastic_factor(intent.torque_z, distance, self.elastic_rotation))
            # The input a channel ignores leaves it rigid (alpha = 0: the input term vanishes).
            controls = self.scooter.user_controls
            if controls is UserControls.CURVATURE:
                alpha_1 = 0.0
            elif controls is UserControls.FRONT_WHEEL:
                alpha_2 = 0.0
        return f_perp, alpha_1, alpha_2

    def _wheelchair_output(self, now_ns, input_stamp, state, pose, intent, period_s,
                           end_of_path) -> ControllerOutput:
        f_perp, alpha_1, _ = self._elastic_inputs(state, intent)
        limits = 0
        target = self._demanded_speed(intent)
        remaining = self.path.length_m - self.params.end_of_path_margin_m - float(state.s_m)
        if not self.path.is_closed and target > 0.0:
            # Slow so as to stop at the end with the braking deceleration.
            stop_speed = math.sqrt(2.0 * self.params.max_deceleration_mps2 * max(remaining, 0.0))
            if stop_speed < target:
                target, limits = stop_speed, limits | LimitFlag.SPEED
        curvature = abs(float(state.curvature_per_m))
        if curvature > 0.0:
            curve_speed = math.sqrt(self.params.max_path_lateral_acceleration_mps2 / curvature)
            if curve_speed < abs(target):
                target = math.copysign(curve_speed, target)
                limits |= LimitFlag.SPEED
        if end_of_path and target >= 0.0:
            target = 0.0
        speed, shaped = self._speed.track(target, period_s)
        tau = self.drive.time_constant_s
        if tau > 0.0:
            # The law at the speed the drive really has (its lag model), not the one
            # commanded; the turn rate then leads by tau (wheelchair_control docstring).
            base_speed = self._drive_speed_mps
            command = self._wheelchair_law(state, base_speed, f_perp, alpha_1)
            acceleration = (speed - base_speed) / tau
            turn_acceleration = None
            if self.params.law is PathLaw.LYAPUNOV and not int(command.limits) & _LEAD_BLOCKERS:
                turn_acceleration = lyapunov_turn_acceleration(
                    state, speed_mps=base_speed, acceleration_mps2=acceleration,
                    turn_rate_rad_s=float(command.turn_rate_rad_s), normal_input=f_perp,
                    alpha=alpha_1, params=self.wheelchair)
            lead = compensate_drive_lag(
                state, command, speed_mps=base_speed,
                acceleration_mps2=acceleration, alpha=alpha_1,
                curvature_acceleration_per_m3=self._curvature_acceleration(float(state.s_m)),
                params=self.wheelchair, drive=self.drive, geometry=self.wheelchair_geometry,
                hold_delay_s=0.5 * period_s if self.drive.compensate_command_hold else 0.0,
                turn_acceleration_rad_s2=turn_acceleration)
            turn_command = lead.turn_rate_rad_s
            limits |= int(command.limits) | lead.limits
        else:
            command = self._wheelchair_law(state, speed, f_perp, alpha_1)
            turn_command = float(command.turn_rate_rad_s)
            limits |= int(command.limits)
        mode = Mode.ELASTIC if alpha_1 > 0.0 else Mode.GUIDED
        code = ReasonCode.NONE
        if end_of_path and speed == 0.0:
            mode, code = Mode.STOPPED, ReasonCode.END_OF_PATH
        return ControllerOutput(
            stamp_ns=now_ns, input_stamp_ns=input_stamp, mode=mode,
            fault_reason=STOP_TEXT.get(code, ""), reason_code=code,
            s_m=float(state.s_m), lateral_m=float(state.lateral_m),
            heading_error_rad=float(state.heading_error_rad),
            curvature_per_m=float(state.curvature_per_m), speed_mps=speed,
            alpha_translation=alpha_1, normal_input=f_perp, u_y=float(command.u),
            turn_rate_rad_s=turn_command, limits=int(limits),
            end_of_path=bool(end_of_path))

    def _wheelchair_law(self, state: FrenetState, speed_mps: float, f_perp: float,
                        alpha: float):
        if self.params.law is PathLaw.LYAPUNOV:
            return lyapunov_law(state, speed_mps, f_perp, alpha, self.wheelchair)
        return wheelchair_law(state, speed_mps, f_perp, alpha, self.wheelchair)

    def _advance_drive_model(self, elapsed_s: float) -> None:
        """Move the drive model's speed on by ``elapsed_s`` under the speed last commanded
        (held since the last tick): tau v-dot = v_cmd - v, solved exactly."""
        tau = self.drive.time_constant_s
        commanded = self._speed.speed_mps
        if tau <= 0.0:
            self._drive_speed_mps = commanded
            return
        decay = math.exp(-elapsed_s / tau)
        self._drive_speed_mps = commanded + (self._drive_speed_mps - commanded) * decay

    def _curvature_acceleration(self, s_m: float) -> float:
        """h = dg/ds of the guiding path at ``s_m`` (1/m^3), from the path's table."""
        table = self._curvature_table
        if table is None or table[0] is not self.path:
            length = self.path.length_m
            count = max(int(math.ceil(length / CURVATURE_TABLE_SPACING_M)) + 1, 3)
            nodes = np.linspace(0.0, length, count)
            rates = np.asarray(self.path.sample(nodes).curvature_rate_per_m2, dtype=float)
            table = (self.path, nodes, np.gradient(rates, nodes))
            self._curvature_table = table
        _, nodes, values = table
        if self.path.is_closed:
            s_m = s_m % float(nodes[-1])
        return float(np.interp(s_m, nodes, values))

    def _scooter_output(self, now_ns, input_stamp, state, pose, intent, steering, period_s,
                        end_of_path) -> ControllerOutput:
        f_perp, alpha_1, alpha_2 = self._elastic_inputs(state, intent)
        if end_of_path:
            stopped = self._safe_output(now_ns, input_stamp, Mode.STOPPED,
                                        ReasonCode.END_OF_PATH,
                                        STOP_TEXT[ReasonCode.END_OF_PATH], period_s, steering,
                                        immobilize=True, pose=pose)
            return dataclasses.replace(
                stopped, s_m=float(state.s_m), lateral_m=float(state.lateral_m),
                heading_error_rad=float(state.heading_error_rad),
                curvature_per_m=float(state.curvature_per_m), end_of_path=True)
        measured_angle = steering.front_wheel_angle_rad
        measured_curvature = steering.curvature_per_m
        if steering.inconsistency > self.scooter.max_steering_inconsistency:
            # No rigid motion fits the wheels (the splay pose after a stop): there is no
            # present (phi, sigma) to integrate from; start from M rolling along the path
            # tangent (psi = 0) with the orientation error held (theta~' = 0).
            measured_angle, measured_curvature = self._aligned_steering(state)
        speed = pose.speed_mps
        if self._last_steering is not None:
            # The motors may realise the commanded axle by its other representative (from
            # the splay pose they take the one nearest the splay): read the motion in the
            # rolling direction the law commanded.
            measured_angle, measured_curvature, speed = steering_nearest(
                measured_angle, measured_curvature, speed, self._last_steering[0])
        command = scooter_law(
            state, front_wheel_angle_rad=measured_angle,
            curvature_per_m=measured_curvature, speed_mps=speed,
            normal_input=f_perp, torque_input=intent.torque_z, alpha_translation=alpha_1,
            alpha_rotation=alpha_2, orientation=self._orientation, params=self.scooter)
        angle, curvature, limits = integrate_steering(
            measured_angle, measured_curvature, command, period_s, self.scooter)
        self._last_steering = (float(angle), float(curvature))
        self._brake_onset = None
        if not self._splay_is_approach:
            self._release_splay()  # rolling again after a stop (or a fault within one)
            self._splay_is_approach = True
        fraction = 0.0
        if not self.path.is_closed:
            # Over the last stretch: splay as far as keeps M at the speed from which the
            # brake profile stops it at the end (the wheelchair slows on the same profile).
            remaining = (self.path.length_m - self.params.end_of_path_margin_m
                         - float(state.s_m))
            stop_speed = math.sqrt(2.0 * self._brake_deceleration_mps2() * max(remaining, 0.0))
            fraction = self._splay_toward(pose.stamp_ns, abs(pose.speed_mps), stop_speed)
            if fraction > 0.0:
                limits = int(limits) | int(LimitFlag.SPEED)
        else:
            self._release_splay()
        mode = Mode.ELASTIC if (alpha_1 > 0.0 or alpha_2 > 0.0) else Mode.GUIDED
        return ControllerOutput(
            stamp_ns=now_ns, input_stamp_ns=input_stamp, mode=mode, fault_reason="",
            s_m=float(state.s_m), lateral_m=float(state.lateral_m),
            heading_error_rad=float(state.heading_error_rad),
            orientation_error_rad=float(command.orientation_error_rad),
            curvature_per_m=float(state.curvature_per_m), speed_mps=speed,
            alpha_translation=alpha_1, alpha_rotation=alpha_2, normal_input=f_perp,
            torque_input=intent.torque_z, u_y=float(command.u_y),
            u_theta=float(command.u_theta), front_wheel_angle_rad=float(angle),
            curvature_command_per_m=float(curvature), immobilize=fraction >= 1.0,
            splay_fraction=fraction,
            limits=int(limits), end_of_path=False)

    def _aligned_steering(self, state: FrenetState) -> tuple[float, float]:
        """(phi, sigma) moving M along the path tangent without changing theta~."""
        _, c_d, _ = self._orientation.evaluate_on_path(state)
        d, _ = safe_distance_factor(state.curvature_per_m, state.lateral_m,
                                    self.scooter.min_distance_factor)
        sigma = (float(state.curvature_per_m) + float(c_d)) / float(d)
        limit = self.scooter.max_curvature_per_m
        return (float(wrap_angle(-float(state.heading_error_rad))),
                float(np.clip(sigma, -limit, limit)))


CONTROLLER_SCHEMAS = {
    "": ControllerParameters,
    "node": ControllerNodeParameters,
    "wheelchair": WheelchairControlParameters,
    "scooter": ScooterControlParameters,
    "scooter_geometry": ScooterGeometry,
    "elastic_translation": ElasticParameters,
    "elastic_rotation": ElasticParameters,
    "orientation": OrientationProfile,
    "drive": DriveParameters,
    "wheelchair_geometry": WheelchairGeometry,
    "feedback": PathFeedbackParameters,
    "free_mode": FreeModeParameters,
}
"""Every parameter of the controller node, by ROS prefix (the node declares these, the
offline re-run reads them, README's table is generated from them)."""


def steering_sample_from_joints(
    stamp_ns: int,
    positions: dict[str, float],
    geometry: ScooterGeometry,
    previous: SteeringSample | None,
    *,
    max_curvature_per_m: float,
) -> SteeringSample | None:
    """The Scooter's measured (front_wheel_angle, sigma) from its steering joints.

    Args:
        stamp_ns: the JointState stamp. positions: joint name -> angle (rad).
        geometry: where the steering wheels are.
        previous: the last sample: its angle picks which of the two equivalent motions
            (phi, sigma) and (phi + pi, -sigma) is meant.
        max_curvature_per_m: an ICR at the front wheel (sigma infinite) is reported as this.

    Returns:
        The sample, or None when a steering joint is missing or the angles are unusable.
    """
    if not all(name in positions for name in STEERING_JOINTS):
        return None
    reference = previous.front_wheel_angle_rad if previous is not None else None
    try:
        # Floats and the geometry's cached layout: this runs on every joint-state sample.
        phi, curvature, inconsistency, _ = motion_from_steering_floats(
            [float(positions[name]) for name in STEERING_JOINTS],
            geometry.steering_wheel_layout(), reference_angle_rad=reference)
    except (TypeError, ValueError):  # a value that is not a number (NaN fails the SVD)
        return None
    if not math.isfinite(curvature):
        curvature = math.copysign(max_curvature_per_m, curvature)
    glide = None
    speed = math.nan
    if all(name in positions for name in GLIDE_WHEEL_JOINTS):
        glide = tuple(float(positions[name]) for name in GLIDE_WHEEL_JOINTS)
        if (previous is not None and previous.glide_angles_rad is not None
                and stamp_ns > previous.stamp_ns):
            increments = [now - before for now, before in zip(glide, previous.glide_angles_rad)]
            try:
                speed = glide_wheel_speed_mps(geometry, increments,
                                              (stamp_ns - previous.stamp_ns) / NS_PER_S)
            except ValueError:
                pass
    return SteeringSample(stamp_ns=stamp_ns, front_wheel_angle_rad=phi,
                          curvature_per_m=curvature, inconsistency=inconsistency,
                          glide_angles_rad=glide, glide_speed_mps=speed)
