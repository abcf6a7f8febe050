"""How the simulated person pushes the Scooter and holds the joystick; where along the path;
what they do when the vehicle stops under them.

The passive Scooter has no speed controller: a constant push larger than its rolling
resistance would accelerate it without bound. A walking person regulates their pace, so
the forward push is the script's force (a feed-forward about equal to the rolling
resistance) plus a proportional correction toward a walking speed, clipped to what a
person pushes (never pulling back: a person walking behind a Scooter lets it roll out).
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["WalkingPace", "forward_push_force_n", "joystick_axes", "ArcLengthTracker",
           "StopReaction", "StopWatcher"]


def _require_positive(settings) -> None:
    """Every field of a settings dataclass a finite number > 0, else ValueError naming it."""
    for field in dataclasses.fields(settings):
        value = getattr(settings, field.name)
        name = f"{type(settings).__name__}.{field.name}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be a number, got {value!r}")
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclasses.dataclass(frozen=True, slots=True)
class WalkingPace:
    """The pace a person pushing the Scooter keeps.

    Attributes:
        speed_mps: the walking speed the person aims for (m/s).
        gain_n_per_mps: extra push per m/s below that speed (N*s/m).
        max_force_n: the largest forward push (N).
    """

    speed_mps: float = 0.65
    gain_n_per_mps: float = 40.0
    max_force_n: float = 40.0

    def __post_init__(self) -> None:
        _require_positive(self)


def forward_push_force_n(pace: WalkingPace, scripted_force_n: float, speed_mps: float) -> float:
    """The forward handle force of a person walking at ``pace``.

    Args:
        pace: the walking pace.
        scripted_force_n: the script's forward input at this instant (N); 0 means hands
            off (start delay, after the stop time), and the push is then 0 too.
        speed_mps: the Scooter's present walking speed (m/s): the speed of M along its
            motion, |v_M|, not the base-x component (a Scooter rolling sideways is not slow).

    Returns:
        The push (N, base x), in ``[0, max_force_n]``.

    Raises:
        ValueError: a non-finite input.
    """
    if not (math.isfinite(scripted_force_n) and math.isfinite(speed_mps)):
        raise ValueError(
            f"push inputs must be finite, got force {scripted_force_n!r} N, "
            f"speed {speed_mps!r} m/s")
    if scripted_force_n == 0.0:
        return 0.0
    force = scripted_force_n + pace.gain_n_per_mps * (pace.speed_mps - speed_mps)
    return min(max(force, 0.0), pace.max_force_n)


def joystick_axes(forward: float, lateral: float) -> tuple[float, float]:
    """The operator input as joystick axes ``(lateral, forward)``, each clipped to [-1, 1].

    Args:
        forward: forward input (+ = forward, joystick units).
        lateral: lateral input (+ = left, joystick units).
    """
    return min(max(lateral, -1.0), 1.0), min(max(forward, -1.0), 1.0)


class ArcLengthTracker:
    """Where the vehicle is along the path, projected with a warm start from the last answer.

    The first query (or one after :meth:`reset`) searches the whole path; later ones search
    near the previous arc length, so a figure-eight crossing or a closed path's lap does
    not make s jump.
    """

    def __init__(self, path) -> None:
        """Args: path: the guiding path (a ``path_geometry.GuidePath``)."""
        self._path = path
        self._s_m: float | None = None

    @property
    def s_m(self) -> float | None:
        """The last arc length (m), None before the first update."""
        return self._s_m

    def reset(self) -> None:
        """Forget the warm start."""
        self._s_m = None

    def update(self, x_m: float, y_m: float) -> float:
        """The arc length (m) of the path point nearest to (x_m, y_m) (path frame, m).

        Raises:
            ValueError: a non-finite coordinate.
        """
        projection = self._path.project(x_m, y_m, s_hint_m=self._s_m)
        self._s_m = float(projection.s_m)
        return self._s_m


@dataclasses.dataclass(frozen=True, slots=True)
class StopReaction:
    """What a person does when the vehicle stops although they push on: they notice, let go,
    and try again. The controller resumes after a safe stop only once the input has been
    neutral (as at start-up), so a script that never lets go leaves the vehicle stopped for
    good after any fault; a person does not.

    Attributes:
        notice_s: the vehicle has stood (true speed below ``stopped_speed_mps``) for this long
            while the script pushes: the person lets go (s, > 0).
        hold_s: hands off for this long, then the script's input again (s, > 0; longer than
            the input's neutral test takes: the Scooter's F/T input counts hands off as
            neutral after 0.5 s of filtered readings below its threshold).
        stopped_speed_mps: the speed below which the vehicle counts as standing (m/s, > 0).
    """

    notice_s: float = 0.5
    hold_s: float = 1.0
    stopped_speed_mps: float = 0.02

    def __post_init__(self) -> None:
        _require_positive(self)


class StopWatcher:
    """The person's side of :class:`StopReaction`, one ground-truth sample at a time.

    ``update`` returns whether the person's hands are off now. Times are the samples' stamps
    (s, sim time), so the graph's operator node and the in-process runner agree exactly.
    """

    def __init__(self, reaction: StopReaction) -> None:
        self.reaction = reaction
        self._standing_since_s: float | None = None
        self._hands_off_until_s: float | None = None
        self.releases = 0

    def update(self, time_s: float, speed_mps: float, *, pushing: bool) -> bool:
        """Args: time_s: the sample's stamp (s); speed_mps: the vehicle's true speed (m/s);
        pushing: the script asks for motion now (a non-zero input)."""
        if self._hands_off_until_s is not None:
            if time_s < self._hands_off_until_s:
                return True
            self._hands_off_until_s = None
        if not pushing or not speed_mps < self.reaction.stopped_speed_mps:
            self._standing_since_s = None
            return False
        if self._standing_since_s is None:
            self._standing_since_s = time_s
        if time_s - self._standing_since_s >= self.reaction.notice_s:
            self._standing_since_s = None
            self._hands_off_until_s = time_s + self.reaction.hold_s
            self.releases += 1
            return True
        return False
