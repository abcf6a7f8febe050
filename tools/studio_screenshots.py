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
                         "--disable-background-timer-throttling"):
            chrome.add_argument(argument)
        driver = None
        try:
            url = studio.start()
            driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=chrome)
            driver.get(url)
            _wait(lambda: driver.execute_script("return window.studio.role") == "driver", 20)
            driver.find_element("id", "start").click()
            stick = driver.find_element("id", "stick")
            ActionChains(driver).move_to_element(stick).click_and_hold().perform()
            _wait(lambda: driver.execute_script(
                "return (window.studio.live || {}).mode") == "GUIDED", 20)
            ActionChains(driver).move_to_element_with_offset(stick, -55, -70).perform()
            _wait(lambda: (driver.execute_script(
                "return (window.studio.live || {}).distance_m") or 0) > 2.5, 60)
            options.out.parent.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(str(options.out))
            ActionChains(driver).release().perform()
        finally:
            if driver is not None:
                driver.quit()
            studio.stop()
    print(f"wrote {options.out}")
    return 0


def _wait(condition, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise SystemExit("make screenshots: the studio page did not get there in time")
        time.sleep(0.05)


if __name__ == "__main__":
    sys.exit(main())
