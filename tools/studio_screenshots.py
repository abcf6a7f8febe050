"""`make screenshots`: README's studio picture (docs/studio_wheelchair.png), made live.

Starts `epc-ros studio` (wheelchair) in a ROS domain of its own, opens the page in Debian's
headless chromium (selenium, /usr/bin/chromedriver), presses Start, holds the on-screen stick
forward and to the left until the path gives (alpha > 0 on the page), and saves the window.
Figures, not a test: nothing is asserted beyond getting there.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "studio_wheelchair.png")
    options = parser.parse_args(argv)
    from selenium import webdriver
    from selenium.webdriver import ActionChains
    from selenium.webdriver.chrome.service import Service

    from epc_ros.tools.studio import StudioGraph, studio_scenario

    with tempfile.TemporaryDirectory(prefix="epc_ros_screenshots_") as scratch:
        studio = StudioGraph(studio_scenario("wheelchair"), Path(scratch) / "run", port=0)
        chrome = webdriver.ChromeOptions()
        chrome.binary_location = "/usr/bin/chromium"
        for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                         "--window-size=1240,640", "--hide-scrollbars",
                         "--disable-background-timer-throttling",
                         "--disable-renderer-backgrounding",
                         "--disable-backgrounding-occluded-windows"):
            chrome.add_argument(argument)
        driver = None
        try:
            url = studio.start()
            driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=chrome)
            driver.get(url)
            _wait(lambda: driver.execute_script("return window.studio.role") == "driver", 20)
            driver.find_element("id", "start").click()
            stick = driver.find_element("id", "stick")
            _drive_left(driver, stick, ActionChains)
            options.out.parent.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(str(options.out))
            ActionChains(driver).release().perform()
        finally:
            if driver is not None:
                driver.quit()
            studio.stop()
    print(f"wrote {options.out}")
    return 0


def _live(driver, key: str):
    return driver.execute_script(f"return (window.studio.live || {{}}).{key}")


def _drive_left(driver, stick, action_chains, *, travel_m: float = 2.5,
                timeout_s: float = 120.0) -> None:
    """Hold the stick forward and left until the page shows ``travel_m`` travelled. When the
    start-up interlock wants a neutral stick again (the page fell silent on a loaded machine
    for longer than the input timeout), back to centre until GUIDED, then out again, as a
    person would."""
    deadline = time.monotonic() + timeout_s
    action_chains(driver).move_to_element(stick).click_and_hold().perform()
    while True:
        _wait(lambda: _live(driver, "mode") == "GUIDED", deadline - time.monotonic(),
              "GUIDED with the stick held at centre")
        action_chains(driver).move_to_element_with_offset(stick, -55, -70).perform()
        blocked_since = None
        while (_live(driver, "distance_m") or 0) <= travel_m:
            if time.monotonic() > deadline:
                raise SystemExit(f"make screenshots: the page did not show {travel_m} m "
                                 f"travelled within {timeout_s:g} s")
            if _live(driver, "mode") in ("STOPPED", "FAULT"):
                blocked_since = blocked_since or time.monotonic()
            else:
                blocked_since = None
            if blocked_since is not None and time.monotonic() - blocked_since > 0.5:
                break
            time.sleep(0.05)
        else:
            return
        action_chains(driver).move_to_element(stick).perform()


def _wait(condition, timeout_s: float, what: str = "the page") -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise SystemExit(f"make screenshots: timed out waiting for {what}")
        time.sleep(0.05)


if __name__ == "__main__":
    sys.exit(main())
