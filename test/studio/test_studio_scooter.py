"""The studio in a real headless browser, Scooter (issue 19 (8)): dragging the handle pushes
the simulated Scooter along the path, a lateral drag deforms it (alpha > 0, y > 0).

The page publishes operator/handle_wrench (the hand's push); the plant's sensor model makes
ft_sensor/wrench from it. Judged on ground truth and epc/state of the studio's graph.
"""

from __future__ import annotations

import math
import time

import pytest

pytest.importorskip("rclpy")

from helpers.studio_browser import open_page  # noqa: E402

# A realtime graph and a browser: run alone, after the rest (make test).
pytestmark = [pytest.mark.timeout(240), pytest.mark.realtime]

GUIDED, ELASTIC = 0, 1
REASON_LOCKED, WAITING_FOR_NEUTRAL, INPUT_DISABLED = 21, 20, 22


def _truth_x(watch) -> float:
    return watch.latest("sim/ground_truth").pose.pose.position.x


def _handle(driver):
    return driver.find_element("id", "stick")


def _drag(driver, dx_px: int, dy_px: int) -> None:
    from selenium.webdriver import ActionChains

    ActionChains(driver).move_to_element_with_offset(_handle(driver), dx_px, dy_px).perform()


def _push_until(run, driver, dx_px, dy_px, condition, *, what, timeout_s=45.0) -> None:
    """Hold the handle dragged by (dx, dy) px until ``condition()``; let go to hands-off
    and take it again when the interlock asks for it (hands off and tared first)."""
    from selenium.webdriver import ActionChains

    watch = run.watch
    deadline = time.monotonic() + timeout_s
    while True:
        ActionChains(driver).move_to_element(_handle(driver)).click_and_hold().perform()
        watch.wait_for(lambda: watch.latest("epc/state").mode in (GUIDED, ELASTIC),
                       timeout_s=20.0, what="GUIDED with the handle taken, not pushed")
        _drag(driver, dx_px, dy_px)
        blocked_since = None
        while not condition():
            state = watch.latest("epc/state")
            blocked = state.reason_code in (WAITING_FOR_NEUTRAL, INPUT_DISABLED)
            blocked_since = (blocked_since or time.monotonic()) if blocked else None
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout_s:g} s waiting for {what}; "
                            f"{watch.describe()}")
            if blocked_since is not None and time.monotonic() - blocked_since > 0.3:
                break
            time.sleep(0.02)
        else:
            return
        ActionChains(driver).release().perform()


def test_dragging_the_handle_pushes_the_scooter_and_a_lateral_drag_deforms(scooter_studio,
                                                                           driver):
    from selenium.webdriver import ActionChains

    run, watch = scooter_studio, scooter_studio.watch
    open_page(driver, run.url)
    assert driver.find_element("id", "vehicle").text.endswith("scooter")
    driver.find_element("id", "start").click()
    watch.wait_for(lambda: watch.latest("epc/state") is not None
                   and watch.latest("epc/state").reason_code != REASON_LOCKED,
                   what="the controller released (Start)")
    since = watch.now_ns()
    _push_until(run, driver, 0, -75,  # up: 30 N forward
                lambda: _truth_x(watch) > 0.5, what="the Scooter 0.5 m along the path")
    wrenches = [m for _, m in watch.since("operator/handle_wrench", since)]
    assert max(w.wrench.force.x for w in wrenches) == pytest.approx(30.0, abs=1.0)
    state = watch.latest("epc/state")
    assert abs(state.y) < 0.1 and state.s > 0.4  # along the path, guided
    ActionChains(driver).release().perform()
    # Up and left: 20 N forward, 24 N to the left: the path gives (alpha > 0), M moves left.
    lateral_since = watch.now_ns()
    _push_until(run, driver, -60, -50,
                lambda: any(m.alpha_translation > 0.0 and m.y > 0.05
                            for _, m in watch.since("epc/state", lateral_since)),
                what="alpha > 0 and y > 0.05 m on /epc/state")
    ActionChains(driver).release().perform()
    watch.wait_for(lambda: math.isclose(watch.latest("operator/handle_wrench").wrench.force.x,
                                        0.0, abs_tol=1e-12),
                   what="the released handle's zero push")
