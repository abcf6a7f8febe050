"""A scripted stand-in for the person: forward push, lateral pushes past obstacles, tremor.

The script is positional where it matters: a lateral push starts and ends at arc lengths
along the guiding path (where the obstacle is), ramped in and out with a raised cosine so
the input is smooth, as a person's is. Tremor is a sum of sinusoids near 10 Hz (the band
thesis chapter 6 analyses) with phases drawn from a seeded generator, so runs repeat.
Inputs are in the device's units: joystick axes in [-1, 1], or newtons / newton-metres.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from epc_ros.core.sim.operator_behaviour import StopReaction

__all__ = ["LateralPush", "OperatorScript", "OperatorInput", "operator_input"]


@dataclasses.dataclass(frozen=True, slots=True)
class LateralPush:
    """A push normal to the vehicle, held between two arc lengths along the guiding path.

    Attributes:
        start_s_m: arc length where the push starts rising (m).
        end_s_m: arc length where it has fallen back to zero (m).
        magnitude: peak lateral input, + = left (input units).
        ramp_m: length of the raised-cosine rise and fall (m).
        torque: peak yaw torque applied with the push (N*m; Scooter), + = CCW.
    """

    start_s_m: float
    end_s_m: float
    magnitude: float
    ramp_m: float = 0.5
    torque: float = 0.0

    def __post_init__(self) -> None:
        for name in ("start_s_m", "end_s_m", "magnitude", "ramp_m", "torque"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"LateralPush.{name} must be finite, got {getattr(self, name)!r}")
        if self.ramp_m <= 0.0:
            raise ValueError(f"LateralPush.ramp_m must be > 0, got {self.ramp_m!r}")
        if self.end_s_m - self.start_s_m < 2.0 * self.ramp_m:
            raise ValueError(
                f"LateralPush from s={self.start_s_m} to s={self.end_s_m} m is shorter than its "
                f"two ramps of {self.ramp_m} m")

    def envelope(self, s_m):
        """0..1: how much of the push acts at arc length s (m; raised-cosine edges); a float
        for a float s, else an array (numpy's cost per call would dwarf one sample's
        arithmetic, and the operator is sampled every step)."""
        if isinstance(s_m, float):
            rise = min(max((s_m - self.start_s_m) / self.ramp_m, 0.0), 1.0)
            fall = min(max((self.end_s_m - s_m) / self.ramp_m, 0.0), 1.0)
            return 0.5 - 0.5 * math.cos(math.pi * (rise if rise <= fall else fall))
        s = np.asarray(s_m, dtype=float)
        rise = np.clip((s - self.start_s_m) / self.ramp_m, 0.0, 1.0)
        fall = np.clip((self.end_s_m - s) / self.ramp_m, 0.0, 1.0)
        edge = np.minimum(rise, fall)
        return 0.5 - 0.5 * np.cos(math.pi * edge)


@dataclasses.dataclass(frozen=True, slots=True)
class OperatorScript:
    """What the simulated person does.

    Attributes:
        forward_input: steady forward input (joystick axis, or push force in N).
        pushes: lateral pushes, by arc length.
        start_delay_s: hands off (zero input) for this long first (start-up neutrality).
        stop_time_s: input returns to zero from this time on (None: never).
        tremor_amplitude: amplitude of the tremor on both axes (input units).
        tremor_frequency_hz: centre frequency of the tremor.
        seed: seeds the tremor's phases.
        stop_reaction: what the person does when the vehicle stops under them
            (``operator_behaviour.StopReaction``; None: they hold on, as a script does).
    """

    forward_input: float = 1.0
    pushes: tuple[LateralPush, ...] = ()
    start_delay_s: float = 0.0
    stop_time_s: float | None = None
    tremor_amplitude: float = 0.0
    tremor_frequency_hz: float = 10.0
    seed: int = 0
    stop_reaction: StopReaction | None = None

    def __post_init__(self) -> None:
        for name in ("forward_input", "start_delay_s", "tremor_amplitude", "tremor_frequency_hz"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"OperatorScript.{name} must be finite")
        if self.start_delay_s < 0.0 or self.tremor_amplitude < 0.0:
            raise ValueError("OperatorScript.start_delay_s and tremor_amplitude must be >= 0")
        if self.tremor_frequency_hz <= 0.0:
            raise ValueError("OperatorScript.tremor_frequency_hz must be > 0")
        object.__setattr__(self, "pushes", tuple(self.pushes))


@dataclasses.dataclass(frozen=True, slots=True)
class OperatorInput:
    """The person's input at one instant, in the base frame (input units)."""

    forward: np.ndarray | float
    lateral: np.ndarray | float
    torque: np.ndarray | float


@functools.lru_cache(maxsize=64)
def _tremor_components(seed: int, axis: int) -> tuple[tuple[float, float], ...]:
    """(frequency factor, phase rad) of the tremor's three sinusoids on one axis, drawn from
    the seeded generator (once per seed and axis, not per sample)."""
    rng = np.random.default_rng(seed + 7919 * axis)
    factors = 1.0 + 0.15 * rng.standard_normal(3)
    phases = rng.uniform(0.0, 2.0 * math.pi, 3)
    return tuple(zip(factors.tolist(), phases.tolist()))


def _tremor(script: OperatorScript, time_s, axis: int):
    """The tremor on one axis at time t (s; a float for a float t, else an array)."""
    if script.tremor_amplitude == 0.0:
        return 0.0
    components = _tremor_components(script.seed, axis)
    if isinstance(time_s, float):
        total = sum(math.sin(2.0 * math.pi * script.tremor_frequency_hz * f * time_s + p)
                    for f, p in components)
        return script.tremor_amplitude * total / 3.0
    t = np.asarray(time_s, dtype=float)
    total = sum(np.sin(2.0 * math.pi * script.tremor_frequency_hz * f * t + p)
                for f, p in components)
    return script.tremor_amplitude * total / 3.0


def operator_input(script: OperatorScript, time_s, s_m) -> OperatorInput:
    """The scripted input at time t (s) with the vehicle at arc length s (m): floats for
    float t and s (:func:`_operator_input_float`), else arrays of their broadcast shape."""
    if isinstance(time_s, float) and isinstance(s_m, float):
        return _operator_input_float(script, time_s, s_m)
    t = np.asarray(time_s, dtype=float)
    active = (t >= script.start_delay_s) & (
        True if script.stop_time_s is None else t < script.stop_time_s)
    lateral = np.zeros(np.broadcast(t, np.asarray(s_m)).shape)
    torque = np.zeros_like(lateral)
    for push in script.pushes:
        envelope = push.envelope(s_m)
        lateral = lateral + push.magnitude * envelope
        torque = torque + push.torque * envelope
    forward = np.where(active, script.forward_input + _tremor(script, t, 0), 0.0)
    lateral = np.where(active, lateral + _tremor(script, t, 1), 0.0)
    torque = np.where(active, torque, 0.0)

    def out(value):
        return float(value) if np.ndim(value) == 0 else value

    return OperatorInput(forward=out(forward), lateral=out(lateral), torque=out(torque))


def _operator_input_float(script: OperatorScript, time_s: float, s_m: float) -> OperatorInput:
    """:func:`operator_input` of one instant in plain floats (its per-step caller, the
    simulated operator, would spend ~50 us a sample in numpy's per-call overhead);
    test_operator_model ties it to the array form."""
    active = time_s >= script.start_delay_s and (
        script.stop_time_s is None or time_s < script.stop_time_s)
    if not active:
        return OperatorInput(forward=0.0, lateral=0.0, torque=0.0)
    lateral = torque = 0.0
    for push in script.pushes:
        envelope = push.envelope(s_m)
        lateral = lateral + push.magnitude * envelope
        torque = torque + push.torque * envelope
    return OperatorInput(forward=script.forward_input + _tremor(script, time_s, 0),
                         lateral=lateral + _tremor(script, time_s, 1), torque=torque)
