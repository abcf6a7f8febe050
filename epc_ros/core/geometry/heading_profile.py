"""A body heading given per waypoint, as a C2 function of arc length along the path.

A waypoint path may carry one world-frame heading per waypoint (``headings_rad`` in its
spec: the way a carried car door should face at each point). The Scooter's orientation law
needs the wanted heading theta_w(s) and its first two derivatives in s (its reference terms
are theta_d' and theta_d''), so the headings become a cubic spline in s through the
waypoints' arc lengths s_i:

* unwrapped first: between consecutive waypoints the heading turns the short way (a change
  of nearly 180 degrees is ambiguous and refused: add a waypoint between);
* open paths: natural end conditions (theta_w'' = 0 at both ends); before the start and past
  the end, where the path runs on as a straight line, the heading holds its end value
  (theta_w' = theta_w'' = 0);
* closed paths: periodic in s with the loop length L, after taking out the whole turns the
  headings make around the loop (theta_w(s + L) = theta_w(s) + 2 pi k), so theta_w, theta_w'
  and theta_w'' are continuous across the closing waypoint.

A cubic spline with these end conditions is C2 (theta_w'' continuous), which is what a
continuous reference u_theta needs; theta_w''' jumps at the waypoints.

The path-relative reference the law uses is then theta_d(s) = theta_w(s) - theta_c(s), with
c_d = theta_w' - c_c and g_d = theta_w'' - g_c (``scooter_control.WaypointOrientation``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["HeadingProfile", "HeadingProfileError", "MAX_HEADING_STEP_RAD"]

FloatArray = npt.NDArray[np.float64]

MAX_HEADING_STEP_RAD = 0.95 * math.pi
"""Largest heading change between consecutive waypoints (rad): near pi the short way is
ambiguous (a rounding decides which way the body turns)."""


class HeadingProfileError(ValueError):
    """Headings that cannot make a profile; ``index`` is the culprit waypoint (or None)."""

    def __init__(self, message: str, *, index: int | None = None) -> None:
        super().__init__(message)
        self.index = index


class HeadingProfile:
    """theta_w(s): the wanted world heading (rad) along a path, with its derivatives in s."""

    def __init__(self, arc_lengths_m: Sequence[float], headings_rad: Sequence[float], *,
                 closed: bool, length_m: float) -> None:
        """Args:
            arc_lengths_m: s_i of each waypoint (m), strictly increasing from 0.
            headings_rad: the world heading wanted at each waypoint (rad, any 2 pi branch).
            closed: a loop (periodic in s with ``length_m``); else open.
            length_m: the path's length L (m); a closed path's last waypoint is before L.

        Raises:
            HeadingProfileError: lengths differ, a heading is not finite, or consecutive
                headings (the last and first too, on a loop) differ by more than
                MAX_HEADING_STEP_RAD the short way.
        """
        from scipy.interpolate import CubicSpline  # deferred: scipy loads slowly

        s = np.asarray(arc_lengths_m, dtype=np.float64)
        given = np.asarray(headings_rad, dtype=np.float64)
        if given.shape != s.shape:
            raise HeadingProfileError(
                f"headings_rad must give one heading per waypoint: {len(given)} headings "
                f"for {len(s)} waypoints")
        bad = np.flatnonzero(~np.isfinite(given))
        if len(bad):
            raise HeadingProfileError(f"heading {bad[0]} must be finite, got {given[bad[0]]}",
                                      index=int(bad[0]))
        self._given = given.copy()
        self._closed = bool(closed)
        self._length = float(length_m)
        sequence = np.append(given, given[0]) if closed else given
        steps = np.angle(np.exp(1j * np.diff(sequence)))  # the short way, in (-pi, pi]
        sharp = np.flatnonzero(np.abs(steps) > MAX_HEADING_STEP_RAD)
        if len(sharp):
            i = int(sharp[0])
            j = (i + 1) % len(given)
            raise HeadingProfileError(
                f"headings {i} and {j} differ by {math.degrees(abs(steps[i])):.0f}° (at most "
                f"{math.degrees(MAX_HEADING_STEP_RAD):.0f}° between waypoints, where the "
                f"short way is clear): add a waypoint between them", index=j)
        unwrapped = given[0] + np.concatenate([[0.0], np.cumsum(steps)])
        if closed:
            knots = np.append(s, self._length)
            # Whole turns around the loop, a multiple of 2 pi: taken out as a ramp so the
            # rest is periodic.
            self._turn_rate = float(unwrapped[-1] - unwrapped[0]) / self._length
            values = unwrapped - self._turn_rate * knots
            values[-1] = values[0]
            spline = CubicSpline(knots, values, bc_type="periodic")
        else:
            knots = s
            self._turn_rate = 0.0
            spline = CubicSpline(knots, unwrapped, bc_type="natural")
        self._knots = knots
        self._knot_list = knots.tolist()
        # Held beyond an open path's ends: the headings as given there, not the end piece's
        # polynomial at its end (which rounds: -5.6e-17 for a 0 heading under scipy 1.11).
        self._end_headings = (float(unwrapped[0]), float(unwrapped[-1]))
        # Ascending-power coefficients per piece: theta = sum a_p (s - s_j)^p.
        self._coefficients = spline.c[::-1].T.copy()  # (pieces, 4)
        self._pieces = [tuple(row) for row in self._coefficients.tolist()]

    @property
    def headings_rad(self) -> FloatArray:
        """The headings as given, one per waypoint (rad; a copy)."""
        return self._given.copy()

    def evaluate(self, s_m: float | FloatArray) -> tuple[Any, Any, Any]:
        """(theta_w in rad, theta_w' in rad/m, theta_w'' in rad/m^2) at arc length ``s_m``
        (m; a float, or an array of them). theta_w is unwrapped (continuous in s)."""
        if isinstance(s_m, (float, int)) and not isinstance(s_m, bool):
            return self._evaluate_scalar(float(s_m))
        s = np.asarray(s_m, dtype=np.float64)
        local, outside, laps = self._reduce_array(s)
        j = np.clip(np.searchsorted(self._knots, local, side="right") - 1, 0,
                    len(self._pieces) - 1)
        t = local - self._knots[j]
        a = self._coefficients[j]
        theta = a[..., 0] + t * (a[..., 1] + t * (a[..., 2] + t * a[..., 3]))
        rate = a[..., 1] + t * (2.0 * a[..., 2] + 3.0 * t * a[..., 3])
        curvature = 2.0 * a[..., 2] + 6.0 * t * a[..., 3]
        if self._closed:
            theta = theta + self._turn_rate * (local + laps * self._length)
            rate = rate + self._turn_rate
        else:
            first, last = self._end_headings
            theta = np.where(s < self._knots[0], first, np.where(s > self._knots[-1], last,
                                                                   theta))
            rate = np.where(outside, 0.0, rate)
            curvature = np.where(outside, 0.0, curvature)
        return theta, rate, curvature

    def _reduce_array(self, s: FloatArray) -> tuple[FloatArray, npt.NDArray[np.bool_],
                                                    FloatArray]:
        if self._closed:
            laps = np.floor(s / self._length)
            return s - laps * self._length, np.zeros(s.shape, dtype=bool), laps
        local = np.clip(s, self._knots[0], self._knots[-1])
        return local, local != s, np.zeros(s.shape)

    def _evaluate_scalar(self, s: float) -> tuple[float, float, float]:
        """``evaluate`` for one float (numpy's overhead per call exceeds the arithmetic)."""
        knots = self._knot_list
        laps = 0.0
        if self._closed:
            laps = math.floor(s / self._length)
            local = s - laps * self._length
        elif s < knots[0]:
            return self._end_headings[0], 0.0, 0.0
        elif s > knots[-1]:
            return self._end_headings[1], 0.0, 0.0
        else:
            local = s
        j = min(max(bisect.bisect_right(knots, local) - 1, 0), len(self._pieces) - 1)
        a0, a1, a2, a3 = self._pieces[j]
        t = local - knots[j]
        theta = a0 + t * (a1 + t * (a2 + t * a3))
        rate = a1 + t * (2.0 * a2 + 3.0 * t * a3)
        curvature = 2.0 * a2 + 6.0 * t * a3
        if self._closed:
            return (theta + self._turn_rate * (local + laps * self._length),
                    rate + self._turn_rate, curvature)
        return theta, rate, curvature
