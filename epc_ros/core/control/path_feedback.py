"""Feeling the path (thesis ch. 7): a joystick feedback intensity from the restoring effort.

The path pulls the vehicle back with the spring term (1 - alpha) k_p sat(y) of the elastic law
(u = -(1 - alpha) k_p sat(y) - ... ). Normalised by its largest value, k_p Y at the
saturation Y = ``max_restoring_deviation_m`` with alpha = 0, it is (1 - alpha) sat(|y|)/Y,
whatever k_p. The intensity sent to a rumble or force-feedback joystick is
    I = clip(gain (1 - alpha) max(min(|y|, Y) - dead_band, 0) / (Y - dead_band), 0, 1),
zero within ``dead_band_m`` of the path (so it is silent when guided on the path), then
rate-limited to ``max_rate_per_s`` in both directions (a step of y, e.g. a path switch, must
not kick the device). On a FAULT or STOPPED tick the target is 0.
"""

from __future__ import annotations

import math

from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.units import NS_PER_S

__all__ = ["PathFeedbackParameters", "restoring_intensity", "PathFeedback"]


@parameter_schema
class PathFeedbackParameters:
    """The joystick feedback that lets the person feel where the path is."""

    enabled: bool = parameter(
        False, read_only=True,
        description="publish sensor_msgs/JoyFeedbackArray on joy/set_feedback (the topic "
        "joy_linux_node forwards to a rumble or force-feedback device)",
    )
    gain: float = parameter(
        1.0, minimum=0.0, maximum=100.0,
        description="intensity at the spring's saturation with alpha = 0 (clipped at 1)",
    )
    dead_band_m: float = parameter(
        0.05, unit="m", minimum=0.0, maximum=5.0,
        description="|y| below which the feedback is silent; it rises from 0 beyond",
    )
    max_rate_per_s: float = parameter(
        2.0, unit="1/s", minimum=0.0, exclusive_minimum=True,
        description="largest change of the intensity per second, up or down",
    )


def restoring_intensity(lateral_m: float, alpha: float, *, saturation_m: float,
                        params: PathFeedbackParameters) -> float:
    """The unlimited intensity I of the module docstring, in [0, 1].

    Args:
        lateral_m: y (m). alpha: alpha_1 in [0, 1].
        saturation_m: Y, the law's max_restoring_deviation_m (m, > 0).
        params: gain and dead band.

    Raises:
        ValueError: Y not above the dead band (no range to rise over).
    """
    span = saturation_m - params.dead_band_m
    if not span > 0.0:
        raise ValueError(f"max_restoring_deviation_m ({saturation_m!r}) must exceed "
                         f"feedback.dead_band_m ({params.dead_band_m!r})")
    if not (math.isfinite(lateral_m) and math.isfinite(alpha)):
        return 0.0
    excess = max(min(abs(lateral_m), saturation_m) - params.dead_band_m, 0.0)
    value = params.gain * (1.0 - min(max(alpha, 0.0), 1.0)) * excess / span
    return min(max(value, 0.0), 1.0)


class PathFeedback:
    """The rate-limited intensity, one update per controller tick (state: the last value)."""

    def __init__(self, params: PathFeedbackParameters) -> None:
        self.params = params
        self.intensity = 0.0
        self._last_ns: int | None = None

    def update_from_tick(self, now_ns: int, *, is_moving: bool, lateral_m: float,
                         alpha: float, saturation_m: float) -> float:
        """:meth:`update` toward the restoring intensity of a tick (0 unless ``is_moving``:
        a FAULT or STOPPED tick)."""
        target = (restoring_intensity(lateral_m, alpha, saturation_m=saturation_m,
                                      params=self.params) if is_moving else 0.0)
        return self.update(now_ns, target)

    def update(self, now_ns: int, target: float) -> float:
        """Move toward ``target`` (in [0, 1]) by at most max_rate_per_s times the time since
        the last update; the first update, or one with time gone back, starts from 0."""
        if self._last_ns is None or now_ns < self._last_ns:
            elapsed_s = 0.0
            self.intensity = 0.0
        else:
            elapsed_s = (now_ns - self._last_ns) / NS_PER_S
        self._last_ns = now_ns
        step = self.params.max_rate_per_s * elapsed_s
        target = min(max(target, 0.0), 1.0)
        self.intensity = min(max(target, self.intensity - step), self.intensity + step)
        return self.intensity
