"""Fixtures of the studio's browser tests: one studio graph per vehicle per module."""

from __future__ import annotations

import pytest

from helpers.studio_browser import require_browser, studio_run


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
