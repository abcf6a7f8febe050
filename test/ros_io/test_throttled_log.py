"""ThrottledLog: each call site prints at most once per period, decided before rclpy."""

from __future__ import annotations

from epc_ros.ros_io.throttled_log import ThrottledLog


class RecordingLogger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def warning(self, text: str) -> None:
        self.lines.append(("warning", text))

    def error(self, text: str) -> None:
        self.lines.append(("error", text))


def test_each_call_site_prints_once_per_period_and_counts_the_rest():
    now = [0.0]
    logger = RecordingLogger()
    log = ThrottledLog(logger, period_s=1.0, clock=lambda: now[0])

    def first_site(index: int) -> None:
        log.warning(f"first {index}")

    def second_site(index: int) -> None:
        log.error(f"second {index}")

    for index in range(50):  # 50 samples 20 ms apart: 1 s
        first_site(index)
        second_site(index)
        now[0] += 0.02
    # Each site printed once, at t = 0: the 50th sample is at 0.98 s, inside the period.
    assert logger.lines == [("warning", "first 0"), ("error", "second 0")]
    assert log.suppressed == 98
    first_site(50)  # t = 1.0 s: a period after the first print
    assert logger.lines[-1] == ("warning", "first 50")
    second_site(50)
    assert logger.lines[-1] == ("error", "second 50") and len(logger.lines) == 4


def test_a_suppressed_line_never_reaches_the_logger():
    calls = []

    class CountingLogger:
        def warning(self, text: str) -> None:
            calls.append(text)

    log = ThrottledLog(CountingLogger(), period_s=10.0, clock=lambda: 5.0)
    for _ in range(1000):
        log.warning("stuck")
    assert calls == ["stuck"] and log.suppressed == 999
