"""Fixtures of the viewer tests: a headless Chromium (tests/test_viewer_browser.py) and a
recording meshcat visualizer (tests/test_viz_*.py); and the session's own folder for the compiled face IK
(planner.compiled), so the tests neither read nor fill the user's cache."""

from __future__ import annotations

import os
import shutil
import tempfile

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


_CACHE_DIR = "PALMGRASP_CACHE_DIR"
_session_cache: str | None = None


def pytest_configure(config):
    """Point planner.compiled at a fresh folder for the session (subprocesses inherit it), unless the caller chose
    one."""
    global _session_cache
    if _CACHE_DIR not in os.environ:
        _session_cache = os.environ[_CACHE_DIR] = tempfile.mkdtemp(prefix="palmgrasp-compiled-")


def pytest_unconfigure(config):
    """Remove the session's folder."""
    if _session_cache is not None:
        shutil.rmtree(_session_cache, ignore_errors=True)
        os.environ.pop(_CACHE_DIR, None)
