"""Fixtures of the studio's browser tests: one studio graph per vehicle per module."""

from __future__ import annotations

import pytest

from helpers.studio_browser import require_browser, start_browser, studio_run


@pytest.fixture(scope="module")
def browser_ready():
    """Skip (CI=true: fail) without Debian's chromium, chromedriver and selenium."""
    require_browser()


@pytest.fixture(scope="module")
def wheelchair_studio(browser_ready, tmp_path_factory):
    """One wheelchair studio graph for the module's tests."""
    yield from studio_run("wheelchair", tmp_path_factory)


@pytest.fixture(scope="module")
def scooter_studio(browser_ready, tmp_path_factory):
    """One Scooter studio graph for the module's tests."""
    yield from studio_run("scooter", tmp_path_factory)


@pytest.fixture(scope="module")
def driver(browser_ready):
    """One headless chromium for the module (seconds to start: it starts while the studio's
    graph does). Tests name the studio fixture first, so the browser leaves before the
    studio stops."""
    browser = start_browser()
    try:
        yield browser
    finally:
        browser.quit()
