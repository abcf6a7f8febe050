"""Log lines that repeat at a sample rate, throttled before rclpy is called.

rclpy's ``throttle_duration_sec`` is decided in C only after the Python logger has built a
``CallerId`` from the caller's frame: ~0.55 ms a call on the project's 2-core machine even
when nothing is printed (a bare disabled ``debug`` costs 3.6 us). A fault that repeats on
every sample pays that on every sample: the Scooter odometry during a stuck glide wheel
logs two such lines per 50 Hz sample. :class:`ThrottledLog` checks the steady clock per call
site first and hands rclpy only the lines that are printed.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

__all__ = ["LOG_THROTTLE_S", "ThrottledLog"]

LOG_THROTTLE_S = 1.0
"""Shortest time between two prints of one call site's line (s, steady clock)."""


class ThrottledLog:
    """A node's throttled warnings and errors: each call site prints at most once per
    ``period_s`` (as rclpy's throttle does, per call site), the others cost a clock read.

    Args:
        logger: the node's logger (``node.get_logger()``).
        period_s: the throttle period (s).
        clock: the steady clock (s), injectable for tests.
    """

    def __init__(self, logger: Any, period_s: float = LOG_THROTTLE_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._logger = logger
        self._period_s = float(period_s)
        self._clock = clock
        self._last_s: dict[tuple[Any, int], float] = {}
        self.suppressed = 0
        """Lines not printed since the node started (all call sites)."""

    def warning(self, text: str) -> None:
        if self._due(sys._getframe(1)):
            self._logger.warning(text)

    def error(self, text: str) -> None:
        if self._due(sys._getframe(1)):
            self._logger.error(text)

    def _due(self, caller: Any) -> bool:
        site = (caller.f_code, caller.f_lineno)
        now_s = self._clock()
        last_s = self._last_s.get(site)
        if last_s is not None and now_s - last_s < self._period_s:
            self.suppressed += 1
            return False
        self._last_s[site] = now_s
        return True
