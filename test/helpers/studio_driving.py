"""Driving the studio page as a person (shared by the studio's browser tests): the on-screen
stick held, deflected and released with selenium's pointer actions, Reset and Start, judged on
the graph's messages (``helpers.studio_browser.GraphWatch``)."""

from __future__ import annotations

import collections
import math

import pytest

GUIDED, ELASTIC, STOPPED = 0, 1, 2
REASON_LOCKED = 21


def _pose(odometry) -> tuple[float, float, float]:
    p, q = odometry.pose.pose.position, odometry.pose.pose.orientation
    return (p.x, p.y, math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y ** 2 + q.z ** 2)))


def _speed(odometry) -> float:
    return math.hypot(odometry.twist.twist.linear.x, odometry.twist.twist.linear.y)


def _reset_and_start(run, driver, pose=(0.0, 0.0, 0.0)) -> None:
    """Reset to ``pose`` on the page, see the plant there at rest, then Start."""
    watch = run.watch
    for field, value in zip(("reset-x", "reset-y", "reset-yaw"), pose):
        element = driver.find_element("id", field)
        element.clear()
        element.send_keys(repr(float(value)))
    since = watch.now_ns()
    driver.find_element("id", "reset").click()
    watch.wait_for(lambda: any(
        max(abs(a - b) for a, b in zip(_pose(m), pose)) < 1e-9 and _speed(m) < 1e-9
        for _, m in watch.since("sim/ground_truth", since)), what=f"the plant reset to {pose}")
    watch.wait_for(lambda: any(
        max(abs(a - b) for a, b in zip(_pose(m), pose)) < 1e-6
        for _, m in watch.since("odom", since)), what=f"odometry reset to {pose}")
    driver.find_element("id", "start").click()
    watch.wait_for(lambda: watch.latest("epc/state") is not None
                   and watch.latest("epc/state").reason_code != REASON_LOCKED,
                   what="the controller released (Start)")


def _stick(driver):
    return driver.find_element("id", "stick")


def _hold_stick(run, driver) -> None:
    """Press the on-screen stick at its centre and hold it until the controller is GUIDED
    (the start-up interlock wants a held, centred stick first)."""
    from selenium.webdriver import ActionChains

    ActionChains(driver).move_to_element(_stick(driver)).click_and_hold().perform()
    run.watch.wait_for(lambda: run.watch.latest("epc/state").mode == GUIDED,
                       what="GUIDED with the stick held at centre")


WAITING_FOR_NEUTRAL, INPUT_DISABLED = 20, 22


def _drive(run, driver, dx_px: int, dy_px: int, condition, *, what: str) -> None:
    """Hold the on-screen stick deflected by (dx, dy) px until ``condition()``."""
    _hold_stick(run, driver)
    _drive_with(run, lambda: _move_stick(driver, dx_px, dy_px),
                lambda: _move_stick(driver, 0, 0), condition, what=what, driver=driver)


PAGE_STATE = """const s = window.studio;
const box = document.getElementById("stick").getBoundingClientRect();
return {held: s.held, stick: s.stick, sent: s.sent, refused: s.refused.length,
        last_refused: s.refused.slice(-3),
        box: [box.left, box.top], scroll: [window.scrollX, window.scrollY],
        focus: document.hasFocus()};"""


def _page_and_joys(run, driver) -> str:
    """What the page and the joy topic say, for a failure message."""
    page = driver.execute_script(PAGE_STATE) if driver is not None else None
    joys = run.watch.since("joy", run.watch.now_ns() - 3_000_000_000)
    recent = collections.Counter(_joy_tuple(m) for _, m in joys)
    return f"page {page}; joys of the last 3 s (sim) {dict(recent)}"


def _drive_with(run, deflect, centre, condition, *, what: str, timeout_s: float = 40.0,
                driver=None):
    """Deflect the held control until ``condition()``, as a person would: when the interlock
    wants neutral again (the page fell silent for 0.1 s on a loaded machine, so the studio
    released the input), back to centre until GUIDED, then out again."""
    import time

    watch = run.watch
    deadline = time.monotonic() + timeout_s
    while True:
        deflect()
        blocked_since = None
        while not condition():
            state = watch.latest("epc/state")
            if state.reason_code in (WAITING_FOR_NEUTRAL, INPUT_DISABLED):
                blocked_since = blocked_since or time.monotonic()
            else:
                blocked_since = None
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout_s:g} s waiting for {what}; "
                            f"{watch.describe()}; {_page_and_joys(run, driver)}")
            if blocked_since is not None and time.monotonic() - blocked_since > 0.3:
                break
            time.sleep(0.02)
        else:
            return
        centre()
        watch.wait_for(lambda: watch.latest("epc/state").mode == GUIDED,
                       what="GUIDED again at centre")


def _move_stick(driver, dx_px: int, dy_px: int) -> None:
    from selenium.webdriver import ActionChains

    ActionChains(driver).move_to_element_with_offset(_stick(driver), dx_px, dy_px).perform()


def _release_stick(driver) -> None:
    from selenium.webdriver import ActionChains

    ActionChains(driver).release().perform()


def _stamp_ns(message) -> int:
    """A message's header stamp (the sim time its publisher gave it), ns."""
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def _joy_tuple(joy) -> tuple:
    return (tuple(round(a, 6) for a in joy.axes), tuple(joy.buttons))
