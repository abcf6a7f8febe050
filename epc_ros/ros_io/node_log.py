"""A node's log lines at run time, without rclpy's per-call frame inspection.

rclpy's ``Logger.info``/``warning``/``error`` build a ``CallerId`` from the caller's frame with
``inspect.getframeinfo`` before anything is printed, throttled or not. That reads the caller's
source file through linecache and, on a module's first line, walks every loaded module's path
with ``os.path.realpath`` (``inspect.getmodule``): 40-45 ms for the fault injector's first
event line and the odometry's first wheel-fault warning (py-spy in a realtime Scooter
campaign), on the very sample that starts a fault; on a loaded two-core machine that burst
held the odometry 0.54 s silent and the controller stopped blind on stale poses. Once the
caches are warm a throttled-away call still costs ~0.55 ms (a bare disabled ``debug``: 3.6 us),
which a fault repeating on every 50 Hz sample pays on every sample.

:class:`NodeLog` takes the call site from ``sys._getframe`` (the code object and line) and hands
the line to the same rcutils call rclpy makes after its inspection, so the console, the log
file and /rosout get the same record (logger name, severity, function, file, line); the
``throttled_*`` lines print at most once per call site per period, decided on the steady
clock before anything else. The nodes print their start-up and shutdown lines through it too:
rclpy's first inspected line in a process costs ~25 ms of CPU (every module's path resolved),
paid by each of the few hundred node processes a test run starts.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from types import FrameType
from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.impl.logging_severity import LoggingSeverity

__all__ = ["LOG_THROTTLE_S", "NodeLog", "rcutils_emit"]

LOG_THROTTLE_S = 1.0
"""Shortest time between two prints of one call site's throttled line (s, steady clock)."""

Emit = Callable[[Any, LoggingSeverity, str, FrameType], None]


def rcutils_emit(logger: Any, severity: LoggingSeverity, text: str, caller: FrameType) -> None:
    """``text`` at ``severity`` on rclpy ``logger``, attributed to ``caller``'s frame, if the
    logger's level lets it through (what ``Logger.log`` does once it has its CallerId)."""
    if not logger.is_enabled_for(severity):
        return
    code = caller.f_code
    _rclpy.rclpy_logging_rcutils_log(severity, logger.name, text, code.co_name,
                                     code.co_filename, caller.f_lineno)


class NodeLog:
    """A node's run-time log lines (see the module docstring).

    Args:
        logger: the node's logger (``node.get_logger()``).
        period_s: the throttle period of the ``throttled_*`` lines (s).
        clock: the steady clock (s), injectable for tests.
        emit: where a line goes (default :func:`rcutils_emit`), injectable for tests.
    """

    def __init__(self, logger: Any, period_s: float = LOG_THROTTLE_S,
                 clock: Callable[[], float] = time.monotonic,
                 emit: Emit = rcutils_emit) -> None:
        self._logger = logger
        self._period_s = float(period_s)
        self._clock = clock
        self._emit = emit
        self._last_s: dict[tuple[Any, int], float] = {}
        self.suppressed = 0
        """Throttled lines not printed since the node started (all call sites)."""

    def info(self, text: str) -> None:
        self._emit(self._logger, LoggingSeverity.INFO, text, sys._getframe(1))

    def warning(self, text: str) -> None:
        self._emit(self._logger, LoggingSeverity.WARN, text, sys._getframe(1))

    def error(self, text: str) -> None:
        self._emit(self._logger, LoggingSeverity.ERROR, text, sys._getframe(1))

    def throttled_warning(self, text: str) -> None:
        caller = sys._getframe(1)
        if self._due(caller):
            self._emit(self._logger, LoggingSeverity.WARN, text, caller)

    def throttled_error(self, text: str) -> None:
        caller = sys._getframe(1)
        if self._due(caller):
            self._emit(self._logger, LoggingSeverity.ERROR, text, caller)

    def _due(self, caller: FrameType) -> bool:
        site = (caller.f_code, caller.f_lineno)
        now_s = self._clock()
        last_s = self._last_s.get(site)
        if last_s is not None and now_s - last_s < self._period_s:
            self.suppressed += 1
            return False
        self._last_s[site] = now_s
        return True
