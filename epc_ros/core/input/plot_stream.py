"""The studio's live plot stream (pure): which fields the page may plot and a bounded buffer.

Every ElasticState (``/epc/state``) and ground-truth odometry (``/sim/ground_truth``) the studio
receives becomes one row ``[stamp_ns, value, ...]`` (the message's header stamp, sim time, as
an integer, so the page's values are matched to the graph's by stamp exactly); the studio
sends the rows gathered since its last state message (``state_rate_hz``). The buffer is
bounded: a page that falls behind loses the oldest rows, and they are counted, never the
studio's memory. Units are in the field names (m, rad, m/s, rad/s; alpha dimensionless;
``normal_input`` in the vehicle's input units, joystick or N).
"""

from __future__ import annotations

import collections
import math
from typing import Any

PlotRow = list[int | float | None]
"""``[stamp_ns, value, ...]``; a non-finite value is None."""

__all__ = ["PlotRow", "STATE_PLOT_FIELDS", "TRUTH_PLOT_FIELDS", "PlotBuffer", "state_row",
           "truth_row", "MAX_ROWS_BUFFERED"]

STATE_PLOT_FIELDS: tuple[tuple[str, str], ...] = (
    ("s_m", "s"), ("y_m", "y"), ("heading_error_rad", "heading_error"),
    ("orientation_error_rad", "orientation_error"), ("curvature_1pm", "curvature"),
    ("speed_mps", "speed"), ("alpha_translation", "alpha_translation"),
    ("alpha_rotation", "alpha_rotation"), ("normal_input", "normal_input"),
    ("torque_input_nm", "torque_input"), ("u_y_1pm", "u_y"), ("u_theta", "u_theta"),
    ("front_wheel_angle_rad", "front_wheel_angle"),
    ("curvature_command_1pm", "curvature_command"), ("turn_rate_rad_s", "turn_rate"),
    ("mode", "mode"),
)
"""(name the page shows, ElasticState field) of every plottable controller variable."""

TRUTH_PLOT_FIELDS: tuple[str, ...] = ("x_m", "y_m", "yaw_rad", "vx_mps", "vy_mps", "wz_rad_s")
"""The ground truth's plottable fields: pose in the odom frame, twist in the base frame."""

MAX_ROWS_BUFFERED = 500
"""Rows kept per source between two sends (10 s of a 50 Hz topic)."""


def _finite_or_none(value: float) -> float | None:
    """JSON has no NaN: a non-finite value is sent as null (a gap in the plot)."""
    value = float(value)
    return value if math.isfinite(value) else None


def state_row(stamp_ns: int, message: Any) -> PlotRow:
    """One ElasticState as ``[stamp_ns, *STATE_PLOT_FIELDS values]``."""
    return [int(stamp_ns), *(_finite_or_none(getattr(message, field))
                             for _, field in STATE_PLOT_FIELDS)]


def truth_row(stamp_ns: int, x_m: float, y_m: float, yaw_rad: float, vx_mps: float,
              vy_mps: float, wz_rad_s: float) -> PlotRow:
    """One ground-truth sample as ``[stamp_ns, *TRUTH_PLOT_FIELDS values]``."""
    return [int(stamp_ns), *(_finite_or_none(v) for v in (x_m, y_m, yaw_rad, vx_mps, vy_mps,
                                                          wz_rad_s))]


class PlotBuffer:
    """Rows gathered between sends, at most ``limit``; the oldest go first (counted)."""

    def __init__(self, limit: int = MAX_ROWS_BUFFERED) -> None:
        if limit < 1:
            raise ValueError(f"limit must be >= 1, got {limit!r}")
        self._rows: collections.deque[PlotRow] = collections.deque(maxlen=limit)
        self.dropped = 0

    def add(self, row: PlotRow) -> None:
        """Keep one row (dropping, and counting, the oldest when full)."""
        if len(self._rows) == self._rows.maxlen:
            self.dropped += 1
        self._rows.append(row)

    def take(self) -> list[PlotRow]:
        """Every row kept since the last take, oldest first; the buffer is then empty."""
        rows = list(self._rows)
        self._rows.clear()
        return rows
