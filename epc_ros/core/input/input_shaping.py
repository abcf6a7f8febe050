"""Operator input shaping: joystick deadzone, tremor filter and Table 5.1, and F/T wrenches.

The joystick path (wheelchair) filters tremor from the raw axes, then applies the deadzone,
then reads the motion semantics of the thesis' joystick table (section 5.1): the forward
axis picks forward, backward or stop, and a lateral deflection outside the deadzone is the
table's "elastic" (the controller's elastic threshold then decides how elastic). Filtering
before the deadzone matters: a filtered signal decays toward zero but never reaches it, so
only a deadzone applied afterwards gives a true stop. By default the deadzone acts on each
axis alone and passes a deflection outside it unchanged, so the speed demand does not depend
on the lateral deflection (nor the lateral on the forward) and the controller's thresholds
act on the deflection the person makes.

The force/torque path (Scooter) tares the sensor bias only while the operator's hands are
off the handle, low-passes, applies a per-axis deadband (zeroing sensor noise, passing
larger readings unchanged, so the controller's 5 N elastic threshold is 5 N applied) and moves
the wrench into the base frame,
the torque taken about the handle point (so a lateral push is not read as a yaw torque).
Both shapers check every sample (non-finite, stale, from the future, out of order) and
answer with ``ok``, ``reason`` and a ``rejection`` kind instead of raising; start-up safety
uses their neutral flags.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math
import numbers

import numpy as np
import numpy.typing as npt

from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.rejection import Rejection, RejectionKind
from epc_ros.core.units import NS_PER_S

__all__ = [
    "MotionDirection",
    "JoystickMotion",
    "DeadzoneShape",
    "FilterKind",
    "apply_deadzone",
    "joystick_motion",
    "LowPassFilter",
    "NeutralDetector",
    "JoystickShaperParameters",
    "JoystickCommand",
    "JoystickShaper",
    "WrenchShaperParameters",
    "ShapedWrench",
    "WrenchShaper",
    "wrench_to_base",
    "JOY_AXIS_PLAUSIBLE_LIMIT",
]

FloatArray = npt.NDArray[np.float64]



class MotionDirection(enum.Enum):
    """Direction of travel asked for by the joystick's forward axis."""

    FORWARD = 1
    STOP = 0
    BACKWARD = -1


class DeadzoneShape(enum.Enum):
    """How the deadzone treats the two axes."""

    RADIAL = "radial"
    """The deflection vector shrinks by the deadzone along its direction, rescaled to reach 1
    (a wrench: its force shrinks by the deadband). Couples the axes: with one axis at full
    deflection the other's output shrinks."""
    PER_AXIS = "per_axis"
    """Each axis alone: ``sign(a) (|a| - d) / (1 - d)`` (a wrench: ``sign(a) (|a| - d)``)."""
    PER_AXIS_PASS = "per_axis_pass"
    """Each axis alone: zero inside the deadzone, unchanged outside it, so a threshold
    downstream acts on the deflection (or force) itself."""


class FilterKind(enum.Enum):
    """Low-pass filter used against tremor."""

    NONE = "none"
    FIRST_ORDER = "first_order"
    BUTTERWORTH_2 = "butterworth_2"


@dataclasses.dataclass(frozen=True, slots=True)
class JoystickMotion:
    """What a joystick deflection asks for (thesis Table 5.1)."""

    direction: MotionDirection
    is_elastic: bool


def apply_deadzone(
    forward_axis: float,
    lateral_axis: float,
    *,
    deadzone: float,
    shape: DeadzoneShape = DeadzoneShape.RADIAL,
) -> tuple[float, float]:
    """Zero small deflections and rescale the rest so the output stays continuous.

    Radial: the deflection vector (clipped to length 1) shrinks by ``deadzone`` along its
    own direction and is rescaled to reach 1 at full deflection. Per-axis: each axis
    independently, ``sign(a) (|a| - d) / (1 - d)``. Per-axis pass: each axis independently,
    0 for ``|a| <= d``, else ``a``.

    Args:
        forward_axis, lateral_axis: deflections in [-1, 1] (values beyond are clipped).
        deadzone: the dead radius or half-width, in [0, 1).
        shape: :class:`DeadzoneShape`.

    Returns:
        ``(forward, lateral)`` after the deadzone, each in [-1, 1].

    Raises:
        ValueError: for a deadzone outside [0, 1) or a non-finite axis.
    """
    if not 0.0 <= deadzone < 1.0:
        raise ValueError(f"deadzone must be in [0, 1), got {deadzone!r}")
    if not (math.isfinite(forward_axis) and math.isfinite(lateral_axis)):
        raise ValueError(f"axes must be finite, got {(forward_axis, lateral_axis)!r}")
    if shape is DeadzoneShape.PER_AXIS:
        return (_axis_deadzone(forward_axis, deadzone), _axis_deadzone(lateral_axis, deadzone))
    if shape is DeadzoneShape.PER_AXIS_PASS:
        return (_axis_cut(forward_axis, deadzone), _axis_cut(lateral_axis, deadzone))
    radius = math.hypot(forward_axis, lateral_axis)
    if radius <= deadzone:
        return 0.0, 0.0
    scale = (min(radius, 1.0) - deadzone) / (1.0 - deadzone) / radius
    return forward_axis * scale, lateral_axis * scale


def _axis_cut(value: float, deadzone: float) -> float:
    magnitude = min(abs(value), 1.0)
    if magnitude <= deadzone:
        return 0.0
    return math.copysign(magnitude, value)


def _axis_deadzone(value: float, deadzone: float) -> float:
    magnitude = min(abs(value), 1.0)
    if magnitude <= deadzone:
        return 0.0
    return math.copysign((magnitude - deadzone) / (1.0 - deadzone), value)


def joystick_motion(
    forward_axis: float, lateral_axis: float, *, elastic_threshold: float
) -> JoystickMotion:
    """The thesis' joystick table (Table 5.1) as a function.

    The forward axis (table's Y) alone sets the direction: > 0 forward, < 0 backward, 0
    stop. A lateral deflection (table's X) larger than ``elastic_threshold`` in magnitude
    asks for elastic mode, in any direction including stop (rows e and f). Feed it axes
    after the deadzone, so "0" means "inside the deadzone".

    Args:
        forward_axis, lateral_axis: shaped deflections (dimensionless).
        elastic_threshold: lateral magnitude that must be exceeded (>= 0; 0 reproduces
            the table's "X != 0").

    Raises:
        ValueError: for a negative threshold or a non-finite axis.
    """
    if not elastic_threshold >= 0.0:
        raise ValueError(f"elastic_threshold must be >= 0, got {elastic_threshold!r}")
    if not (math.isfinite(forward_axis) and math.isfinite(lateral_axis)):
        raise ValueError(f"axes must be finite, got {(forward_axis, lateral_axis)!r}")
    if forward_axis > 0.0:
        direction = MotionDirection.FORWARD
    elif forward_axis < 0.0:
        direction = MotionDirection.BACKWARD
    else:
        direction = MotionDirection.STOP
    return JoystickMotion(direction=direction, is_elastic=abs(lateral_axis) > elastic_threshold)


class LowPassFilter:
    """A first-order or second-order Butterworth low-pass with explicit state.

    The continuous filter (first order: 1/(1 + s/w); Butterworth: w^2/(s^2 + sqrt(2) w s +
    w^2), w = 2 pi cutoff) is solved exactly over each interval between stamps for an
    input held at the newest sample's value, so irregular sample times need no resampling.
    The first sample initialises the state to the input (no start-up transient); an older or
    repeated stamp leaves the state as it is.
    """

    def __init__(self, kind: FilterKind, cutoff_hz: float, size: int = 1):
        """Args:
            kind: :class:`FilterKind`.
            cutoff_hz: -3 dB frequency (Hz, > 0).
            size: number of channels filtered together.

        Raises:
            ValueError: for a non-positive cutoff or size.
        """
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            raise ValueError(f"cutoff_hz must be > 0, got {cutoff_hz!r}")
        if size < 1:
            raise ValueError(f"size must be >= 1, got {size!r}")
        self._kind = kind
        self._omega = 2.0 * math.pi * cutoff_hz
        self._size = size
        self._output = np.zeros(size)
        self._rate = np.zeros(size)
        self._stamp_ns: int | None = None

    @property
    def output(self) -> FloatArray:
        """The present filter output."""
        return self._output.copy()

    @property
    def is_initialised(self) -> bool:
        """True once a sample has been fed."""
        return self._stamp_ns is not None

    def reset(self) -> None:
        """Forget the state; the next sample initialises it."""
        self._output = np.zeros(self._size)
        self._rate = np.zeros(self._size)
        self._stamp_ns = None

    def update(self, stamp_ns: int, value: npt.ArrayLike) -> FloatArray:
        """Feed one sample held since the previous stamp; return the output at ``stamp_ns``."""
        sample = np.asarray(value, dtype=float).reshape(self._size)
        if self._stamp_ns is None or self._kind is FilterKind.NONE:
            self._output = sample.copy()
            self._rate = np.zeros(self._size)
            self._stamp_ns = stamp_ns
            return self._output.copy()
        if stamp_ns <= self._stamp_ns:
            return self._output.copy()
        dt_s = (stamp_ns - self._stamp_ns) / NS_PER_S
        self._stamp_ns = stamp_ns
        # The sample stands for the input over the interval that ends at its stamp, so the
        # output answers it at once (no extra sample of delay).
        # Channel by channel in plain floats: the same operations, in the same order, as the
        # array expressions they replace (identical results, without numpy's per-call cost).
        samples, outputs = sample.tolist(), self._output.tolist()
        if self._kind is FilterKind.FIRST_ORDER:
            factor = math.exp(-self._omega * dt_s)
            self._output = np.array([value + (output - value) * factor
                                     for value, output in zip(samples, outputs)])
        else:
            sigma = self._omega / math.sqrt(2.0)
            damped = sigma
            decay = math.exp(-sigma * dt_s)
            cos_d, sin_d = math.cos(damped * dt_s), math.sin(damped * dt_s)
            output_gain = cos_d + sigma / damped * sin_d
            rate_gain = cos_d - sigma / damped * sin_d
            omega_squared = self._omega**2
            new_outputs, new_rates = [], []
            for value, output, rate in zip(samples, outputs, self._rate.tolist()):
                error = output - value
                new_outputs.append(value + decay * (error * output_gain + rate * sin_d / damped))
                new_rates.append(decay * (-error * omega_squared / damped * sin_d
                                          + rate * rate_gain))
            self._output, self._rate = np.array(new_outputs), np.array(new_rates)
        return self._output.copy()


class NeutralDetector:
    """Whether a condition has held, sample after sample, for at least ``hold_s``."""

    def __init__(self, hold_s: float):
        """Raises: ValueError for a negative or non-finite hold time."""
        if not (math.isfinite(hold_s) and hold_s >= 0.0):
            raise ValueError(f"hold_s must be >= 0, got {hold_s!r}")
        self._hold_ns = round(hold_s * NS_PER_S)
        self._since_ns: int | None = None

    @property
    def since_ns(self) -> int | None:
        """Stamp at which the condition started to hold, or None."""
        return self._since_ns

    def reset(self) -> None:
        """Forget the streak."""
        self._since_ns = None

    def update(self, stamp_ns: int, is_within: bool) -> bool:
        """Record one sample; True once the condition has held for the hold time."""
        if not is_within:
            self._since_ns = None
            return False
        if self._since_ns is None or stamp_ns < self._since_ns:
            self._since_ns = stamp_ns
        return stamp_ns - self._since_ns >= self._hold_ns


def _stamp_problem(stamp_ns: object, now_ns: object, last_ns: int | None,
                   max_age_s: float, future_tolerance_s: float) -> Rejection | None:
    for name, value in (("stamp_ns", stamp_ns), ("now_ns", now_ns)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            return Rejection(RejectionKind.MALFORMED, f"{name} must be an integer, got {value!r}")
    stamp, now = int(stamp_ns), int(now_ns)  # type: ignore[call-overload]
    age_s = (now - stamp) / NS_PER_S
    if age_s > max_age_s:
        return Rejection(RejectionKind.STALE,
                         f"stale: sample is {age_s:.6g} s old (max_age_s {max_age_s:g})")
    if -age_s > future_tolerance_s:
        return Rejection(RejectionKind.FUTURE,
                         f"from the future: stamp is {-age_s:.6g} s ahead of now "
                         f"(future_tolerance_s {future_tolerance_s:g})")
    if last_ns is not None and stamp <= last_ns:
        return Rejection(RejectionKind.OUT_OF_ORDER,
                         f"out of order: stamp {stamp} ns is not after the previous {last_ns} ns")
    return None


JOY_AXIS_PLAUSIBLE_LIMIT = 1.5
"""|raw axis| beyond which a joystick sample is rejected (Joy promises [-1, 1]; the margin
admits a miscalibrated stick, which is clipped)."""


@parameter_schema
class JoystickShaperParameters:
    """Deadzone, tremor filter and sample checks for the joystick (no elastic threshold: the
    controller's ``elastic_translation.threshold`` is the only one)."""

    deadzone: float = parameter(
        0.1, minimum=0.0, maximum=0.95, description="Deadzone radius (or half-width per axis)."
    )
    deadzone_shape: DeadzoneShape = parameter(
        DeadzoneShape.PER_AXIS_PASS,
        description="Deadzone on each axis, passing deflections outside it unchanged "
        "(per_axis_pass: the axes stay independent and the controller's elastic threshold "
        "acts on the deflection), rescaled per axis (per_axis), or on the deflection's "
        "length (radial: full forward shrinks the lateral).",
    )
    filter_kind: FilterKind = parameter(
        FilterKind.BUTTERWORTH_2,
        description="Tremor low-pass applied to the raw axes before the deadzone.",
    )
    filter_cutoff_hz: float = parameter(
        3.0,
        unit="Hz",
        minimum=0.0,
        exclusive_minimum=True,
        description="Cutoff of the tremor filter; tremor sits near 10 Hz.",
    )
    require_enable_button: bool = parameter(
        False, description="Output motion only while the enable (deadman) button is held."
    )
    neutral_hold_s: float = parameter(
        0.5,
        unit="s",
        minimum=0.0,
        description="Both raw axes must stay inside the deadzone this long to count as neutral.",
    )
    max_age_s: float = parameter(
        0.2, unit="s", minimum=0.0, exclusive_minimum=True,
        description="Older samples are rejected as stale.",
    )
    future_tolerance_s: float = parameter(
        0.05, unit="s", minimum=0.0,
        description="Samples stamped further ahead of now are rejected.",
    )


@dataclasses.dataclass(frozen=True, slots=True)
class JoystickCommand:
    """One shaped joystick sample.

    Attributes:
        ok: False when the sample was rejected (then everything is neutral and safe).
        reason: why it was rejected, or a note ('' when nothing to say).
        stamp_ns: the sample's stamp (ns).
        rejection: the kind of refusal when rejected, else None.
        forward, lateral: filtered axes after the deadzone, in [-1, 1] (zero when disabled).
        motion: the Table 5.1 reading of ``forward`` and ``lateral`` (elastic: the lateral
            axis is outside the deadzone).
        is_enabled: the enable button condition is met (always True when not required).
        is_neutral: the raw axes have stayed inside the deadzone for ``neutral_hold_s``.
    """

    ok: bool
    reason: str
    stamp_ns: int
    forward: float
    lateral: float
    motion: JoystickMotion
    is_enabled: bool
    is_neutral: bool
    rejection: RejectionKind | None = None


_STOPPED = JoystickMotion(direction=MotionDirection.STOP, is_elastic=False)


class JoystickShaper:
    """Raw joystick axes to a shaped, checked command (tremor filter, deadzone, Table 5.1)."""

    def __init__(self, params: JoystickShaperParameters | None = None):
        self._params = params or JoystickShaperParameters()
        self._shape = DeadzoneShape(self._params.deadzone_shape)
        self._filter = LowPassFilter(
            FilterKind(self._params.filter_kind), self._params.filter_cutoff_hz, size=2
        )
        self._neutral = NeutralDetector(self._params.neutral_hold_s)
        self._last_ns: int | None = None

    def update(
        self,
        forward_axis: float,
        lateral_axis: float,
        *,
        stamp_ns: int,
        now_ns: int,
        enable_pressed: bool | None = None,
    ) -> JoystickCommand:
        """Shape one joystick sample; never raises for bad data.

        Args:
            forward_axis: raw forward deflection in [-1, 1] (+ = push forward).
            lateral_axis: raw lateral deflection in [-1, 1] (+ = left).
            stamp_ns: the sample's stamp (integer ns).
            now_ns: the present time (integer ns) for the staleness check.
            enable_pressed: the enable button's state, if the device has one.
        """
        params = self._params
        # What the values say comes first: a broken device is the finding whether or not its
        # sample also came late (on a loaded machine a fault's samples arrive stale).
        forward_raw, lateral_raw = 0.0, 0.0
        problem: Rejection | None
        try:
            forward_raw, lateral_raw = float(forward_axis), float(lateral_axis)
        except (TypeError, ValueError):
            problem = Rejection(RejectionKind.MALFORMED, "axes must be numbers, got "
                                f"{(forward_axis, lateral_axis)!r}")
        else:
            problem = None
            if not (math.isfinite(forward_raw) and math.isfinite(lateral_raw)):
                problem = Rejection(RejectionKind.NON_FINITE, "non-finite axis in "
                                    f"{(forward_raw, lateral_raw)!r}")
            elif max(abs(forward_raw), abs(lateral_raw)) > JOY_AXIS_PLAUSIBLE_LIMIT:
                # sensor_msgs/Joy axes are in [-1, 1]: far beyond, the device is broken,
                # not pushed hard, and clipping would turn it into full deflection.
                problem = Rejection(
                    RejectionKind.IMPLAUSIBLE,
                    f"implausible axis in {(forward_raw, lateral_raw)!r}: beyond "
                    f"+-{JOY_AXIS_PLAUSIBLE_LIMIT:g}")
        problem = problem or _stamp_problem(
            stamp_ns, now_ns, self._last_ns, params.max_age_s, params.future_tolerance_s
        )
        stamp = int(stamp_ns) if isinstance(stamp_ns, numbers.Integral) else -1
        if problem is not None:
            self._neutral.reset()
            return JoystickCommand(False, problem.text, stamp, 0.0, 0.0, _STOPPED, False, False,
                                   rejection=problem.kind)
        self._last_ns = stamp
        raw = (min(max(float(forward_raw), -1.0), 1.0), min(max(float(lateral_raw), -1.0), 1.0))
        dead = params.deadzone
        if self._shape is DeadzoneShape.RADIAL:
            is_inside = math.hypot(raw[0], raw[1]) <= dead
        else:
            is_inside = abs(raw[0]) <= dead and abs(raw[1]) <= dead
        is_neutral = self._neutral.update(stamp, is_inside)
        filtered = self._filter.update(stamp, raw)
        forward, lateral = apply_deadzone(
            float(filtered[0]), float(filtered[1]), deadzone=dead, shape=self._shape
        )
        is_enabled = (not params.require_enable_button) or enable_pressed is True
        if not is_enabled:
            return JoystickCommand(
                True, "enable button not pressed", stamp, 0.0, 0.0, _STOPPED, False, is_neutral
            )
        motion = joystick_motion(forward, lateral, elastic_threshold=0.0)
        return JoystickCommand(True, "", stamp, forward, lateral, motion, True, is_neutral)


def wrench_to_base(
    wrench_in_sensor: npt.ArrayLike, *, sensor_yaw_rad: float, sensor_position_m: npt.ArrayLike
) -> FloatArray:
    """Move a planar wrench from the sensor frame to the base frame's origin.

    Args:
        wrench_in_sensor: ``(f_x_n, f_y_n, torque_z_nm)`` in the sensor frame, torque about
            the sensor origin.
        sensor_yaw_rad: yaw of the sensor frame in the base frame (rad).
        sensor_position_m: sensor origin ``(x, y)`` in the base frame (m).

    Returns:
        ``(f_x_n, f_y_n, torque_z_nm)`` in the base frame, torque about the base origin M:
        ``f_b = R f_s`` and ``tau_b = tau_s + p x f_b``.
    """
    force_x, force_y, torque = np.asarray(wrench_in_sensor, dtype=float).reshape(3).tolist()
    position_x, position_y = np.asarray(sensor_position_m, dtype=float).reshape(2).tolist()
    return np.array(_wrench_to_base_floats((force_x, force_y, torque), sensor_yaw_rad,
                                           (position_x, position_y)))


def _wrench_to_base_floats(wrench: tuple[float, float, float], sensor_yaw_rad: float,
                           sensor_position_m: tuple[float, float]
                           ) -> tuple[float, float, float]:
    """:func:`wrench_to_base` on plain floats."""
    cos_y, sin_y = math.cos(sensor_yaw_rad), math.sin(sensor_yaw_rad)
    force_x = cos_y * wrench[0] - sin_y * wrench[1]
    force_y = sin_y * wrench[0] + cos_y * wrench[1]
    torque = wrench[2] + sensor_position_m[0] * force_y - sensor_position_m[1] * force_x
    return force_x, force_y, torque


@parameter_schema
class WrenchShaperParameters:
    """Mounting, tare, filter, deadband and sample checks for the handle F/T sensor."""

    sensor_position_m: tuple = parameter(
        (-1.1, 0.0), unit="m", description="Sensor origin (x, y) in the base frame."
    )
    sensor_yaw_rad: float = parameter(
        0.0, unit="rad", description="Yaw of the sensor frame relative to the base frame."
    )
    handle_position_m: tuple = parameter(
        (-1.1, 0.0), unit="m",
        description="Handle point (x, y) in the base frame: the output torque is about it.",
    )
    hands_off_force_n: float = parameter(
        4.0, unit="N", minimum=0.0, exclusive_minimum=True,
        description="Tared force (raw and filtered) below which the handle counts as untouched.",
    )
    hands_off_torque_nm: float = parameter(
        0.4, unit="N*m", minimum=0.0, exclusive_minimum=True,
        description="Tared torque (raw and filtered) below which the handle counts as "
        "untouched.",
    )
    hands_off_hold_s: float = parameter(
        0.5, unit="s", minimum=0.0, exclusive_minimum=True,
        description="Hands-off time before taring (the tare moves toward the mean over this "
        "window) and before the input counts as neutral.",
    )
    max_tare_drift_force_n_per_s: float = parameter(
        0.05, unit="N/s", minimum=0.0, exclusive_minimum=True,
        description="Fastest sensor force drift a re-tare follows: after the first tare the "
        "bias moves by at most this times the time since the last tare, per axis (a hand "
        "creeping onto the handle below the hands-off threshold is not tared away).",
    )
    max_tare_drift_torque_nm_per_s: float = parameter(
        0.005, unit="N*m/s", minimum=0.0, exclusive_minimum=True,
        description="Fastest sensor torque drift a re-tare follows (as the force's).",
    )
    filter_kind: FilterKind = parameter(
        FilterKind.BUTTERWORTH_2,
        description="Low-pass applied to the sensor wrench.",
    )
    filter_cutoff_hz: float = parameter(
        5.0, unit="Hz", minimum=0.0, exclusive_minimum=True,
        description="Cutoff of the wrench low-pass.",
    )
    force_deadband_n: float = parameter(
        2.0, unit="N", minimum=0.0,
        description="Force readings (per axis, or the magnitude if radial) up to this give "
        "no input.",
    )
    torque_deadband_nm: float = parameter(
        0.2, unit="N*m", minimum=0.0,
        description="Torque readings up to this give no input.",
    )
    deadband_shape: DeadzoneShape = parameter(
        DeadzoneShape.PER_AXIS_PASS,
        description="per_axis_pass: each force axis and the torque zeroed inside the "
        "deadband, unchanged outside (the 5 N elastic threshold is then 5 N applied, and "
        "the lateral force does not depend on the forward push); per_axis: reduced by it "
        "per axis; radial: the force magnitude reduced by it (the old shaping).",
    )
    sensor_force_range_n: float = parameter(
        150.0, unit="N", minimum=0.0, exclusive_minimum=True,
        description="Sensor force range per axis; readings at it are saturated.",
    )
    sensor_torque_range_nm: float = parameter(
        15.0, unit="N*m", minimum=0.0, exclusive_minimum=True,
        description="Sensor torque range; readings at it are saturated.",
    )
    saturation_margin: float = parameter(
        0.01, minimum=0.0, maximum=0.5,
        description="A reading within this fraction of the range counts as saturated.",
    )
    max_age_s: float = parameter(
        0.1, unit="s", minimum=0.0, exclusive_minimum=True,
        description="Older samples are rejected as stale.",
    )
    future_tolerance_s: float = parameter(
        0.02, unit="s", minimum=0.0,
        description="Samples stamped further ahead of now are rejected.",
    )

    def __post_init__(self) -> None:
        for name in ("sensor_position_m", "handle_position_m"):
            if len(getattr(self, name)) != 2:
                raise ValueError(
                    f"WrenchShaperParameters.{name} must be (x, y), got "
                    f"{getattr(self, name)!r}"
                )


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class ShapedWrench:
    """One shaped handle wrench sample.

    Attributes:
        ok: False when the sample must not drive the vehicle: rejected (non-finite, stale,
            future, out of order: state untouched), saturated, or not yet tared.
        reason: why, or '' when ok.
        stamp_ns: the sample's stamp (ns).
        rejection: the kind of refusal for rejected data, else None (saturated and not yet
            tared samples are states of the sensor, not refused data).
        wrench_in_base: ``(f_x_n, f_y_n, torque_z_nm)``, tared, filtered and deadbanded, in
            the base frame with the torque about the handle point (UserIntent.torque_z: the
            person's twist of the handle, not the moment r x F of a lateral push about M;
            zero when not ok).
        is_hands_off: the tared wrench, raw and filtered, is below the hands-off thresholds.
        is_neutral: hands off for ``hands_off_hold_s`` and tared (start-up safety).
        is_tared: a bias has been measured.
        is_saturated: the raw reading reached the sensor range on some axis.
        bias_in_sensor: the present bias estimate (sensor frame).
    """

    ok: bool
    reason: str
    stamp_ns: int
    wrench_in_base: FloatArray
    is_hands_off: bool
    is_neutral: bool
    is_tared: bool
    is_saturated: bool
    bias_in_sensor: FloatArray
    rejection: RejectionKind | None = None


def _window_mean(samples: list[tuple[float, ...]]) -> FloatArray:
    """``np.mean(samples, axis=0)`` summed in plain floats in numpy's order (row after row
    down the axis), so the same bits without building a (K, 3) array every sample."""
    totals = list(samples[0])
    for sample in samples[1:]:
        for axis, value in enumerate(sample):
            totals[axis] += value
    return np.array([total / len(samples) for total in totals])


class WrenchShaper:
    """Handle F/T sensor samples to a tared, filtered wrench in the base frame.

    Order per sample: checks, saturation test on the raw reading, low-pass of the raw
    reading, bias subtraction (the filter has unit DC gain, so filtering before the tare
    equals filtering after it and a new tare causes no transient), hands-off test, tare
    update, deadband in the sensor frame (so a dead force adds no r x F torque), transform.

    Tare rule: while hands-off has held for ``hands_off_hold_s``, the bias moves toward the
    mean raw reading over the last ``hands_off_hold_s``; the window is discarded as soon as
    the wrench exceeds a threshold or a sample saturates, so the bias is never taken under
    load. The first tare takes the mean as it is (the bias starts at zero). Every later one
    moves the bias, per axis, by at most ``max_tare_drift_force_n_per_s`` (N/s; the torque's
    ``max_tare_drift_torque_nm_per_s``) times the time since the previous tare.

    Why a rate bound: hands-off is only "below 4 N", so a hand that leans in slowly stays
    hands-off until it pushes 4 N, and a tare that took the window mean unbounded followed
    it (the mean lags a ramp of r N/s by r/4 N over the 0.5 s window: any push slower than
    16 N/s was absorbed and elasticity never started). Nothing in the reading alone tells
    such a hand from sensor drift (thermal, creep), but their rates are far apart: drift
    builds over minutes, a person leaning in adds a newton or more per second. Bounded at
    0.05 N/s (3 N a minute), a ramp of r N/s from hands-off is absorbed by at most
    0.05 * 4 / (r - 0.05) N before it leaves hands-off (0.1 N at 2 N/s, 0.2 N at 1 N/s),
    while drift up to 0.05 N/s is still followed. A steadiness test on the window instead
    would still take a hand that rests still below 4 N at once (this bound takes it no
    faster than drift); a freeze while the vehicle moves would need the controller's state
    here and would not cover a push from standstill.
    """

    def __init__(self, params: WrenchShaperParameters | None = None):
        self._params = params or WrenchShaperParameters()
        self._filter = LowPassFilter(
            FilterKind(self._params.filter_kind), self._params.filter_cutoff_hz, size=3
        )
        self._hands_off = NeutralDetector(self._params.hands_off_hold_s)
        self._window: collections.deque[tuple[int, tuple[float, ...]]] = collections.deque()
        self._bias = np.zeros(3)
        self._is_tared = False
        self._tared_ns = 0
        self._last_ns: int | None = None

    @property
    def bias_in_sensor(self) -> FloatArray:
        """The present bias estimate ``(f_x_n, f_y_n, torque_z_nm)`` (sensor frame)."""
        return self._bias.copy()

    @property
    def is_tared(self) -> bool:
        """True once a bias has been measured."""
        return self._is_tared

    def _rejected(self, problem: Rejection, stamp: int) -> ShapedWrench:
        return ShapedWrench(
            ok=False,
            reason=problem.text,
            rejection=problem.kind,
            stamp_ns=stamp,
            wrench_in_base=np.zeros(3),
            is_hands_off=False,
            is_neutral=False,
            is_tared=self._is_tared,
            is_saturated=False,
            bias_in_sensor=self._bias.copy(),
        )

    def _retare(self, window_mean: FloatArray, stamp_ns: int) -> None:
        """Move the bias toward the hands-off window's mean, at the drift-rate bound."""
        if self._is_tared:
            params = self._params
            elapsed_s = max(stamp_ns - self._tared_ns, 0) / NS_PER_S
            reaches = (elapsed_s * params.max_tare_drift_force_n_per_s,
                       elapsed_s * params.max_tare_drift_force_n_per_s,
                       elapsed_s * params.max_tare_drift_torque_nm_per_s)
            window_mean = np.array([
                bias + min(max(mean - bias, -reach), reach)
                for mean, bias, reach in zip(window_mean.tolist(), self._bias.tolist(), reaches)
            ])
        self._bias = window_mean
        self._is_tared = True
        self._tared_ns = stamp_ns

    def _deadband(self, wrench: FloatArray) -> FloatArray:
        params = self._params
        shape = DeadzoneShape(params.deadband_shape)
        if shape is not DeadzoneShape.RADIAL:
            limits = (params.force_deadband_n, params.force_deadband_n,
                      params.torque_deadband_nm)
            out = []
            for value, limit in zip(wrench.tolist(), limits):
                if abs(value) <= limit:
                    out.append(0.0)
                elif shape is DeadzoneShape.PER_AXIS_PASS:
                    out.append(value)
                else:
                    out.append(math.copysign(abs(value) - limit, value))
            return np.array(out)
        force = wrench[:2]
        magnitude = float(np.hypot(force[0], force[1]))
        if magnitude <= params.force_deadband_n:
            force = np.zeros(2)
        else:
            force = force * (magnitude - params.force_deadband_n) / magnitude
        torque = float(wrench[2])
        if abs(torque) <= params.torque_deadband_nm:
            torque = 0.0
        else:
            torque = math.copysign(abs(torque) - params.torque_deadband_nm, torque)
        return np.array([force[0], force[1], torque])

    def update(
        self, wrench_in_sensor: npt.ArrayLike, *, stamp_ns: int, now_ns: int
    ) -> ShapedWrench:
        """Shape one sensor sample; never raises for bad data.

        Args:
            wrench_in_sensor: raw ``(f_x_n, f_y_n, torque_z_nm)`` in the sensor frame.
            stamp_ns: the sample's stamp (integer ns).
            now_ns: the present time (integer ns) for the staleness checks.
        """
        params = self._params
        # What the values say comes first (as for the joystick).
        raw = np.zeros(3)
        problem: Rejection | None = None
        try:
            raw = np.asarray(wrench_in_sensor, dtype=float).reshape(3)
        except (TypeError, ValueError):
            problem = Rejection(RejectionKind.MALFORMED,
                                f"wrench must be three numbers, got {wrench_in_sensor!r}")
        else:
            if not all(math.isfinite(value) for value in raw.tolist()):
                problem = Rejection(RejectionKind.NON_FINITE,
                                    f"non-finite wrench {raw.tolist()!r}")
        problem = problem or _stamp_problem(
            stamp_ns, now_ns, self._last_ns, params.max_age_s, params.future_tolerance_s
        )
        stamp = int(stamp_ns) if isinstance(stamp_ns, numbers.Integral) else -1
        if problem is not None:
            return self._rejected(problem, stamp)
        self._last_ns = stamp
        # Per-axis checks in plain floats (three values a sample; numpy costs more).
        limits = (params.sensor_force_range_n, params.sensor_force_range_n,
                  params.sensor_torque_range_nm)
        raw_floats = raw.tolist()
        saturated_axes = [abs(value) >= limit * (1.0 - params.saturation_margin)
                          for value, limit in zip(raw_floats, limits)]
        is_saturated = any(saturated_axes)
        # A sensor measures nothing beyond its range: clip what enters the filter, so a
        # corrupt reading (1e300) cannot linger in its state past the saturated sample.
        clipped = tuple(min(max(value, -limit), limit)
                        for value, limit in zip(raw_floats, limits))
        raw = np.array(clipped)
        filtered = self._filter.update(stamp, raw)
        # Hands off needs both the filtered and the raw tared wrench below the thresholds:
        # the filter lags the onset of a push, and raw samples of a push must never enter
        # the tare window.
        bias = self._bias.tolist()
        filtered_floats = filtered.tolist()
        is_hands_off = not is_saturated and all(
            math.hypot(tared[0], tared[1]) < params.hands_off_force_n
            and abs(tared[2]) < params.hands_off_torque_nm
            for tared in ([value - offset for value, offset in zip(filtered_floats, bias)],
                          [value - offset for value, offset in zip(clipped, bias)])
        )
        is_held = self._hands_off.update(stamp, is_hands_off)
        if is_hands_off:
            self._window.append((stamp, clipped))
            oldest = stamp - round(params.hands_off_hold_s * NS_PER_S)
            while self._window and self._window[0][0] < oldest:
                self._window.popleft()
            if is_held:
                self._retare(_window_mean([sample for _, sample in self._window]), stamp)
        else:
            self._window.clear()
        is_neutral = is_held and self._is_tared
        # Torque about the handle: move the wrench by the sensor's offset from the handle.
        offset = (float(params.sensor_position_m[0]) - float(params.handle_position_m[0]),
                  float(params.sensor_position_m[1]) - float(params.handle_position_m[1]))
        dead_x, dead_y, dead_z = self._deadband(filtered - self._bias).tolist()
        shaped = np.array(_wrench_to_base_floats((dead_x, dead_y, dead_z),
                                                 params.sensor_yaw_rad, offset))
        reason = ""
        if is_saturated:
            names = [name for name, hit in zip(("f_x", "f_y", "torque_z"), saturated_axes) if hit]
            reason = f"saturated: {', '.join(names)} at the sensor range"
        elif not self._is_tared:
            reason = f"not tared yet: keep hands off the handle for {params.hands_off_hold_s:g} s"
        ok = not reason
        return ShapedWrench(
            ok=ok,
            reason=reason,
            stamp_ns=stamp,
            wrench_in_base=shaped if ok else np.zeros(3),
            is_hands_off=is_hands_off,
            is_neutral=is_neutral,
            is_tared=self._is_tared,
            is_saturated=is_saturated,
            bias_in_sensor=self._bias.copy(),
        )
