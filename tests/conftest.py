"""Fixtures of the viewer tests: a headless Chromium (tests/test_viewer_browser.py) and a
recording meshcat visualizer (tests/test_viz_*.py)."""

from __future__ import annotations

import pytest
from browser import CHROMIUM, FLAGS, VIEWPORT, require_browser
from palm_scenes import RecordingWindow


@pytest.fixture(scope="session")
def chromium_context(tmp_path_factory):
    """One headless Chromium with a fresh profile for the session (closed at the end)."""
    require_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=CHROMIUM, headless=True,
            args=FLAGS, viewport=VIEWPORT)
        try:
            yield context
        finally:
            context.close()


@pytest.fixture
def page(chromium_context):
    """A new tab, closed after the test."""
    p = chromium_context.new_page()
    try:
        yield p
    finally:
        p.close()


@pytest.fixture
def rec():
    """A ``meshcat.Visualizer`` on a :class:`RecordingWindow`, and that window (no server)."""
    import meshcat

    window = RecordingWindow()
    return meshcat.Visualizer(window=window), window
